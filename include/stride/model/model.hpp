// The quadruped's rigid-body model, built once from the URDF: a floating base and 12 revolute
// joints in core::kJointNames order, with fixed-joint children (feet, sensor links) lumped into
// their movable parent. Model is immutable after build_model(); all scratch lives in Data
// (model/data.hpp), so the algorithms in model/algorithms.hpp never allocate.
//
// Conventions (the same as Pinocchio's, so results compare directly):
//   q = [base position in world (3), base orientation quaternion (x, y, z, w) (4), joints (12)]
//   v = [base linear velocity in the base frame (3), base angular velocity in the base frame (3),
//        joint rates (12)]
//   Spatial vectors are ordered (linear, angular) and expressed in the body's own frame.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "stride/core/robot.hpp"

namespace stride::config {
struct UrdfRobot;
struct Board;
}

namespace stride::model {

inline constexpr int kNq = core::kNq;          // 19
inline constexpr int kNv = core::kNv;          // 18
inline constexpr int kNj = core::kNumJoints;   // 12
inline constexpr int kNumFeet = core::kNumLegs;
inline constexpr int kNumBodies = 1 + kNj;     // base + one body per joint

using ConfigVector = Eigen::Matrix<double, kNq, 1>;
using TangentVector = Eigen::Matrix<double, kNv, 1>;
using JointVector = Eigen::Matrix<double, kNj, 1>;
using MassMatrix = Eigen::Matrix<double, kNv, kNv>;
using FootJacobian = Eigen::Matrix<double, 3, kNv>;

// Inertia of one rigid body about its own frame's origin, in the (mass, first moment, rotational
// inertia about the origin) form: it adds and transforms without recomputing a centre of mass.
struct BodyInertia {
  double mass = 0.0;
  Eigen::Vector3d first_moment = Eigen::Vector3d::Zero();        // mass * centre of mass
  Eigen::Matrix3d rotational = Eigen::Matrix3d::Zero();          // about the frame origin

  Eigen::Vector3d com() const { return mass > 0.0 ? Eigen::Vector3d(first_moment / mass) : Eigen::Vector3d::Zero(); }
  // Rotational inertia about the centre of mass.
  Eigen::Matrix3d about_com() const;
  // Adds a body given by its mass, centre of mass and inertia about the centre of mass, all in
  // this frame.
  void add(double m, const Eigen::Vector3d& c, const Eigen::Matrix3d& inertia_com);
  // This inertia expressed in a parent frame where this frame sits at (rotation, translation).
  BodyInertia transformed(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) const;
  BodyInertia& operator+=(const BodyInertia& other);
};

struct Model {
  // parent[i] is the body that body i hangs from; parent[0] = -1 (the floating base).
  std::array<int, kNumBodies> parent{};
  // Placement of body i's joint frame in its parent's frame (at q_i = 0).
  std::array<Eigen::Matrix3d, kNumBodies> joint_rotation{};
  std::array<Eigen::Vector3d, kNumBodies> joint_translation{};
  // Unit rotation axis of joint i in body i's frame (body 0 has none).
  std::array<Eigen::Vector3d, kNumBodies> axis{};
  std::array<BodyInertia, kNumBodies> inertia{};

  // Each foot: the body it is fixed to (a shank) and the foot centre in that body's frame.
  std::array<int, kNumFeet> foot_body{};
  std::array<Eigen::Vector3d, kNumFeet> foot_offset{};
  // Radius of the foot's sphere collision (0 if it has none): the foot centre stands this high.
  std::array<double, kNumFeet> foot_radius{};
  // The three joints of each leg, in kJointNames order (HAA, HFE, KFE), as joint indices 0..11.
  std::array<std::array<int, 3>, kNumFeet> leg_joints{};

  Eigen::Vector3d gravity{0.0, 0.0, -9.81};  // world frame, m/s^2
  double total_mass = 0.0;

  // From the URDF's <limit> elements, in kJointNames order.
  JointVector q_lower = JointVector::Zero(), q_upper = JointVector::Zero();
  JointVector velocity_limit = JointVector::Zero(), effort_limit = JointVector::Zero();

  std::string name;
  std::string base_link;
};

// Builds the model from a parsed URDF. Throws config::ConfigError when the URDF does not have the
// expected shape: the 12 joints of core::kJointNames as revolute joints, each leg a chain
// base -> HAA -> HFE -> KFE -> foot, and the four foot links of core::kFootNames.
Model build_model(const config::UrdfRobot& urdf);

// A configuration with the base level at the origin in x, y and the given joint angles, raised so
// that the lowest foot touches z = 0 (its sphere, not its centre): the standing pose on flat ground.
ConfigVector standing_configuration(const Model& model, const JointVector& joints);

// The board's nominal stance (its joints' nominal_stance_rad) on flat ground: the standing
// configuration every module starts from (stand-up target, the NLP's single rigid body, the sim).
ConfigVector nominal_standing_configuration(const Model& model, const config::Board& board);

// q (+) v * dt on the configuration manifold (the base integrates its body-frame twist exactly
// with the SE(3) exponential); used by tests, the simulator's reference and the planners.
ConfigVector integrate(const ConfigVector& q, const TangentVector& v, double dt);

// Neutral configuration: base at the origin, identity orientation, joints zero.
ConfigVector neutral_configuration();

}  // namespace stride::model
