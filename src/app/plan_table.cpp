#include "stride/app/plan_table.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "stride/nlp/formulation.hpp"

namespace stride::app {
namespace {

Eigen::Matrix3d euler_zyx(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

PlanTable::PlanTable(nlp::Formulation& nlp, const Eigen::VectorXd& x, double dt,
                     const Eigen::Vector3d& robot_position, double robot_yaw, double foot_radius)
    : dt_(dt), duration_(nlp.spec().horizon) {
  const nlp::Task& task = nlp.task();
  // Plan frame -> world: the plan's start (x, y, yaw) onto the robot's.
  const double dyaw = robot_yaw - task.start.z();
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d start(task.start.x(), task.start.y(), 0.0);
  const Eigen::Vector3d offset(robot_position.x(), robot_position.y(), 0.0);
  auto to_world = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d { return rz * (p - start) + offset; };
  const Eigen::Vector3d com_in_base = nlp.robot().com_in_base;
  const double* xs = x.data();

  const int n = static_cast<int>(std::ceil(duration_ / dt)) + 1;
  samples_.resize(n);
  for (int k = 0; k < n; ++k) {
    const nlp::State s = nlp.sample(xs, std::min(k * dt, duration_));
    PlanSample& p = samples_[k];
    p.base_rotation = rz * euler_zyx(s.euler);
    p.angular_velocity = rz * s.angular_velocity;
    // The base origin sits -R c from the CoM: its velocity adds -w x (R c).
    const Eigen::Vector3d rc = p.base_rotation * com_in_base;
    p.base_position = to_world(s.com) - rc;
    p.base_velocity = rz * s.com_velocity - p.angular_velocity.cross(rc);
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      p.foot[leg] = to_world(s.foot[leg]) + Eigen::Vector3d(0.0, 0.0, foot_radius);
      p.force[leg] = rz * s.force[leg];
      p.contact[leg] = s.contact[leg];
    }
  }
  // Accelerations and foot velocities by central differences of the samples.
  for (int k = 0; k < n; ++k) {
    const PlanSample& a = samples_[std::max(k - 1, 0)];
    const PlanSample& b = samples_[std::min(k + 1, n - 1)];
    const double h = dt * (std::min(k + 1, n - 1) - std::max(k - 1, 0));
    PlanSample& p = samples_[k];
    p.base_acceleration = (b.base_velocity - a.base_velocity) / h;
    p.angular_acceleration = (b.angular_velocity - a.angular_velocity) / h;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      p.foot_velocity[leg] = p.contact[leg] ? Eigen::Vector3d::Zero()
                                            : Eigen::Vector3d((b.foot[leg] - a.foot[leg]) / h);
    }
  }
  for (int k = 0; k < n; ++k) {
    const PlanSample& a = samples_[std::max(k - 1, 0)];
    const PlanSample& b = samples_[std::min(k + 1, n - 1)];
    const double h = dt * (std::min(k + 1, n - 1) - std::max(k - 1, 0));
    PlanSample& p = samples_[k];
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      p.foot_acceleration[leg] = p.contact[leg] ? Eigen::Vector3d::Zero()
                                                : Eigen::Vector3d((b.foot_velocity[leg] - a.foot_velocity[leg]) / h);
    }
  }
  // Swing progress: time since lift-off over the swing's duration.
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    for (int k = 0; k < n;) {
      if (samples_[k].contact[leg]) {
        ++k;
        continue;
      }
      int e = k;
      while (e < n && !samples_[e].contact[leg]) ++e;
      for (int i = k; i < e; ++i) {
        samples_[i].swing_progress[leg] = (i - k + 0.5) / static_cast<double>(e - k);
      }
      k = e;
    }
  }
  goal_ = samples_.back().base_position;
}

const PlanSample& PlanTable::at(double t) const {
  const int k = std::clamp(static_cast<int>(std::lround(t / dt_)), 0,
                           static_cast<int>(samples_.size()) - 1);
  return samples_[k];
}

}  // namespace stride::app
