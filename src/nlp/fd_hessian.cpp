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
  obj0_.resize(n_);
  obj1_.resize(n_);
  con0_.resize(n_);
  con1_.resize(n_);
  diff_.resize(n_);

  // Pattern: every (i, j) whose gradient entry i moves when x_j does, at a few noisy points with
  // random multipliers, plus the diagonal; symmetric.
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  const Eigen::VectorXd &xl = nlp.x_lower(), &xu = nlp.x_upper();
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<std::set<int>> pattern(n_);
  for (int i = 0; i < n_; ++i) pattern[i].insert(i);
  Eigen::VectorXd x(n_), lambda(m_);
  const Gradient cost_gradient = [this](const double* at, double* g) { nlp_.cost_gradient(at, g); };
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
    gradients(x.data(), lambda.data(), cost_gradient, obj0_.data(), con0_.data());
    for (int j = 0; j < n_; ++j) {
      std::copy_n(x.data(), n_, x_work_.data());
      const double h = step_for(x[j]);
      x_work_[j] += h;
      gradients(x_work_.data(), lambda.data(), cost_gradient, obj1_.data(), con1_.data());
      // The costs' and the constraints' parts apart: the costs' entries (e.g. force with force)
      // are many orders below the multipliers times the constraints' and would drown in them.
      for (int i = 0; i < n_; ++i) {
        const bool cost_moves = std::abs(obj1_[i] - obj0_[i]) / h > 1e-9 * std::abs(obj0_[i]) + 1e-12;
        const bool rows_move = std::abs(con1_[i] - con0_[i]) / h > 1e-6 * (1.0 + std::abs(con0_[i]));
        if (cost_moves || rows_move) {
          pattern[i].insert(j);
          pattern[j].insert(i);
        }
      }
    }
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
  group_entries_.assign(num_groups_, {});
  for (size_t e = 0; e < rows_.size(); ++e) group_entries_[group_[source_col_[e]]].push_back(static_cast<int>(e));
}

void FdHessian::gradients(const double* x, const double* lambda, const Gradient& grad, double* objective,
                          double* rows) {
  grad(x, objective);
  std::fill(rows, rows + n_, 0.0);
  nlp_.jacobian_values(x, jac_values_.data());
  for (size_t k = 0; k < jac_values_.size(); ++k) rows[jac_cols_[k]] += lambda[jac_rows_[k]] * jac_values_[k];
}

void FdHessian::values(const double* x, double obj_factor, const double* lambda, const Gradient& grad,
                       double* values) {
  gradients(x, lambda, grad, obj0_.data(), con0_.data());
  for (int j = 0; j < n_; ++j) step_[j] = step_for(x[j]);
  // One difference per group; each entry reads the group of its source column. The objective's
  // and the constraints' differences are taken apart and then summed, so each is rounded at its
  // own scale.
  for (int c = 0; c < num_groups_; ++c) {
    std::copy_n(x, n_, x_work_.data());
    for (int j : members_[c]) x_work_[j] += step_[j];
    gradients(x_work_.data(), lambda, grad, obj1_.data(), con1_.data());
    for (int i = 0; i < n_; ++i) diff_[i] = obj_factor * (obj1_[i] - obj0_[i]) + (con1_[i] - con0_[i]);
    for (int e : group_entries_[c]) values[e] = diff_[source_row_[e]] / step_[source_col_[e]];
  }
}

}  // namespace stride::nlp
