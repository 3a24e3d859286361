// The simulation target: world, drives and IMU in lockstep. See
// include/stride/sim/sim_hardware.hpp.
#include "stride/sim/sim_hardware.hpp"

#include <cmath>
#include <stdexcept>

namespace stride::sim {

SimHardware::SimHardware(const config::Board& board, const config::Calibration& calibration,
                         const SimParams& params, const DriveFaults& faults, std::uint64_t seed)
    : model_(model::build_model(board.urdf)) {
  num_buses_ = static_cast<int>(board.buses.size());
  if (num_buses_ > kMaxBuses) throw std::invalid_argument("sim: too many CAN buses");
  if (board.control_rate_hz <= 0.0) throw std::invalid_argument("sim: control rate must be > 0");
  period_s_ = 1.0 / board.control_rate_hz;
  const double steps = period_s_ / params.step_s;
  substeps_ = static_cast<int>(std::lround(steps));
  if (substeps_ < 1 || std::abs(steps - substeps_) > 1e-9) {
    throw std::invalid_argument("sim: the control period must be a whole number of physics steps");
  }
  period_ns_ = std::llround(period_s_ * 1e9);

  std::array<can::LoopbackBus*, kMaxBuses> raw{};
  for (int b = 0; b < num_buses_; ++b) {
    buses_[b] = std::make_unique<can::LoopbackBus>(64, board.buses[b].interface);
    raw[b] = buses_[b].get();
  }
  world_ = std::make_unique<World>(board.urdf, model_, params);
  if (params.initial == InitialState::kLying) {
    world_->settle_lying();
  } else {
    model::JointVector stance;
    for (int j = 0; j < model::kNj; ++j) stance[j] = board.joints[j].nominal_stance_rad;
    model::ConfigVector q = model::standing_configuration(model_, stance);
    // standing_configuration already rests the foot spheres on z = 0; drop from a little above.
    q[2] += params.standing_drop_m;
    world_->set_state(q, model::TangentVector::Zero());
  }
  drives_ = std::make_unique<Drives>(board, calibration, faults, seed, raw.data());
  imu_ = std::make_unique<Imu>(board.imu, calibration.imu_in_base, seed ^ 0x9E3779B97F4A7C15ull);
  imu_->reset(*world_);
}

SimHardware::~SimHardware() = default;

bool SimHardware::read_imu(app::ImuSample* out) {
  if (!imu_fresh_) return false;
  *out = imu_sample_;
  imu_fresh_ = false;
  return true;
}

std::int64_t SimHardware::wait_next_tick() {
  World& w = *world_;
  drives_->consume_commands(w.time_s());
  model::JointVector tau;
  for (int k = 0; k < substeps_; ++k) {
    drives_->compute_torques(w.joint_positions(), w.joint_velocities(), w.time_s(), &tau);
    w.apply_joint_torques(tau);
    w.step();
  }
  ++tick_;
  for (int b = 0; b < num_buses_; ++b) buses_[b]->set_time_ns(now_ns());
  drives_->send_replies(w.joint_positions(), w.joint_velocities(), w.time_s());
  imu_sample_ = imu_->sample(w, period_s_, now_ns());
  imu_fresh_ = true;
  return 0;
}

}  // namespace stride::sim
