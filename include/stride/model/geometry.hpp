// Small geometry helpers shared by the model and the simulator: the cross-product matrix and the
// URDF's roll-pitch-yaw convention, so both read an <origin> the same way.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

namespace stride::model {

// [x] with [x] y = x cross y.
inline Eigen::Matrix3d skew(const Eigen::Vector3d& x) {
  Eigen::Matrix3d s;
  s << 0.0, -x.z(), x.y(), x.z(), 0.0, -x.x(), -x.y(), x.x(), 0.0;
  return s;
}

// URDF rpy: fixed-axis roll about X, then pitch about Y, then yaw about Z.
inline Eigen::Matrix3d rpy_rotation(const std::array<double, 3>& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

inline Eigen::Vector3d to_vector(const std::array<double, 3>& x) { return {x[0], x[1], x[2]}; }

}  // namespace stride::model
