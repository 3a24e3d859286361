// The whole-body controller's fixed-size Goldfarb-Idnani QP solver: checked against Ipopt on
// thousands of random strictly convex QPs of WBC-like sizes, on degenerate and infeasible ones, for
// its warm start and iteration cap, and for zero heap allocations in solve().
#include "stride/wbc/qp_solver.hpp"

#include <gtest/gtest.h>
#include <malloc.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ipopt_qp.hpp"
#include "stride/core/alloc_counter.hpp"

namespace stride::wbc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// The WBC's worst case: 18 generalized accelerations + 3 forces per foot for 4 stance feet, 18
// equality rows (floating-base dynamics and stance feet), 20 friction-pyramid and unilateral rows.
constexpr int kN = 30;
constexpr int kMe = 18;
constexpr int kMi = 20;
using WbcSolver = QpSolver<kN, kMe, kMi>;

// A QP at its actual size, for Ipopt and for the checks.
struct DenseQp {
  MatrixXd H;
  VectorXd g;
  MatrixXd CE;
  VectorXd ce0;
  MatrixXd CI;
  VectorXd ci0;
  int n() const { return static_cast<int>(g.size()); }
  int me() const { return static_cast<int>(ce0.size()); }
  int mi() const { return static_cast<int>(ci0.size()); }
};

// Copies a dense QP into the fixed-size storage; the unused part is filled with `unused` (NaN in
// the tests that check it is never read).
template <int N, int ME, int MI>
void load(const DenseQp& qp, QpProblem<N, ME, MI>& p, double unused = 0.0) {
  p.H.setConstant(unused);
  p.g.setConstant(unused);
  p.CE.setConstant(unused);
  p.ce0.setConstant(unused);
  p.CI.setConstant(unused);
  p.ci0.setConstant(unused);
  p.n = qp.n();
  p.me = qp.me();
  p.mi = qp.mi();
  p.H.topLeftCorner(p.n, p.n) = qp.H;
  p.g.head(p.n) = qp.g;
  p.CE.topLeftCorner(p.me, p.n) = qp.CE;
  p.ce0.head(p.me) = qp.ce0;
  p.CI.topLeftCorner(p.mi, p.n) = qp.CI;
  p.ci0.head(p.mi) = qp.ci0;
}

class QpGenerator {
 public:
  explicit QpGenerator(std::uint32_t seed) : rng_(seed) {}

  double normal() { return normal_(rng_); }
  double uniform(double lo, double hi) { return std::uniform_real_distribution<>(lo, hi)(rng_); }
  int integer(int lo, int hi) { return std::uniform_int_distribution<>(lo, hi)(rng_); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }

  MatrixXd gaussian(int rows, int cols) {
    MatrixXd m(rows, cols);
    for (int j = 0; j < cols; ++j) {
      for (int i = 0; i < rows; ++i) m(i, j) = normal();
    }
    return m;
  }

  // Symmetric positive definite with eigenvalues spread over `condition` around `scale`.
  MatrixXd spd(int n, double condition, double scale = 1.0) {
    const MatrixXd q = gaussian(n, n).householderQr().householderQ();
    VectorXd eig(n);
    for (int i = 0; i < n; ++i) eig[i] = scale * std::pow(condition, uniform(-0.5, 0.5));
    const MatrixXd h = q * eig.asDiagonal() * q.transpose();
    return 0.5 * (h + h.transpose());
  }

  // Rows with norms spread over two decades, so the solver's row normalization matters.
  MatrixXd rows(int m, int n) {
    MatrixXd c = gaussian(m, n);
    for (int i = 0; i < m; ++i) c.row(i) *= std::pow(10.0, uniform(-1.0, 1.0));
    return c;
  }

  // A strictly convex QP with a known feasible point x_f: about a third of the inequalities hold
  // with equality there, and the unconstrained minimum lies well away so that many end up active.
  DenseQp feasible_qp(int n, int me, int mi) {
    DenseQp qp;
    qp.H = spd(n, std::pow(10.0, uniform(0.0, 4.0)), std::pow(10.0, uniform(-1.0, 1.0)));
    const VectorXd x_f = gaussian(n, 1);
    qp.CE = rows(me, n);
    qp.ce0 = -qp.CE * x_f;
    qp.CI = rows(mi, n);
    VectorXd slack(mi);
    for (int i = 0; i < mi; ++i) slack[i] = chance(0.3) ? 0.0 : uniform(0.0, 2.0);
    qp.ci0 = -qp.CI * x_f + slack.cwiseProduct(qp.CI.rowwise().norm());
    const VectorXd x_free = x_f + uniform(0.5, 4.0) * gaussian(n, 1);
    qp.g = -qp.H * x_free;
    return qp;
  }

  // Infeasible by Farkas: one inequality row is minus a positive combination of other rows (and
  // of equality rows, any sign), with constants that make the combination read 0 >= gap > 0.
  DenseQp infeasible_qp(int n, int me, int mi) {
    DenseQp qp = feasible_qp(n, me, mi);
    const int k = integer(1, std::min(mi - 1, 4));
    VectorXd row = VectorXd::Zero(n);
    double constant = 0.0;
    for (int j = 0; j < k; ++j) {
      const int i = integer(0, mi - 2);
      const double w = uniform(0.2, 2.0);
      row += w * qp.CI.row(i).transpose();
      constant += w * qp.ci0[i];
    }
    for (int i = 0; i < me; ++i) {
      if (!chance(0.3)) continue;
      const double w = normal();
      row += w * qp.CE.row(i).transpose();
      constant += w * qp.ce0[i];
    }
    qp.CI.row(mi - 1) = -row.transpose();
    qp.ci0[mi - 1] = -constant - uniform(0.01, 1.0) * std::max(1.0, row.norm());
    return qp;
  }

 private:
  std::mt19937 rng_;
  std::normal_distribution<> normal_;
};

double inf_norm(const VectorXd& v) { return v.size() == 0 ? 0.0 : v.lpNorm<Eigen::Infinity>(); }

// Checks the KKT conditions of a result on its own, independent of any reference.
template <int N, int ME, int MI>
::testing::AssertionResult satisfies_kkt(const DenseQp& qp, const QpResult<N, ME, MI>& r,
                                         double tol = 1e-7) {
  const int n = qp.n();
  const VectorXd x = r.x.head(n);
  const VectorXd lambda = r.equality_multipliers.head(qp.me());
  const VectorXd mu = r.inequality_multipliers.head(qp.mi());
  const VectorXd gradient = qp.H * x + qp.g;
  const VectorXd stationarity = gradient - qp.CE.transpose() * lambda - qp.CI.transpose() * mu;
  const double scale = 1.0 + inf_norm(qp.g) + inf_norm(qp.H * x) +
                       inf_norm(qp.CE.transpose() * lambda) + inf_norm(qp.CI.transpose() * mu);
  const VectorXd s = qp.CI * x + qp.ci0;
  double complementarity = 0.0;
  for (int i = 0; i < qp.mi(); ++i) {
    complementarity = std::max(
        complementarity, std::abs(mu[i] * s[i]) / (1.0 + std::abs(mu[i]) * qp.CI.row(i).norm()));
  }
  const double min_mu = qp.mi() == 0 ? 0.0 : mu.minCoeff();
  const double eq_violation = inf_norm(qp.CE * x + qp.ce0);
  const double in_violation = qp.mi() == 0 ? 0.0 : std::max(0.0, -s.minCoeff());
  if (inf_norm(stationarity) <= tol * scale && min_mu >= -tol * scale &&
      complementarity <= tol * (1.0 + inf_norm(x)) && eq_violation <= tol * (1.0 + inf_norm(x)) &&
      in_violation <= tol * (1.0 + inf_norm(x))) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure()
         << "KKT: stationarity " << inf_norm(stationarity) << " (scale " << scale << "), min mu "
         << min_mu << ", complementarity " << complementarity << ", equality violation "
         << eq_violation << ", inequality violation " << in_violation;
}

// Same optimum within 1e-6 relative to scale: x against |x|, the objective against |f| and the
// size of its terms.
::testing::AssertionResult same_optimum(const DenseQp& qp, const VectorXd& x, double f,
                                        const VectorXd& x_ref, double f_ref, double tol = 1e-6) {
  const double dx = inf_norm(x - x_ref);
  const double x_scale = std::max(1.0, inf_norm(x_ref));
  const double f_scale =
      std::max({1.0, std::abs(f_ref), std::abs(qp.g.dot(x_ref)), x_ref.dot(qp.H * x_ref)});
  if (dx <= tol * x_scale && std::abs(f - f_ref) <= tol * f_scale) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "|x - x_ref| = " << dx << " (|x_ref| " << x_scale
                                       << "), f = " << f << " vs f_ref = " << f_ref;
}

// True when the rows active at x (all equalities, inequalities with a slack below 1e-7 of their
// norm) are linearly independent with some margin: then the multipliers are unique (LICQ) and
// well conditioned enough to compare with Ipopt's.
bool licq_holds(const DenseQp& qp, const VectorXd& x) {
  const VectorXd s = qp.CI * x + qp.ci0;
  std::vector<int> active;
  for (int i = 0; i < qp.mi(); ++i) {
    if (std::abs(s[i]) <= 1e-7 * qp.CI.row(i).norm() * std::max(1.0, inf_norm(x))) {
      active.push_back(i);
    }
  }
  const int rows = qp.me() + static_cast<int>(active.size());
  if (rows > qp.n()) return false;
  if (rows == 0) return true;
  MatrixXd a(rows, qp.n());
  for (int i = 0; i < qp.me(); ++i) a.row(i) = qp.CE.row(i).normalized();
  for (int k = 0; k < static_cast<int>(active.size()); ++k) {
    a.row(qp.me() + k) = qp.CI.row(active[k]).normalized();
  }
  const VectorXd sv = a.jacobiSvd().singularValues();
  return sv[sv.size() - 1] >= 1e-3 * sv[0];
}

struct Comparison {
  int mismatches = 0;
  int multipliers_compared = 0;
  int iterations = 0;
};

// Solves `count` random feasible QPs with a QpSolver<N, ME, MI> and with Ipopt and compares the
// optimum, the objective and, where they are unique, the multipliers; sizes drawn up to the maxima
// (always the maxima when full_size). Prints the first few mismatches.
template <int N, int ME, int MI>
Comparison compare_with_ipopt(int count, std::uint32_t seed, bool full_size,
                              testing::IpoptQpSolver& ipopt) {
  QpGenerator gen(seed);
  auto solver = std::make_unique<QpSolver<N, ME, MI>>();
  auto problem = std::make_unique<QpProblem<N, ME, MI>>();
  Comparison c;
  for (int k = 0; k < count; ++k) {
    const int n = full_size ? N : gen.integer(1, N);
    const int me = full_size ? ME : gen.integer(0, std::min(ME, n));
    const int mi = full_size ? MI : gen.integer(0, MI);
    const DenseQp qp = gen.feasible_qp(n, me, mi);
    load(qp, *problem);
    const auto& r = solver->solve(*problem);
    c.iterations += r.iterations;
    const auto ref = ipopt.solve(qp.H, qp.g, qp.CE, qp.ce0, qp.CI, qp.ci0);
    std::ostringstream why;
    if (r.status != QpStatus::kOptimal) {
      why << "status " << to_string(r.status);
    } else if (ref.status != Ipopt::Solve_Succeeded) {
      why << "Ipopt status " << ref.status;
    } else if (auto kkt = satisfies_kkt(qp, r); !kkt) {
      why << kkt.message();
    } else if (auto same = same_optimum(qp, r.x.head(n), r.objective, ref.x, ref.objective);
               !same) {
      why << same.message();
    } else if (licq_holds(qp, ref.x)) {
      ++c.multipliers_compared;
      const double scale = 1.0 + inf_norm(ref.lambda) + inf_norm(ref.mu);
      const double dl = inf_norm(r.equality_multipliers.head(me) - ref.lambda);
      const double dm = inf_norm(r.inequality_multipliers.head(mi) - ref.mu);
      if (std::max(dl, dm) > 1e-5 * scale) {
        why << "multipliers differ: lambda by " << dl << ", mu by " << dm << " (scale " << scale
            << ")";
      }
    }
    if (!why.str().empty() && ++c.mismatches <= 5) {
      ADD_FAILURE() << "QP " << k << " (n " << n << ", me " << me << ", mi " << mi
                    << "): " << why.str();
    }
  }
  return c;
}

class QpSolverTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Ipopt and MUMPS allocate and free their work space in every iteration; without this glibc
    // hands it back to the kernel each time, which costs the comparisons about a quarter of their
    // time on this kind of VM.
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
    mallopt(M_TOP_PAD, 64 << 20);
    ipopt_ = new testing::IpoptQpSolver;
  }
  static void TearDownTestSuite() {
    delete ipopt_;
    ipopt_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(ipopt_->initialized()); }

  static testing::IpoptQpSolver* ipopt_;
};
testing::IpoptQpSolver* QpSolverTest::ipopt_ = nullptr;

// min 1/2 |x - a|^2 s.t. x0 + x1 + x2 = 1, x >= 0 with a = (1, 0.5, -1): the projection onto the
// simplex, x = (0.75, 0.25, 0); x - a = (-0.25, -0.25, 1) = lambda (1, 1, 1) + mu gives lambda =
// -0.25, mu = (0, 0, 1.25); f = |x|^2 / 2 - a'x = -0.5625.
DenseQp simplex_projection() {
  DenseQp qp;
  qp.H = MatrixXd::Identity(3, 3);
  qp.g.resize(3);
  qp.g << -1.0, -0.5, 1.0;  // -a (a VectorXd filled in place: GCC 12 misreads a Vector3d's copy)
  qp.CE = MatrixXd::Ones(1, 3);
  qp.ce0 = VectorXd::Constant(1, -1.0);
  qp.CI = MatrixXd::Identity(3, 3);
  qp.ci0 = VectorXd::Zero(3);
  return qp;
}

TEST_F(QpSolverTest, IpoptReferenceSolvesAKnownQp) {
  const DenseQp qp = simplex_projection();
  const auto ref = ipopt_->solve(qp.H, qp.g, qp.CE, qp.ce0, qp.CI, qp.ci0);
  ASSERT_EQ(ref.status, Ipopt::Solve_Succeeded);
  EXPECT_NEAR(ref.x[0], 0.75, 1e-8);
  EXPECT_NEAR(ref.x[1], 0.25, 1e-8);
  EXPECT_NEAR(ref.x[2], 0.0, 1e-8);
  EXPECT_NEAR(ref.lambda[0], -0.25, 1e-7);
  EXPECT_NEAR(ref.mu[2], 1.25, 1e-7);
  EXPECT_NEAR(ref.mu[0], 0.0, 1e-7);
}

TEST_F(QpSolverTest, SolvesAKnownQp) {
  const DenseQp qp = simplex_projection();
  QpSolver<3, 1, 3> solver;
  QpProblem<3, 1, 3> problem;
  load(qp, problem);
  const auto& r = solver.solve(problem);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  EXPECT_NEAR(r.x[0], 0.75, 1e-14);
  EXPECT_NEAR(r.x[1], 0.25, 1e-14);
  EXPECT_NEAR(r.x[2], 0.0, 1e-14);
  EXPECT_NEAR(r.equality_multipliers[0], -0.25, 1e-14);
  EXPECT_NEAR(r.inequality_multipliers[0], 0.0, 1e-14);
  EXPECT_NEAR(r.inequality_multipliers[1], 0.0, 1e-14);
  EXPECT_NEAR(r.inequality_multipliers[2], 1.25, 1e-14);
  ASSERT_EQ(r.num_active, 1);
  EXPECT_EQ(r.active_set[0], 2);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_NEAR(r.objective, -0.5625, 1e-14);
  EXPECT_LE(r.max_violation, 1e-15);
}

// Ipopt is the slow half of these comparisons (about 15 ms a solve here, much of it in
// getrusage() for timing statistics that 3.11 cannot switch off), so they are split into tests
// that ctest can run in parallel, and a further few thousand QPs below are checked against the KKT
// conditions alone, which for a convex QP prove optimality.
TEST_F(QpSolverTest, MatchesIpoptOnRandomFullSizeQps) {
  const Comparison c = compare_with_ipopt<kN, kMe, kMi>(400, 1, true, *ipopt_);
  EXPECT_EQ(c.mismatches, 0);
  EXPECT_GT(c.multipliers_compared, 200);
  // Not trivial: many inequalities become active on the way.
  EXPECT_GT(c.iterations, 400 * 4);
}

TEST_F(QpSolverTest, MatchesIpoptOnRandomQps) {
  const Comparison c = compare_with_ipopt<kN, kMe, kMi>(600, 2, false, *ipopt_);
  EXPECT_EQ(c.mismatches, 0);
  EXPECT_GT(c.multipliers_compared, 300);
}

TEST_F(QpSolverTest, OtherSizesMatchIpopt) {
  int mismatches = 0;
  mismatches += compare_with_ipopt<24, 12, 8>(120, 3, false, *ipopt_).mismatches;  // 2 feet
  mismatches += compare_with_ipopt<8, 0, 12>(80, 4, false, *ipopt_).mismatches;    // no equalities
  mismatches += compare_with_ipopt<4, 2, 0>(30, 5, false, *ipopt_).mismatches;  // no inequalities
  mismatches += compare_with_ipopt<1, 1, 3>(30, 6, false, *ipopt_).mismatches;
  EXPECT_EQ(mismatches, 0);
}

// The sizes the whole-body controller instantiates: level 1 (30 variables, 18 equalities, 48
// inequalities) and the null-space levels (12 variables, no equalities, 48 inequalities).
TEST_F(QpSolverTest, MatchesIpoptAtTheWholeBodyControllersSizes) {
  const Comparison level1 = compare_with_ipopt<30, 18, 48>(500, 7, false, *ipopt_);
  const Comparison level23 = compare_with_ipopt<12, 0, 48>(500, 8, false, *ipopt_);
  EXPECT_EQ(level1.mismatches, 0);
  EXPECT_EQ(level23.mismatches, 0);
  EXPECT_GT(level1.iterations + level23.iterations, 1000) << "constraints must become active";
}

TEST_F(QpSolverTest, SatisfiesKktOnThousandsMoreRandomQps) {
  QpGenerator gen(17);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  int failures = 0;
  for (int k = 0; k < 6000; ++k) {
    const bool full = k % 4 == 0;
    const int n = full ? kN : gen.integer(1, kN);
    const int me = full ? kMe : gen.integer(0, std::min(kMe, n));
    const int mi = full ? kMi : gen.integer(0, kMi);
    const DenseQp qp = gen.feasible_qp(n, me, mi);
    load(qp, *problem);
    const auto& r = solver->solve(*problem);
    const auto kkt = satisfies_kkt(qp, r);
    if ((r.status != QpStatus::kOptimal || !kkt) && ++failures <= 5) {
      ADD_FAILURE() << "QP " << k << " (n " << n << ", me " << me << ", mi " << mi << "): status "
                    << to_string(r.status) << ", " << kkt.message();
    }
  }
  EXPECT_EQ(failures, 0);
}

TEST_F(QpSolverTest, IgnoresUnusedStorage) {
  QpGenerator gen(7);
  auto solver = std::make_unique<WbcSolver>();
  auto clean = std::make_unique<WbcSolver::Problem>();
  auto dirty = std::make_unique<WbcSolver::Problem>();
  for (int k = 0; k < 50; ++k) {
    const DenseQp qp =
        gen.feasible_qp(gen.integer(1, kN - 1), gen.integer(0, 8), gen.integer(0, 19));
    load(qp, *clean);
    load(qp, *dirty, std::numeric_limits<double>::quiet_NaN());
    const VectorXd x_clean = solver->solve(*clean).x;
    const auto& r = solver->solve(*dirty);
    ASSERT_EQ(r.status, QpStatus::kOptimal);
    EXPECT_EQ(r.x, x_clean);
  }
}

TEST_F(QpSolverTest, RedundantEqualitiesAreSkipped) {
  QpGenerator gen(8);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  for (int k = 0; k < 60; ++k) {
    const int n = gen.integer(6, kN);
    const int me = gen.integer(1, std::min(8, n - 1));
    const int extra = gen.integer(1, kMe - me);
    const DenseQp reduced = gen.feasible_qp(n, me, gen.integer(0, kMi));
    // Duplicates and combinations of the original rows, consistent with them.
    DenseQp qp = reduced;
    qp.CE.conservativeResize(me + extra, n);
    qp.ce0.conservativeResize(me + extra);
    for (int i = me; i < me + extra; ++i) {
      const VectorXd w = gen.chance(0.5) ? VectorXd(VectorXd::Unit(me, gen.integer(0, me - 1)))
                                         : VectorXd(gen.gaussian(me, 1));
      qp.CE.row(i) = w.transpose() * reduced.CE;
      qp.ce0[i] = w.dot(reduced.ce0);
    }
    load(qp, *problem);
    const auto& r = solver->solve(*problem);
    ASSERT_EQ(r.status, QpStatus::kOptimal) << "QP " << k;
    EXPECT_EQ(r.redundant_equalities, extra);
    EXPECT_TRUE(satisfies_kkt(qp, r)) << "QP " << k;
    const auto ref =
        ipopt_->solve(reduced.H, reduced.g, reduced.CE, reduced.ce0, reduced.CI, reduced.ci0);
    ASSERT_EQ(ref.status, Ipopt::Solve_Succeeded);
    EXPECT_TRUE(same_optimum(qp, r.x.head(n), r.objective, ref.x, ref.objective)) << "QP " << k;
  }
}

TEST_F(QpSolverTest, InconsistentEqualitiesAreInfeasible) {
  QpGenerator gen(9);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  for (int k = 0; k < 100; ++k) {
    const int n = gen.integer(4, kN);
    const int me = gen.integer(1, std::min(10, n - 1));
    DenseQp qp = gen.feasible_qp(n, me + 1, gen.integer(0, kMi));
    const VectorXd w = gen.gaussian(me, 1);
    qp.CE.row(me) = w.transpose() * qp.CE.topRows(me);
    qp.ce0[me] = w.dot(qp.ce0.head(me)) + gen.uniform(1e-3, 1.0) * qp.CE.row(me).norm();
    load(qp, *problem);
    EXPECT_EQ(solver->solve(*problem).status, QpStatus::kInfeasible) << "QP " << k;
  }
}

// Duplicate inequality rows and rows implied by positive combinations of others, often active at
// the optimum together with the rows they come from, so that more rows are active than the working
// set can hold independently: the optimum is that of the problem without them.
TEST_F(QpSolverTest, DependentInequalitiesMatchIpopt) {
  QpGenerator gen(10);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  int mismatches = 0;
  int degenerate = 0;
  for (int k = 0; k < 200; ++k) {
    const int n = gen.integer(2, kN);
    const int me = gen.integer(0, std::min(kMe, n - 1));
    const int mi = gen.integer(2, 14);
    const int extra = gen.integer(1, kMi - mi);
    const DenseQp reduced = gen.feasible_qp(n, me, mi);
    DenseQp qp = reduced;
    qp.CI.conservativeResize(mi + extra, n);
    qp.ci0.conservativeResize(mi + extra);
    for (int i = mi; i < mi + extra; ++i) {
      VectorXd w = VectorXd::Zero(mi);
      if (gen.chance(0.5)) {
        w[gen.integer(0, mi - 1)] = gen.uniform(0.1, 3.0);  // a duplicate, scaled
      } else {
        for (int j = 0; j < 3; ++j) w[gen.integer(0, mi - 1)] += gen.uniform(0.1, 1.0);
      }
      qp.CI.row(i) = w.transpose() * reduced.CI;
      qp.ci0[i] = w.dot(reduced.ci0) + (gen.chance(0.7) ? 0.0 : gen.uniform(0.0, 1.0));
    }
    // Shuffle so that the implied rows are not always the last candidates.
    std::vector<int> order(mi + extra);
    for (int i = 0; i < mi + extra; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(k));
    const MatrixXd ci = qp.CI;
    const VectorXd c0 = qp.ci0;
    for (int i = 0; i < mi + extra; ++i) {
      qp.CI.row(i) = ci.row(order[i]);
      qp.ci0[i] = c0[order[i]];
    }
    load(qp, *problem);
    const auto& r = solver->solve(*problem);
    const auto ref =
        ipopt_->solve(reduced.H, reduced.g, reduced.CE, reduced.ce0, reduced.CI, reduced.ci0);
    ASSERT_EQ(ref.status, Ipopt::Solve_Succeeded);
    const VectorXd s = qp.CI * ref.x + qp.ci0;
    const VectorXd s_scaled = s.cwiseQuotient(qp.CI.rowwise().norm());
    int active = me;
    for (int i = 0; i < s.size(); ++i) active += std::abs(s_scaled[i]) < 1e-7 ? 1 : 0;
    if (active > n) ++degenerate;
    const bool ok = r.status == QpStatus::kOptimal && satisfies_kkt(qp, r) &&
                    same_optimum(qp, r.x.head(n), r.objective, ref.x, ref.objective);
    if (!ok && ++mismatches <= 5) {
      ADD_FAILURE() << "QP " << k << ": status " << to_string(r.status) << ", "
                    << satisfies_kkt(qp, r).message() << ", "
                    << same_optimum(qp, r.x.head(n), r.objective, ref.x, ref.objective).message();
    }
  }
  EXPECT_EQ(mismatches, 0);
  // The set does contain degenerate optima (more active rows than variables).
  EXPECT_GT(degenerate, 0);
}

// x, y >= 1 and x + y >= 2 all active at (1, 1), the minimum of |x|^2: three active rows in 2-D.
TEST_F(QpSolverTest, SolvesADegenerateVertex) {
  QpSolver<2, 0, 3> solver;
  QpProblem<2, 0, 3> p;
  p.set_zero();
  p.H.setIdentity();
  p.CI << 1, 0, 0, 1, 1, 1;
  p.ci0 << -1, -1, -2;
  const auto& r = solver.solve(p);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  EXPECT_NEAR(r.x[0], 1.0, 1e-14);
  EXPECT_NEAR(r.x[1], 1.0, 1e-14);
  // H x + g = CI' mu: mu non-unique, but non-negative and reproducing the gradient (1, 1).
  const Eigen::Vector2d gradient = p.CI.transpose() * r.inequality_multipliers;
  EXPECT_NEAR(gradient[0], 1.0, 1e-14);
  EXPECT_NEAR(gradient[1], 1.0, 1e-14);
  EXPECT_GE(r.inequality_multipliers.minCoeff(), 0.0);
}

TEST_F(QpSolverTest, InfeasibleProblemsAreReported) {
  QpGenerator gen(11);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  for (int k = 0; k < 400; ++k) {
    const bool full = k % 4 == 0;
    const int n = full ? kN : gen.integer(1, kN);
    const int me = full ? kMe : gen.integer(0, std::min(kMe, n - 1));
    const int mi = full ? kMi : gen.integer(2, kMi);
    const DenseQp qp = gen.infeasible_qp(n, me, mi);
    load(qp, *problem);
    const auto& r = solver->solve(*problem);
    EXPECT_EQ(r.status, QpStatus::kInfeasible)
        << "QP " << k << " (n " << n << ", me " << me << ", mi " << mi << ")";
    // The reference does not find a solution either (a handful: Ipopt is slow to give up).
    if (k < 10) {
      const auto ref = ipopt_->solve(qp.H, qp.g, qp.CE, qp.ce0, qp.CI, qp.ci0);
      EXPECT_NE(ref.status, Ipopt::Solve_Succeeded) << "QP " << k;
    }
  }
}

TEST_F(QpSolverTest, ContradictoryBoundsAndParallelRowsAreInfeasible) {
  QpSolver<2, 1, 2> solver;
  QpProblem<2, 1, 2> p;
  p.set_zero();
  p.H.setIdentity();
  // x0 >= 1 and x0 <= 0.
  p.me = 0;
  p.CI << 1, 0, -1, 0;
  p.ci0 << -1, 0;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInfeasible);
  // x0 + x1 = 0 and 2 (x0 + x1) >= 1: parallel to the equality, violated.
  p.me = 1;
  p.mi = 1;
  p.CE << 1, 1;
  p.ce0 << 0;
  p.CI.row(0) << 2, 2;
  p.ci0[0] = -1;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInfeasible);
  // Satisfied instead (2 (x0 + x1) >= -1): the optimum of the equality alone.
  p.ci0[0] = 1;
  p.g << -1, 0;
  const auto& r = solver.solve(p);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  EXPECT_NEAR(r.x[0], 0.5, 1e-14);
  EXPECT_NEAR(r.x[1], -0.5, 1e-14);
}

TEST_F(QpSolverTest, ZeroRowsAreConstants) {
  QpSolver<2, 1, 2> solver;
  QpProblem<2, 1, 2> p;
  p.set_zero();
  p.H.setIdentity();
  p.g << 1, 1;
  p.CI.row(0) << 1, 0;  // x0 >= 0, and a zero row
  p.ci0 << 0, 0.5;
  const auto& r = solver.solve(p);
  ASSERT_EQ(r.status, QpStatus::kOptimal);  // 0 = 0 and 0.5 >= 0 hold whatever x is
  EXPECT_NEAR(r.x[0], 0.0, 1e-15);
  EXPECT_NEAR(r.x[1], -1.0, 1e-15);
  p.ci0[1] = -0.5;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInfeasible);
  p.ci0[1] = 0.5;
  p.ce0[0] = 1.0;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInfeasible);
}

TEST_F(QpSolverTest, SemidefiniteHessianIsReportedUnlessRegularized) {
  QpSolver<3, 1, 1> solver;
  QpProblem<3, 1, 1> p;
  p.set_zero();
  p.H.diagonal() << 1, 1, 0;
  p.g << 0, 0, -1;
  p.CE << 1, 1, 1;
  p.ce0 << -1;
  p.CI.row(0) << 0, 0, -1;  // x2 <= 2
  p.ci0 << 2;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kNotPositiveDefinite);
  p.H(2, 2) = -1.0;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kNotPositiveDefinite);
  p.H(2, 2) = 0.0;
  QpSettings settings;
  settings.regularization = 1e-9;
  solver.set_settings(settings);
  const auto& r = solver.solve(p);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  // x2 = 2 (its bound), x0 = x1 = -1/2 from the equality.
  EXPECT_NEAR(r.x[2], 2.0, 1e-8);
  EXPECT_NEAR(r.x[0], -0.5, 1e-8);
  EXPECT_NEAR(r.x[1], -0.5, 1e-8);
}

TEST_F(QpSolverTest, InvalidProblemsAreReported) {
  QpSolver<3, 1, 1> solver;
  QpProblem<3, 1, 1> p;
  p.set_zero();
  p.H.setIdentity();
  p.n = 4;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInvalidProblem);
  p.n = 0;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInvalidProblem);
  p.n = 3;
  p.mi = 2;
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInvalidProblem);
  p.mi = 1;
  p.g[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solver.solve(p).status, QpStatus::kInvalidProblem);
  p.g[1] = 0.0;
  // Nothing was factored yet.
  EXPECT_EQ(solver.solve(p, {}, QpFactor::kReuse).status, QpStatus::kInvalidProblem);
  EXPECT_EQ(solver.solve(p).status, QpStatus::kOptimal);
}

TEST_F(QpSolverTest, ReusedFactorGivesTheSameSolution) {
  QpGenerator gen(12);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  const DenseQp qp = gen.feasible_qp(kN, 10, kMi);
  load(qp, *problem);
  const VectorXd x = solver->solve(*problem).x;
  // A new gradient on the same H, from the factor of the last solve.
  problem->g.head(kN) += gen.gaussian(kN, 1);
  const VectorXd x_new = solver->solve(*problem).x;
  auto reuse = std::make_unique<WbcSolver>();
  ASSERT_EQ(reuse->factorize(problem->H, kN), QpStatus::kOptimal);
  const auto& r = reuse->solve(*problem, {}, QpFactor::kReuse);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  EXPECT_LE(inf_norm(r.x - x_new), 1e-12);
  // A factor from the caller (Eigen's here).
  auto given = std::make_unique<WbcSolver>();
  WbcSolver::MatrixN l = qp.H.llt().matrixL();
  ASSERT_EQ(given->set_cholesky_factor(l, kN), QpStatus::kOptimal);
  EXPECT_LE(inf_norm(given->solve(*problem, {}, QpFactor::kReuse).x - x_new), 1e-10);
  EXPECT_GT(inf_norm(x - x_new), 1e-3);  // the second problem really was another
  // A factor of another size is refused.
  problem->n = kN - 1;
  EXPECT_EQ(reuse->solve(*problem, {}, QpFactor::kReuse).status, QpStatus::kInvalidProblem);
}

// A 400 Hz controller's sequence: each problem a small drift of the last. Warm-started from the
// last active set, the solver finds the same optimum in fewer working-set changes.
TEST_F(QpSolverTest, WarmStartGivesTheSameOptimumWithFewerIterations) {
  QpGenerator gen(13);
  auto cold = std::make_unique<WbcSolver>();
  auto warm = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  int cold_iterations = 0;
  int warm_iterations = 0;
  int warm_zero = 0;
  int steps = 0;
  for (int sequence = 0; sequence < 20; ++sequence) {
    DenseQp qp = gen.feasible_qp(kN, kMe, kMi);
    const VectorXd dg = gen.gaussian(kN, 1) * 0.02 * inf_norm(qp.g);
    const VectorXd dc = gen.gaussian(kMi, 1) * 0.02;
    std::array<int, kMi> last{};
    int num_last = 0;
    for (int tick = 0; tick < 25; ++tick, ++steps) {
      qp.g += dg;
      qp.ci0 += dc;
      load(qp, *problem);
      const auto& rc = cold->solve(*problem);
      const auto& rw = warm->solve(*problem, std::span<const int>(last.data(), num_last));
      ASSERT_EQ(rc.status, QpStatus::kOptimal);
      ASSERT_EQ(rw.status, QpStatus::kOptimal);
      EXPECT_LE(inf_norm(rw.x - rc.x), 1e-9 * std::max(1.0, inf_norm(rc.x)))
          << "sequence " << sequence << " tick " << tick;
      EXPECT_NEAR(rw.objective, rc.objective, 1e-9 * std::max(1.0, std::abs(rc.objective)));
      cold_iterations += rc.iterations;
      warm_iterations += rw.iterations;
      warm_zero += rw.iterations == 0 ? 1 : 0;
      num_last = rw.num_active;
      std::copy_n(rw.active_set.begin(), num_last, last.begin());
    }
  }
  EXPECT_LT(warm_iterations * 3, cold_iterations)
      << "warm " << warm_iterations << ", cold " << cold_iterations;
  EXPECT_GT(warm_zero, steps / 2);  // mostly the last active set is still the optimal one
  // The very same problem again: its own active set is optimal at once.
  const auto& r = cold->solve(*problem);
  const VectorXd x = r.x;
  std::array<int, kMi> active{};
  std::copy_n(r.active_set.begin(), r.num_active, active.begin());
  const auto& again = warm->solve(*problem, std::span<const int>(active.data(), r.num_active));
  EXPECT_EQ(again.status, QpStatus::kOptimal);
  EXPECT_EQ(again.iterations, 0);
  EXPECT_LE(inf_norm(again.x - x), 1e-12 * std::max(1.0, inf_norm(x)));
}

TEST_F(QpSolverTest, WarmStartSkipsInvalidRows) {
  QpGenerator gen(14);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  DenseQp qp = gen.feasible_qp(6, 3, 12);
  load(qp, *problem);
  const VectorXd x = solver->solve(*problem).x;
  // Out of range, repeated, and more rows than the free dimensions (3) can hold.
  const std::array<int, 10> warm_start{-1, 12, 40, 0, 0, 1, 2, 3, 4, 5};
  const auto& r = solver->solve(*problem, warm_start);
  ASSERT_EQ(r.status, QpStatus::kOptimal);
  EXPECT_EQ(r.warm_start_used, 3);
  EXPECT_LE(inf_norm(r.x - x), 1e-10 * std::max(1.0, inf_norm(x)));
}

TEST_F(QpSolverTest, CapReturnsTheLastIterateWhenNoneWasFeasible) {
  QpGenerator gen(15);
  auto solver = std::make_unique<WbcSolver>();
  auto problem = std::make_unique<WbcSolver::Problem>();
  int tested = 0;
  for (int k = 0; k < 20; ++k) {
    const DenseQp qp = gen.feasible_qp(kN, kMe, kMi);
    load(qp, *problem);
    const auto& full = solver->solve(*problem);
    ASSERT_EQ(full.status, QpStatus::kOptimal);
    const int needed = full.iterations;
    const double optimum = full.objective;
    if (needed < 3) continue;
    ++tested;
    QpSettings settings;
    settings.max_iterations = needed - 1;
    solver->set_settings(settings);
    const auto& r = solver->solve(*problem);
    EXPECT_EQ(r.status, QpStatus::kMaxIterationsInfeasible);
    EXPECT_EQ(r.iterations, needed - 1);
    EXPECT_GT(r.max_violation, settings.feasibility_tolerance);
    EXPECT_FALSE(r.has_solution());
    // The dual method's objective rises towards the optimum from below.
    EXPECT_LE(r.objective, optimum + 1e-9 * std::max(1.0, std::abs(optimum)));
    // The equalities hold all along.
    const VectorXd x = r.x.head(kN);
    EXPECT_LE(inf_norm(qp.CE * x + qp.ce0), 1e-8 * std::max(1.0, inf_norm(x)));
    solver->set_settings({});
  }
  EXPECT_GT(tested, 10);
}

// min 1/2 |x - c|^2 s.t. x >= 0, warm-started with every bound active: x = 0 is feasible but its
// multipliers -c_i are negative where c_i > 0. Each drop frees one such coordinate and stays
// feasible, so the cap returns the best feasible iterate.
TEST_F(QpSolverTest, CapReturnsTheBestFeasibleIterateFromAWarmStart) {
  QpSolver<6, 0, 6> solver;
  QpProblem<6, 0, 6> p;
  p.set_zero();
  p.H.setIdentity();
  Eigen::Matrix<double, 6, 1> c;
  c << 1.0, -2.0, 3.0, 0.5, -1.0, 2.0;
  p.g = -c;
  p.CI.setIdentity();
  const std::array<int, 6> all{0, 1, 2, 3, 4, 5};
  const auto& optimal = solver.solve(p, all);
  ASSERT_EQ(optimal.status, QpStatus::kOptimal);
  EXPECT_EQ(optimal.iterations, 4);  // the four positive c_i
  const double optimum = optimal.objective;
  EXPECT_LE((optimal.x - c.cwiseMax(0.0)).lpNorm<Eigen::Infinity>(), 1e-15);
  QpSettings settings;
  settings.max_iterations = 2;
  solver.set_settings(settings);
  const auto& r = solver.solve(p, all);
  EXPECT_EQ(r.status, QpStatus::kMaxIterationsFeasible);
  EXPECT_TRUE(r.has_solution());
  EXPECT_EQ(r.iterations, 2);
  EXPECT_LE(r.max_violation, 0.0);
  EXPECT_GT(r.objective, optimum + 0.1);
  EXPECT_LT(r.objective, 0.0);  // better than x = 0: the best, not the first, feasible iterate
  EXPECT_EQ(r.num_active, 4);
  // The cap at 0 returns the warm start's own point.
  settings.max_iterations = 0;
  solver.set_settings(settings);
  const auto& first = solver.solve(p, all);
  EXPECT_EQ(first.status, QpStatus::kMaxIterationsFeasible);
  EXPECT_EQ(first.x.norm(), 0.0);
}

TEST_F(QpSolverTest, SolveAllocatesNothing) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  QpGenerator gen(16);
  constexpr int kProblems = 40;
  auto solver = std::make_unique<WbcSolver>();
  std::vector<std::unique_ptr<WbcSolver::Problem>> problems;
  for (int k = 0; k < kProblems; ++k) {
    problems.push_back(std::make_unique<WbcSolver::Problem>());
    const bool infeasible = k % 5 == 4;
    const int n = k % 2 == 0 ? kN : gen.integer(4, kN);
    const int me = std::min(kMe, n - 2);
    load(infeasible ? gen.infeasible_qp(n, me, kMi) : gen.feasible_qp(n, me, kMi), *problems[k]);
  }
  QpSettings capped;
  capped.max_iterations = 3;
  std::array<int, kMi> last{};
  int num_last = 0;
  int optimal = 0;
  int infeasible = 0;
  int max_iterations = 0;
  std::uint64_t allocations = 0;
  std::uint64_t frees = 0;
  {
    core::AllocationScope scope;
    for (int k = 0; k < kProblems; ++k) {
      solver->set_settings(k % 7 == 6 ? capped : QpSettings{});
      const auto& r = solver->solve(*problems[k], std::span<const int>(last.data(), num_last));
      optimal += r.status == QpStatus::kOptimal ? 1 : 0;
      infeasible += r.status == QpStatus::kInfeasible ? 1 : 0;
      max_iterations += r.status == QpStatus::kMaxIterationsInfeasible ||
                                r.status == QpStatus::kMaxIterationsFeasible
                            ? 1
                            : 0;
      num_last = r.num_active;
      std::copy_n(r.active_set.begin(), num_last, last.begin());
      solver->solve(*problems[k], std::span<const int>(last.data(), num_last));
      solver->solve(*problems[k], {}, QpFactor::kReuse);
    }
    allocations = scope.count();
    frees = scope.deallocation_count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(frees, 0u);
  // Every path was taken.
  EXPECT_GT(optimal, 0);
  EXPECT_GT(infeasible, 0);
  EXPECT_GT(max_iterations, 0);
}

}  // namespace
}  // namespace stride::wbc
