// The fixed-lag smoother's Ceres factors (private to the estimator module; Ceres stays in its
// .cpp files): the IMU preintegration between two keyframes, a stance foot seen from a keyframe
// (leg odometry), the gauge on the window's oldest keyframe; the marginalization prior is in
// smoother_prior.hpp. A keyframe's
// parameter blocks: position (3), orientation quaternion x, y, z, w (4, Eigen's order, on
// ceres::EigenQuaternionManifold), velocity (3), biases gyro then accelerometer (6).
#pragma once

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "preintegration.hpp"

namespace stride::estimator::detail {

template <class T>
Eigen::Quaternion<T> exp_quaternion(const Eigen::Matrix<T, 3, 1>& phi) {
  T aa[3] = {phi[0], phi[1], phi[2]}, q[4];  // ceres: w, x, y, z
  ceres::AngleAxisToQuaternion(aa, q);
  return Eigen::Quaternion<T>(q[0], q[1], q[2], q[3]);
}

template <class T>
Eigen::Matrix<T, 3, 1> log_quaternion(const Eigen::Quaternion<T>& q) {
  const T w[4] = {q.w(), q.x(), q.y(), q.z()};
  T aa[3];
  ceres::QuaternionToAngleAxis(w, aa);
  return {aa[0], aa[1], aa[2]};
}

// r = [rotation, velocity, position, gyro bias, accelerometer bias] between keyframes i and j.
struct ImuFactor {
  ImuFactor(const Preintegration& pre, const Eigen::Vector3d& gravity, double gyro_walk,
            double accel_walk)
      : pre_(pre), g_(gravity), d_q0_(pre.d_r) {
    Eigen::Matrix<double, 15, 15> cov = Eigen::Matrix<double, 15, 15>::Zero();
    cov.block<9, 9>(0, 0) = pre.cov;
    cov.block<3, 3>(9, 9).diagonal().setConstant(gyro_walk * gyro_walk * pre.dt);
    cov.block<3, 3>(12, 12).diagonal().setConstant(accel_walk * accel_walk * pre.dt);
    cov += 1e-12 * Eigen::Matrix<double, 15, 15>::Identity();
    sqrt_info_ = Eigen::LLT<Eigen::Matrix<double, 15, 15>>(cov.inverse()).matrixL().transpose();
  }

  template <class T>
  bool operator()(const T* pi, const T* qi, const T* vi, const T* bi, const T* pj, const T* qj,
                  const T* vj, const T* bj, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p_i(pi), v_i(vi), p_j(pj), v_j(vj);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(qi), q_j(qj);
    const V3 dbg = V3(bi[0], bi[1], bi[2]) - pre_.bg0.cast<T>();
    const V3 dba = V3(bi[3], bi[4], bi[5]) - pre_.ba0.cast<T>();
    const T dt = T(pre_.dt);
    const Eigen::Quaternion<T> d_q =
        d_q0_.cast<T>() * exp_quaternion<T>(Eigen::Matrix<T, 3, 3>(pre_.dr_dbg.cast<T>()) * dbg);
    const Eigen::Matrix<T, 3, 3> ri_t = q_i.toRotationMatrix().transpose();
    Eigen::Matrix<T, 15, 1> r;
    r.template segment<3>(0) = log_quaternion<T>(d_q.conjugate() * q_i.conjugate() * q_j);
    r.template segment<3>(3) = ri_t * (v_j - v_i - g_.cast<T>() * dt) -
                               (pre_.d_v.cast<T>() + pre_.dv_dbg.cast<T>() * dbg + pre_.dv_dba.cast<T>() * dba);
    r.template segment<3>(6) = ri_t * (p_j - p_i - v_i * dt - T(0.5) * g_.cast<T>() * dt * dt) -
                               (pre_.d_p.cast<T>() + pre_.dp_dbg.cast<T>() * dbg + pre_.dp_dba.cast<T>() * dba);
    for (int k = 0; k < 6; ++k) r[9 + k] = bj[k] - bi[k];
    Eigen::Map<Eigen::Matrix<T, 15, 1>> out(residual);
    out = sqrt_info_.cast<T>() * r;
    return true;
  }

  static ceres::CostFunction* create(const Preintegration& pre, const Eigen::Vector3d& g,
                                     double gyro_walk, double accel_walk) {
    return new ceres::AutoDiffCostFunction<ImuFactor, 15, 3, 4, 3, 6, 3, 4, 3, 6>(
        new ImuFactor(pre, g, gyro_walk, accel_walk));
  }

  Preintegration pre_;
  Eigen::Vector3d g_;
  Eigen::Quaterniond d_q0_;
  Eigen::Matrix<double, 15, 15> sqrt_info_;
};

// A stance foot centre f (world) seen from keyframe k: R_k^T (f + rolled - p_k) = y, the foot in
// the IMU frame from the kinematics; `rolled` is how far the centre has rolled since touchdown.
struct LegFactor {
  LegFactor(const Eigen::Vector3d& y, const Eigen::Vector3d& rolled, const Eigen::Matrix3d& cov)
      : y_(y), rolled_(rolled) {
    sqrt_info_ = Eigen::LLT<Eigen::Matrix3d>(cov.inverse()).matrixL().transpose();
  }
  template <class T>
  bool operator()(const T* pk, const T* qk, const T* f, T* residual) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Eigen::Quaternion<T>> q(qk);
    const V3 rel = V3(f[0], f[1], f[2]) + rolled_.cast<T>() - V3(pk[0], pk[1], pk[2]);
    Eigen::Map<V3> out(residual);
    out = sqrt_info_.cast<T>() * (q.conjugate() * rel - y_.cast<T>());
    return true;
  }
  static ceres::CostFunction* create(const Eigen::Vector3d& y, const Eigen::Vector3d& rolled,
                                     const Eigen::Matrix3d& cov) {
    return new ceres::AutoDiffCostFunction<LegFactor, 3, 3, 4, 3>(new LegFactor(y, rolled, cov));
  }
  Eigen::Vector3d y_, rolled_;
  Eigen::Matrix3d sqrt_info_;
};

// The gauge: the window's oldest keyframe's position and yaw held where the last solve put them
// (nothing the smoother measures sees them; the marginalization prior says nothing of them).
struct GaugeFactor {
  double p0[3], q0[4];  // x, y, z, w
  double sigma_p, sigma_yaw;
  template <class T>
  bool operator()(const T* p, const T* q, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (p[k] - p0[k]) / sigma_p;
    const Eigen::Map<const Eigen::Quaternion<T>> qm(q);
    const Eigen::Quaternion<T> q_ref{T(q0[3]), T(q0[0]), T(q0[1]), T(q0[2])};
    r[3] = log_quaternion<T>(qm * q_ref.conjugate())[2] / sigma_yaw;  // about the world's vertical
    return true;
  }
  static ceres::CostFunction* create(const GaugeFactor& g) {
    return new ceres::AutoDiffCostFunction<GaugeFactor, 4, 3, 4>(new GaugeFactor(g));
  }
};

}  // namespace stride::estimator::detail
