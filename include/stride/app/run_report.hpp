// The end of stride run: what a run is judged by (the scenario's success criteria, on the
// simulator from its truth, on the robot from the controller's state), the report it writes
// (report.json, the same as --json prints) and the summary on the terminal.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>
#include <string>

#include "stride/can/candump_log.hpp"
#include "stride/config/board.hpp"
#include "stride/control/control_loop.hpp"
#include "stride/core/rt_thread.hpp"
#include "stride/core/rusage.hpp"
#include "stride/planner/planner_thread.hpp"
#include "stride/app/perception.hpp"
#include "stride/app/run_spec.hpp"
#include "stride/hal/hardware.hpp"
#include "stride/wbc/behaviour.hpp"

namespace stride::sim {
class World;
}

namespace stride::app {

class RunRecorder;

// Everything the report speaks of, gathered after the loop has run.
struct RunFacts {
  const RunSpec* spec = nullptr;
  std::string scenario, controller, init, log_dir;
  wbc::Motion motion = wbc::Motion::kStand;
  bool use_wbc = true;
  std::uint64_t seed = 0;
  double duration_s = 0.0, rate_hz = 0.0, wall_s = 0.0, nominal_height_m = 0.0;
  FaultPlan faults;
  double walk_start_s = -1.0;  // when the planned walk's clock started (negative: never)
  const config::Board* board = nullptr;
  const hal::Hardware* hw = nullptr;
  const control::ControlLoop* loop = nullptr;
  const RunRecorder* recorder = nullptr;
  const can::CandumpWriter* can_log = nullptr;
  const estimator::BaseStateSource* base_source = nullptr;
  const sim::World* truth = nullptr;         // the simulation target's; null on the robot
  const planner::PlanOutcome* plan = nullptr;  // a planned scenario's; null otherwise
  const wbc::PlanTable* walked_plan = nullptr;  // the plan the controller walked, if any
  const planner::ReplanStats* replans = nullptr;  // a planned walk's replans (the planner's side)
  control::ControlState operation_end_state = control::ControlState::kInit;  // when the stop began
  core::RtResult realtime;          // the control thread's
  core::RtResult planner_realtime;  // the planner thread's, with a plan
  core::PageFaults loop_page_faults;  // the control thread's over the loop (run() start to end)
  std::int64_t peak_rss_kb = -1;      // the process's, after the loop
  bool plotted = false;
  // Seeing the pallet (obstacle source apriltag): the perception thread's summary, the camera's
  // counters and the frames written to the run directory; null without.
  const PerceptionSummary* perception = nullptr;
  hal::CameraCounters camera;
  std::vector<std::string> frame_files;
  double end_s = 0.0;  // the target's clock when the loop ended (s), for the estimate's age
};

struct RunVerdict {
  bool success = false;
  std::string failure;  // the first unmet criterion
  double height_m, drift_m, tilt_deg, goal_error_m;  // at the end of operation; NaN where unknown
  bool fell = false;       // tilted over 45 degrees
  bool collapsed = false;  // the base went below the board's collapsed height while operating
  bool rest = false;       // the controlled stop lowered the base and every drive confirmed its exit
  // A planned walk: the yaw error to the plan's goal (deg), the feet standing on the top box's
  // surface (the pallets), the largest base angular velocity while walking (rad/s).
  double goal_yaw_error_deg = std::nan("");
  double goal_height_error_m = std::nan("");
  int feet_on_top = -1;  // -1: no box to stand on
  double peak_angular_velocity_rad_s = std::nan("");
};

RunVerdict judge(const RunFacts& facts);
class JsonWriter;
// The report's "obstacle" section (the pallets; run_report_obstacle.cpp).
void write_obstacle(JsonWriter& w, const RunFacts& facts);
// The report's "timeline" and "events", and its "threads" table (run_report_timeline.cpp).
void write_timeline(JsonWriter& w, const RunFacts& facts);
// The report's "replan" section (run_report_replan.cpp): a planned walk's replans.
void write_replan(JsonWriter& w, const RunFacts& facts);
void write_threads(JsonWriter& w, const RunFacts& facts);
std::string report_json(const RunFacts& facts, const RunVerdict& verdict);
void print_summary(const RunFacts& facts, const RunVerdict& verdict);

}  // namespace stride::app
