// Data's constructor: every member is fixed-size, so it only sets the identity placements.
#include "stride/model/data.hpp"

namespace stride::model {

Data::Data(const Model& model) {
  li_r.fill(Eigen::Matrix3d::Identity());
  o_r.fill(Eigen::Matrix3d::Identity());
  li_p.fill(Eigen::Vector3d::Zero());
  o_p.fill(Eigen::Vector3d::Zero());
  foot_position.fill(Eigen::Vector3d::Zero());
  foot_velocity.fill(Eigen::Vector3d::Zero());
  foot_jdot_v.fill(Eigen::Vector3d::Zero());
  foot_jacobian.fill(FootJacobian::Zero());
  (void)model;
}

}  // namespace stride::model
