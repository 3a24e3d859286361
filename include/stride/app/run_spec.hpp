// What one stride run is asked to do, as data: the scenario, the target, the simulation's
// settings and injected faults, the planned walk's task and planner. stride run fills it from its
// options (each checked once, here), stride eval builds one per task; run_scenario() runs it.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "stride/nlp/formulation.hpp"
#include "stride/planner/planner.hpp"
#include "stride/terrain/terrain.hpp"
#include "stride/wbc/behaviour.hpp"

namespace stride::app {

class Args;

// What the --fault options ask for, every one of them.
struct FaultPlan {
  // A fault's time: seconds into the run, or (@walk+T) after the planned walk's start, the
  // instant its clock starts once the re-stance is done (wbc::Behaviour::walk_start_s).
  struct When {
    double s = 0.0;
    bool from_walk = false;
    // In the run's time, given when the walk started (negative: it has not; a walk-relative
    // time is then never).
    double in_run(double walk_start_s) const {
      if (!from_walk) return s;
      return walk_start_s >= 0.0 ? walk_start_s + s : std::numeric_limits<double>::infinity();
    }
  };
  struct Silent {
    int joint;  // drive-silent:JOINT@T: the drive stops answering at T
    When at;
  };
  struct Push {
    double force_n;  // push:FORCEN@T: lateral (+y) push on the base for 0.2 s
    When at;
  };
  std::vector<Silent> silent;
  std::vector<Push> pushes;
  bool garbage_frames = false;
  double stall_s = 0.0;  // stall:SECONDS@T: the control thread held up
  When stall_at;
  bool imu_silent = false;  // imu-silent@T: the IMU stops sending
  When imu_silent_at;

  bool any() const {
    return !silent.empty() || !pushes.empty() || garbage_frames || stall_s > 0.0 || imu_silent;
  }
  // Whether a fault's time is given from the walk's start.
  bool any_from_walk() const {
    bool walk = (stall_s > 0.0 && stall_at.from_walk) || (imu_silent && imu_silent_at.from_walk);
    for (const Silent& s : silent) walk |= s.at.from_walk;
    for (const Push& p : pushes) walk |= p.at.from_walk;
    return walk;
  }
  // When joint's drive is made silent, in the run's time (infinity: never).
  double silent_at(int joint, double walk_start_s) const {
    for (const Silent& s : silent) {
      if (s.joint == joint) return s.at.in_run(walk_start_s);
    }
    return std::numeric_limits<double>::infinity();
  }
  bool silences(int joint) const {
    for (const Silent& s : silent) {
      if (s.joint == joint) return true;
    }
    return false;
  }
};

// Every --fault, each checked: the kind, the joint, the force and the time within the run.
FaultPlan parse_faults(const std::vector<std::string>& specs, double duration);

struct RunSpec {
  std::string scenario = "stand";  // stand, sway, trot_in_place, flat, single_pallet, double_pallet
  wbc::Motion motion = wbc::Motion::kStand;
  // A planned walk (flat and the pallets): its terrain, task (nlp/scenario.hpp), initializer,
  // the cap on the online optimization (then the capped plan is walked, converged or not), the
  // problem variant, a kinematic box for experiments.
  bool planned = false;
  terrain::TerrainKind plan_env = terrain::TerrainKind::kFlat;
  Eigen::Vector3d task = Eigen::Vector3d(-1.5, 0.0, 0.0);
  planner::Init init = planner::Init::kHeuristic;
  std::optional<int> iterations;
  // Replanning while walking at this rate of the plan's time (0: off; docs/replanning.md).
  double replan_hz = 5.0;
  std::optional<int> replan_iterations;  // the replans' iteration cap (experiments, tests)
  nlp::Variant variant = nlp::Variant::kFull;
  std::optional<Eigen::Vector3d> box;
  // Where a pallet walk's planner takes the pallet's pose from: the camera's frames and the tags
  // on the pallet ("apriltag": the robot plans with the pallet where it sees it), or the
  // scenario's pose as given ("given"); flat ground has none.
  std::string obstacle_source = "given";
  int save_frames = 0;  // the first N camera frames kept as raw PGM in the run directory
  // sim, apriltag: the first sighting's error handed to the planner (PerceptionConfig).
  double sighting_error_m = 0.0, sighting_error_deg = 0.0;

  std::string target = "sim";  // sim or robot
  std::string controller = "wbc";  // wbc or pd
  // The whole-body controller's base state: the robot's estimator, or (simulation, for diagnosis)
  // the simulator's truth passed through.
  std::string state_source = "estimator";
  bool smoother = true;  // the estimator's fixed-lag smoother beside the filter
  double duration_s = 12.0;
  std::uint64_t seed = 1;
  std::string board_dir = "boards/anymal_c", calib_dir = "calib/anymal_c_sim";
  std::string iface;  // robot: the buses' interfaces in place of the board's (--iface), or empty
  std::string log_root = "logs";  // empty: no run directory (stride eval), the report only
  bool realtime = false;            // sim: the board's real-time scheduling, wall-clock periods
  bool allow_non_realtime = false;  // robot: run without what real-time set-up was not granted

  // The simulation target.
  bool start_lying = true;
  terrain::Terrain terrain;  // the world's terrain (a pallet scenario's is its own)
  double friction = 0.8, contact_stiffness = 1e5, contact_damping = 2e3;
  double drop_rate = 0.0;
  int reply_delay_ticks = 0;
  FaultPlan faults;

  bool quiet = false;       // nothing on stderr but errors (--json, stride eval)
  bool catch_signals = true;  // SIGINT and SIGTERM begin the controlled stop

  bool use_wbc() const { return controller == "wbc"; }
  bool pallets() const { return planned && plan_env != terrain::TerrainKind::kFlat; }
};

// stride run's options (the lists both verbs share), and the spec they ask for. Throws
// UsageError naming the option, the value and what is allowed; refuses options the target or
// scenario would ignore.
void add_run_options(Args& args);
RunSpec run_spec_from(const Args& args);

}  // namespace stride::app
