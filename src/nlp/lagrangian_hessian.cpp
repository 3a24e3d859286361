// The Hessian of the Lagrangian: analytic, the switch times' rows and columns in closed form or by
// differences (lagrangian_hessian.hpp).
#include "stride/nlp/lagrangian_hessian.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace stride::nlp {

namespace {

double step_for(double x) { return 1e-6 * std::max(1.0, std::abs(x)); }

}  // namespace

LagrangianHessian::LagrangianHessian(Formulation& nlp, SwitchTimes switch_times, int sample_points, unsigned seed)
    : nlp_(nlp), n_(nlp.num_variables()), m_(nlp.num_constraints()), switch_times_(switch_times) {
  const int nnz = nlp.jacobian_nonzeros();
  jac_rows_.resize(nnz);
  jac_cols_.resize(nnz);
  jac_values_.resize(nnz);
  nlp.jacobian_structure(jac_rows_.data(), jac_cols_.data());
  x_work_.resize(n_);
  diff_.assign(n_, 0.0);
  jac_step_.resize(nnz);
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  auto timing = [&](int v) { return category[v] == VariableCategory::kTiming; };
  for (int v = 0; v < n_; ++v) {
    if (timing(v)) timing_.push_back(v);
  }

  // The row units (evaluated together, Formulation::row_units), their Jacobian entries, and per
  // column the units that hold it.
  const std::vector<std::pair<int, int>> units = nlp.row_units();
  std::vector<int> unit_of_row(m_, -1);
  for (size_t u = 0; u < units.size(); ++u) {
    for (int r = units[u].first; r < units[u].first + units[u].second; ++r) unit_of_row[r] = static_cast<int>(u);
  }
  std::vector<std::vector<int>> entries_of_unit(units.size());
  for (int k = 0; k < nnz; ++k) entries_of_unit[unit_of_row[jac_rows_[k]]].push_back(k);
  std::vector<std::vector<int>> units_of_col(n_);
  for (int k = 0; k < nnz; ++k) {
    std::vector<int>& list = units_of_col[jac_cols_[k]];
    const int u = unit_of_row[jac_rows_[k]];
    if (std::find(list.begin(), list.end(), u) == list.end()) list.push_back(u);
  }
  // Per switch time, the units that hold it (only those move when it is stepped).
  timing_rows_.assign(timing_.size() * static_cast<size_t>(m_), 0);
  timing_jac_entries_.assign(timing_.size(), {});
  for (size_t t = 0; t < timing_.size(); ++t) {
    for (int u : units_of_col[timing_[t]]) {
      timing_rows_[t * m_ + units[u].first] = 1;
      timing_jac_entries_[t].insert(timing_jac_entries_[t].end(), entries_of_unit[u].begin(), entries_of_unit[u].end());
    }
  }

  // The pattern (pairs i >= j) at a few noisy points with random multipliers. Which collocation
  // points a phase covers depends on its switch times, and so do the couplings: the first point
  // has every switch time near its lower bound, the second near its upper bound (each grid time
  // inside a timing window is then seen on both sides), the rest at random.
  const Eigen::VectorXd &xl = nlp.x_lower(), &xu = nlp.x_upper();
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < n_; ++i) pairs.emplace_back(i, i);
  Eigen::VectorXd x(n_), lambda(m_);
  std::vector<double> jtl(n_);  // J^T lambda at the sample point
  for (int p = 0; p < sample_points; ++p) {
    nlp.heuristic(x);
    for (int i = 0; i < n_; ++i) {
      if (timing(i)) {
        const double u = p == 0 ? 0.02 : p == 1 ? 0.98 : unit(rng);
        x[i] = xl[i] + u * (xu[i] - xl[i]);
        continue;
      }
      const double scale = category[i] == VariableCategory::kForce ? 30.0 : 0.05;
      x[i] = std::clamp(x[i] + scale * normal(rng), xl[i], xu[i]);
    }
    for (int i = 0; i < m_; ++i) lambda[i] = normal(rng);
    nlp.constraint_hessian_pairs(x.data(), lambda.data(), pairs, !timing_.empty());
    if (timing_.empty()) continue;
    // The differences find every entry that moves with a switch time whichever way the values
    // are computed (the closed form's pairs above are the same set; both are kept).
    nlp.jacobian_values(x.data(), jac_values_.data());
    std::fill(jtl.begin(), jtl.end(), 0.0);
    for (int k = 0; k < nnz; ++k) jtl[jac_cols_[k]] += lambda[jac_rows_[k]] * jac_values_[k];
    std::copy_n(x.data(), n_, x_work_.data());
    for (size_t t = 0; t < timing_.size(); ++t) {
      const int j = timing_[t];
      const double h = difference(t, x.data(), lambda.data());
      for (int k : timing_jac_entries_[t]) {
        const int i = jac_cols_[k];
        if (std::abs(diff_[i]) / h > 1e-6 * (1.0 + std::abs(jtl[i]))) pairs.emplace_back(std::max(i, j), std::min(i, j));
      }
      for (int k : timing_jac_entries_[t]) diff_[jac_cols_[k]] = 0.0;
    }
  }
  // The costs' entries (closed form, Formulation::cost_hessian_*).
  cost_rows_.resize(nlp.cost_hessian_entries());
  cost_cols_.resize(cost_rows_.size());
  cost_values_.resize(cost_rows_.size());
  nlp.cost_hessian_structure(cost_rows_.data(), cost_cols_.data());
  for (size_t k = 0; k < cost_rows_.size(); ++k) {
    pairs.emplace_back(std::max(cost_rows_[k], cost_cols_[k]), std::min(cost_rows_[k], cost_cols_[k]));
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());

  // Entries in row order, the map from a pair to its entry, and where each switch time's entries
  // are read: the row of J^T lambda's difference that holds them.
  index_.assign(static_cast<size_t>(n_) * n_, -1);
  timing_entries_.assign(timing_.size(), {});
  std::vector<int> timing_index(n_, -1);
  for (size_t t = 0; t < timing_.size(); ++t) timing_index[timing_[t]] = static_cast<int>(t);
  for (const auto& [i, j] : pairs) {
    const int e = static_cast<int>(rows_.size());
    rows_.push_back(i);
    cols_.push_back(j);
    index_[static_cast<size_t>(i) * n_ + j] = e;
    if (timing(j)) {
      timing_entries_[timing_index[j]].emplace_back(e, i);
    } else if (timing(i)) {
      timing_entries_[timing_index[i]].emplace_back(e, j);
    }
  }
  cost_entry_.resize(cost_rows_.size());
  for (size_t k = 0; k < cost_rows_.size(); ++k) {
    const int i = std::max(cost_rows_[k], cost_cols_[k]), j = std::min(cost_rows_[k], cost_cols_[k]);
    cost_entry_[k] = index_[static_cast<size_t>(i) * n_ + j];
  }
  diag_entry_.resize(n_);
  for (int i = 0; i < n_; ++i) diag_entry_[i] = index_[static_cast<size_t>(i) * n_ + i];
}

double LagrangianHessian::difference(size_t t, const double* x, const double* lambda) {
  const int j = timing_[t];
  const double h = step_for(x[j]);
  x_work_[j] = x[j] + h;
  nlp_.jacobian_rows(x_work_.data(), jac_step_.data(), &timing_rows_[t * m_]);
  for (int k : timing_jac_entries_[t]) diff_[jac_cols_[k]] += lambda[jac_rows_[k]] * (jac_step_[k] - jac_values_[k]);
  x_work_[j] = x[j];
  return h;
}

void LagrangianHessian::values(const double* x, double obj_factor, const double* lambda, double cost_weight,
                               const double* diagonal, double* values) {
  std::fill(values, values + rows_.size(), 0.0);
  // The constraints' part, analytically; the switch times' rows and columns too unless they are
  // differenced below (and without switch times, no second-order pass: nothing in it is timed).
  const bool differenced = switch_times_ == SwitchTimes::kDifferenced && !timing_.empty();
  nlp_.constraint_hessian(x, lambda, index_.data(), values, !timing_.empty() && !differenced);
  // Differenced: the switch times' rows and columns by one difference of J^T lambda per switch
  // time, evaluating and differencing only the row units that hold it (the others do not move).
  if (differenced) {
    nlp_.jacobian_values(x, jac_values_.data());
    std::copy_n(x, n_, x_work_.data());
    for (size_t t = 0; t < timing_.size(); ++t) {
      const double h = difference(t, x, lambda);
      for (const auto& [e, row] : timing_entries_[t]) values[e] = diff_[row] / h;
      for (int k : timing_jac_entries_[t]) diff_[jac_cols_[k]] = 0.0;
    }
  }
  // The objective's part in closed form.
  if (obj_factor != 0.0 && cost_weight != 0.0 && !cost_entry_.empty()) {
    nlp_.cost_hessian_values(x, cost_values_.data());
    const double s = obj_factor * cost_weight;
    for (size_t k = 0; k < cost_entry_.size(); ++k) values[cost_entry_[k]] += s * cost_values_[k];
  }
  if (obj_factor != 0.0 && diagonal != nullptr) {
    for (int i = 0; i < n_; ++i) values[diag_entry_[i]] += obj_factor * diagonal[i];
  }
}

}  // namespace stride::nlp
