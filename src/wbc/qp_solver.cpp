// Status names of the whole-body controller's QP solver (the solver itself is a template in the
// header, since its sizes are compile-time).
#include "stride/wbc/qp_solver.hpp"

namespace stride::wbc {

std::string_view to_string(QpStatus status) noexcept {
  switch (status) {
    case QpStatus::kOptimal:
      return "optimal";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kMaxIterationsFeasible:
      return "max_iterations_feasible";
    case QpStatus::kMaxIterationsInfeasible:
      return "max_iterations_infeasible";
    case QpStatus::kNotPositiveDefinite:
      return "not_positive_definite";
    case QpStatus::kInvalidProblem:
      return "invalid_problem";
  }
  return "unknown";
}

}  // namespace stride::wbc
