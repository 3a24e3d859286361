#include "stride/app/stand_controller.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include "stride/model/algorithms.hpp"

namespace stride::app {

const char* to_string(ControlState s) {
  switch (s) {
    case ControlState::kInit: return "INIT";
    case ControlState::kStandUp: return "STAND_UP";
    case ControlState::kStand: return "STAND";
    case ControlState::kWbc: return "WBC";
    case ControlState::kDamp: return "DAMP";
  }
  return "?";
}

const char* to_string(FaultKind k) {
  switch (k) {
    case FaultKind::kDriveTimeout: return "drive_timeout";
    case FaultKind::kJointLimit: return "joint_limit";
    case FaultKind::kVelocityLimit: return "velocity_limit";
    case FaultKind::kNonFinite: return "non_finite";
    case FaultKind::kNoBaseState: return "no_base_state";
    case FaultKind::kControllerFailed: return "controller_failed";
  }
  return "?";
}

StandController::StandController(const config::Board& board, const model::Model& model,
                                 StandGains gains)
    : model_(model), data_(model), gains_(gains) {
  for (int j = 0; j < core::kNumJoints; ++j) {
    const config::JointConfig& jc = board.joints[j];
    nominal_[j] = jc.nominal_stance_rad;
    lower_[j] = jc.position_limit_rad.min;
    upper_[j] = jc.position_limit_rad.max;
    torque_limit_[j] = jc.torque_limit_nm;
    velocity_limit_[j] = jc.velocity_limit_rad_s;
    bus_of_[j] = jc.bus;
  }
  feet_of(nominal_, feet_nominal_);
}

void StandController::feet_of(const std::array<double, core::kNumJoints>& q,
                              std::array<Eigen::Vector3d, core::kNumLegs>& feet) {
  model::ConfigVector c = model::neutral_configuration();
  for (int j = 0; j < core::kNumJoints; ++j) c[7 + j] = q[j];
  model::foot_jacobians(model_, data_, c);
  feet = data_.foot_position;
}

void StandController::inverse_kinematics(const std::array<Eigen::Vector3d, core::kNumLegs>& targets,
                                         std::array<double, core::kNumJoints>& q) {
  for (int iter = 0; iter < 3; ++iter) {
    model::ConfigVector c = model::neutral_configuration();
    for (int j = 0; j < core::kNumJoints; ++j) c[7 + j] = q[j];
    model::foot_jacobians(model_, data_, c);
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      const Eigen::Matrix3d jl = data_.foot_jacobian[leg].block<3, 3>(0, 6 + 3 * leg);
      const Eigen::Vector3d e = targets[leg] - data_.foot_position[leg];
      // Damped least squares: well-behaved near the folded and the straight singularities.
      const Eigen::Matrix3d a = jl.transpose() * jl + 1e-4 * Eigen::Matrix3d::Identity();
      const Eigen::Vector3d dq = a.ldlt().solve(jl.transpose() * e);
      for (int k = 0; k < 3; ++k) {
        const int j = 3 * leg + k;
        // Inside the limits by a margin, so that tracking error never trips the limit monitor.
        const double margin = 2.0 * gains_.limit_margin_rad;
        q[j] = std::clamp(q[j] + dq[k], lower_[j] + margin, upper_[j] - margin);
      }
    }
  }
}

void StandController::trip(FaultKind kind, int joint, double t, std::uint64_t tick) {
  // Every joint's first fault is kept (up to the list's capacity), also after DAMP.
  bool seen = joint >= 0 && reported_[joint];
  for (const Fault& f : faults_) seen |= joint < 0 && f.joint < 0 && f.kind == kind;
  if (!seen) {
    if (joint >= 0) reported_[joint] = true;
    (void)faults_.push_back(Fault{kind, joint, joint >= 0 ? bus_of_[joint] : -1, t, tick});
  }
  state_ = ControlState::kDamp;
}

void StandController::damp(const JointState& joints,
                           std::array<JointCommand, core::kNumJoints>& commands) const {
  for (int j = 0; j < core::kNumJoints; ++j) {
    JointCommand c{0.0, 0.0, 0.0, gains_.damp_kd, 0.0};
    // Inside the guard band the spring's target is the joint itself (no force): pure damping.
    const double lo = lower_[j] + gains_.damp_guard_rad, hi = upper_[j] - gains_.damp_guard_rad;
    if (joints.valid[j] && std::isfinite(joints.q[j]) && (joints.q[j] < lo || joints.q[j] > hi)) {
      c.q = std::clamp(joints.q[j], lo, hi);
      c.kp = gains_.damp_limit_kp;
    }
    commands[j] = c;
  }
}

void StandController::check_commands(double t, std::uint64_t tick, const JointState& joints,
                                     std::array<JointCommand, core::kNumJoints>& commands) {
  for (int j = 0; j < core::kNumJoints && state_ != ControlState::kDamp; ++j) {
    const JointCommand& c = commands[j];
    if (!std::isfinite(c.q) || !std::isfinite(c.qd) || !std::isfinite(c.kp) ||
        !std::isfinite(c.kd) || !std::isfinite(c.tau)) {
      trip(FaultKind::kNonFinite, j, t, tick);
    }
  }
  if (state_ == ControlState::kDamp) {
    damp(joints, commands);
    return;
  }
  // Whoever filled the commands, no feed-forward beyond the board's torque limits leaves.
  for (int j = 0; j < core::kNumJoints; ++j) {
    commands[j].tau = std::clamp(commands[j].tau, -torque_limit_[j], torque_limit_[j]);
  }
}

// Joint torques that hold the robot's weight shared over four feet, with the base assumed level:
// tau = g_joints(q) - J_leg^T f, f = (0, 0, m g / 4). Without an estimator this is the best
// feed-forward a joint-space stand has; the PD closes the rest.
void StandController::feed_forward(const JointState& joints, double scale,
                                   std::array<JointCommand, core::kNumJoints>& commands) {
  model::ConfigVector q = model::neutral_configuration();
  for (int j = 0; j < core::kNumJoints; ++j) q[7 + j] = joints.q[j];
  model::foot_jacobians(model_, data_, q);
  const model::TangentVector& g = model::generalized_gravity(model_, data_, q);
  const Eigen::Vector3d f = -model_.gravity * (model_.total_mass / model::kNumFeet);
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const Eigen::Vector3d tau =
        data_.foot_jacobian[leg].block<3, 3>(0, 6 + 3 * leg).transpose() * f;
    for (int k = 0; k < 3; ++k) {
      const int j = 3 * leg + k;
      commands[j].tau = scale * (g[6 + j] - tau[k]);
    }
  }
}

void StandController::update(double t, const JointState& joints,
                             const std::array<bool, core::kNumJoints>& faulted, std::uint64_t tick,
                             std::array<JointCommand, core::kNumJoints>& commands,
                             bool* send_motor_mode) {
  *send_motor_mode = false;
  // Safety monitor first: it decides what this tick may send.
  for (int j = 0; j < core::kNumJoints; ++j) {
    if (faulted[j]) trip(FaultKind::kDriveTimeout, j, t, tick);
  }
  for (int j = 0; j < core::kNumJoints && state_ != ControlState::kDamp; ++j) {
    if (!joints.valid[j]) continue;
    if (!std::isfinite(joints.q[j]) || !std::isfinite(joints.qd[j]) ||
        !std::isfinite(joints.tau[j])) {
      trip(FaultKind::kNonFinite, j, t, tick);  // decoded replies are finite; offsets may not be
      continue;
    }
    if (state_ == ControlState::kInit) continue;
    if (joints.q[j] < lower_[j] - gains_.limit_margin_rad ||
        joints.q[j] > upper_[j] + gains_.limit_margin_rad) {
      trip(FaultKind::kJointLimit, j, t, tick);
    } else if (std::abs(joints.qd[j]) > gains_.velocity_margin * velocity_limit_[j]) {
      trip(FaultKind::kVelocityLimit, j, t, tick);
    }
  }

  switch (state_) {
    case ControlState::kInit:
      // Enter motor mode, repeated every tick until every drive has answered (a lost frame
      // leaves no drive limp), then two zero-gain ticks to read where the joints are.
      for (JointCommand& c : commands) c = JointCommand{};
      if (!joints.all_valid()) {
        *send_motor_mode = true;
        init_ticks_ = 0;
      } else if (init_ticks_++ >= 2) {
        start_ = joints.q;
        ik_q_ = joints.q;
        stand_up_start_s_ = t;
        feet_of(start_, feet_start_);
        state_ = ControlState::kStandUp;
      }
      break;
    case ControlState::kStandUp:
    case ControlState::kStand: {
      double load = 1.0;  // share of the weight the feet carry, for the feed-forward
      if (state_ == ControlState::kStandUp) {
        auto smooth = [](double x) { return x * x * (3.0 - 2.0 * x); };  // zero slope at the ends
        const double since = t - stand_up_start_s_;
        std::array<Eigen::Vector3d, core::kNumLegs> targets;
        // Rise straight above wherever the feet are: friction holds them, so following their
        // measured horizontal position (and planning only the height) leaves no internal force
        // for the PD to fight.
        std::array<Eigen::Vector3d, core::kNumLegs> feet_now;
        feet_of(joints.q, feet_now);
        const double x = smooth(std::min(1.0, since / gains_.rise_s));
        for (int leg = 0; leg < model::kNumFeet; ++leg) {
          targets[leg] = feet_now[leg];
          targets[leg].z() = (1.0 - x) * feet_start_[leg].z() + x * feet_nominal_[leg].z();
        }
        load = x;
        if (since >= gains_.rise_s) {
          state_ = ControlState::kStand;
          standing_since_s_ = t;
        }
        inverse_kinematics(targets, ik_q_);
      }
      for (int j = 0; j < core::kNumJoints; ++j) {
        commands[j].q = ik_q_[j];
        commands[j].qd = 0.0;
        commands[j].kp = gains_.kp;
        commands[j].kd = gains_.kd;
      }
      feed_forward(joints, load, commands);
      for (int j = 0; j < core::kNumJoints; ++j) {
        commands[j].tau = std::clamp(commands[j].tau, -torque_limit_[j], torque_limit_[j]);
      }
      break;
    }
    case ControlState::kWbc:
      break;  // the whole-body controller fills the commands
    case ControlState::kDamp:
      damp(joints, commands);
      break;
  }
}

}  // namespace stride::app
