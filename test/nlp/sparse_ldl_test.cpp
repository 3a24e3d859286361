// SparseLdl: solutions, inertia and floored pivots against dense Eigen on random sparse
// symmetric matrices shaped like Ipopt's KKT systems, its input checks, and that factor and
// solve allocate nothing.
#include "stride/nlp/sparse_ldl.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "stride/core/alloc_counter.hpp"

namespace stride::nlp {
namespace {

struct Triplets {
  int n = 0;
  std::vector<int> rows, cols;
  std::vector<double> values;
  void add(int r, int c, double v) {
    rows.push_back(r);
    cols.push_back(c);
    values.push_back(v);
  }
  Eigen::MatrixXd dense() const {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    for (size_t k = 0; k < rows.size(); ++k) {
      a(rows[k], cols[k]) += values[k];
      if (rows[k] != cols[k]) a(cols[k], rows[k]) += values[k];
    }
    return a;
  }
};

// [H + D, J^T; J, -delta I]: nx primal variables with a sparse banded Hessian (convex when
// `convex`, else of either sign), m constraint rows each touching a few variables, and a few dense
// columns (the switch times of the NLP, the low-rank rows of Ipopt's L-BFGS). Both triangles are
// used for the entries, some repeated, as Ipopt's triplets are.
Triplets kkt(int nx, int m, double delta, bool convex, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> pick(0, nx - 1);
  Triplets t;
  t.n = nx + m;
  for (int i = 0; i < nx; ++i) {
    t.add(i, i, convex ? 3.0 + u(rng) : 2.0 * u(rng));
    for (int k = 1; k <= 3 && i + k < nx; ++k) {
      const double v = 0.3 * u(rng);
      if (k == 2) {
        t.add(i, i + k, v);  // upper triangle
      } else {
        t.add(i + k, i, v / 2);  // a repeated entry: the halves add up
        t.add(i + k, i, v / 2);
      }
    }
  }
  for (int dense = 0; dense < 3; ++dense) {
    const int col = pick(rng);
    for (int i = 0; i < nx; i += 2) {
      if (i != col) t.add(std::max(i, col), std::min(i, col), 0.05 * u(rng));
    }
  }
  for (int r = 0; r < m; ++r) {
    const int row = nx + r;
    t.add(row, row, -delta);
    for (int k = 0; k < 4; ++k) t.add(row, pick(rng), u(rng));
    t.add(row, (r * 7) % nx, 1.0 + u(rng) * 0.5);  // every row has a sizeable entry
  }
  return t;
}

int negative_eigenvalues(const Eigen::MatrixXd& a) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(a);
  return static_cast<int>((eig.eigenvalues().array() < 0.0).count());
}

TEST(SparseLdlTest, SolvesQuasiDefiniteSystemsAndCountsTheConstraintsAsNegativePivots) {
  for (auto ordering : {SparseLdl::Ordering::kAmd, SparseLdl::Ordering::kNestedDissection}) {
    for (unsigned seed : {1u, 2u, 3u}) {
      const Triplets t = kkt(120, 50, 1e-6, true, seed);
      SparseLdl ldl(t.n, static_cast<int>(t.rows.size()), t.rows.data(), t.cols.data(), false, ordering);
      ldl.factor(t.values.data(), 1e-14);
      EXPECT_EQ(ldl.floored_pivots(), 0);
      EXPECT_EQ(ldl.negative_pivots(), 50) << "seed " << seed;
      const Eigen::MatrixXd a = t.dense();
      std::mt19937 rng(seed);
      std::normal_distribution<double> g;
      Eigen::VectorXd b(t.n);
      for (int i = 0; i < t.n; ++i) b[i] = g(rng);
      Eigen::VectorXd x = b;
      ldl.solve(x.data());
      const Eigen::VectorXd reference = a.lu().solve(b);
      EXPECT_LT((a * x - b).norm(), 1e-9 * b.norm()) << "seed " << seed;
      EXPECT_LT((x - reference).norm(), 1e-7 * reference.norm()) << "seed " << seed;
    }
  }
}

// A dense indefinite matrix is one supernode wider than the narrow path's 8 columns: the panel
// factorization, the triangular solve and the blocked update; with a sparse part below it, both
// paths feed each other.
TEST(SparseLdlTest, WideSupernodesFactorLikeNarrowOnes) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int dense : {12, 45, 80}) {
    Triplets t = kkt(60, 20, 1e-5, true, 12 + dense);
    const int first = t.n;
    t.n += dense;
    for (int i = 0; i < dense; ++i) {
      t.add(first + i, first + i, (i % 3 == 0 ? -1.0 : 1.0) * (dense + 1.0 + u(rng)));
      for (int j = 0; j < i; ++j) t.add(first + i, first + j, u(rng));
      for (int k = 0; k < 3; ++k) t.add(first + i, (i * 5 + k * 17) % 60, 0.2 * u(rng));
    }
    SparseLdl ldl(t.n, static_cast<int>(t.rows.size()), t.rows.data(), t.cols.data(), false);
    ldl.factor(t.values.data(), 1e-14);
    ASSERT_EQ(ldl.floored_pivots(), 0) << dense;
    const Eigen::MatrixXd a = t.dense();
    EXPECT_EQ(ldl.negative_pivots(), negative_eigenvalues(a)) << dense;
    Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(t.n, 1.0, -3.0);
    Eigen::VectorXd x = b;
    ldl.solve(x.data());
    EXPECT_LT((a * x - b).norm(), 1e-9 * b.norm()) << dense;
  }
}

TEST(SparseLdlTest, GivesTheInertiaOfAnIndefiniteHessianBlock) {
  // A non-convex Hessian block: the pivots' signs are the matrix's inertia (Sylvester), which
  // is what Ipopt checks before it accepts a Newton step.
  for (unsigned seed : {4u, 5u, 6u}) {
    const Triplets t = kkt(90, 30, 1e-4, false, seed);
    SparseLdl ldl(t.n, static_cast<int>(t.rows.size()), t.rows.data(), t.cols.data(), false);
    ldl.factor(t.values.data(), 1e-14);
    ASSERT_EQ(ldl.floored_pivots(), 0) << "seed " << seed;
    const Eigen::MatrixXd a = t.dense();
    EXPECT_EQ(ldl.negative_pivots(), negative_eigenvalues(a)) << "seed " << seed;
    EXPECT_GT(ldl.negative_pivots(), 30);
    Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(t.n, -1.0, 2.0);
    Eigen::VectorXd x = b;
    ldl.solve(x.data());
    EXPECT_LT((a * x - b).norm(), 1e-7 * b.norm()) << "seed " << seed;
  }
}

TEST(SparseLdlTest, FloorsAZeroPivotAndCountsIt) {
  // [[0, 1], [1, 0]]: whichever column comes first, its pivot is zero.
  const int rows[] = {1, 0, 1};
  const int cols[] = {0, 0, 1};
  const double values[] = {1.0, 0.0, 0.0};
  SparseLdl ldl(2, 3, rows, cols, false);
  ldl.factor(values, 1e-10);
  EXPECT_EQ(ldl.floored_pivots(), 1);
  double rhs[] = {1.0, 2.0};
  ldl.solve(rhs);
  EXPECT_TRUE(std::isfinite(rhs[0]) && std::isfinite(rhs[1]));
  // The same pattern with a regularized diagonal needs no floor and solves exactly.
  const double regularized[] = {1.0, 1e-3, -1e-3};
  ldl.factor(regularized, 1e-10);
  EXPECT_EQ(ldl.floored_pivots(), 0);
  EXPECT_EQ(ldl.negative_pivots(), 1);
  double b[] = {1.0, 2.0};
  ldl.solve(b);
  EXPECT_NEAR(1e-3 * b[0] + b[1], 1.0, 1e-12);
  EXPECT_NEAR(b[0] - 1e-3 * b[1], 2.0, 1e-12);
  // A NaN pivot is floored too (the factorization completes; the caller sees the count).
  const double nan_values[] = {1.0, std::nan(""), 1.0};
  ldl.factor(nan_values, 1e-10);
  EXPECT_GE(ldl.floored_pivots(), 1);
}

TEST(SparseLdlTest, TakesIndicesFromOneAndKnowsItsPattern) {
  const Triplets t = kkt(40, 15, 1e-6, true, 7);
  std::vector<int> r1(t.rows), c1(t.cols);
  for (int& v : r1) ++v;
  for (int& v : c1) ++v;
  const int nz = static_cast<int>(t.rows.size());
  SparseLdl zero(t.n, nz, t.rows.data(), t.cols.data(), false);
  SparseLdl one(t.n, nz, r1.data(), c1.data(), true);
  zero.factor(t.values.data(), 1e-14);
  one.factor(t.values.data(), 1e-14);
  std::vector<double> a(t.n, 1.0), b(t.n, 1.0);
  zero.solve(a.data());
  one.solve(b.data());
  for (int i = 0; i < t.n; ++i) EXPECT_DOUBLE_EQ(a[i], b[i]);
  EXPECT_TRUE(one.same_pattern(t.n, nz, r1.data(), c1.data()));
  EXPECT_FALSE(one.same_pattern(t.n, nz, t.rows.data(), t.cols.data()));
  EXPECT_FALSE(one.same_pattern(t.n, nz - 1, r1.data(), c1.data()));
  EXPECT_EQ(one.dimension(), t.n);
  EXPECT_EQ(one.nonzeros(), nz);
  EXPECT_GE(one.factor_nonzeros(), t.n);
  EXPECT_GT(one.flops(), 0.0);
}

TEST(SparseLdlTest, RejectsIndicesOutsideTheMatrixNamingThem) {
  const int rows[] = {0, 3};
  const int cols[] = {0, 1};
  try {
    SparseLdl ldl(3, 2, rows, cols, false);
    FAIL() << "no error for row 3 of a 3 x 3 matrix";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("entry 1 at (3, 1)"), std::string::npos) << what;
    EXPECT_NE(what.find("dimension 3"), std::string::npos) << what;
  }
  const int one_based[] = {0, 1};
  EXPECT_THROW(SparseLdl(3, 2, one_based, one_based, true), std::invalid_argument);
  EXPECT_THROW(SparseLdl(0, 0, rows, cols, false), std::invalid_argument);
  const int r2[] = {0, 1};
  const double v2[] = {1.0, 1.0};
  SparseLdl ldl(2, 2, r2, r2, false);
  EXPECT_THROW(ldl.factor(v2, 0.0), std::invalid_argument);
  EXPECT_THROW(ldl.factor(v2, std::nan("")), std::invalid_argument);
}

TEST(SparseLdlTest, FactorAndSolveAllocateNothing) {
  ASSERT_TRUE(core::allocation_hooks_linked())
      << "the allocation hooks are not linked into this test binary: the count would be 0";
  Triplets t = kkt(400, 160, 1e-6, true, 9);
  // and a dense block of 250 columns: one wide supernode with its products and solves
  const int first = t.n, dense = 250;
  t.n += dense;
  for (int i = 0; i < dense; ++i) {
    t.add(first + i, first + i, dense + 1.0);
    for (int j = 0; j < i; ++j) t.add(first + i, first + j, 0.5 / (1 + i - j));
    t.add(first + i, i % 400, 0.1);
  }
  SparseLdl ldl(t.n, static_cast<int>(t.rows.size()), t.rows.data(), t.cols.data(), false);
  std::vector<double> rhs(t.n, 1.0);
  ldl.factor(t.values.data(), 1e-14);
  const core::AllocationScope scope;
  for (int k = 0; k < 3; ++k) {
    ldl.factor(t.values.data(), 1e-14);
    ldl.solve(rhs.data());
  }
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace stride::nlp
