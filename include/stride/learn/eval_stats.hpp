// Statistics of optimization outcomes (stride train fit and eval): the filter threshold and the
// per-initializer comparison of the paper's Fig. 4, from dataset records.
#pragma once

#include <string>
#include <vector>

#include "stride/learn/dataset.hpp"

namespace stride::learn {

inline constexpr double kConvergedViolation = 1e-4;  // the solver's constraint tolerance

// The outcome is a plan: the solver converged and the result is feasible to the tolerance.
bool converged(const Record& r);

// Linear-interpolated quantile q in [0, 1] of v; +inf entries count as the largest values (a
// quantile that falls on one is +inf, never NaN); NaN for an empty v.
double quantile(std::vector<double> v, double q);

// The start of the cost distribution's tail over the converged outcomes: Tukey's upper fence,
// Q3 + 1.5 (Q3 - Q1). Throws std::runtime_error with fewer than 8 converged outcomes.
double tail_threshold(const std::vector<Record>& records);

// The first iteration whose iterate is feasible to the tolerance and costs at most `threshold`
// (from the record's trace); +inf when there is none.
double iterations_to_converge(const Record& r, double threshold);

struct InitializerStats {
  std::string name;
  int tasks = 0;
  double converged_within[4] = {};  // fractions within 0, 5, 25, 100 iterations
  double median_iters = 0, p90_iters = 0;  // +inf when more than half / a tenth never converge
  double cost_quantiles[5] = {};    // p10, p25, p50, p75, p90 of the converged outcomes' costs
  double max_force_n = 0, max_force_median_n = 0;
  // Not a good plan: not converged, or converged with a cost above the threshold.
  double outlier_fraction = 0;
  double failed_fraction = 0;       // the not-converged part of it
  double plan_ms_median = 0, plan_ms_p90 = 0, plan_ms_p99 = 0, plan_ms_max = 0;  // inference + the whole solve
  // Tasks whose run went on past its first iterate feasible to 1e-4: for projections, the ones
  // refined with the costs (SolverOptions::refine_above_cost); a full costed solve nearly always
  // does (it stops at its optimum or its budget, not at the first feasible point).
  double past_feasible_fraction = 0;
  std::vector<double> iterations;   // per task, +inf when never
};

InitializerStats initializer_stats(const std::string& name, const std::vector<Record>& records,
                                   double threshold);

}  // namespace stride::learn
