// The simulation target behind hal::Hardware: the ODE world, the twelve simulated drives on four
// CAN loopback buses and the simulated IMU on a fifth loopback bus of its own (board imu.can, as
// on the robot: docs/estimator.md), advanced in lockstep by wait_next_tick() (one control period
// = several physics substeps). The control code sees only the buses and the clock; truth() is for
// reports and tests. Everything is allocated in the constructor.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>

#include "stride/hal/hardware.hpp"
#include "stride/can/loopback_transport.hpp"
#include "stride/core/clock.hpp"
#include "stride/core/fixed_vector.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/sim/camera_feed.hpp"
#include "stride/sim/drives.hpp"
#include "stride/sim/imu.hpp"
#include "stride/sim/world.hpp"

namespace stride::sim {

class SimHardware final : public hal::Hardware {
 public:
  // The seed feeds the drive fault model (seed) and the IMU noise (a value derived from it).
  // Throws std::invalid_argument (naming the values) if the control period is not a whole number
  // of physics steps, or the board or faults are out of the simulator's range.
  SimHardware(const config::Board& board, const config::Calibration& calibration,
              const SimParams& params, const DriveFaults& faults, std::uint64_t seed);
  ~SimHardware() override;

  int num_buses() const override { return num_buses_; }
  can::Transport& bus(int index) override { return buses_[index]->controller_end(); }
  // The IMU's bus: one sample per imu.rate_hz period, taken at physics substep boundaries (the
  // last at the period's end), stamped and counted in the device's sample time (simulated time).
  can::Transport* imu_bus() override { return &imu_bus_->controller_end(); }
  can::LoopbackBus& imu_loopback() { return *imu_bus_; }
  // The last IMU sample before quantization (tests).
  const hal::ImuSample& last_imu_sample() const { return imu_sample_; }
  const Imu& imu() const { return *imu_; }
  // From the next period on the IMU sends nothing: a silent IMU, for fault injection.
  void silence_imu() { imu_silent_ = true; }
  // The IMU goes silent once simulated time reaches at_s (stride run --fault imu-silent@T).
  void schedule_imu_silence(double at_s) { imu_silent_at_s_ = at_s; }
  std::int64_t now_ns() override { return tick_ * period_ns_; }
  // One control period: the drives take the commands sent and reply at once with the joint state
  // at the period's start (stamped kReplyLatencyNs later), physics substeps with the drives'
  // torques, then the bus clocks move to the period's end and one IMU sample is taken there.
  // The controller thus reads joint states one period old, as from real MIT drives. Returns 0,
  // or when paced the periods missed.
  std::int64_t wait_next_tick() override;
  std::int64_t tick_deadline_ns() const override;
  // From here on each period also lasts a period of the wall clock (stride run --realtime): after
  // the physics, wait_next_tick() sleeps until the period's end, and ticks have wall-clock
  // deadlines. Start-up only.
  void pace_to_wall_clock();
  // Once simulated time reaches at_s, one wait_next_tick() also sleeps `seconds` of wall time:
  // a stuck control thread, for the watchdog (stride run --fault stall:SECONDS@T).
  void schedule_stall(double at_s, double seconds);
  const char* target_name() const override { return "sim"; }

  // The front camera (sim/camera_feed.hpp: exposed in the physics steps, rendered on the reader's
  // thread), seeing `terrain` as it is; lockstep: each period waits for its frames to be read.
  // Start-up only; pace_to_wall_clock() ends the lockstep.
  void attach_camera(const config::Calibration& calibration, const terrain::Terrain& terrain,
                     const CameraParams& params, bool lockstep);
  bool read_camera(hal::CameraFrame* out, std::int64_t timeout_ns) override;
  hal::CameraCounters camera_counters() const override { return camera_ ? camera_->counters() : hal::CameraCounters{}; }
  // The camera, or null without one.
  CameraFeed* camera() { return camera_.get(); }

  const World& truth() const { return *world_; }
  // A push on the base: `force_world` from t_start for `duration` seconds (simulated time).
  // Pushes that overlap add up. Start-up, or between periods on the thread that calls
  // wait_next_tick() (faults timed from the walk's start); throws std::invalid_argument beyond
  // kMaxPushes. Never allocates.
  static constexpr int kMaxPushes = 8;
  void schedule_push(double t_start, const Eigen::Vector3d& force_world, double duration);
  const Drives& drives() const { return *drives_; }
  // The drive of `joint` stops answering once simulated time reaches at_s (--fault
  // drive-silent); between periods, as schedule_push.
  void schedule_drive_silence(int joint, double at_s) { drives_->set_death_time(joint, at_s); }
  // The loopback bus itself (both ends), e.g. for a test that injects frames.
  can::LoopbackBus& loopback(int index) { return *buses_[index]; }
  int substeps_per_tick() const { return substeps_; }
  std::int64_t period_ns() const { return period_ns_; }

 private:
  static constexpr int kMaxBuses = 8;

  model::Model model_;
  std::array<std::unique_ptr<can::LoopbackBus>, kMaxBuses> buses_;
  int num_buses_ = 0;
  std::unique_ptr<World> world_;
  std::unique_ptr<Drives> drives_;
  std::unique_ptr<Imu> imu_;
  std::unique_ptr<can::LoopbackBus> imu_bus_;
  std::unique_ptr<CameraFeed> camera_;
  hal::ImuSample imu_sample_;
  std::uint32_t imu_base_id_ = 0;
  int imu_every_substeps_ = 0;  // physics substeps per IMU sample
  bool imu_silent_ = false;
  double imu_silent_at_s_ = std::numeric_limits<double>::infinity();
  struct Push {
    double start_s, end_s;
    Eigen::Vector3d force_world;
  };
  core::FixedVector<Push, kMaxPushes> pushes_;
  std::unique_ptr<core::PeriodicTimer> pacer_;
  double stall_at_s_ = 0.0, stall_s_ = 0.0;
  std::int64_t tick_ = 0;
  std::int64_t period_ns_ = 0;
  int substeps_ = 0;
  double period_s_ = 0.0;
};

}  // namespace stride::sim
