// From a solved NLP to the table the whole-body controller reads: the plan sampled at the table's
// period, its frame mapped onto the robot's (the plan's start put where the robot stands), the
// CoM moved to the base frame's origin and the contact points lifted to foot centres.
#pragma once

#include <Eigen/Core>

#include "stride/wbc/plan_table.hpp"

namespace stride::nlp {
class Formulation;
}

namespace stride::planner {

// Where a plan is put in the world.
struct Placement {
  Eigen::Vector3d robot_position = Eigen::Vector3d::Zero();  // the plan's start (x, y) goes here
  double robot_yaw = 0.0;                                    // and its start heading to this
  double foot_radius = 0.0;  // lifts the NLP's contact points to foot centres
};

// Samples the solution x of `nlp` (for its current task) into `out`. False, with `out` empty,
// when the plan's horizon does not fit the table. Allocates nothing.
bool sample_plan(nlp::Formulation& nlp, const Eigen::Ref<const Eigen::VectorXd>& x,
                 const Placement& placement, wbc::PlanTable& out);
// The inverse of the table's mapping for a foot: a foot centre in the world to the NLP's contact
// point in the plan's frame (for the current task).
Eigen::Vector3d foot_to_plan_frame(const nlp::Formulation& nlp, const Placement& placement,
                                   const Eigen::Vector3d& world);

}  // namespace stride::planner
