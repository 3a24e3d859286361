// The whole-body controller's hierarchy checked on the model alone: the equations of motion hold
// with the torques it returns, stance feet do not accelerate, the forces respect the friction
// pyramid, the base task is met exactly when the levels above leave room, the force level acts
// only in what is left, and update() allocates nothing.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "stride/config/board.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/model/algorithms.hpp"
#include "stride/wbc/whole_body_controller.hpp"

namespace stride::wbc {
namespace {

class WbcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    board_ = new config::Board(config::load_board(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c"));
    model_ = new model::Model(model::build_model(board_->urdf));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete board_;
  }
  model::ConfigVector standing() const {
    model::JointVector j;
    for (int k = 0; k < model::kNj; ++k) j[k] = board_->joints[k].nominal_stance_rad;
    return model::standing_configuration(*model_, j);
  }
  WbcReference hold(const model::ConfigVector& q) const {
    WbcReference ref;
    ref.base_position = q.head<3>();
    return ref;
  }
  // |M qdd + h - S' tau - J' f|: the equations of motion with the controller's own outputs.
  double dynamics_residual(const model::ConfigVector& q, const model::TangentVector& v,
                           const WbcOutput& out, const WbcReference& ref) const {
    model::Data d(*model_);
    model::TangentVector lhs = model::crba(*model_, d, q) * out.qdd;
    lhs += model::nonlinear_effects(*model_, d, q, v);
    model::foot_jacobians(*model_, d, q);
    model::TangentVector rhs = model::TangentVector::Zero();
    rhs.tail<model::kNj>() = out.tau;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      if (ref.stance[leg]) rhs += d.foot_jacobian[leg].transpose() * out.force[leg];
    }
    return (lhs - rhs).cwiseAbs().maxCoeff();
  }
  static config::Board* board_;
  static model::Model* model_;
};
config::Board* WbcTest::board_ = nullptr;
model::Model* WbcTest::model_ = nullptr;

TEST_F(WbcTest, StandingHoldSatisfiesDynamicsAndSharesTheWeight) {
  WholeBodyController wbc(*model_, WbcParams{});
  const model::ConfigVector q = standing();
  const model::TangentVector v = model::TangentVector::Zero();
  const WbcReference ref = hold(q);
  const WbcOutput& out = wbc.update(q, v, ref);
  ASSERT_TRUE(out.ok()) << to_string(out.level[0]) << to_string(out.level[1]) << to_string(out.level[2]);
  EXPECT_EQ(out.stance_feet, 4);
  EXPECT_LT(dynamics_residual(q, v, out, ref), 1e-6);
  EXPECT_LT(out.qdd.cwiseAbs().maxCoeff(), 1e-6) << "holding still needs no acceleration";
  double fz = 0.0;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    fz += out.force[leg].z();
    // The force level, with no reference, asks for the smallest forces: an even share each.
    EXPECT_NEAR(out.force[leg].z(), model_->total_mass * 9.81 / 4.0, 2.0) << leg;
  }
  EXPECT_NEAR(fz, model_->total_mass * 9.81, 1e-6);
}

TEST_F(WbcTest, TrotStanceMeetsTheBaseAndSwingTasksWithinFrictionAndTorqueLimits) {
  WbcParams params;
  WholeBodyController wbc(*model_, params);
  const model::ConfigVector q = standing();
  model::TangentVector v = model::TangentVector::Zero();
  v[1] = 0.05;  // some motion, so the velocity terms matter
  v[5] = 0.05;
  WbcReference ref = hold(q);
  ref.stance = {true, false, false, true};  // a trot pair in swing
  model::Data d(*model_);
  model::foot_jacobians(*model_, d, q);
  for (int leg : {1, 2}) {
    ref.foot_position[leg] = d.foot_position[leg] + Eigen::Vector3d(0.0, 0.0, 0.02);
  }
  ref.base_acceleration = Eigen::Vector3d(0.0, 0.2, 0.0);
  const WbcOutput& out = wbc.update(q, v, ref);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out.stance_feet, 2);
  EXPECT_LT(dynamics_residual(q, v, out, ref), 1e-6);
  model::foot_kinematics(*model_, d, q, v);
  for (int leg : {0, 3}) {
    // Stance feet do not accelerate: J qdd + Jdot v = 0.
    const Eigen::Vector3d acc = d.foot_jacobian[leg] * out.qdd + d.foot_jdot_v[leg];
    EXPECT_LT(acc.norm(), 1e-6) << leg;
    const Eigen::Vector3d f = out.force[leg];
    EXPECT_GE(f.z(), params.min_normal_force - 1e-6);
    EXPECT_LE(std::abs(f.x()), params.friction * f.z() + 1e-6);
    EXPECT_LE(std::abs(f.y()), params.friction * f.z() + 1e-6);
  }
  for (int leg : {1, 2}) EXPECT_LT(out.force[leg].norm(), 1e-12) << "no force in swing";
  for (int j = 0; j < model::kNj; ++j) {
    EXPECT_LE(std::abs(out.tau[j]), params.torque_limit[j] + 1e-6) << j;
  }
  // Level 2 has room here (no inequality active): the swing feet accelerate as their PD asks, up
  // to the bias of the level's small regularization on a square, not well-conditioned task.
  const Eigen::Vector3d a_swing = d.foot_jacobian[1] * out.qdd + d.foot_jdot_v[1];
  const Eigen::Vector3d wanted = params.kp_swing * Eigen::Vector3d(0.0, 0.0, 0.02) -
                                 params.kd_swing * d.foot_velocity[1];
  EXPECT_EQ(out.iterations[1], 0) << "the case is meant to leave every inequality inactive";
  EXPECT_LT((a_swing - wanted).norm(), 1e-2 * (1.0 + wanted.norm()))
      << a_swing.transpose() << " | wanted " << wanted.transpose() << " | tau " << out.tau.transpose()
      << " | iterations " << out.iterations[0] << " " << out.iterations[1];
}

TEST_F(WbcTest, ForceLevelFollowsAReachableReferenceWithoutDisturbingTheBase) {
  WholeBodyController wbc(*model_, WbcParams{});
  const model::ConfigVector q = standing();
  const model::TangentVector v = model::TangentVector::Zero();
  WbcReference ref = hold(q);
  const double share = model_->total_mass * 9.81 / 4.0;
  // Internal forces: each foot pushes 20 N outward (the ground pulls it inward), which changes
  // neither the net force nor, with the feet level, the net moment: reachable in level 3.
  ref.has_forces = true;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const double side = leg % 2 == 0 ? -1.0 : 1.0;  // left feet (LF, LH) are at +y
    ref.force[leg] = Eigen::Vector3d(0.0, 20.0 * side, share);
  }
  const WbcOutput& out = wbc.update(q, v, ref);
  ASSERT_TRUE(out.ok());
  EXPECT_LT(out.qdd.head<6>().cwiseAbs().maxCoeff(), 1e-6) << "level 3 must not move the base";
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    EXPECT_LT((out.force[leg] - ref.force[leg]).norm(), 0.5) << leg << ": " << out.force[leg].transpose();
  }
  // An unreachable reference (more weight on the front feet than the centre of mass allows) is
  // approached only as far as level 2 (the base held still) permits: the front share stays even.
  ref.force = {Eigen::Vector3d(0, 0, 1.2 * share), Eigen::Vector3d(0, 0, 1.2 * share),
               Eigen::Vector3d(0, 0, 0.8 * share), Eigen::Vector3d(0, 0, 0.8 * share)};
  const WbcOutput& out2 = wbc.update(q, v, ref);
  EXPECT_LT(out2.qdd.head<6>().cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NEAR(out2.force[0].z() + out2.force[1].z(), 2.0 * share, 0.5);
}

// A yawed and rolled base that moves: the base task is met in the world frame, so a frame slip
// (R for R') in the task rows would show. With four feet down the base task has room (6 rows in
// 12 free directions, no inequality active).
TEST_F(WbcTest, BaseTaskIsMetInTheWorldFrameForARotatedMovingBase) {
  WbcParams params;
  WholeBodyController wbc(*model_, params);
  model::ConfigVector q = standing();
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()));
  q.segment<4>(3) << rot.x(), rot.y(), rot.z(), rot.w();
  model::TangentVector v = model::TangentVector::Zero();
  v.head<3>() << 0.05, -0.03, 0.0;  // base frame
  v.segment<3>(3) << 0.0, 0.0, 0.1;
  WbcReference ref;
  ref.base_position = q.head<3>();
  ref.base_rotation = rot.toRotationMatrix();
  const Eigen::Matrix3d r = rot.toRotationMatrix();
  ref.base_velocity = r * v.head<3>();  // no velocity error: the PD adds nothing
  ref.base_angular_velocity = r * v.segment<3>(3);
  ref.base_acceleration = Eigen::Vector3d(0.2, -0.1, 0.05);
  ref.base_angular_acceleration = Eigen::Vector3d(0.0, 0.1, -0.2);
  const WbcOutput& out = wbc.update(q, v, ref);
  ASSERT_TRUE(out.ok());
  EXPECT_LT(dynamics_residual(q, v, out, ref), 1e-6);
  // World linear acceleration of the base origin: R (vdot + w x v), angular: R wdot.
  const Eigen::Vector3d a_world =
      r * (out.qdd.head<3>() + v.segment<3>(3).cross(v.head<3>()));
  const Eigen::Vector3d alpha_world = r * out.qdd.segment<3>(3);
  EXPECT_LT((a_world - ref.base_acceleration).norm(), 1e-6) << a_world.transpose();
  EXPECT_LT((alpha_world - ref.base_angular_acceleration).norm(), 1e-6) << alpha_world.transpose();
}

// Torque limits low enough to bind: the levels below keep them as hard constraints, so the
// torques stay within them even though the base task then cannot be met exactly.
TEST_F(WbcTest, BindingTorqueLimitsHoldAcrossTheLevels) {
  WbcParams params;
  params.torque_limit = model::JointVector::Constant(14.0);
  WholeBodyController wbc(*model_, params);
  const model::ConfigVector q = standing();
  WbcReference ref;
  ref.base_position = q.head<3>();
  ref.base_acceleration = Eigen::Vector3d(0.0, 0.0, 3.0);  // push up hard
  const WbcOutput& out = wbc.update(q, model::TangentVector::Zero(), ref);
  ASSERT_TRUE(out.ok()) << to_string(out.level[0]) << " " << to_string(out.level[1]);
  EXPECT_GT(out.iterations[1], 0) << "a limit must have become active in level 2";
  for (int j = 0; j < model::kNj; ++j) EXPECT_LE(std::abs(out.tau[j]), 14.0 + 1e-6) << j;
  EXPECT_LT(out.qdd[2], 3.0) << "the task gives way to the limits";
}

// A swing foot asked to move as its knee at 16 rad/s would move it (either way), the knee already
// at 9 rad/s that way: without a bound the level-2 task drives the knee past 12 rad/s within the
// horizon; with swing_velocity_limit 10 every swing joint's qd + horizon qdd stays within it (the
// task gives way), on both legs of the swinging pair (the other one moving too). A joint already
// past the limit may not speed up further. A limit <= 0 is an error naming the joint.
// A swing foot asked for 100 m/s^2 (a plan's short swing) shares level 2 with the base: capped at
// max_swing_acceleration, the base's own acceleration stays near its reference (0) instead of
// being traded against the foot's.
TEST_F(WbcTest, AHardSwingDoesNotPushTheBase) {
  const model::ConfigVector q = standing();
  model::Data d(*model_);
  model::foot_jacobians(*model_, d, q);
  WbcReference ref = hold(q);
  ref.stance = {false, true, true, true};
  ref.foot_acceleration[0] = Eigen::Vector3d(60.0, 0.0, 80.0);
  WbcParams uncapped;
  uncapped.max_swing_acceleration = std::numeric_limits<double>::infinity();
  WholeBodyController capped_wbc(*model_, WbcParams{});
  WholeBodyController free_wbc(*model_, uncapped);
  const model::TangentVector v = model::TangentVector::Zero();
  const WbcOutput free_out = free_wbc.update(q, v, ref);
  const WbcOutput capped_out = capped_wbc.update(q, v, ref);
  ASSERT_TRUE(free_out.ok());
  ASSERT_TRUE(capped_out.ok());
  const double free_base = free_out.qdd.head<3>().norm(), capped_base = capped_out.qdd.head<3>().norm();
  EXPECT_GT(free_base, 5.0) << "the uncapped foot drags the base";
  EXPECT_LT(capped_base, 0.5 * free_base);
}

TEST_F(WbcTest, SwingJointSpeedsStayWithinTheirLimit) {
  const model::ConfigVector q = standing();
  model::Data d(*model_);
  model::foot_jacobians(*model_, d, q);
  const int knee = model_->leg_joints[1][2], other_knee = model_->leg_joints[2][2];
  // The swing acceleration cap off in both: this is the joint-speed bound's test.
  WbcParams params;
  params.swing_velocity_limit = model::JointVector::Constant(10.0);
  params.max_swing_acceleration = std::numeric_limits<double>::infinity();
  WholeBodyController bounded(*model_, params);
  WbcParams free_params;
  free_params.max_swing_acceleration = std::numeric_limits<double>::infinity();
  WholeBodyController unbounded(*model_, free_params);
  const double horizon = params.velocity_horizon_s;
  for (const double sign : {1.0, -1.0}) {
    model::TangentVector v = model::TangentVector::Zero();
    v[6 + knee] = 9.0 * sign;
    v[6 + other_knee] = -9.0 * sign;
    WbcReference ref = hold(q);
    ref.stance = {true, false, false, true};
    for (const auto& [leg, s] : {std::pair{1, sign}, std::pair{2, -sign}}) {
      const int k = model_->leg_joints[leg][2];
      ref.foot_velocity[leg] = 16.0 * s * d.foot_jacobian[leg].col(6 + k);
      ref.foot_position[leg] = d.foot_position[leg] + 0.05 * ref.foot_velocity[leg];
    }
    const auto predicted = [&](const WbcOutput& out, int joint) { return v[6 + joint] + horizon * out.qdd[6 + joint]; };
    const WbcOutput free_out = unbounded.update(q, v, ref);
    ASSERT_TRUE(free_out.ok());
    for (const int k : {knee, other_knee}) {
      ASSERT_GT(std::abs(predicted(free_out, k)), 12.0) << "the case must ask for more than the limit: " << k << " " << sign;
    }
    const WbcOutput& out = bounded.update(q, v, ref);
    ASSERT_TRUE(out.ok()) << to_string(out.level[0]) << " " << to_string(out.level[1]) << " " << to_string(out.level[2]);
    EXPECT_LT(dynamics_residual(q, v, out, ref), 1e-6);
    for (int leg : {1, 2}) {
      for (int joint : model_->leg_joints[leg]) {
        EXPECT_LE(std::abs(predicted(out, joint)), 10.0 + 1e-6) << joint << " " << sign;
      }
    }
    // Already past the limit (12 rad/s): no further speed-up, and level 1 stays feasible.
    v[6 + knee] = 12.0 * sign;
    const WbcOutput& past = bounded.update(q, v, ref);
    ASSERT_TRUE(past.ok());
    EXPECT_LE(sign * past.qdd[6 + knee], 1e-6) << sign;
  }
  for (const double bad : {0.0, -1.0, std::nan("")}) {
    WbcParams wrong;
    wrong.swing_velocity_limit[4] = bad;
    try {
      WholeBodyController wbc(*model_, wrong);
      ADD_FAILURE() << "no error for " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("swing_velocity_limit[4]"), std::string::npos) << e.what();
    }
  }
}

TEST_F(WbcTest, SwingJointsNearTheirPositionLimitDoNotRunIntoIt) {
  // A swinging knee 0.1 rad short of its (flexed) limit, asked to fold on at 6 rad/s: with the
  // position rows it may not speed towards the limit, and brakes; without them it folds on.
  model::ConfigVector q = standing();
  const int leg = 1, knee = model_->leg_joints[leg][2];
  WbcParams params;
  params.swing_velocity_limit = model::JointVector::Constant(10.0);
  params.max_swing_acceleration = std::numeric_limits<double>::infinity();
  params.joint_lower = model::JointVector::Constant(-2.7);
  params.joint_upper = model::JointVector::Constant(2.7);
  WholeBodyController free_wbc(*model_, params);
  params.swing_position_limits = true;
  WholeBodyController limited(*model_, params);
  q[7 + knee] = params.joint_lower[knee] + 0.1;
  model::Data d(*model_);
  model::foot_jacobians(*model_, d, q);
  model::TangentVector v = model::TangentVector::Zero();
  v[6 + knee] = -6.0;
  WbcReference ref = hold(q);
  ref.stance = {true, false, true, true};
  ref.foot_velocity[leg] = -8.0 * d.foot_jacobian[leg].col(6 + knee);
  ref.foot_position[leg] = d.foot_position[leg] + 0.05 * ref.foot_velocity[leg];
  const WbcOutput free_out = free_wbc.update(q, v, ref);
  ASSERT_TRUE(free_out.ok());
  EXPECT_LT(free_out.qdd[6 + knee], 0.0) << "the case must drive the knee towards its limit";
  const WbcOutput& out = limited.update(q, v, ref);
  ASSERT_TRUE(out.ok()) << to_string(out.level[0]) << " " << to_string(out.level[1]);
  EXPECT_LT(dynamics_residual(q, v, out, ref), 1e-6);
  // Within the margin already: the knee must brake, by at most the brake's deceleration.
  EXPECT_GE(out.qdd[6 + knee], params.position_brake_rad_s2 - 1e-6);
  // Far from its limits the leg swings as without the rows.
  q[7 + knee] = standing()[7 + knee];
  model::foot_jacobians(*model_, d, q);
  v[6 + knee] = 0.0;
  ref.foot_velocity[leg] = 0.5 * d.foot_jacobian[leg].col(6 + knee);
  ref.foot_position[leg] = d.foot_position[leg];
  const WbcOutput far_free = free_wbc.update(q, v, ref);
  const WbcOutput& far = limited.update(q, v, ref);
  ASSERT_TRUE(far.ok());
  EXPECT_LT((far.qdd - far_free.qdd).norm(), 1e-6 * (1.0 + far_free.qdd.norm()));
}

TEST_F(WbcTest, ASlippingFootKeepsItsLoadWhileFewerFeetStandThanTheCapNeeds) {
  // Three feet stand and one of them slides: capped (the default) it may carry half its share at
  // most; with slip_cap_min_stance 4 the cap waits for the fourth foot.
  const model::ConfigVector q = standing();
  model::Data d(*model_);
  model::foot_jacobians(*model_, d, q);
  WbcReference ref = hold(q);
  ref.stance = {true, true, true, false};
  ref.foot_position[3] = d.foot_position[3];
  // The base moving sideways with the legs still: every stance foot slides at 0.3 m/s.
  model::TangentVector v = model::TangentVector::Zero();
  v[1] = 0.3;
  WbcParams params;
  WholeBodyController capped(*model_, params);
  params.slip_cap_min_stance = 4;
  WholeBodyController waits(*model_, params);
  const double share = model_->total_mass * 9.81 / 3.0;
  const WbcOutput capped_out = capped.update(q, v, ref);
  ASSERT_TRUE(capped_out.ok());
  for (int leg = 0; leg < 3; ++leg) EXPECT_LE(capped_out.force[leg].z(), 0.5 * share + 1e-6) << leg;
  const WbcOutput& out = waits.update(q, v, ref);
  ASSERT_TRUE(out.ok());
  double largest = 0.0;
  for (int leg = 0; leg < 3; ++leg) largest = std::max(largest, out.force[leg].z());
  EXPECT_GT(largest, 0.5 * share + 1.0);
}

TEST_F(WbcTest, UpdateDoesNotAllocate) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  WbcParams params;  // with every row kind in use: the swing legs' speed bounds too
  params.swing_velocity_limit = model::JointVector::Constant(10.0);
  WholeBodyController wbc(*model_, params);
  const model::ConfigVector q = standing();
  WbcReference ref = hold(q);
  core::AllocationScope scope;  // from the very first update: nothing is allocated lazily
  for (int k = 0; k < 50; ++k) {
    ref.stance = {k % 2 == 0, true, true, k % 2 == 0};
    if (k % 10 == 9) ref.stance = {false, false, false, false};  // every row a speed bound: 48
    wbc.update(q, model::TangentVector::Zero(), ref);
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(scope.deallocation_count(), 0u);
}

}  // namespace
}  // namespace stride::wbc
