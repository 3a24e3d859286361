// Finite-difference Hessian of the Lagrangian with a column coloring (fd_hessian.hpp).
#include "stride/nlp/fd_hessian.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

namespace stride::nlp {

namespace {

double step_for(double x) { return 1e-6 * std::max(1.0, std::abs(x)); }

}  // namespace

FdHessian::FdHessian(Formulation& nlp, int sample_points, unsigned seed)
    : nlp_(nlp), n_(nlp.num_variables()), m_(nlp.num_constraints()) {
  const int nnz = nlp.jacobian_nonzeros();
  jac_rows_.resize(nnz);
  jac_cols_.resize(nnz);
  jac_values_.resize(nnz);
  nlp.jacobian_structure(jac_rows_.data(), jac_cols_.data());
  step_.resize(n_);
  x_work_.resize(n_);
  diff_.assign(n_, 0.0);
  jac_step_.resize(nnz);

  // The row units (evaluated together, Formulation::row_units) and their Jacobian entries.
  const std::vector<std::pair<int, int>> units = nlp.row_units();
  std::vector<int> unit_of_row(m_, -1);
  for (size_t u = 0; u < units.size(); ++u) {
    for (int r = units[u].first; r < units[u].first + units[u].second; ++r) unit_of_row[r] = static_cast<int>(u);
  }
  std::vector<std::vector<int>> entries_of_unit(units.size());
  for (int k = 0; k < nnz; ++k) entries_of_unit[unit_of_row[jac_rows_[k]]].push_back(k);
  // Per column: the units that hold it.
  std::vector<std::vector<int>> units_of_col(n_);
  for (int k = 0; k < nnz; ++k) {
    std::vector<int>& list = units_of_col[jac_cols_[k]];
    const int u = unit_of_row[jac_rows_[k]];
    if (std::find(list.begin(), list.end(), u) == list.end()) list.push_back(u);
  }

  // Pattern of the constraints' part: every (i, j) whose entry i of J^T lambda moves when x_j
  // does, at a few noisy points with random multipliers (only the units holding column j are
  // evaluated); plus the costs' closed-form entries and the diagonal; symmetric.
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  const Eigen::VectorXd &xl = nlp.x_lower(), &xu = nlp.x_upper();
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<std::set<int>> pattern(n_);
  for (int i = 0; i < n_; ++i) pattern[i].insert(i);
  Eigen::VectorXd x(n_), lambda(m_);
  std::vector<double> jtl(n_);  // J^T lambda at the sample point
  std::vector<std::uint8_t> mask(m_, 0);
  std::vector<int> touched;
  // Which collocation points a phase covers depends on its switch times, and so do the couplings:
  // the first point has every switch time near its lower bound, the second near its upper bound
  // (each grid time inside a timing window is then seen on both sides), the rest at random.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int p = 0; p < sample_points; ++p) {
    nlp.heuristic(x);
    for (int i = 0; i < n_; ++i) {
      if (category[i] == VariableCategory::kTiming) {
        const double u = p == 0 ? 0.02 : p == 1 ? 0.98 : unit(rng);
        x[i] = xl[i] + u * (xu[i] - xl[i]);
        continue;
      }
      const double scale = category[i] == VariableCategory::kForce ? 30.0 : 0.05;
      x[i] = std::clamp(x[i] + scale * normal(rng), xl[i], xu[i]);
    }
    for (int i = 0; i < m_; ++i) lambda[i] = normal(rng);
    nlp.jacobian_values(x.data(), jac_values_.data());
    std::fill(jtl.begin(), jtl.end(), 0.0);
    for (int k = 0; k < nnz; ++k) jtl[jac_cols_[k]] += lambda[jac_rows_[k]] * jac_values_[k];
    std::copy_n(x.data(), n_, x_work_.data());
    for (int j = 0; j < n_; ++j) {
      const double h = step_for(x[j]);
      x_work_[j] = x[j] + h;
      for (int u : units_of_col[j]) mask[units[u].first] = 1;
      nlp.jacobian_rows(x_work_.data(), jac_step_.data(), mask.data());
      touched.clear();
      for (int u : units_of_col[j]) {
        for (int k : entries_of_unit[u]) {
          diff_[jac_cols_[k]] += lambda[jac_rows_[k]] * (jac_step_[k] - jac_values_[k]);
          touched.push_back(jac_cols_[k]);
        }
        mask[units[u].first] = 0;
      }
      for (int i : touched) {
        if (std::abs(diff_[i]) / h > 1e-6 * (1.0 + std::abs(jtl[i]))) {
          pattern[i].insert(j);
          pattern[j].insert(i);
        }
      }
      for (int i : touched) diff_[i] = 0.0;
      x_work_[j] = x[j];
    }
  }

  // The costs' entries (closed form, Formulation::cost_hessian_*).
  cost_rows_.resize(nlp.cost_hessian_entries());
  cost_cols_.resize(cost_rows_.size());
  cost_values_.resize(cost_rows_.size());
  nlp.cost_hessian_structure(cost_rows_.data(), cost_cols_.data());
  for (size_t k = 0; k < cost_rows_.size(); ++k) {
    pattern[cost_rows_[k]].insert(cost_cols_[k]);
    pattern[cost_cols_[k]].insert(cost_rows_[k]);
  }

  // Groups: a switch time alone (its row is dense); other columns greedily, largest first, no two
  // in a group with an entry in the same row other than a switch time's.
  auto timing = [&](int v) { return category[v] == VariableCategory::kTiming; };
  group_.assign(n_, -1);
  std::vector<int> order;
  for (int v = 0; v < n_; ++v) {
    if (!timing(v)) order.push_back(v);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return pattern[a].size() > pattern[b].size(); });
  std::vector<int> used_by(n_ + 1, -1);
  int plain_groups = 0;
  for (int j : order) {
    for (int i : pattern[j]) {
      if (timing(i)) continue;
      for (int k : pattern[i]) {
        if (!timing(k) && group_[k] >= 0) used_by[group_[k]] = j;
      }
    }
    int c = 0;
    while (used_by[c] == j) ++c;
    group_[j] = c;
    plain_groups = std::max(plain_groups, c + 1);
  }
  num_groups_ = plain_groups;
  for (int v = 0; v < n_; ++v) {
    if (timing(v)) group_[v] = num_groups_++;
  }
  members_.assign(num_groups_, {});
  for (int v = 0; v < n_; ++v) members_[group_[v]].push_back(v);

  // Entries of the lower triangle and where each is read.
  for (int i = 0; i < n_; ++i) {
    for (int j : pattern[i]) {
      if (j > i) continue;
      rows_.push_back(i);
      cols_.push_back(j);
      if (timing(j)) {
        source_col_.push_back(j);
        source_row_.push_back(i);
      } else if (timing(i)) {
        source_col_.push_back(i);
        source_row_.push_back(j);
      } else {
        source_col_.push_back(j);
        source_row_.push_back(i);
      }
    }
  }
  {
    std::vector<std::vector<std::pair<int, int>>> by_row(n_);  // (col, entry)
    for (size_t e = 0; e < rows_.size(); ++e) by_row[rows_[e]].emplace_back(cols_[e], static_cast<int>(e));
    auto entry = [&](int i, int j) {
      const auto& r = by_row[i];
      const auto it = std::lower_bound(r.begin(), r.end(), std::make_pair(j, -1));
      return it->second;  // present: the pattern holds every cost entry and the diagonal
    };
    cost_entry_.resize(cost_rows_.size());
    for (size_t k = 0; k < cost_rows_.size(); ++k) cost_entry_[k] = entry(cost_rows_[k], cost_cols_[k]);
    diag_entry_.resize(n_);
    for (int i = 0; i < n_; ++i) diag_entry_[i] = entry(i, i);
  }
  group_entries_.assign(num_groups_, {});
  for (size_t e = 0; e < rows_.size(); ++e) group_entries_[group_[source_col_[e]]].push_back(static_cast<int>(e));

  // Per group, the row units that hold one of its columns (only those move when the group is
  // stepped) and their Jacobian entries.
  group_rows_.assign(static_cast<size_t>(num_groups_) * m_, 0);
  group_jac_entries_.assign(num_groups_, {});
  for (int v = 0; v < n_; ++v) {
    const int c = group_[v];
    for (int u : units_of_col[v]) {
      std::uint8_t& mark = group_rows_[static_cast<size_t>(c) * m_ + units[u].first];
      if (mark) continue;
      mark = 1;
      group_jac_entries_[c].insert(group_jac_entries_[c].end(), entries_of_unit[u].begin(), entries_of_unit[u].end());
    }
  }
}

void FdHessian::values(const double* x, double obj_factor, const double* lambda, double cost_weight,
                       const double* diagonal, double* values) {
  nlp_.jacobian_values(x, jac_values_.data());
  for (int j = 0; j < n_; ++j) step_[j] = step_for(x[j]);
  std::copy_n(x, n_, x_work_.data());
  // The constraints' part: one difference of J^T lambda per group, each entry read from the group
  // of its source column; only the row units that hold one of the group's columns are evaluated
  // and differenced (the other rows do not move).
  for (int c = 0; c < num_groups_; ++c) {
    for (int j : members_[c]) x_work_[j] = x[j] + step_[j];
    nlp_.jacobian_rows(x_work_.data(), jac_step_.data(), &group_rows_[static_cast<size_t>(c) * m_]);
    for (int k : group_jac_entries_[c]) diff_[jac_cols_[k]] += lambda[jac_rows_[k]] * (jac_step_[k] - jac_values_[k]);
    for (int e : group_entries_[c]) values[e] = diff_[source_row_[e]] / step_[source_col_[e]];
    for (int k : group_jac_entries_[c]) diff_[jac_cols_[k]] = 0.0;
    for (int j : members_[c]) x_work_[j] = x[j];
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
