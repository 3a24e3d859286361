// Featherstone's recursions on the quadruped's 13-body tree, written on 3-vectors and 3x3 blocks
// rather than 6x6 spatial matrices: every transform is a rotation plus a translation, every
// inertia (mass, first moment, rotational), which keeps each algorithm to a few hundred flops.
#include "stride/model/algorithms.hpp"
#include "stride/model/geometry.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace stride::model {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// Rotation by angle about a unit axis (Rodrigues).
inline Matrix3d axis_rotation(const Vector3d& a, double angle) {
  const double c = std::cos(angle), s = std::sin(angle), t = 1.0 - c;
  Matrix3d r;
  r << t * a.x() * a.x() + c, t * a.x() * a.y() - s * a.z(), t * a.x() * a.z() + s * a.y(),
      t * a.x() * a.y() + s * a.z(), t * a.y() * a.y() + c, t * a.y() * a.z() - s * a.x(),
      t * a.x() * a.z() - s * a.y(), t * a.y() * a.z() + s * a.x(), t * a.z() * a.z() + c;
  return r;
}

// Spatial inertia times a motion (v, w): momentum (m v + w x h, h x v + I_o w).
inline void inertia_times(const BodyInertia& in, const Spatial& m, Spatial& out) {
  out.linear = in.mass * m.linear + m.angular.cross(in.first_moment);
  out.angular = in.first_moment.cross(m.linear) + in.rotational * m.angular;
}

// Parent-frame force of a child-frame force, the child at (r, p) in the parent.
inline void force_to_parent(const Matrix3d& r, const Vector3d& p, const Spatial& f, Spatial& out) {
  const Vector3d lin = r * f.linear;
  out.linear += lin;
  out.angular += r * f.angular + p.cross(lin);
}

inline void update_placements(const Model& model, Data& data, const ConfigVector& q) {
  data.o_r[0] = base_rotation(q);
  data.o_p[0] = q.head<3>();
  for (int i = 1; i < kNumBodies; ++i) {
    const int p = model.parent[i];
    data.li_r[i] = model.joint_rotation[i] * axis_rotation(model.axis[i], q[6 + i]);
    data.li_p[i] = model.joint_translation[i];
    data.o_r[i] = data.o_r[p] * data.li_r[i];
    data.o_p[i] = data.o_r[p] * data.li_p[i] + data.o_p[p];
  }
}

// Composite inertias of every subtree, each in its root body's frame; needs placements.
inline void update_composites(const Model& model, Data& data) {
  for (int i = 0; i < kNumBodies; ++i) data.composite[i] = model.inertia[i];
  for (int i = kNumBodies - 1; i > 0; --i) {
    data.composite[model.parent[i]] += data.composite[i].transformed(data.li_r[i], data.li_p[i]);
  }
}

}  // namespace

Matrix3d base_rotation(const ConfigVector& q) {
  return Eigen::Quaterniond(q[6], q[3], q[4], q[5]).normalized().toRotationMatrix();
}

void forward_kinematics(const Model& model, Data& data, const ConfigVector& q) {
  update_placements(model, data, q);
}

void foot_jacobians(const Model& model, Data& data, const ConfigVector& q) {
  update_placements(model, data, q);
  const Matrix3d& r0 = data.o_r[0];
  for (int leg = 0; leg < kNumFeet; ++leg) {
    const int b = model.foot_body[leg];
    const Vector3d foot = data.o_r[b] * model.foot_offset[leg] + data.o_p[b];
    data.foot_position[leg] = foot;
    FootJacobian& jac = data.foot_jacobian[leg];
    jac.setZero();
    jac.block<3, 3>(0, 0) = r0;
    jac.block<3, 3>(0, 3) = -skew(foot - data.o_p[0]) * r0;
    for (int j : model.leg_joints[leg]) {
      const int bj = j + 1;
      const Vector3d axis = data.o_r[bj] * model.axis[bj];
      jac.col(6 + j) = axis.cross(foot - data.o_p[bj]);
    }
  }
}

void foot_kinematics(const Model& model, Data& data, const ConfigVector& q,
                     const TangentVector& v) {
  foot_jacobians(model, data, q);
  // Body velocities and the velocity-product accelerations (v-dot = 0) along the chains.
  data.v[0].linear = v.head<3>();
  data.v[0].angular = v.segment<3>(3);
  data.a[0].linear.setZero();
  data.a[0].angular.setZero();
  for (int i = 1; i < kNumBodies; ++i) {
    const int p = model.parent[i];
    const Matrix3d rt = data.li_r[i].transpose();
    const Vector3d s = model.axis[i] * v[5 + i];
    const Spatial& vp = data.v[p];
    const Spatial& ap = data.a[p];
    Spatial& vi = data.v[i];
    vi.angular = rt * vp.angular + s;
    vi.linear = rt * (vp.linear + vp.angular.cross(data.li_p[i]));
    data.a[i].angular = rt * ap.angular + vi.angular.cross(s);
    data.a[i].linear = rt * (ap.linear + ap.angular.cross(data.li_p[i])) + vi.linear.cross(s);
  }
  for (int leg = 0; leg < kNumFeet; ++leg) {
    const int b = model.foot_body[leg];
    const Vector3d& r = model.foot_offset[leg];
    const Spatial& vb = data.v[b];
    const Spatial& ab = data.a[b];
    const Vector3d vel = vb.linear + vb.angular.cross(r);
    data.foot_velocity[leg] = data.o_r[b] * vel;
    // Classical acceleration of a body-fixed point from the body-frame spatial acceleration.
    data.foot_jdot_v[leg] = data.o_r[b] * (ab.linear + ab.angular.cross(r) + vb.angular.cross(vel));
  }
}

const TangentVector& rnea(const Model& model, Data& data, const ConfigVector& q,
                          const TangentVector& v, const TangentVector& a) {
  update_placements(model, data, q);
  // Gravity enters as an upward acceleration of the base (Featherstone's trick).
  data.v[0].linear = v.head<3>();
  data.v[0].angular = v.segment<3>(3);
  data.a[0].linear = a.head<3>() - data.o_r[0].transpose() * model.gravity;
  data.a[0].angular = a.segment<3>(3);
  Spatial momentum;
  for (int i = 0; i < kNumBodies; ++i) {
    Spatial& vi = data.v[i];
    Spatial& ai = data.a[i];
    if (i > 0) {
      const int p = model.parent[i];
      const Matrix3d rt = data.li_r[i].transpose();
      const Vector3d s = model.axis[i] * v[5 + i];
      const Spatial& vp = data.v[p];
      const Spatial& ap = data.a[p];
      vi.angular = rt * vp.angular + s;
      vi.linear = rt * (vp.linear + vp.angular.cross(data.li_p[i]));
      ai.angular = rt * ap.angular + model.axis[i] * a[5 + i] + vi.angular.cross(s);
      ai.linear = rt * (ap.linear + ap.angular.cross(data.li_p[i])) + vi.linear.cross(s);
    }
    Spatial& fi = data.f[i];
    inertia_times(model.inertia[i], ai, fi);
    inertia_times(model.inertia[i], vi, momentum);
    fi.linear += vi.angular.cross(momentum.linear);
    fi.angular += vi.angular.cross(momentum.angular) + vi.linear.cross(momentum.linear);
  }
  for (int i = kNumBodies - 1; i > 0; --i) {
    data.tau[5 + i] = model.axis[i].dot(data.f[i].angular);
    force_to_parent(data.li_r[i], data.li_p[i], data.f[i], data.f[model.parent[i]]);
  }
  data.tau.head<3>() = data.f[0].linear;
  data.tau.segment<3>(3) = data.f[0].angular;
  return data.tau;
}

const MassMatrix& crba(const Model& model, Data& data, const ConfigVector& q) {
  update_placements(model, data, q);
  update_composites(model, data);
  MassMatrix& m = data.mass_matrix;
  m.setZero();
  const BodyInertia& base = data.composite[0];
  const Matrix3d sh = skew(base.first_moment);
  m.block<3, 3>(0, 0) = base.mass * Matrix3d::Identity();
  m.block<3, 3>(0, 3) = -sh;
  m.block<3, 3>(3, 0) = sh;
  m.block<3, 3>(3, 3) = base.rotational;
  for (int i = kNumBodies - 1; i > 0; --i) {
    const int col = 5 + i;
    const BodyInertia& ci = data.composite[i];
    const Vector3d& axis = model.axis[i];
    Spatial f;
    f.linear = axis.cross(ci.first_moment);
    f.angular = ci.rotational * axis;
    m(col, col) = axis.dot(f.angular);
    for (int k = i;;) {
      Spatial g;
      force_to_parent(data.li_r[k], data.li_p[k], f, g);
      f = g;
      k = model.parent[k];
      if (k == 0) {
        m.block<3, 1>(0, col) = f.linear;
        m.block<3, 1>(3, col) = f.angular;
        m.block<1, 3>(col, 0) = f.linear.transpose();
        m.block<1, 3>(col, 3) = f.angular.transpose();
        break;
      }
      const double mij = model.axis[k].dot(f.angular);
      m(col, 5 + k) = mij;
      m(5 + k, col) = mij;
    }
  }
  return m;
}

const TangentVector& nonlinear_effects(const Model& model, Data& data, const ConfigVector& q,
                                       const TangentVector& v) {
  data.nle = rnea(model, data, q, v, TangentVector::Zero());
  return data.nle;
}

const TangentVector& generalized_gravity(const Model& model, Data& data, const ConfigVector& q) {
  data.gravity_torque = rnea(model, data, q, TangentVector::Zero(), TangentVector::Zero());
  return data.gravity_torque;
}

const Vector3d& center_of_mass(const Model& model, Data& data, const ConfigVector& q) {
  update_placements(model, data, q);
  Vector3d moment = Vector3d::Zero();
  double mass = 0.0;
  for (int i = 0; i < kNumBodies; ++i) {
    const BodyInertia& in = model.inertia[i];
    moment += data.o_r[i] * in.first_moment + in.mass * data.o_p[i];
    mass += in.mass;
  }
  data.com = moment / mass;
  return data.com;
}

SingleRigidBody composite_inertia(const Model& model, Data& data, const ConfigVector& q) {
  update_placements(model, data, q);
  update_composites(model, data);
  const BodyInertia& whole = data.composite[0];
  SingleRigidBody out;
  out.mass = whole.mass;
  out.com_in_base = whole.com();
  out.inertia_about_com = whole.about_com();
  return out;
}

}  // namespace stride::model
