// Scratch and results of the model algorithms for one Model. Every member has a size fixed at
// compile time, so constructing a Data is the only allocation-free set-up an algorithm needs and
// nothing allocates afterwards (tested). One Data per thread.
#pragma once

#include <array>

#include "stride/model/model.hpp"

namespace stride::model {

// A spatial motion (linear, angular) or force (force, moment) in some body frame.
struct Spatial {
  Eigen::Vector3d linear = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular = Eigen::Vector3d::Zero();
};

struct SingleRigidBody {
  double mass = 0.0;
  Eigen::Vector3d com_in_base = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_about_com = Eigen::Matrix3d::Zero();  // in base axes
};

struct Data {
  explicit Data(const Model& model);

  // Placement of body i in its parent (liMi) and in the world (oMi).
  std::array<Eigen::Matrix3d, kNumBodies> li_r{};
  std::array<Eigen::Vector3d, kNumBodies> li_p{};
  std::array<Eigen::Matrix3d, kNumBodies> o_r{};
  std::array<Eigen::Vector3d, kNumBodies> o_p{};

  std::array<Spatial, kNumBodies> v{};  // body velocities, body frame
  std::array<Spatial, kNumBodies> a{};  // body spatial accelerations, body frame
  std::array<Spatial, kNumBodies> f{};  // body forces, body frame
  std::array<BodyInertia, kNumBodies> composite{};

  TangentVector tau = TangentVector::Zero();  // rnea output
  TangentVector nle = TangentVector::Zero();  // nonlinear effects: Coriolis, centrifugal, gravity
  TangentVector gravity_torque = TangentVector::Zero();
  MassMatrix mass_matrix = MassMatrix::Zero();

  std::array<Eigen::Vector3d, kNumFeet> foot_position{};   // world frame
  std::array<Eigen::Vector3d, kNumFeet> foot_velocity{};   // world frame
  std::array<FootJacobian, kNumFeet> foot_jacobian{};      // world-frame linear velocity
  std::array<Eigen::Vector3d, kNumFeet> foot_jdot_v{};     // world-frame, J-dot times v

  Eigen::Vector3d com = Eigen::Vector3d::Zero();  // world frame
};

}  // namespace stride::model
