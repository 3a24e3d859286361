// The statistics stride train fit and eval report: quantiles with never-converged tasks, the tail
// threshold, convergence read from traces, outliers.
#include "stride/learn/eval_stats.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace stride::learn {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Record outcome(double cost, int status, std::vector<double> violation, std::vector<double> costs) {
  Record r;
  r.cost = cost;
  r.status = status;
  r.max_violation = status == 0 ? 1e-6 : 1.0;
  r.trace_violation = std::move(violation);
  r.trace_cost = std::move(costs);
  r.max_force_n = 100 + cost;
  r.solve_ms = 10 * cost;
  return r;
}

TEST(EvalStatsTest, QuantilesInterpolateAndNeverTurnInfinityIntoNan) {
  EXPECT_DOUBLE_EQ(quantile({1, 2, 3, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile({4, 1, 3, 2}, 0.0), 1);
  EXPECT_DOUBLE_EQ(quantile({4, 1, 3, 2}, 1.0), 4);
  // On an element followed by +inf (odd count median), and between a value and +inf.
  EXPECT_DOUBLE_EQ(quantile({1, 2, kInf}, 0.5), 2);
  EXPECT_EQ(quantile({1, 2, kInf, kInf}, 0.5), kInf);
  EXPECT_EQ(quantile({1, kInf, kInf}, 0.9), kInf);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

TEST(EvalStatsTest, TailThresholdIsTukeysUpperFenceOfTheConvergedCosts) {
  std::vector<Record> recs;
  for (int i = 1; i <= 8; ++i) recs.push_back(outcome(i, 0, {}, {}));
  recs.push_back(outcome(1000, 1, {}, {}));  // max_iter: not part of the distribution
  // Q1 = 2.75, Q3 = 6.25 over 1..8: fence 6.25 + 1.5 * 3.5.
  EXPECT_DOUBLE_EQ(tail_threshold(recs), 6.25 + 1.5 * 3.5);
  recs.resize(7);
  EXPECT_THROW(tail_threshold(recs), std::runtime_error);
}

TEST(EvalStatsTest, ConvergenceIsTheFirstFeasibleIterateUnderTheThreshold) {
  const double nan = std::nan("");
  const Record r = outcome(5, 0, {1.0, 1e-5, 1e-5, 2e-5, nan}, {3, 20, 8, 7, nan});
  EXPECT_EQ(iterations_to_converge(r, 10.0), 2);  // iteration 1 is feasible but costs 20
  EXPECT_EQ(iterations_to_converge(r, 100.0), 1);
  EXPECT_EQ(iterations_to_converge(r, 5.0), kInf);
  EXPECT_EQ(iterations_to_converge(outcome(1, 0, {1e-6}, {0.5}), 1.0), 0);  // the guess itself
}

TEST(EvalStatsTest, StatsCountOutliersAndFailuresAgainstAllTasks) {
  std::vector<Record> recs = {
      outcome(2, 0, {1, 1e-5}, {2, 2}),       // converges at 1
      outcome(3, 0, {1, 1, 1, 1, 1, 1, 1e-5}, {3, 3, 3, 3, 3, 3, 3}),  // at 6
      outcome(50, 0, {1, 1e-5}, {50, 50}),    // feasible but an outlier: never converges
      outcome(4, 3, {1, 1}, {4, 4}),          // error: failed, also an outlier
  };
  const InitializerStats s = initializer_stats("x", recs, 10.0);
  EXPECT_EQ(s.tasks, 4);
  EXPECT_DOUBLE_EQ(s.converged_within[0], 0.0);
  EXPECT_DOUBLE_EQ(s.converged_within[1], 0.25);
  EXPECT_DOUBLE_EQ(s.converged_within[2], 0.5);
  EXPECT_DOUBLE_EQ(s.outlier_fraction, 0.5);
  EXPECT_DOUBLE_EQ(s.failed_fraction, 0.25);
  EXPECT_EQ(s.median_iters, kInf);  // {1, 6, inf, inf}: half never converge
  EXPECT_DOUBLE_EQ(s.cost_quantiles[2], 3);  // converged outcomes 2, 3, 50
  EXPECT_DOUBLE_EQ(s.max_force_n, 150);
  EXPECT_DOUBLE_EQ(s.plan_ms_max, 500);  // solve_ms 10 times the cost
  EXPECT_DOUBLE_EQ(s.plan_ms_median, 35);
}

// A projection stops at its first feasible iterate; one refined with the costs goes on past it.
// Traces are padded with NaN to the iteration limit, as gen stores them.
TEST(EvalStatsTest, CountsTheRunsThatWentOnPastTheFirstFeasibleIterate) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Record> recs = {
      outcome(2, 0, {1, 1e-5, nan, nan, nan}, {2, 2, nan, nan, nan}),  // stopped there
      outcome(12, 0, {1, 1e-5, 1e-6, 1e-6, nan}, {20, 20, 15, 12, nan}),  // went on (3 iterations)
      outcome(4, 3, {1, 1, nan, nan, nan}, {4, 4, nan, nan, nan}),  // never feasible
  };
  recs[0].iterations = 1;
  recs[1].iterations = 3;
  recs[2].iterations = 1;
  const InitializerStats s = initializer_stats("x", recs, 13.0);
  EXPECT_DOUBLE_EQ(s.past_feasible_fraction, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.converged_within[1], 2.0 / 3.0);  // the second at iteration 3, cost 12
  // Plan times 20, 120, 40 ms (solve_ms 10 times the cost): p99 between the two largest.
  EXPECT_DOUBLE_EQ(s.plan_ms_max, 120);
  EXPECT_GT(s.plan_ms_p99, 40);
  EXPECT_LT(s.plan_ms_p99, 120);
}

}  // namespace
}  // namespace stride::learn
