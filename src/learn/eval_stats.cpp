// Outcome statistics: quantiles that tolerate +inf, the tail threshold, convergence from traces.
#include "stride/learn/eval_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "stride/nlp/solver.hpp"

namespace stride::learn {

bool converged(const Record& r) {
  return r.status == static_cast<int>(nlp::SolveStatus::kConverged) && r.max_violation <= kConvergedViolation;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  if (f == 0.0 || i + 1 >= v.size()) return v[i];
  if (std::isinf(v[i + 1])) return v[i + 1];  // between a value and +inf: not a number to average
  return v[i] * (1 - f) + v[i + 1] * f;
}

double tail_threshold(const std::vector<Record>& records) {
  std::vector<double> costs;
  for (const Record& r : records) {
    if (converged(r)) costs.push_back(r.cost);
  }
  if (costs.size() < 8) {
    throw std::runtime_error("fewer than 8 converged outcomes (" + std::to_string(costs.size()) +
                             "): nothing to fit");
  }
  const double q1 = quantile(costs, 0.25), q3 = quantile(costs, 0.75);
  return q3 + 1.5 * (q3 - q1);
}

double iterations_to_converge(const Record& r, double threshold) {
  const std::size_t n = std::min(r.trace_violation.size(), r.trace_cost.size());
  for (std::size_t k = 0; k < n; ++k) {
    if (std::isnan(r.trace_violation[k])) break;
    if (r.trace_violation[k] <= kConvergedViolation && r.trace_cost[k] <= threshold) {
      return static_cast<double>(k);
    }
  }
  return std::numeric_limits<double>::infinity();
}

InitializerStats initializer_stats(const std::string& name, const std::vector<Record>& records,
                                   double threshold) {
  InitializerStats s;
  s.name = name;
  s.tasks = static_cast<int>(records.size());
  std::vector<double> costs, forces, plan;
  const double limits[4] = {0, 5, 25, 100};
  for (const Record& r : records) {
    const double k = iterations_to_converge(r, threshold);
    s.iterations.push_back(k);
    for (int i = 0; i < 4; ++i) s.converged_within[i] += k <= limits[i] ? 1.0 : 0.0;
    if (converged(r)) {
      costs.push_back(r.cost);
      if (r.cost > threshold) s.outlier_fraction += 1;
    } else {
      s.failed_fraction += 1;
      s.outlier_fraction += 1;
    }
    forces.push_back(r.max_force_n);
    plan.push_back(r.init_ms + r.solve_ms);
    const std::size_t n = std::min(r.trace_violation.size(), static_cast<std::size_t>(r.iterations) + 1);
    for (std::size_t k = 0; k < n; ++k) {
      if (r.trace_violation[k] <= kConvergedViolation) {
        if (static_cast<int>(k) < r.iterations) s.past_feasible_fraction += 1;
        break;
      }
    }
  }
  const double n = std::max(1, s.tasks);
  for (double& w : s.converged_within) w /= n;
  s.outlier_fraction /= n;
  s.past_feasible_fraction /= n;
  s.failed_fraction /= n;
  s.median_iters = quantile(s.iterations, 0.5);
  s.p90_iters = quantile(s.iterations, 0.9);
  const double qs[5] = {0.1, 0.25, 0.5, 0.75, 0.9};
  for (int i = 0; i < 5; ++i) s.cost_quantiles[i] = quantile(costs, qs[i]);
  s.max_force_n = forces.empty() ? 0 : *std::max_element(forces.begin(), forces.end());
  s.max_force_median_n = quantile(forces, 0.5);
  s.plan_ms_median = quantile(plan, 0.5);
  s.plan_ms_p90 = quantile(plan, 0.9);
  s.plan_ms_p99 = quantile(plan, 0.99);
  s.plan_ms_max = plan.empty() ? 0 : *std::max_element(plan.begin(), plan.end());
  return s;
}

}  // namespace stride::learn
