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
// A step is solved again, at most this often, with the variables it takes past their bounds held
// on them and the inequality rows its linearization takes past theirs held to them.
constexpr int kRounds = 6;
}  // namespace

struct FeasibilityStep::Impl {
  Formulation& nlp;
  int n = 0, m = 0, nnz = 0;
  std::vector<int> jac_rows, jac_cols;
  std::vector<double> jac, g, x_scale, g_scale, values, rhs, residual;
  std::vector<char> fixed, active, clamped;
  std::vector<double> target;  // each row's distance to its target (scaled), 0 for a free row
  std::vector<double> shift;   // a clamped variable's move onto its bound (scaled)
  std::vector<double> dx;      // the step (scaled)
  Eigen::VectorXd best, trial;  // the least violated point of the rounds so far, this round's
  std::unique_ptr<SparseLdl> ldl;
  Impl(Formulation& f) : nlp(f) {}
  // The system for the active rows and the free variables (the clamped ones' moves given), solved:
  // dx. False when it is numerically singular (a pivot floored, the linearization's residual over
  // kResidualShare of the largest row distance, or a value not finite).
  bool solve();
  // Holds the variables dx takes past their bounds, or, when there are none, activates the
  // inequality rows it takes past theirs (by the linearization at x). Returns how many.
  int hold_what_dx_breaks(const Eigen::Ref<const Eigen::VectorXd>& x);
  // x moved by dx, within the variables' bounds, into out.
  void apply(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd& out) const {
    const Eigen::VectorXd &xl = nlp.x_lower(), &xu = nlp.x_upper();
    out = x;
    for (int j = 0; j < n; ++j) {
      if (!fixed[j]) out[j] = std::clamp(x[j] + dx[j] / x_scale[j], xl[j], xu[j]);
    }
  }
};

bool FeasibilityStep::Impl::solve() {
  double* row_diagonal = values.data() + n + nnz;
  double* r = rhs.data() + n;
  std::copy(target.begin(), target.end(), r);
  for (int i = 0; i < m; ++i) {
    // A free row's Jacobian entries are zeroed below, so it reads -y_i = 0: no coupling.
    row_diagonal[i] = active[i] ? -kRegularization : -1.0;
  }
  for (int q = 0; q < nnz; ++q) {
    const int i = jac_rows[q], j = jac_cols[q];
    const double a = active[i] && !fixed[j] ? g_scale[i] * jac[q] / x_scale[j] : 0.0;
    if (clamped[j]) r[i] -= a * shift[j];
    values[n + q] = clamped[j] ? 0.0 : a;
  }
  std::fill_n(rhs.begin(), n, 0.0);
  std::copy_n(r, m, residual.begin());
  double largest = 0.0;
  for (int i = 0; i < m; ++i) largest = std::max(largest, std::abs(target[i]));
  ldl->factor(values.data(), kPivotFloor);
  if (ldl->floored_pivots() > 0) return false;
  ldl->solve(rhs.data());
  // The linearization's residual r - A dx (a free row's is 0 - 0).
  for (int q = 0; q < nnz; ++q) residual[jac_rows[q]] -= values[n + q] * rhs[jac_cols[q]];
  double worst = 0.0;
  for (int i = 0; i < m; ++i) worst = std::max(worst, std::abs(residual[i]));
  bool finite = true;
  for (int j = 0; j < n; ++j) {
    dx[j] = clamped[j] ? shift[j] : rhs[j];
    finite = finite && std::isfinite(dx[j]);
  }
  return finite && worst <= kResidualShare * largest;
}

int FeasibilityStep::Impl::hold_what_dx_breaks(const Eigen::Ref<const Eigen::VectorXd>& x) {
  const Eigen::VectorXd &gl = nlp.g_lower(), &gu = nlp.g_upper();
  const Eigen::VectorXd &xl = nlp.x_lower(), &xu = nlp.x_upper();
  int held = 0;
  for (int j = 0; j < n; ++j) {
    if (fixed[j] || clamped[j]) continue;
    const double v = x[j] + dx[j] / x_scale[j];
    if (v >= xl[j] && v <= xu[j]) continue;
    clamped[j] = 1;
    shift[j] = ((v < xl[j] ? xl[j] : xu[j]) - x[j]) * x_scale[j];
    ++held;
  }
  if (held > 0) return held;  // the variables first: a far step's linearization misleads on rows
  // The free rows' values after the step, by the linearization (residual is free here).
  std::copy(g.begin(), g.end(), residual.begin());
  for (int q = 0; q < nnz; ++q) {
    const int i = jac_rows[q], j = jac_cols[q];
    if (!active[i]) residual[i] += jac[q] * dx[j] / x_scale[j];
  }
  for (int i = 0; i < m; ++i) {
    if (active[i] || (residual[i] >= gl[i] && residual[i] <= gu[i])) continue;
    active[i] = 1;
    target[i] = g_scale[i] * ((residual[i] < gl[i] ? gl[i] : gu[i]) - g[i]);
    ++held;
  }
  return held;
}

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
  s.clamped.resize(s.n);
  s.active.resize(s.m);
  s.target.resize(s.m);
  s.shift.resize(s.n);
  s.dx.resize(s.n);
  s.best.resize(s.n);
  s.trial.resize(s.n);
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
  // The fixed variables as the bounds are now (a replan pins more of them: pin_prefix).
  const Eigen::VectorXd &xl = s.nlp.x_lower(), &xu = s.nlp.x_upper();
  for (int j = 0; j < s.n; ++j) s.fixed[j] = xl[j] == xu[j];
  for (int i = 0; i < s.m; ++i) {
    // An equality row's target is its value; a violated inequality's the bound it is past.
    const bool active = gl[i] == gu[i] || s.g[i] < gl[i] || s.g[i] > gu[i];
    const double target = s.g[i] < gl[i] ? gl[i] : gu[i];
    s.active[i] = active;
    s.target[i] = active ? s.g_scale[i] * (target - s.g[i]) : 0.0;
  }
  std::fill(s.clamped.begin(), s.clamped.end(), 0);
  if (!s.solve()) return -1;
  // Clamping after the solve alone left the rows a clamped variable carries violated, and free
  // rows near their bounds were taken past them (docs/nlp.md): solved again with both held, and
  // the round whose point is the least violated kept.
  s.apply(x, s.best);
  double best = s.nlp.max_violation(s.best.data());
  for (int round = 1; round < kRounds; ++round) {
    if (s.hold_what_dx_breaks(x) == 0 || !s.solve()) break;
    s.apply(x, s.trial);
    const double v = s.nlp.max_violation(s.trial.data());
    if (v < best) {
      best = v;
      s.best.swap(s.trial);
    }
  }
  x = s.best;
  int held = 0;
  for (int i = 0; i < s.m; ++i) held += s.active[i];
  return held;
}

}  // namespace stride::nlp
