// Fixed-size dense convex QP solver for the whole-body controller: the dual active-set method of
// Goldfarb and Idnani (1983), sized at compile time so that solve() never touches the heap, warm-
// started from a previous active set, with a cap on working-set changes that bounds the worst case
// of a control tick.
//
//   minimize    1/2 x' H x + g' x
//   subject to  CE x + ce0 = 0   (me rows)
//               CI x + ci0 >= 0  (mi rows)
//
// The method starts from the unconstrained minimum -H^-1 g and adds violated constraints one at a
// time, dropping active ones whose multipliers would turn negative, so every iterate is the
// minimum over its working set with multipliers >= 0 (dual feasible) and becomes primal feasible
// only at the optimum. It keeps J = L^-T Q and the upper-triangular R of L^-1 N = Q [R; 0] (H = L
// L', N the working-set normals), updated by a Householder reflection when a row is added and by
// Givens rotations when one is dropped.
//
// Cost of a solve: the Cholesky factor and J0 = L^-T, O(n^3) (skipped with QpFactor::kReuse); one
// O(n^2) addition per equality row and per warm-start row; then O(n^2 + mi n) per working-set
// change, of which there are at most QpSettings::max_iterations.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string_view>

namespace stride::wbc {

enum class QpStatus : std::uint8_t {
  kOptimal,
  kInfeasible,  // no x satisfies the constraints (within the tolerances): x is the last iterate
  // The cap on working-set changes was hit. kMaxIterationsFeasible: x is the best feasible iterate
  // found (satisfies every constraint, not optimal; the multipliers are those of its working set,
  // some negative). Only a warm start can produce one, since the dual method's iterates are primal
  // infeasible until the optimum. kMaxIterationsInfeasible: x is the last iterate (equalities
  // hold; after a cold start its objective is a lower bound on the optimum), max_violation says
  // how far from feasible it is.
  kMaxIterationsFeasible,
  kMaxIterationsInfeasible,
  // H (+ regularization) has a pivot below min_pivot * max diagonal: singular or indefinite. With
  // H positive definite a QP is never unbounded, so there is no kUnbounded.
  kNotPositiveDefinite,
  kInvalidProblem,  // sizes out of range, a non-finite entry, or kReuse without a matching factor
};

std::string_view to_string(QpStatus status) noexcept;

struct QpSettings {
  // Cap on working-set changes (each constraint added or dropped counts one) per solve. Each costs
  // O(n^2 + mi n), so the cap bounds the solve's worst case.
  int max_iterations = 100;
  // Constraints are normalized to unit-norm rows internally, so this is a distance in x: a row
  // counts as satisfied when (CI_i x + ci0_i) / |CI_i| >= -feasibility_tolerance.
  double feasibility_tolerance = 1e-9;
  // A constraint counts as linearly dependent on the working set when the part of its normal
  // outside the working set's span (in the H^-1 metric) is below this fraction of the whole.
  double dependence_tolerance = 1e-10;
  // Added to H's diagonal before factoring (an absolute value). The method needs H positive
  // definite: a caller whose H is only semidefinite (a null-space level of the WBC hierarchy, say)
  // sets a small value here, about 1e-8 times H's scale, and gets the optimum of the regularized
  // problem (of those optimal for H, roughly the one of least norm); with 0 such an H is reported
  // kNotPositiveDefinite rather than solved inaccurately.
  double regularization = 0.0;
  // Cholesky pivots below this fraction of H's largest diagonal entry mean "not positive definite".
  double min_pivot = 1e-12;
};

// The problem data, in storage of the compile-time maxima; only the top-left n x n of H, n of g,
// me x n of CE and so on are read. H must be symmetric (its lower triangle is factored; the whole
// is used for the objective value).
template <int N, int ME, int MI>
struct QpProblem {
  int n = N;
  int me = ME;
  int mi = MI;
  Eigen::Matrix<double, N, N> H;
  Eigen::Matrix<double, N, 1> g;
  Eigen::Matrix<double, ME, N> CE;
  Eigen::Matrix<double, ME, 1> ce0;
  Eigen::Matrix<double, MI, N> CI;
  Eigen::Matrix<double, MI, 1> ci0;

  void set_zero() {
    H.setZero();
    g.setZero();
    CE.setZero();
    ce0.setZero();
    CI.setZero();
    ci0.setZero();
  }
};

template <int N, int ME, int MI>
struct QpResult {
  QpStatus status = QpStatus::kInvalidProblem;
  // Working-set changes of this solve (the number the cap bounds); the warm start's own additions
  // are not counted, its drops are.
  int iterations = 0;
  int warm_start_used = 0;        // warm-start rows taken into the initial working set
  int redundant_equalities = 0;   // consistent, linearly dependent equality rows (multiplier 0)
  double objective = 0.0;         // of x, including the regularization
  double max_violation = 0.0;     // of x in the problem's units: max |CE x + ce0|, -(CI x + ci0)
  Eigen::Matrix<double, N, 1> x;  // first n entries used, the rest 0
  // KKT: H x + g = CE' lambda + CI' mu, mu >= 0, mu_i (CI_i x + ci0_i) = 0.
  Eigen::Matrix<double, ME, 1> equality_multipliers;    // lambda
  Eigen::Matrix<double, MI, 1> inequality_multipliers;  // mu, 0 for inactive rows
  // Indices (rows of CI) of the active inequalities, in the order they were added: pass them as
  // the next solve's warm start.
  std::array<int, (MI < N ? MI : N)> active_set{};
  int num_active = 0;

  std::span<const int> active_inequalities() const noexcept {
    return {active_set.data(), static_cast<std::size_t>(num_active)};
  }
  bool has_solution() const noexcept {
    return status == QpStatus::kOptimal || status == QpStatus::kMaxIterationsFeasible;
  }
};

// Where solve() takes the Cholesky factor of H from.
enum class QpFactor : std::uint8_t {
  kCompute,  // factor problem.H (+ regularization) now
  // The one from the last factorize(), set_cholesky_factor() or kCompute solve (of the same n;
  // a failed one leaves none). H is still read, for the objective value only.
  kReuse,
};

// N, ME, MI: the maxima of variables, equality and inequality rows. Holds every workspace
// (about 3 N^2 doubles), so construct it before the control loop and keep it.
template <int N, int ME, int MI>
class QpSolver {
  static_assert(N >= 1 && ME >= 0 && MI >= 0, "QpSolver needs N >= 1, ME >= 0, MI >= 0");

 public:
  using Problem = QpProblem<N, ME, MI>;
  using Result = QpResult<N, ME, MI>;
  using MatrixN = Eigen::Matrix<double, N, N>;
  using VectorN = Eigen::Matrix<double, N, 1>;

  explicit QpSolver(const QpSettings& settings = {}) : settings_(settings) {
    J0_.setZero();
    J_.setZero();
    R_.setZero();
    x_.setZero();
    u_.setZero();
    d_.setZero();
    z_.setZero();
    r_.setZero();
    np_.setZero();
    v_.setZero();
    w_.setZero();
    s_.setZero();
    best_x_.setZero();
    best_u_.setZero();
    result_.x.setZero();
    result_.equality_multipliers.setZero();
    result_.inequality_multipliers.setZero();
  }

  const QpSettings& settings() const noexcept { return settings_; }
  void set_settings(const QpSettings& settings) noexcept { settings_ = settings; }

  // Factors the top-left n x n of H + regularization * I for later kReuse solves. kOptimal when
  // the factor is stored.
  QpStatus factorize(const MatrixN& H, int n) noexcept {
    factor_n_ = -1;
    if (n < 1 || n > N) return QpStatus::kInvalidProblem;
    if (!H.topLeftCorner(n, n).allFinite()) return QpStatus::kInvalidProblem;
    // Outer-product Cholesky in R_ (free until a solve), column by column so inner loops are
    // contiguous.
    auto& L = R_;
    double max_diag = 0.0;
    for (int j = 0; j < n; ++j) {
      for (int i = j; i < n; ++i) L(i, j) = H(i, j);
      L(j, j) += settings_.regularization;
      max_diag = std::max(max_diag, L(j, j));
    }
    if (!(max_diag > 0.0)) return QpStatus::kNotPositiveDefinite;
    const double min_pivot = settings_.min_pivot * max_diag;
    for (int k = 0; k < n; ++k) {
      const double pivot = L(k, k);
      if (!(pivot > min_pivot)) return QpStatus::kNotPositiveDefinite;
      const double lkk = std::sqrt(pivot);
      L(k, k) = lkk;
      const int rest = n - k - 1;
      if (rest == 0) break;
      L.col(k).segment(k + 1, rest) /= lkk;
      for (int j = k + 1; j < n; ++j) {
        L.col(j).segment(j, n - j) -= L(j, k) * L.col(k).segment(j, n - j);
      }
    }
    return store_inverse_transpose(L, n);
  }

  // Takes a lower-triangular L with L L' = H (+ regularization) from the caller, for kReuse.
  // kOptimal when the factor is stored.
  QpStatus set_cholesky_factor(const MatrixN& L, int n) noexcept {
    factor_n_ = -1;
    if (n < 1 || n > N) return QpStatus::kInvalidProblem;
    for (int j = 0; j < n; ++j) {
      if (!(L(j, j) != 0.0) || !std::isfinite(L(j, j))) return QpStatus::kNotPositiveDefinite;
      for (int i = j; i < n; ++i) R_(i, j) = L(i, j);
    }
    return store_inverse_transpose(R_, n);
  }

  // Solves the problem. warm_start lists inequality rows to try as the initial working set (the
  // last solve's active_inequalities(), say): rows out of range, repeated or linearly dependent on
  // the rows before them are skipped. Returns result(); allocates nothing.
  const Result& solve(const Problem& problem, std::span<const int> warm_start = {},
                      QpFactor factor = QpFactor::kCompute) noexcept {
    Result& res = result_;
    res.iterations = 0;
    res.warm_start_used = 0;
    res.redundant_equalities = 0;
    res.num_active = 0;
    n_ = problem.n;
    me_ = problem.me;
    mi_ = problem.mi;
    q_ = 0;
    num_eq_active_ = 0;
    have_best_ = false;
    x_.setZero();  // so that an early return reports 0, not the last solve's x
    if (n_ < 1 || n_ > N || me_ < 0 || me_ > ME || mi_ < 0 || mi_ > MI) {
      n_ = 0;
      me_ = 0;
      mi_ = 0;
      return finish(problem, QpStatus::kInvalidProblem);
    }
    if (!problem.g.head(n_).allFinite() || !problem.CE.topLeftCorner(me_, n_).allFinite() ||
        !problem.ce0.head(me_).allFinite() || !problem.CI.topLeftCorner(mi_, n_).allFinite() ||
        !problem.ci0.head(mi_).allFinite()) {
      return finish(problem, QpStatus::kInvalidProblem);
    }
    if (factor == QpFactor::kCompute) {
      const QpStatus status = factorize(problem.H, n_);
      if (status != QpStatus::kOptimal) return finish(problem, status);
    } else if (factor_n_ != n_) {
      return finish(problem, QpStatus::kInvalidProblem);
    }
    const double tol = settings_.feasibility_tolerance;

    // Unit-norm rows make the tolerances distances and keep badly scaled rows from dominating
    // the choice of the most violated one. A zero row is a constant: true or infeasible.
    for (int i = 0; i < me_; ++i) {
      const double norm = row_norm(problem.CE, i);
      inv_norm_eq_[i] = norm > kTinyNorm ? 1.0 / norm : 0.0;
      if (inv_norm_eq_[i] == 0.0 && std::abs(problem.ce0[i]) > tol) {
        return finish(problem, QpStatus::kInfeasible);
      }
    }
    for (int i = 0; i < mi_; ++i) {
      const double norm = row_norm(problem.CI, i);
      inv_norm_in_[i] = norm > kTinyNorm ? 1.0 / norm : 0.0;
      if (inv_norm_in_[i] == 0.0 && problem.ci0[i] < -tol) {
        return finish(problem, QpStatus::kInfeasible);
      }
      in_working_set_[i] = false;
    }

    J_.topLeftCorner(n_, n_) = J0_.topLeftCorner(n_, n_);

    // Equalities first, never dropped. A dependent row is skipped here and checked for
    // consistency once x is known.
    for (int i = 0; i < me_; ++i) {
      redundant_eq_[i] = false;
      if (inv_norm_eq_[i] == 0.0) continue;
      load_normal(problem.CE, i, inv_norm_eq_[i]);
      compute_d();
      if (add_constraint(i)) {
        ++num_eq_active_;
      } else {
        redundant_eq_[i] = true;
        ++res.redundant_equalities;
      }
    }
    for (int w : warm_start) {
      if (w < 0 || w >= mi_ || in_working_set_[w] || inv_norm_in_[w] == 0.0) continue;
      load_normal(problem.CI, w, inv_norm_in_[w]);
      compute_d();
      if (add_constraint(w)) {
        in_working_set_[w] = true;
        ++res.warm_start_used;
      }
    }
    compute_primal_dual(problem);
    for (int i = 0; i < me_; ++i) {
      if (redundant_eq_[i] && std::abs(equality_slack(problem, i)) > tol) {
        return finish(problem, QpStatus::kInfeasible);
      }
    }

    // A warm start's working set need not be dual feasible: drop the most negative multiplier
    // until it is. These iterates may be primal feasible; keep the last such (the lowest
    // objective, since dropping only lowers it) in case the cap is hit.
    while (true) {
      int worst = -1;
      for (int k = num_eq_active_; k < q_; ++k) {
        if (u_[k] < 0.0 && (worst < 0 || u_[k] < u_[worst])) worst = k;
      }
      if (worst < 0) break;
      compute_slacks(problem);
      if (most_violated() < 0) save_best();
      if (res.iterations >= settings_.max_iterations) return finish_capped(problem);
      drop_constraint(worst);
      ++res.iterations;
      compute_primal_dual(problem);
    }

    // Goldfarb-Idnani from a dual-feasible working set.
    while (true) {
      compute_slacks(problem);
      const int p = most_violated();
      if (p < 0) {
        compute_primal_dual(problem);  // exact minimum over the final working set
        return finish(problem, QpStatus::kOptimal);
      }
      if (res.iterations >= settings_.max_iterations) return finish_capped(problem);
      load_normal(problem.CI, p, inv_norm_in_[p]);
      double slack = s_[p];  // < 0
      double u_new = 0.0;    // multiplier of p while it is being added
      while (true) {
        compute_d();
        // Step direction in x (z) and in the working set's multipliers (r).
        double d2 = 0.0;
        const bool full_step_exists = independent(&d2);
        if (full_step_exists) {
          z_.head(n_).noalias() = J_.block(0, q_, n_, n_ - q_) * d_.segment(q_, n_ - q_);
        }
        back_substitute_r();
        // Partial step: the largest step before an active inequality's multiplier reaches 0.
        double t_partial = kInf;
        int drop = -1;
        for (int k = num_eq_active_; k < q_; ++k) {
          if (r_[k] > 0.0) {
            const double t = u_[k] / r_[k];
            if (t < t_partial) {
              t_partial = t;
              drop = k;
            }
          }
        }
        if (!full_step_exists && drop < 0) {
          // p is a combination of the working set's normals with no inequality to drop: the
          // combination proves infeasibility (Farkas).
          return finish(problem, QpStatus::kInfeasible);
        }
        // Every pass of this loop changes the working set once: check the cap before it does.
        if (res.iterations >= settings_.max_iterations) return finish_capped(problem);
        if (!full_step_exists) {
          // A step in the dual only, until p is independent of what is left.
          for (int k = 0; k < q_; ++k) u_[k] -= t_partial * r_[k];
          u_new += t_partial;
          drop_constraint(drop);
          ++res.iterations;
          continue;
        }
        const double t_full = -slack / d2;  // z . np == d2
        const double t = std::min(t_full, t_partial);
        x_.head(n_) += t * z_.head(n_);
        for (int k = 0; k < q_; ++k) u_[k] -= t * r_[k];
        u_new += t;
        if (t_full <= t_partial) {
          // d_ is still J' np: J changed in no way since.
          add_constraint(p);
          u_[q_ - 1] = u_new;
          in_working_set_[p] = true;
          ++res.iterations;
          break;
        }
        slack = np_.head(n_).dot(x_.head(n_)) + problem.ci0[p] * inv_norm_in_[p];
        drop_constraint(drop);
        ++res.iterations;
      }
    }
  }

  const Result& result() const noexcept { return result_; }

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  // Rows shorter than this are zero rows (1 / kTinyNorm stays finite).
  static constexpr double kTinyNorm = 1e-300;
  static constexpr int kMaxActive = MI + ME < N ? MI + ME : N;

  template <class Matrix>
  double row_norm(const Matrix& C, int i) const noexcept {
    double sum = 0.0;
    for (int j = 0; j < n_; ++j) sum += C(i, j) * C(i, j);
    return std::sqrt(sum);
  }

  template <class Matrix>
  void load_normal(const Matrix& C, int i, double scale) noexcept {
    for (int j = 0; j < n_; ++j) np_[j] = C(i, j) * scale;
  }

  // J0 = L^-T, from L in the lower triangle of Lw: solve L y = e_k per column, y is row k of J0.
  QpStatus store_inverse_transpose(MatrixN& Lw, int n) noexcept {
    for (int k = 0; k < n; ++k) {
      d_.head(n).setZero();
      d_[k] = 1.0;
      for (int m = k; m < n; ++m) {
        d_[m] /= Lw(m, m);
        if (m + 1 < n) d_.segment(m + 1, n - m - 1) -= d_[m] * Lw.col(m).segment(m + 1, n - m - 1);
      }
      J0_.row(k).head(n) = d_.head(n).transpose();
    }
    if (!J0_.topLeftCorner(n, n).allFinite()) return QpStatus::kNotPositiveDefinite;
    factor_n_ = n;
    return QpStatus::kOptimal;
  }

  void compute_d() noexcept {
    d_.head(n_).noalias() = J_.topLeftCorner(n_, n_).transpose() * np_.head(n_);
  }

  // Whether the part of d = J' np outside the working set, d[q, n), is large enough for a step;
  // its squared norm is z . np, z = J2 d[q, n) the step in x.
  bool independent(double* d2_out) const noexcept {
    const int m = n_ - q_;
    const double d2 = m > 0 ? d_.segment(q_, m).squaredNorm() : 0.0;
    *d2_out = d2;
    return std::sqrt(d2) > settings_.dependence_tolerance * d_.head(n_).norm();
  }

  // Adds the constraint whose d = J' np is in d_ at position q_: one Householder reflection of
  // columns q_.. of J leaves only d_[q_] nonzero, which then closes column q_ of R. (Givens
  // rotations, as in the paper, do the same in 1.5 times the flops and without vectorizing.)
  // False (nothing added) when the row depends linearly on the working set.
  bool add_constraint(int id) noexcept {
    double d2 = 0.0;
    if (!independent(&d2)) return false;
    const int m = n_ - q_;
    if (m > 1) {
      // v = d2 - alpha e1 with alpha = -sign(d[q]) |d2| (no cancellation); H = I - beta v v'.
      const double alpha = d_[q_] > 0.0 ? -std::sqrt(d2) : std::sqrt(d2);
      v_.head(m) = d_.segment(q_, m);
      v_[0] -= alpha;
      const double beta = 2.0 / v_.head(m).squaredNorm();
      w_.head(n_).noalias() = J_.block(0, q_, n_, m) * v_.head(m);
      w_.head(n_) *= beta;
      J_.block(0, q_, n_, m).noalias() -= w_.head(n_) * v_.head(m).transpose();
      d_[q_] = alpha;
    }
    for (int i = 0; i <= q_; ++i) R_(i, q_) = d_[i];
    active_[q_] = id;
    u_[q_] = 0.0;
    ++q_;
    return true;
  }

  // Drops working-set position k (an inequality): shifts R's columns left and restores its
  // triangle with rotations of rows k.., applied to J's columns alike (R = J' N).
  void drop_constraint(int k) noexcept {
    in_working_set_[active_[k]] = false;
    for (int c = k; c + 1 < q_; ++c) {
      for (int i = 0; i <= c + 1; ++i) R_(i, c) = R_(i, c + 1);
      active_[c] = active_[c + 1];
      u_[c] = u_[c + 1];
    }
    --q_;
    for (int j = k; j < q_; ++j) {
      const double a = R_(j, j);
      const double b = R_(j + 1, j);
      if (b == 0.0) continue;
      const double h = std::sqrt(a * a + b * b);  // entries of J' N: no overflow to guard
      const double c = a / h;
      const double s = b / h;
      R_(j, j) = h;
      R_(j + 1, j) = 0.0;
      for (int col = j + 1; col < q_; ++col) {
        const double r0 = R_(j, col);
        const double r1 = R_(j + 1, col);
        R_(j, col) = c * r0 + s * r1;
        R_(j + 1, col) = -s * r0 + c * r1;
      }
      rotate_columns(J_, j, j + 1, c, s, n_);
    }
  }

  static void rotate_columns(MatrixN& M, int a, int b, double c, double s, int n) noexcept {
    for (int i = 0; i < n; ++i) {
      const double ma = M(i, a);
      const double mb = M(i, b);
      M(i, a) = c * ma + s * mb;
      M(i, b) = -s * ma + c * mb;
    }
  }

  // r = R^-1 d[0, q).
  void back_substitute_r() noexcept {
    for (int i = q_ - 1; i >= 0; --i) {
      double sum = d_[i];
      for (int j = i + 1; j < q_; ++j) sum -= R_(i, j) * r_[j];
      r_[i] = sum / R_(i, i);
    }
  }

  double normalized_constant(const Problem& problem, int k) const noexcept {
    const int i = active_[k];
    return k < num_eq_active_ ? problem.ce0[i] * inv_norm_eq_[i] : problem.ci0[i] * inv_norm_in_[i];
  }

  // The minimum over the working set and its multipliers, straight from J and R: with x = J1 a +
  // J2 b the working rows read R' a = -c and the objective is |a|^2/2 + |b|^2/2 + g'J (a; b), so
  // b = -J2' g, and J'(Hx + g) = (R u; 0) gives u = R^-1 (a + J1' g).
  void compute_primal_dual(const Problem& problem) noexcept {
    for (int i = 0; i < q_; ++i) {
      double sum = -normalized_constant(problem, i);
      for (int j = 0; j < i; ++j) sum -= R_(j, i) * r_[j];
      r_[i] = sum / R_(i, i);  // a
    }
    w_.head(n_).noalias() = J_.topLeftCorner(n_, n_).transpose() * problem.g.head(n_);  // J' g
    v_.head(n_) = -w_.head(n_);
    v_.head(q_) = r_.head(q_);  // (a; -J2' g)
    x_.head(n_).noalias() = J_.topLeftCorner(n_, n_) * v_.head(n_);
    d_.head(q_) = r_.head(q_) + w_.head(q_);
    for (int i = q_ - 1; i >= 0; --i) {
      double sum = d_[i];
      for (int j = i + 1; j < q_; ++j) sum -= R_(i, j) * u_[j];
      u_[i] = sum / R_(i, i);
    }
  }

  double equality_slack(const Problem& problem, int i) const noexcept {
    double sum = problem.ce0[i];
    for (int j = 0; j < n_; ++j) sum += problem.CE(i, j) * x_[j];
    return sum * inv_norm_eq_[i];
  }

  // Normalized slacks s = (CI x + ci0) / |CI_i| of all inequality rows.
  void compute_slacks(const Problem& problem) noexcept {
    if (mi_ == 0) return;
    s_.head(mi_).noalias() = problem.CI.topLeftCorner(mi_, n_) * x_.head(n_);
    for (int i = 0; i < mi_; ++i) s_[i] = (s_[i] + problem.ci0[i]) * inv_norm_in_[i];
  }

  // The most violated row outside the working set, or -1 when all are satisfied.
  int most_violated() const noexcept {
    int p = -1;
    double worst = -settings_.feasibility_tolerance;
    for (int i = 0; i < mi_; ++i) {
      if (!in_working_set_[i] && inv_norm_in_[i] != 0.0 && s_[i] < worst) {
        worst = s_[i];
        p = i;
      }
    }
    return p;
  }

  void save_best() noexcept {
    have_best_ = true;
    best_x_.head(n_) = x_.head(n_);
    best_u_.head(q_) = u_.head(q_);
    for (int k = 0; k < q_; ++k) best_active_[k] = active_[k];
    best_q_ = q_;
  }

  const Result& finish_capped(const Problem& problem) noexcept {
    if (!have_best_) return finish(problem, QpStatus::kMaxIterationsInfeasible);
    x_.head(n_) = best_x_.head(n_);
    u_.head(best_q_) = best_u_.head(best_q_);
    for (int k = 0; k < best_q_; ++k) active_[k] = best_active_[k];
    q_ = best_q_;
    return finish(problem, QpStatus::kMaxIterationsFeasible);
  }

  // Copies x, the multipliers (back to the caller's row scaling) and the active set into the
  // result, with the objective and the constraint violation of x.
  const Result& finish(const Problem& problem, QpStatus status) noexcept {
    Result& res = result_;
    res.status = status;
    res.x.setZero();
    res.equality_multipliers.setZero();
    res.inequality_multipliers.setZero();
    res.num_active = 0;
    res.objective = 0.0;
    res.max_violation = 0.0;
    if (n_ == 0) return res;
    res.x.head(n_) = x_.head(n_);
    for (int k = 0; k < q_; ++k) {
      const int i = active_[k];
      if (k < num_eq_active_) {
        res.equality_multipliers[i] = u_[k] * inv_norm_eq_[i];
      } else {
        res.inequality_multipliers[i] = u_[k] * inv_norm_in_[i];
        res.active_set[res.num_active++] = i;
      }
    }
    double quadratic = 0.0;
    for (int j = 0; j < n_; ++j) {
      quadratic +=
          x_[j] * (problem.H.col(j).head(n_).dot(x_.head(n_)) + settings_.regularization * x_[j]);
    }
    res.objective = 0.5 * quadratic + problem.g.head(n_).dot(x_.head(n_));
    for (int i = 0; i < me_; ++i) {
      double sum = problem.ce0[i];
      for (int j = 0; j < n_; ++j) sum += problem.CE(i, j) * x_[j];
      res.max_violation = std::max(res.max_violation, std::abs(sum));
    }
    for (int i = 0; i < mi_; ++i) {
      double sum = problem.ci0[i];
      for (int j = 0; j < n_; ++j) sum += problem.CI(i, j) * x_[j];
      res.max_violation = std::max(res.max_violation, -sum);
    }
    return res;
  }

  QpSettings settings_;
  int n_ = 0;
  int me_ = 0;
  int mi_ = 0;
  int factor_n_ = -1;  // size of the factor in J0_, -1 when there is none
  int q_ = 0;          // working-set size: equalities at [0, num_eq_active_), inequalities after
  int num_eq_active_ = 0;
  MatrixN J0_;  // L^-T of the last factor
  MatrixN J_;   // L^-T Q: columns [0, q) span the working set's normals, [q, n) their complement
  MatrixN R_;   // upper triangle of J' N over the working set (and scratch for the factor)
  VectorN x_;
  VectorN u_;   // multipliers of the working set, for its unit-norm rows
  VectorN d_;   // J' np
  VectorN z_;   // step in x
  VectorN r_;   // step in the multipliers (per unit step in the new one's)
  VectorN np_;  // unit normal of the row being added
  VectorN v_;   // Householder vector
  VectorN w_;   // J2 v
  std::array<int, kMaxActive> active_{};
  Eigen::Matrix<double, MI, 1> s_;
  std::array<double, ME> inv_norm_eq_{};
  std::array<double, MI> inv_norm_in_{};
  std::array<bool, ME> redundant_eq_{};
  std::array<bool, MI> in_working_set_{};
  bool have_best_ = false;
  int best_q_ = 0;
  VectorN best_x_;
  VectorN best_u_;
  std::array<int, kMaxActive> best_active_{};
  Result result_;
};

}  // namespace stride::wbc
