// A solved trajectory, sampled once at the control rate into fixed storage before the control loop
// starts, so that the 400 Hz tick reads its reference without touching the NLP (and without
// allocating). The plan's frame is mapped onto the robot's: its start is where the robot stands.
// Base references are for the base frame origin (the NLP plans the centre of mass); feet are foot
// centres (the NLP plans contact points, the sphere's bottom); forces act on the robot.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "stride/model/model.hpp"

namespace stride::nlp {
class Formulation;
}

namespace stride::app {

struct PlanSample {
  Eigen::Vector3d base_position, base_velocity, base_acceleration;
  Eigen::Matrix3d base_rotation;
  Eigen::Vector3d angular_velocity, angular_acceleration;  // world
  std::array<Eigen::Vector3d, model::kNumFeet> foot, foot_velocity, foot_acceleration, force;
  std::array<bool, model::kNumFeet> contact{};
  std::array<double, model::kNumFeet> swing_progress{};  // 0..1 through the current swing
};

class PlanTable {
 public:
  // Samples the solution x of `nlp` every dt. `robot_position` and `robot_yaw` are where the plan's
  // start is put in the world; the foot radius lifts contact points to foot centres.
  PlanTable(nlp::Formulation& nlp, const Eigen::VectorXd& x, double dt,
            const Eigen::Vector3d& robot_position, double robot_yaw, double foot_radius);

  // The sample at time t since the plan's start (held at the end).
  const PlanSample& at(double t) const;
  double duration() const { return duration_; }
  // Where the plan ends its base, in the world.
  const Eigen::Vector3d& goal() const { return goal_; }

 private:
  std::vector<PlanSample> samples_;
  double dt_ = 0.0, duration_ = 0.0;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
};

}  // namespace stride::app
