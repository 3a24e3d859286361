// The Hessian of the Lagrangian, sigma * hess f + sum_i lambda_i hess g_i, by forward differences
// of its analytic gradient sigma * grad f + J^T lambda, one gradient per group of columns that
// share no row of the Hessian (a greedy coloring of its pattern).
//
// The pattern is found once, at construction, by differencing every column at sample points (the
// heuristic guess with noise, switch times at the low and the high end of their windows and at
// random, random multipliers): n gradients per point, 1-2 s in all (busy machine). The costs' part
// and the constraints' part are differenced apart, in the pattern and in the values: the costs'
// entries (force with force, say) are orders of magnitude below the multipliers times the rows'.
// The switch times' rows are dense (a switch time moves every polynomial of its phase), so each
// switch time is a group of its own and its entries are read from its own column; every other
// entry from its column's group. Measured: flat trot 848 variables, 9378 entries in the lower
// triangle (J^T J would have 71286), 106 groups; single pallet walk 1132 variables, 14441
// entries, 118 groups; phase durations fixed: 54 and 68 groups.
#pragma once

#include <functional>
#include <vector>

#include "stride/nlp/formulation.hpp"

namespace stride::nlp {

class FdHessian {
 public:
  // grad(x, g): the objective's gradient at x (the solver's objective, which may differ from the
  // problem's costs); the pattern is found with the problem's costs' gradient and the diagonal.
  using Gradient = std::function<void(const double* x, double* grad)>;

  FdHessian(Formulation& nlp, int sample_points = 3, unsigned seed = 1);

  int nonzeros() const { return static_cast<int>(rows_.size()); }  // lower triangle
  int groups() const { return num_groups_; }
  const std::vector<int>& rows() const { return rows_; }
  const std::vector<int>& cols() const { return cols_; }

  // The lower triangle's values, in the order of rows()/cols(). grad is called groups() + 1 times.
  void values(const double* x, double obj_factor, const double* lambda, const Gradient& grad,
              double* values);

 private:
  // The objective's gradient and J^T lambda at x, apart.
  void gradients(const double* x, const double* lambda, const Gradient& grad, double* objective,
                 double* rows);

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
  std::vector<double> step_, x_work_, obj0_, obj1_, con0_, con1_, diff_;
};

}  // namespace stride::nlp
