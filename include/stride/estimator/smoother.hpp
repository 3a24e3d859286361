// The fixed-lag smoother: a Ceres factor graph over the last window_keyframes keyframes (every
// keyframe_every_ticks control ticks: 20 Hz over 1.5 s by default), with IMU preintegration
// between keyframes, stance-foot (leg odometry) factors under a Cauchy loss, the marginalization
// prior (what the keyframes that left the window knew, the gauge's directions taken out) and the
// gauge (the oldest keyframe's position and yaw held where the last solve put them); see
// docs/estimator.md for why. Each solve is bounded by max_solver_time_s and max_iterations.
//
// Threads: the control thread push()es one SmootherInput a tick into a fixed SPSC ring (no
// allocation, no lock, never waits; a full ring drops and counts) and polls corrections from a
// triple buffer. The smoother's own thread (start()/stop()) drains the ring, builds keyframes and
// solves; Ceres and every allocation live there. process() does the same work synchronously (replay,
// tests). Ceres stays out of this header (pimpl).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/core/latency_histogram.hpp"
#include "stride/core/rt_thread.hpp"
#include "stride/estimator/types.hpp"
#include "stride/model/model.hpp"

namespace stride::estimator {

// docs/estimator.md gives each setting's reason.
struct SmootherParams {
  int keyframe_every_ticks = 20;  // 20 Hz at 400 Hz
  int window_keyframes = 30;      // 1.5 s
  double max_solver_time_s = 0.02;
  int max_iterations = 8;
  // IMU densities (from the board).
  double gyro_noise = 1.87e-4, accel_noise = 1.86e-3;
  double gyro_bias_walk = 2.66e-5, accel_bias_walk = 4.33e-4;
  // Leg odometry: foot position noise per axis (m), encoders (rad), the Cauchy loss's scale (in
  // standard deviations).
  double kinematics_noise_m = 0.002, encoder_noise_rad = 0.002, cauchy_scale = 3.0;
  double joint_latency_s = 0.0025;
  bool rolling_feet = true;
  // The first prior (the filter's state; tilt, velocity, biases) and the gauge on the oldest
  // keyframe (position, yaw).
  double anchor_position_m = 1e-3, anchor_tilt_rad = 3e-3, anchor_yaw_rad = 1e-3;
  double anchor_velocity_m_s = 0.02, anchor_gyro_bias = 5e-3, anchor_accel_bias = 0.05;
  // Keep the smoothed keyframes leaving the window (replay's trajectory; allocates).
  bool record_trajectory = false;
};

SmootherParams smoother_params_for(const config::Board& board);

// A smoothed keyframe: the IMU frame in the world.
struct SmoothedKeyframe {
  std::int64_t stamp_ns = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  // bias-corrected rate, IMU frame
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero(), accel_bias = Eigen::Vector3d::Zero();
};

// A smoothed keyframe's base frame (the IMU's mounting undone): position, rotation (world from
// base), world velocity. Allocates nothing.
struct SmoothedBase {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
};
SmoothedBase base_of(const SmoothedKeyframe& k, const config::Pose& imu_in_base);

struct SmootherStats {
  std::uint64_t ticks = 0, keyframes = 0, solves = 0;
  std::uint64_t dropped_inputs = 0;        // the ring was full
  std::uint64_t time_limited = 0;          // solves ended by max_solver_time_s
  std::uint64_t iteration_limited = 0;     // ... by max_iterations
  std::uint64_t failed = 0;                // Ceres reported no usable solution
  std::uint64_t leg_factors = 0;           // in the last solve
  double last_solve_ms = 0.0, max_solve_ms = 0.0, mean_solve_ms = 0.0;
  core::LatencyHistogram solve_ns;         // every solve's wall time
  int window = 0;                          // keyframes in the window
  // Heap use on the smoother's thread (Ceres builds each solve's problem on the heap; the
  // control thread does not wait on it), counted by the allocation hooks where linked.
  std::uint64_t heap_allocations = 0, heap_frees = 0;
};

class FixedLagSmoother {
 public:
  static constexpr std::size_t kInputCapacity = 2048;  // ticks: 5 s at 400 Hz

  FixedLagSmoother(const model::Model& model, const SmootherParams& params,
                   const config::Pose& imu_in_base);
  ~FixedLagSmoother();  // stops the thread
  FixedLagSmoother(const FixedLagSmoother&) = delete;
  FixedLagSmoother& operator=(const FixedLagSmoother&) = delete;

  // Control thread: real-time safe. False when the ring was full (counted).
  bool push(const SmootherInput& in);
  // Control thread: the newest correction, if one came since the last call.
  bool poll_correction(Correction* out);

  // The smoother's thread: real-time settings applied on it when given (the board's
  // threads.smoother). Start-up and shut-down only.
  void start(const core::RtConfig* rt = nullptr);
  void stop();
  bool running() const;
  // Simulation in lockstep (before start()): solves bounded by max_iterations alone, and sync()
  // waits until the thread has taken in (and solved on) every input pushed, so the corrections
  // arrive at the same tick whatever the machine's speed (docs/estimator.md).
  void set_lockstep(bool lockstep);
  void sync();

  // Without the thread: drains the ring, solves if a keyframe was added. Returns the solves.
  int process();
  // Replay: at the end, the window's keyframes join the recorded trajectory.
  void flush_trajectory();
  const std::vector<SmoothedKeyframe>& trajectory() const;
  // The newest keyframe of the last solve (false before the first). One reading thread.
  bool latest(SmoothedKeyframe* out) const;
  // The IMU's mounting the smoother was built with (for base_of()).
  const config::Pose& imu_in_base() const;
  // The smoother's counters, as of its last solve (any one reading thread).
  SmootherStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stride::estimator
