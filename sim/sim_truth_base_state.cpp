#include "stride/sim/sim_truth_base_state.hpp"

namespace stride::sim {

bool SimTruthBaseState::read(estimator::BaseState* out) {
  const World& w = hw_.truth();
  out->stamp_ns = static_cast<std::int64_t>(w.time_s() * 1e9);
  out->position = w.base_position();
  out->quaternion_xyzw = w.base_quaternion_xyzw();
  const Eigen::Matrix<double, 6, 1> twist = w.base_twist_body();
  out->linear_velocity_base = twist.head<3>();
  out->angular_velocity_base = twist.tail<3>();
  return true;
}

}  // namespace stride::sim
