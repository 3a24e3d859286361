// Seeing the pallet during a run: the perception thread takes the target's camera frames
// (hal::Hardware::read_camera: the simulator's renderer, or the robot's camera), detects the
// tag36h11 tags, and fuses the pallet's pose in the world (vision::PalletLocalizer) through the
// base's estimated pose at each frame's exposure; once the pose has settled over a few frames and
// the robot stands, it asks the planner thread for the walk with the pallet where it is seen and
// the plan's start where the robot believes it stands. The control thread's only part is the
// history of base poses that the run's observer fills after each tick (lock-free, no allocation).
// Frames are kept in buffers allocated at start-up and written to the run directory at the end.
// docs/vision.md.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <functional>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "stride/control/control_loop.hpp"
#include "stride/core/latency_histogram.hpp"
#include "stride/core/rt_thread.hpp"
#include "stride/hal/hardware.hpp"
#include "stride/planner/planner_thread.hpp"
#include "stride/terrain/terrain.hpp"
#include "stride/vision/pallet_localizer.hpp"
#include "stride/vision/tag_detector.hpp"

namespace stride::app {

// The base's pose after each tick, as the controllers had it (the estimator's, or the named
// stand-in), for the perception thread to look up at a frame's exposure. One writer (the run's
// observer, on the control thread), one reader; each entry under a sequence lock.
class BasePoseHistory final : public control::TickObserver {
 public:
  struct Entry {
    std::int64_t stamp_ns = 0;  // the tick's time on the target's clock
    bool valid = false;         // the base state was read this tick
    control::ControlState state = control::ControlState::kInit;
    Eigen::Isometry3d world_from_base = Eigen::Isometry3d::Identity();
  };
  static constexpr int kSize = 256;  // 0.64 s at 400 Hz

  // The tick's time on the target's clock: now_ns of `hw`, read by the observer.
  explicit BasePoseHistory(hal::Hardware& hw) : hw_(hw) {}
  void after_tick(const control::ControlLoop& loop) override;
  // The writer's side: one entry (after_tick() makes it from the loop).
  void push(const Entry& entry);

  // The entry nearest to stamp_ns among those kept; empty before the first tick, or when the
  // nearest is more than `tolerance_ns` away.
  std::optional<Entry> at(std::int64_t stamp_ns, std::int64_t tolerance_ns) const;
  std::optional<Entry> latest() const;

 private:
  // stamp, valid and state, position (3), rotation (9, row-major).
  static constexpr int kWords = 14;
  struct Slot {
    std::atomic<std::uint32_t> seq{0};
    std::array<std::atomic<std::uint64_t>, kWords> words{};
  };
  bool read(int index, Entry* out) const;

  hal::Hardware& hw_;
  std::array<Slot, kSize> slots_{};
  std::atomic<std::int64_t> written_{0};
};

// Several observers after each tick, in order.
class TickObservers final : public control::TickObserver {
 public:
  // Throws std::invalid_argument beyond 4 (null ones are left out).
  explicit TickObservers(std::initializer_list<control::TickObserver*> list);
  void after_tick(const control::ControlLoop& loop) override;

 private:
  std::array<control::TickObserver*, 4> list_{};
  int n_ = 0;
};

struct PerceptionConfig {
  terrain::TerrainKind env = terrain::TerrainKind::kSinglePallet;
  terrain::TagSet tags;        // the pallet's tags, as placed on it
  double pose_max_age_s = 2.0;  // board.yaml camera.pose_max_age_s
  int frames_to_plan = 5;       // fused frames before the plan is asked for
  Eigen::Vector3d com_in_base = Eigen::Vector3d::Zero();
  double foot_radius = 0.0;
  int save_raw_frames = 0;  // the first N frames kept as they came (stride run --save-frames)
  // A disturbance for the simulation's suites (stride run --sighting-error M,DEG): the pallet's
  // pose of the first plan request is off by M along the pallet's heading and DEG in yaw, as a
  // first detection from afar may be; later sightings are as seen.
  double first_sighting_error_m = 0.0, first_sighting_error_rad = 0.0;
  core::RtConfig rt;        // the board's perception thread, or normal scheduling
  // Called on the thread as it ends, early (the camera failed) or at stop() (simulation: releases
  // the camera's lockstep, so the loop waits for no frame nobody reads).
  std::function<void()> on_exit;
};

// One frame kept for the run directory: the pixels and what was detected in them.
struct KeptFrame {
  std::string name;  // "first_detection", "plan_request", "last_detection", or "raw_0007"
  std::int64_t index = -1;
  double stamp_s = 0.0;
  vision::GrayImage image;
  vision::TagDetections detections;
};

// What the perception thread did, for the report (read after the run, or by the app's thread).
struct PerceptionSummary {
  std::int64_t frames = 0;              // frames read from the camera
  std::int64_t frames_with_tags = 0;    // one or more of the pallet's tags detected
  std::int64_t frames_without_base = 0;  // no base pose at the exposure: not used
  std::array<std::int64_t, 6> outcomes{};  // by vision::FrameOutcome
  vision::PalletEstimate estimate;
  double last_frame_s = 0.0;  // the newest frame's exposure (target clock, s)
  double first_tags_s = -1.0;  // the first frame with one of the pallet's tags (-1: none)
  bool requested = false;     // the plan was asked for
  double request_s = 0.0;     // when (the base pose's time)
  Eigen::Vector3d task = Eigen::Vector3d::Zero();  // the task it asked for (X, Y, YAW)
  terrain::PalletPose pallet_at_request;
  int frames_at_request = 0;
  std::string waiting;  // why no plan was asked for yet (empty once asked)
  std::string error;    // why the thread stopped early (the camera failed), or empty
  core::RtResult realtime;  // what the thread's real-time set-up was granted
  // A frame's production once it was there (the rendering in simulation, the dequeue and
  // conversion on the robot), its detection and its localization.
  core::LatencyHistogram read_ns, detect_ns, localize_ns;
};

class Perception {
 public:
  // Starts the thread. `planner` may be null (no plan to ask for: the pose is only reported).
  // hw, history and planner must outlive it.
  Perception(const PerceptionConfig& config, hal::Hardware& hw, const vision::CameraModel& camera,
             const Eigen::Isometry3d& base_from_camera, const BasePoseHistory& history,
             planner::PlannerThread* planner);
  ~Perception();
  Perception(const Perception&) = delete;
  Perception& operator=(const Perception&) = delete;

  // Ends the thread (after the frame in hand); then summary() and frames() are final.
  void stop();

  PerceptionSummary summary() const;
  // The frames kept (the named ones that happened, then the raw ones), after stop().
  std::vector<const KeptFrame*> frames() const;

  // The task that puts the plan's start at the robot's CoM (world), seen from a pallet at `pallet`
  // (nlp::scenario_task's inverse), each component pulled into its range when within 3 cm or 2
  // degrees of it; empty, with `why`, when further out.
  // Why the plan cannot be asked for yet with the estimate `e` and the newest base pose `now`
  // (null: none yet): not seen, seen in too few frames, no base pose, the robot not standing, the
  // pose older than config.pose_max_age_s. Empty when it can. tags_seen_without_base: the
  // last frame with tags had no base pose to place them (said instead of "not seen").
  static std::string not_ready(const vision::PalletEstimate& e, const BasePoseHistory::Entry* now,
                               const PerceptionConfig& config, bool tags_seen_without_base = false);
  static std::optional<Eigen::Vector3d> task_for(terrain::TerrainKind env, const terrain::PalletPose& pallet,
                                                 const Eigen::Isometry3d& world_from_base,
                                                 const Eigen::Vector3d& com_in_base, std::string* why);

 private:
  void loop();
  void frame(const hal::CameraFrame& f);
  // Asks for the plan when the pose has settled and the robot stands; else says why not.
  void maybe_request(const hal::CameraFrame& f);
  void keep(KeptFrame& slot, const hal::CameraFrame& f);

  PerceptionConfig config_;
  hal::Hardware& hw_;
  const BasePoseHistory& history_;
  planner::PlannerThread* planner_;
  vision::TagDetector detector_;
  vision::PalletLocalizer localizer_;
  vision::TagDetections detections_;
  KeptFrame first_, request_, last_;
  std::vector<KeptFrame> raw_;
  int raw_kept_ = 0;
  bool tags_seen_without_base_ = false;
  mutable std::mutex mutex_;  // guards summary_ (never taken by the control thread)
  PerceptionSummary summary_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// The kept frames into `dir` (made): each named one as PNG with its detections drawn (outline,
// ID, axes from the tag's pose), each raw one as PGM. Returns the files' names, in order.
std::vector<std::string> write_kept_frames(const Perception& perception, const vision::CameraModel& camera,
                                           const terrain::TagSet& tags, const std::string& dir);

}  // namespace stride::app
