// Solving a Formulation with Ipopt (Debian's 3.11.9, MUMPS). Ipopt stays behind this header: the
// application and the TNLP adapter are built once per Solver and re-used for every solve (new
// task, new initial guess) without re-allocating this side's buffers; Ipopt allocates inside
// itself on each solve, on the planner thread only.
#pragma once

#include <Eigen/Core>
#include <memory>

#include "stride/nlp/formulation.hpp"

namespace stride::nlp {

enum class SolveStatus { kConverged, kMaxIter, kInfeasible, kError };
const char* status_name(SolveStatus status);
// Every Ipopt ApplicationReturnStatus (by its integer value) to one of the four.
SolveStatus map_ipopt_status(int ipopt_status);

struct SolverOptions {
  int max_iter = 100;
  double constraint_tol = 1e-4;  // max violation accepted as converged
  double tol = 1e-3;             // Ipopt's overall (scaled) optimality tolerance
  bool exact_hessian = false;    // not implemented: limited-memory (L-BFGS) only
  // With costs: a feasibility solve, the costs from its solution, then feasibility again from
  // there (solver.cpp says why), sharing max_iter; the last phase gets polish_iterations of them.
  bool two_phase = true;
  int polish_iterations = 15;
  int print_level = 0;
  double max_cpu_s = 30.0;
};

struct SolveResult {
  SolveStatus status = SolveStatus::kError;
  int ipopt_status = 0;
  int iterations = 0;
  double solve_ms = 0.0;
  double first_iter_ms = 0.0;  // from the call to the end of iteration 1 (set-up included)
  double mean_iter_ms = 0.0;   // solve time / iterations
  double cost = 0.0;
  double max_violation = 0.0;
  double max_force_n = 0.0;    // largest force node magnitude
  Eigen::VectorXd x;           // the last iterate (the solution when converged)
};

class Solver {
 public:
  Solver(Formulation& nlp, const SolverOptions& options = {});
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // Solves from x0 (size nlp.num_variables()) for the formulation's current task.
  const SolveResult& solve(const Eigen::Ref<const Eigen::VectorXd>& x0);
  const SolveResult& result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stride::nlp
