// The first behaviour: enter motor mode, stand up from lying to the board's nominal stance height
// with joint-space PD over CAN (plus a gravity and weight-sharing feed-forward from the model, so
// the stance is reached without a steady-state error), hold, and the safety monitor inside every
// tick: a silent drive, a joint outside its limits or a non-finite reading sends the state machine
// to DAMP (no feed-forward, joint damping only), which it never leaves by itself.
#pragma once

#include <array>
#include <cstdint>

#include "stride/app/joint_io.hpp"
#include "stride/config/board.hpp"
#include "stride/core/fixed_vector.hpp"
#include "stride/model/data.hpp"
#include "stride/model/model.hpp"

namespace stride::app {

// kWbc: standing, and the whole-body controller (the caller) fills the commands; the safety
// monitor still runs first in every tick.
enum class ControlState : std::uint8_t { kInit, kStandUp, kStand, kWbc, kDamp };
const char* to_string(ControlState s);

enum class FaultKind : std::uint8_t {
  kDriveTimeout,
  kJointLimit,
  kVelocityLimit,
  kNonFinite,
  kNoBaseState,       // the whole-body controller lost its base state
  kControllerFailed,  // the whole-body controller's QPs failed several ticks in a row
};
const char* to_string(FaultKind k);

struct Fault {
  FaultKind kind = FaultKind::kDriveTimeout;
  int joint = -1;  // index into core::kJointNames
  int bus = -1;    // index into the board's buses
  double detected_at_s = 0.0;
  std::uint64_t tick = 0;
};

struct StandGains {
  double kp = 150.0;        // N m / rad
  double kd = 3.0;          // N m s / rad
  double damp_kd = 2.0;     // N m s / rad in DAMP
  // Stand-up in foot space through the model's leg inverse kinematics: the feet stay where they
  // are on the ground and the base rises above them to the stance's height. A joint-space
  // interpolation from lying to the nominal joint angles would ask the loaded feet to slide inward;
  // friction holds them, and the robot ends centimetres low, fighting itself with internal forces.
  double rise_s = 3.0;
  double limit_margin_rad = 0.05;  // beyond the board's joint limits before it is a fault
  double velocity_margin = 1.5;    // times the board's velocity limit before it is a fault
  // DAMP: joint damping, plus a spring that only acts beyond the joint limits (pushing back to
  // them): the robot settles without folding a joint past its range.
  double damp_limit_kp = 400.0;
  double damp_guard_rad = 0.1;  // the spring starts this far inside the limits
};

class StandController {
 public:
  StandController(const config::Board& board, const model::Model& model, StandGains gains = {});

  // One control tick at time t (s since start) from the decoded joint states and the drive
  // faults (faulted[j]: joint j's drive has timed out); fills the commands (except in kWbc), and
  // says whether to send enter-motor-mode frames instead.
  void update(double t, const JointState& joints, const std::array<bool, core::kNumJoints>& faulted,
              std::uint64_t tick, std::array<JointCommand, core::kNumJoints>& commands,
              bool* send_motor_mode);
  // The last check of a tick: commands the caller filled (the WBC's) must be finite; otherwise
  // DAMP, and the commands are replaced by DAMP's.
  void check_commands(double t, std::uint64_t tick, const JointState& joints,
                      std::array<JointCommand, core::kNumJoints>& commands);
  // A fault found outside the monitor (by the caller): DAMP, and recorded.
  void fault(FaultKind kind, double t, std::uint64_t tick) { trip(kind, -1, t, tick); }
  // In kStand, hands the commands over to the whole-body controller (kWbc).
  void hand_over() {
    if (state_ == ControlState::kStand) state_ = ControlState::kWbc;
  }
  double standing_since_s() const { return standing_since_s_; }

  ControlState state() const { return state_; }
  const core::FixedVector<Fault, 8>& faults() const { return faults_; }

 private:
  void trip(FaultKind kind, int joint, double t, std::uint64_t tick);
  void damp(const JointState& joints, std::array<JointCommand, core::kNumJoints>& commands) const;
  void feed_forward(const JointState& joints, double scale,
                    std::array<JointCommand, core::kNumJoints>& commands);
  // Base-frame foot positions of joint angles q (base at the origin, level).
  void feet_of(const std::array<double, core::kNumJoints>& q,
               std::array<Eigen::Vector3d, core::kNumLegs>& feet);
  // A few damped Newton steps from `q` toward the foot targets, within the joint limits.
  void inverse_kinematics(const std::array<Eigen::Vector3d, core::kNumLegs>& targets,
                          std::array<double, core::kNumJoints>& q);

  const model::Model& model_;
  model::Data data_;
  StandGains gains_;
  std::array<double, core::kNumJoints> nominal_{}, start_{}, lower_{}, upper_{}, torque_limit_{},
      velocity_limit_{};
  std::array<bool, core::kNumJoints> reported_{};  // joints with a fault already recorded
  double standing_since_s_ = -1.0;
  std::array<int, core::kNumJoints> bus_of_{};
  ControlState state_ = ControlState::kInit;
  double stand_up_start_s_ = 0.0;
  std::array<Eigen::Vector3d, core::kNumLegs> feet_start_{}, feet_nominal_{};
  std::array<double, core::kNumJoints> ik_q_{};  // warm start of the inverse kinematics
  int init_ticks_ = 0;
  core::FixedVector<Fault, 8> faults_;
};

}  // namespace stride::app
