// The Hessian of the Lagrangian, sigma * (objective) + sum_i lambda_i hess g_i: the objective's
// part in closed form (the costs' Hessian from Formulation::cost_hessian_values, the projection's
// proximity diagonal), the constraints' part by forward differences of the analytic J^T lambda,
// one difference per group of columns that share no row of the Hessian (a greedy coloring of its
// pattern). A group's difference evaluates only the row units (Formulation::row_units) that hold
// one of its columns: about a quarter of the rows for a group of 8 columns.
//
// The pattern is found once, at construction, by differencing every column at sample points (the
// heuristic guess with noise, switch times at the low and the high end of their windows and at
// random, random multipliers), again evaluating only the units that hold the column. The switch
// times' rows are dense (a switch time moves every polynomial of its phase), so each switch time
// is a group of its own and its entries are read from its own column; every other entry from its
// column's group. Measured: flat trot 848 variables, 9378 entries in the lower triangle (J^T J
// would have 71286), 106 groups; single pallet walk 1132 variables, 14441 entries, 118 groups;
// phase durations fixed: 54 and 68 groups.
#pragma once

#include <cstdint>
#include <vector>

#include "stride/nlp/formulation.hpp"

namespace stride::nlp {

class FdHessian {
 public:
  FdHessian(Formulation& nlp, int sample_points = 3, unsigned seed = 1);

  int nonzeros() const { return static_cast<int>(rows_.size()); }  // lower triangle
  int groups() const { return num_groups_; }
  const std::vector<int>& rows() const { return rows_; }
  const std::vector<int>& cols() const { return cols_; }

  // The lower triangle's values, in the order of rows()/cols(), of the Lagrangian
  // obj_factor * (cost_weight * costs + 1/2 sum_i diagonal_i (x_i - c_i)^2) + lambda^T g
  // (diagonal may be null: no such term). One full Jacobian and groups() partial ones.
  void values(const double* x, double obj_factor, const double* lambda, double cost_weight,
              const double* diagonal, double* values);

 private:
  Formulation& nlp_;
  int n_ = 0, m_ = 0;
  std::vector<int> jac_rows_, jac_cols_;
  std::vector<double> jac_values_;
  std::vector<int> rows_, cols_;        // lower-triangle entries (row >= col)
  std::vector<int> source_col_;         // per entry: the column whose difference holds it
  std::vector<int> source_row_;         // per entry: the row read in that difference
  std::vector<int> group_;              // per variable
  std::vector<std::vector<int>> members_;        // per group: its variables
  std::vector<std::vector<int>> group_entries_;  // per group: the entries read from it
  int num_groups_ = 0;
  std::vector<std::uint8_t> group_rows_;              // per group, m marks: its row units' first rows
  std::vector<std::vector<int>> group_jac_entries_;  // per group: the Jacobian entries of those units
  std::vector<double> jac_step_;                      // the Jacobian's values at the stepped point
  std::vector<int> cost_rows_, cost_cols_, cost_entry_;  // the costs' triplets and their entries
  std::vector<double> cost_values_;
  std::vector<int> diag_entry_;                          // per variable: its diagonal entry
  std::vector<double> step_, x_work_, diff_;
};

}  // namespace stride::nlp
