// The rigid-body algorithms, named after the textbook (Featherstone, "Rigid Body Dynamics
// Algorithms"): free functions over (Model, Data), none of which allocates.
#pragma once

#include "stride/model/data.hpp"
#include "stride/model/model.hpp"

namespace stride::model {

// Base rotation (world from base) of a configuration.
Eigen::Matrix3d base_rotation(const ConfigVector& q);

// Placements of every body (data.li_*, data.o_*).
void forward_kinematics(const Model& model, Data& data, const ConfigVector& q);

// Placements, foot positions and world-frame foot Jacobians (3 x 18 each).
void foot_jacobians(const Model& model, Data& data, const ConfigVector& q);

// Everything foot_jacobians computes, plus foot velocities and J-dot times v.
void foot_kinematics(const Model& model, Data& data, const ConfigVector& q, const TangentVector& v);

// Recursive Newton-Euler: the generalized forces tau = M(q) a + h(q, v), gravity included. Rows
// 0..5 are the wrench on the base in the base frame (zero for a physically consistent motion
// without contacts), rows 6..17 the joint torques.
const TangentVector& rnea(const Model& model, Data& data, const ConfigVector& q,
                          const TangentVector& v, const TangentVector& a);

// Composite-rigid-body algorithm: the joint-space mass matrix M(q), full symmetric.
const MassMatrix& crba(const Model& model, Data& data, const ConfigVector& q);

// h(q, v) = C(q, v) v + g(q).
const TangentVector& nonlinear_effects(const Model& model, Data& data, const ConfigVector& q,
                                       const TangentVector& v);

// g(q): generalized gravity.
const TangentVector& generalized_gravity(const Model& model, Data& data, const ConfigVector& q);

// Centre of mass in the world frame (also left in data.com).
const Eigen::Vector3d& center_of_mass(const Model& model, Data& data, const ConfigVector& q);

// The whole robot locked at joint angles q as one rigid body: mass, centre of mass and inertia
// about it, in the base frame. At the nominal stance these are the NLP's single-rigid-body model.
SingleRigidBody composite_inertia(const Model& model, Data& data, const ConfigVector& q);

}  // namespace stride::model
