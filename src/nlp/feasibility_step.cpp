#include "stride/nlp/feasibility_step.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "stride/nlp/sparse_ldl.hpp"

namespace stride::nlp {

namespace {
// The constraints' block's regularization (scaled units, where the Jacobian's entries are O(1)):
// below any real row's pivot, large enough that a row repeating another has a finite multiplier.
constexpr double kRegularization = 1e-8;
constexpr double kPivotFloor = 1e-14;
// A solve whose linearization residual exceeds this share of the largest row distance is not a
// step (a nearly singular system: the elimination order can grow entries like 1 / eps).
constexpr double kResidualShare = 1e-3;
}  // namespace

struct FeasibilityStep::Impl {
  Formulation& nlp;
  int n = 0, m = 0, nnz = 0;
  std::vector<int> jac_rows, jac_cols;
  std::vector<double> jac, g, x_scale, g_scale, values, rhs, residual;
  std::vector<char> fixed, active;
  std::unique_ptr<SparseLdl> ldl;
  Impl(Formulation& f) : nlp(f) {}
};

FeasibilityStep::FeasibilityStep(Formulation& nlp, const Eigen::Ref<const Eigen::VectorXd>& x_scale)
    : impl_(std::make_unique<Impl>(nlp)) {
  Impl& s = *impl_;
  s.n = nlp.num_variables();
  s.m = nlp.num_constraints();
  s.nnz = nlp.jacobian_nonzeros();
  if (x_scale.size() != s.n) {
    throw std::invalid_argument("nlp: a feasibility step's metric of " + std::to_string(x_scale.size()) +
                                " entries for a problem of " + std::to_string(s.n) + " variables");
  }
  s.jac_rows.resize(s.nnz);
  s.jac_cols.resize(s.nnz);
  nlp.jacobian_structure(s.jac_rows.data(), s.jac_cols.data());
  s.jac.resize(s.nnz);
  s.g.resize(s.m);
  s.x_scale.assign(x_scale.data(), x_scale.data() + s.n);
  std::vector<double> unused(s.n);
  s.g_scale.resize(s.m);
  nlp.scaling(unused.data(), s.g_scale.data());
  s.fixed.resize(s.n);
  s.active.resize(s.m);
  for (int i = 0; i < s.n; ++i) s.fixed[i] = nlp.x_lower()[i] == nlp.x_upper()[i];
  // The pattern, lower triangle: the variables' diagonal, the Jacobian below it, the rows' diagonal.
  const int nz = s.n + s.nnz + s.m;
  std::vector<int> rows(nz), cols(nz);
  for (int i = 0; i < s.n; ++i) rows[i] = cols[i] = i;
  for (int q = 0; q < s.nnz; ++q) {
    rows[s.n + q] = s.n + s.jac_rows[q];
    cols[s.n + q] = s.jac_cols[q];
  }
  for (int i = 0; i < s.m; ++i) rows[s.n + s.nnz + i] = cols[s.n + s.nnz + i] = s.n + i;
  s.ldl = std::make_unique<SparseLdl>(s.n + s.m, nz, rows.data(), cols.data(), false);
  s.values.resize(nz);
  s.rhs.resize(s.n + s.m);
  s.residual.resize(s.m);
  std::fill_n(s.values.begin(), s.n, 1.0);
}

FeasibilityStep::~FeasibilityStep() = default;

int FeasibilityStep::step(Eigen::Ref<Eigen::VectorXd> x) {
  Impl& s = *impl_;
  s.nlp.constraints(x.data(), s.g.data());
  s.nlp.jacobian_values(x.data(), s.jac.data());
  const Eigen::VectorXd &gl = s.nlp.g_lower(), &gu = s.nlp.g_upper();
  const Eigen::VectorXd &xl = s.nlp.x_lower(), &xu = s.nlp.x_upper();
  double* row_diagonal = s.values.data() + s.n + s.nnz;
  double* r = s.rhs.data() + s.n;
  int held = 0;
  for (int i = 0; i < s.m; ++i) {
    // An equality row's target is its value; a violated inequality's the bound it is past.
    const bool active = gl[i] == gu[i] || s.g[i] < gl[i] || s.g[i] > gu[i];
    const double target = s.g[i] < gl[i] ? gl[i] : gu[i];
    s.active[i] = active;
    r[i] = active ? s.g_scale[i] * (target - s.g[i]) : 0.0;
    // A free row's Jacobian entries are zeroed below, so it reads -y_i = 0: no coupling.
    row_diagonal[i] = active ? -kRegularization : -1.0;
    held += active;
  }
  for (int q = 0; q < s.nnz; ++q) {
    const int i = s.jac_rows[q], j = s.jac_cols[q];
    const bool use = s.active[i] && !s.fixed[j];
    s.values[s.n + q] = use ? s.g_scale[i] * s.jac[q] / s.x_scale[j] : 0.0;
  }
  std::fill_n(s.rhs.begin(), s.n, 0.0);
  std::copy_n(r, s.m, s.residual.begin());
  double largest = 0.0;
  for (int i = 0; i < s.m; ++i) largest = std::max(largest, std::abs(r[i]));
  s.ldl->factor(s.values.data(), kPivotFloor);
  if (s.ldl->floored_pivots() > 0) return -1;
  s.ldl->solve(s.rhs.data());
  // The linearization's residual r - A dx (a free row's is 0 - 0).
  for (int q = 0; q < s.nnz; ++q) s.residual[s.jac_rows[q]] -= s.values[s.n + q] * s.rhs[s.jac_cols[q]];
  double worst = 0.0;
  for (int i = 0; i < s.m; ++i) worst = std::max(worst, std::abs(s.residual[i]));
  bool finite = true;
  for (int j = 0; j < s.n; ++j) finite = finite && std::isfinite(s.rhs[j]);
  if (!finite || !(worst <= kResidualShare * largest)) return -1;
  for (int j = 0; j < s.n; ++j) {
    if (s.fixed[j]) continue;
    x[j] = std::clamp(x[j] + s.rhs[j] / s.x_scale[j], xl[j], xu[j]);
  }
  return held;
}

}  // namespace stride::nlp
