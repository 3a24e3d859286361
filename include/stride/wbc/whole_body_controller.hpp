// The 400 Hz whole-body controller: a hierarchy of three QPs over x = [generalized accelerations
// (18), contact forces (3 per stance foot)], each solved in the null space of the levels above
// (Bellicoso et al. 2016 style), with every inequality of level 1 kept as a hard constraint in
// the levels below, so a lower level can never buy its objective with an infeasible torque or
// force.
//   1. floating-base equations of motion, stance feet do not accelerate; torque limits, friction
//      pyramid and unilateral normal force; swing legs' joint speeds (swing_velocity_limit, and
//      towards their position limits with swing_position_limits);
//   2. base linear and angular acceleration (PD on the reference plus its feed-forward) and
//      swing-foot acceleration;
//   3. contact forces toward the reference forces (or toward small forces when there are none).
// Torques follow from the joint rows of the equations of motion. Sizes are fixed for the worst
// case (4 stance feet); everything is allocated in the constructor (WbcData), nothing in update().
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>

#include "stride/model/data.hpp"
#include "stride/model/model.hpp"

namespace stride::wbc {

inline constexpr int kMaxStance = 4;
inline constexpr int kMaxVars = model::kNv + 3 * kMaxStance;                    // 30
inline constexpr int kMaxEq1 = 6 + 3 * kMaxStance;                              // 18
// 48: torque bounds, then per foot either its stance rows (fz bounds, pyramid) or, in swing, its
// three joints' speed bounds (6 rows either way).
inline constexpr int kMaxIneq = 2 * model::kNj + 6 * kMaxStance;
inline constexpr int kNullDim = model::kNj;  // dimension left after level 1: always 12

// Eigen's fixed-size vectors are not zeroed by value-initialization: an array of them is.
using FootVectors = std::array<Eigen::Vector3d, model::kNumFeet>;
inline FootVectors zero_feet() {
  FootVectors f;
  f.fill(Eigen::Vector3d::Zero());
  return f;
}

// What to track, in the world frame.
struct WbcReference {
  Eigen::Vector3d base_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d base_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d base_acceleration = Eigen::Vector3d::Zero();
  Eigen::Matrix3d base_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d base_angular_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d base_angular_acceleration = Eigen::Vector3d::Zero();
  std::array<bool, model::kNumFeet> stance{true, true, true, true};
  FootVectors foot_position = zero_feet();  // swing feet
  FootVectors foot_velocity = zero_feet();
  FootVectors foot_acceleration = zero_feet();
  FootVectors force = zero_feet();  // stance feet, force on the robot
  bool has_forces = false;
};

struct WbcParams {
  double kp_base_linear = 400.0, kd_base_linear = 40.0;    // 1/s^2, 1/s
  double kp_base_angular = 400.0, kd_base_angular = 40.0;
  double kp_swing = 900.0, kd_swing = 60.0;
  // The swing feet's commanded acceleration (reference plus feedback) is capped at this (m/s^2).
  double max_swing_acceleration = 40.0;
  // The swing feet's rows in level 2 are scaled by this against the base's (1: equal weight).
  double swing_task_weight = 1.0;
  // Friction pyramid coefficient (|f_x|, |f_y| <= friction f_z; the simulator's ODE pyramid has
  // 0.8). 0.6 let the QP put a just-landed foot's force on the pyramid's corner (tangential 0.85
  // of a normal force of 37 N, held for 70 ms) while the diagonal pair lifted off, and the foot
  // slid at 2 m/s until a knee's velocity limit tripped (flat, -0.81,0.29,0.30, learned plan).
  // Measured with stride run --scenario flat on two sets of 16 sampled tasks: plans from the
  // learned initializer walk 8 / 16 and 10 / 16 at 0.4 against 4 / 16 and 6 / 16 at 0.6 (7 / 16 at
  // 0.5, 5 / 16 at 0.3 on the first set); plans from the heuristic 3 / 16 and 9 / 16 at both.
  double friction = 0.4;
  double min_normal_force = 5.0;   // N
  double max_normal_force = 500.0;  // N
  model::JointVector torque_limit = model::JointVector::Constant(40.0);
  // A swing leg's joint speeds (rad/s): level 1 bounds each one's acceleration so that the speed
  // predicted over velocity_horizon_s, qd + horizon qdd, stays within the limit (a joint already
  // past it may not speed up further), and the swing-foot task below gives way: the foot lags its
  // reference rather than the knee tripping the drive's velocity limit. The bound is on the
  // commanded accelerations; the drive's speed follows them through the joint PD and may
  // overshoot a little. Infinite: no bound; > 0 required. stride run takes the board's
  // velocity_limit_rad_s. Stance legs move with the base and keep no bound here (a bound there
  // would constrain the base's motion in level 1).
  model::JointVector swing_velocity_limit =
      model::JointVector::Constant(std::numeric_limits<double>::infinity());
  double velocity_horizon_s = 0.02;
  // With swing_position_limits, a swing joint's speed towards its position limit (joint_lower,
  // joint_upper: the board's) is bounded too, by its distance from the limit less
  // position_margin_rad over position_time_s, and one already faster may be made to brake, by at
  // most position_brake_rad_s2: the swing-foot task gives way rather than a folding leg running
  // into its limit (docs/wbc.md, "The pallets"). stride run sets it on a terrain with steps.
  bool swing_position_limits = false;
  model::JointVector joint_lower = model::JointVector::Constant(-std::numeric_limits<double>::infinity());
  model::JointVector joint_upper = model::JointVector::Constant(std::numeric_limits<double>::infinity());
  double position_margin_rad = 0.15, position_time_s = 0.05, position_brake_rad_s2 = 150.0;
  double regularization = 1e-9;  // relative to each level's scale: keeps its QP strictly convex
  // Slipping: a stance foot faster than this (m/s) has its force bound lowered, while at least
  // slip_cap_min_stance feet stand (with fewer the others cannot take its load: the base sinks,
  // the foot unloads and slides further; stride run sets 4 on a terrain with steps, docs/wbc.md).
  double slip_velocity = 0.15;
  int slip_cap_min_stance = 0;
  int max_qp_iterations = 60;  // working-set changes per QP: bounds the worst case
};

enum class QpOutcome : std::uint8_t { kOptimal, kCapped, kInfeasible, kError };
const char* to_string(QpOutcome o);

struct WbcOutput {
  model::TangentVector qdd = model::TangentVector::Zero();
  FootVectors force = zero_feet();  // world, on the robot (zero in swing)
  model::JointVector tau = model::JointVector::Zero();
  std::array<QpOutcome, 3> level{};
  std::array<int, 3> iterations{};
  int stance_feet = 0;
  bool ok() const;
};

struct WbcWorkspace;  // the QP solvers and fixed-size matrices, kept out of this header

class WholeBodyController {
 public:
  WholeBodyController(const model::Model& model, const WbcParams& params);
  ~WholeBodyController();
  WholeBodyController(const WholeBodyController&) = delete;
  WholeBodyController& operator=(const WholeBodyController&) = delete;

  // One tick from the measured state (q, v in the model's conventions) and the reference.
  const WbcOutput& update(const model::ConfigVector& q, const model::TangentVector& v,
                          const WbcReference& ref);

  const model::Data& data() const { return data_; }
  WbcParams& params() { return params_; }

 private:
  // update()'s steps, in order (whole_body_controller.cpp).
  struct Sizes {
    std::array<int, model::kNumFeet> stance_index{};  // -1: swing
    int nc = 0, n = 0, m1 = 0, mi = 0;  // stance feet, variables, level-1 equalities, inequalities
  };
  Sizes sizes_of(const WbcReference& ref) const;
  void level1_rows(const model::ConfigVector& q, const model::TangentVector& v,
                   const WbcReference& ref, const Sizes& s);
  void solve_level1(const Sizes& s);
  void solve_level2(const model::ConfigVector& q, const model::TangentVector& v,
                    const WbcReference& ref, const Sizes& s);
  void solve_level3(const WbcReference& ref, const Sizes& s);

  const model::Model& model_;
  WbcParams params_;
  model::Data data_;
  std::unique_ptr<WbcWorkspace> ws_;
  WbcOutput out_;
};

}  // namespace stride::wbc
