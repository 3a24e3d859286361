// The smoother's marginalization prior. See src/estimator/smoother_prior.hpp.
#include "smoother_prior.hpp"

#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

namespace stride::estimator::detail {
namespace {

// r = r0 + J dx, dx the tangent offset of the blocks from x0 (rotations: log(q q0^-1)).
struct PriorResidual {
  std::vector<PriorBlock> blocks;  // sizes and kinds only
  Eigen::VectorXd x0, r0;
  Eigen::MatrixXd j;

  template <class T>
  bool operator()(T const* const* x, T* residual) const {
    Eigen::Matrix<T, Eigen::Dynamic, 1> dx(j.cols());
    int a = 0, t = 0;
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      const PriorBlock& b = blocks[i];
      if (b.quaternion()) {
        const Eigen::Quaternion<T> q(x[i][3], x[i][0], x[i][1], x[i][2]);
        const Eigen::Quaternion<T> q0(T(x0[a + 3]), T(x0[a]), T(x0[a + 1]), T(x0[a + 2]));
        const Eigen::Quaternion<T> e = q * q0.conjugate();
        const T w[4] = {e.w(), e.x(), e.y(), e.z()};
        T aa[3];
        ceres::QuaternionToAngleAxis(w, aa);
        for (int k = 0; k < 3; ++k) dx[t + k] = aa[k];
      } else {
        for (int k = 0; k < b.size; ++k) dx[t + k] = x[i][k] - T(x0[a + k]);
      }
      a += b.size;
      t += b.tangent();
    }
    Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>> r(residual, j.rows());
    r = r0.cast<T>() + j.cast<T>() * dx;
    return true;
  }
};

// d q / d d for q = exp(d) q0 at d = 0 (Eigen's storage x, y, z, w).
Eigen::Matrix<double, 4, 3> quaternion_tangent(const double* q) {
  const Eigen::Vector3d v(q[0], q[1], q[2]);
  Eigen::Matrix3d s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  Eigen::Matrix<double, 4, 3> m;
  m.topRows<3>() = 0.5 * (q[3] * Eigen::Matrix3d::Identity() - s);
  m.row(3) = -0.5 * v.transpose();
  return m;
}

}  // namespace

void MarginalPrior::reset(const std::vector<PriorBlock>& blocks, const Eigen::VectorXd& sigma) {
  blocks_ = blocks;
  int n = 0, t = 0;
  for (const PriorBlock& b : blocks) {
    n += b.size;
    t += b.tangent();
  }
  x0_.resize(n);
  int a = 0;
  for (const PriorBlock& b : blocks) {
    for (int k = 0; k < b.size; ++k) x0_[a + k] = b.data[k];
    a += b.size;
  }
  sqrt_info_ = sigma.head(t).cwiseInverse().asDiagonal();
  r0_ = Eigen::VectorXd::Zero(t);
  remove_gauge();
}

void MarginalPrior::remove_gauge() {
  int t = 0;
  for (const PriorBlock& b : blocks_) t += b.tangent();
  Eigen::MatrixXd n = Eigen::MatrixXd::Zero(t, 4);  // translation x, y, z, yaw
  const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ();
  int o = 0;
  for (const PriorBlock& b : blocks_) {
    const Eigen::Vector3d x = b.size == 3 ? Eigen::Vector3d(b.data[0], b.data[1], b.data[2]) : Eigen::Vector3d::Zero();
    switch (b.kind) {
      case PriorBlock::kPoint:
        n.block<3, 3>(o, 0).setIdentity();
        n.block<3, 1>(o, 3) = ez.cross(x);
        break;
      case PriorBlock::kRotation: n.block<3, 1>(o, 3) = ez; break;  // q = exp(yaw e_z) q
      case PriorBlock::kVector: n.block<3, 1>(o, 3) = ez.cross(x); break;
      case PriorBlock::kBias: break;
    }
    o += b.tangent();
  }
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(n);
  const Eigen::MatrixXd u = qr.householderQ() * Eigen::MatrixXd::Identity(t, 4);  // orthonormal basis
  sqrt_info_ -= (sqrt_info_ * u) * u.transpose();
}

bool MarginalPrior::constrains(const double* block) const {
  for (const PriorBlock& b : blocks_) {
    if (b.data == block) return true;
  }
  return false;
}

ceres::CostFunction* MarginalPrior::cost_function() const {
  auto* f = new PriorResidual{blocks_, x0_, r0_, sqrt_info_};
  auto* c = new ceres::DynamicAutoDiffCostFunction<PriorResidual, 4>(f);
  for (const PriorBlock& b : blocks_) c->AddParameterBlock(b.size);
  c->SetNumResiduals(static_cast<int>(r0_.size()));
  return c;
}

bool MarginalPrior::marginalize(const std::vector<LinearizedFactor>& factors,
                                const std::vector<PriorBlock>& drop, const std::vector<PriorBlock>& keep) {
  // Tangent offsets: the dropped blocks first.
  std::map<const double*, std::pair<PriorBlock, int>> index;
  int m = 0;
  for (const PriorBlock& b : drop) {
    index[b.data] = {b, m};
    m += b.tangent();
  }
  int n = m;
  for (const PriorBlock& b : keep) {
    index[b.data] = {b, n};
    n += b.tangent();
  }
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);

  std::unique_ptr<ceres::CostFunction> own = valid() ? std::unique_ptr<ceres::CostFunction>(cost_function()) : nullptr;
  std::vector<LinearizedFactor> all = factors;
  if (own) {
    LinearizedFactor p{own.get(), nullptr, {}};
    for (const PriorBlock& b : blocks_) p.blocks.push_back(b.data);
    all.push_back(p);
  }
  for (const LinearizedFactor& f : all) {
    const int nr = f.cost->num_residuals();
    Eigen::VectorXd r(nr);
    std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jac(f.blocks.size());
    std::vector<double*> jp(f.blocks.size());
    for (std::size_t i = 0; i < f.blocks.size(); ++i) {
      jac[i].resize(nr, f.cost->parameter_block_sizes()[i]);
      jp[i] = jac[i].data();
    }
    if (!f.cost->Evaluate(f.blocks.data(), r.data(), jp.data())) return false;
    double w = 1.0;
    if (f.loss) {
      double rho[3];
      f.loss->Evaluate(r.squaredNorm(), rho);
      w = std::sqrt(std::max(rho[1], 0.0));
    }
    r *= w;
    std::vector<Eigen::MatrixXd> jt(f.blocks.size());
    std::vector<int> off(f.blocks.size());
    for (std::size_t i = 0; i < f.blocks.size(); ++i) {
      auto it = index.find(f.blocks[i]);
      if (it == index.end()) return false;
      const PriorBlock& b = it->second.first;
      off[i] = it->second.second;
      jt[i] = b.quaternion() ? Eigen::MatrixXd(w * jac[i] * quaternion_tangent(b.data)) : Eigen::MatrixXd(w * jac[i]);
    }
    for (std::size_t i = 0; i < jt.size(); ++i) {
      g.segment(off[i], jt[i].cols()) += jt[i].transpose() * r;
      for (std::size_t k = 0; k < jt.size(); ++k) {
        h.block(off[i], off[k], jt[i].cols(), jt[k].cols()) += jt[i].transpose() * jt[k];
      }
    }
  }

  // Schur complement of the dropped block; its inverse through the eigenvalues (it may be
  // rank-deficient: a landmark seen once along its line of sight).
  const int k = n - m;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> em(0.5 * (h.topLeftCorner(m, m) + h.topLeftCorner(m, m).transpose()));
  const double em_max = em.eigenvalues().cwiseAbs().maxCoeff();
  Eigen::VectorXd inv = em.eigenvalues();
  for (int i = 0; i < m; ++i) inv[i] = inv[i] > 1e-12 * em_max ? 1.0 / inv[i] : 0.0;
  const Eigen::MatrixXd hmm_inv = em.eigenvectors() * inv.asDiagonal() * em.eigenvectors().transpose();
  const Eigen::MatrixXd hkm = h.block(m, 0, k, m);
  Eigen::MatrixXd hs = h.bottomRightCorner(k, k) - hkm * hmm_inv * hkm.transpose();
  const Eigen::VectorXd gs = g.tail(k) - hkm * hmm_inv * g.head(m);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (hs + hs.transpose()));
  const double es_max = es.eigenvalues().cwiseAbs().maxCoeff();
  int rank = 0;
  for (int i = 0; i < k; ++i) rank += es.eigenvalues()[i] > 1e-12 * es_max ? 1 : 0;
  sqrt_info_.resize(rank, k);
  r0_.resize(rank);
  for (int i = k - rank, row = 0; i < k; ++i, ++row) {
    const double s = std::sqrt(es.eigenvalues()[i]);
    sqrt_info_.row(row) = s * es.eigenvectors().col(i).transpose();
    r0_[row] = es.eigenvectors().col(i).dot(gs) / s;
  }
  blocks_ = keep;
  int a = 0;
  for (const PriorBlock& b : keep) a += b.size;
  x0_.resize(a);
  a = 0;
  for (const PriorBlock& b : keep) {
    for (int i = 0; i < b.size; ++i) x0_[a + i] = b.data[i];
    a += b.size;
  }
  remove_gauge();
  return true;
}

}  // namespace stride::estimator::detail
