#include "stride/planner/plan_sampler.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "stride/nlp/formulation.hpp"

namespace stride::planner {
namespace {

Eigen::Matrix3d euler_zyx(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

bool sample_plan(nlp::Formulation& nlp, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Placement& placement, wbc::PlanTable& out) {
  const double duration = nlp.spec().horizon;
  if (!out.begin(duration)) return false;
  const nlp::Task& task = nlp.task();
  // Plan frame -> world: the plan's start (x, y, yaw) onto the robot's.
  const double dyaw = placement.robot_yaw - task.start.z();
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d start(task.start.x(), task.start.y(), 0.0);
  const Eigen::Vector3d offset(placement.robot_position.x(), placement.robot_position.y(), 0.0);
  auto to_world = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d { return rz * (p - start) + offset; };
  const Eigen::Vector3d com_in_base = nlp.robot().com_in_base;
  const double dt = out.dt();
  for (int k = 0; k < out.size(); ++k) {
    const nlp::State s = nlp.sample(x.data(), std::min(k * dt, duration));
    wbc::PlanSample& p = out.sample(k);
    p.base_rotation = rz * euler_zyx(s.euler);
    p.angular_velocity = rz * s.angular_velocity;
    // The base origin sits -R c from the CoM: its velocity adds -w x (R c).
    const Eigen::Vector3d rc = p.base_rotation * com_in_base;
    p.base_position = to_world(s.com) - rc;
    p.base_velocity = rz * s.com_velocity - p.angular_velocity.cross(rc);
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      p.foot[leg] = to_world(s.foot[leg]) + Eigen::Vector3d(0.0, 0.0, placement.foot_radius);
      p.force[leg] = rz * s.force[leg];
      p.contact[leg] = s.contact[leg];
    }
  }
  out.finish();
  return true;
}

Eigen::Vector3d foot_to_plan_frame(const nlp::Formulation& nlp, const Placement& placement,
                                   const Eigen::Vector3d& world) {
  const nlp::Task& task = nlp.task();
  const double dyaw = placement.robot_yaw - task.start.z();
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d start(task.start.x(), task.start.y(), 0.0);
  const Eigen::Vector3d offset(placement.robot_position.x(), placement.robot_position.y(), 0.0);
  const Eigen::Vector3d p = world - Eigen::Vector3d(0.0, 0.0, placement.foot_radius);
  return rz.transpose() * (p - offset) + start;
}

}  // namespace stride::planner
