// Solving a Formulation with Ipopt (Debian's 3.11.9, MUMPS). Ipopt stays behind this header: the
// application and the TNLP adapter are built once per Solver and re-used for every solve (new
// task, new initial guess) without re-allocating this side's buffers; Ipopt allocates inside
// itself on each solve, on the planner thread only.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stride/nlp/formulation.hpp"

namespace stride::nlp {

enum class SolveStatus { kConverged, kMaxIter, kInfeasible, kError };
const char* status_name(SolveStatus status);
// Every Ipopt ApplicationReturnStatus (by its integer value) to one of the four.
SolveStatus map_ipopt_status(int ipopt_status);
// How many getrusage() calls this thread's Solvers' Ipopt runs made that were answered without
// the system call (zeros: Ipopt's step timing, where nothing reads it; rusage_interposer.cpp).
std::uint64_t quiet_getrusage_calls();

// Raised whenever a change of the solver's own Ipopt settings, or of how a cost is counted,
// changes its outcomes; stride train's data hash mixes it, so outcomes made under other settings
// are not resumed into or merged with new ones (docs/nlp.md lists what each value changed).
inline constexpr int kSolverSettingsRevision = 7;

// How Ipopt factorizes its KKT systems: SparseLdl (sparse_ldl.hpp: a supernodal LDL^T without
// pivoting, behind Ipopt's MA27 interface; 2-3 times cheaper factorizations and 5-7 times cheaper
// solves) or Debian's MUMPS 5.5 (sequential). docs/nlp.md, "The KKT solver".
enum class LinearSolver { kSparseLdl, kMumps };
const char* linear_solver_name(LinearSolver solver);  // "ldl", "mumps"

struct SolverOptions {
  int max_iter = 100;
  double constraint_tol = 1e-4;  // max violation accepted as converged
  double tol = 1e-3;             // Ipopt's overall (scaled) optimality tolerance
  // true: Ipopt's Newton steps with the Lagrangian's Hessian, analytic (lagrangian_hessian.hpp,
  // its pattern found when the Solver is built); false: limited-memory BFGS. Which one stride
  // takes where: nlp::costed_solve_uses_exact_hessian (scenario.hpp; docs/nlp.md, "The Hessian").
  bool exact_hessian = false;
  // With costs: a feasibility solve, the costs from its solution, then feasibility again from
  // there (docs/nlp.md, "The solver"), sharing max_iter; the last phase gets polish_iterations of
  // them. With exact_hessian: the feasibility solve by L-BFGS, then the costs with the exact
  // Hessian (false: one costed run with it from the start).
  bool two_phase = true;
  int polish_iterations = 15;
  // Stop at the first iterate feasible to constraint_tol, with the costs off: the projection of a
  // good guess (the learned initializer's) onto the constraints. Overrides two_phase.
  bool project_only = false;
  // With project_only and costs: when the projection ends on a feasible plan that costs more than
  // this, the costed solve continues from that plan with the exact Hessian (the Newton run of
  // exact_hessian's route, monotone mu from 3e-2) for the rest of max_iter, and the cheaper
  // feasible plan of the two is the result. The learned initializer's cost threshold (where the
  // costs of its training data's tail start, LearnedInitializer::cost_threshold) goes here:
  // such a projection landed in a costly basin, which the guess could not tell. Infinite: never.
  double refine_above_cost = std::numeric_limits<double>::infinity();
  // The projection's objective: proximity_weight/2 times the squared distance from the guess in
  // the projection's scaled units (Formulation::scaling, forces in quarter weights, times
  // projection_scale's factors below), so the projection is the nearest
  // feasible point and keeps what the guess got right; 0: no objective (any feasible point).
  double proximity_weight = 10.0;
  // Plus this times the problem's costs: the distance alone lets the projection slide a foothold
  // onto a step edge (where the smoothed terrain meets any height) or roughen the forces; a little
  // of the costs keeps what they were fitted for. stride plan, run and train eval take
  // nlp::projection_cost_weight(env) (scenario.hpp), stride train gen 0.3 for its data
  // (docs/nlp.md, "Projections of a learned guess").
  double projection_cost_weight = 0.1;
  // The projection's variable scaling per category (base linear and base angular: node values
  // and rates; feet: footholds and swing apexes; forces; switch times), factors on
  // Formulation::scaling: Ipopt's scaled units, in which both the
  // proximity's distance and the L-BFGS start (a multiple of the identity) are measured, so a
  // larger factor makes that category dearer to move. Empty: nlp::projection_scale(env)
  // (scenario.hpp). Costed solves keep Formulation::scaling.
  std::optional<std::array<double, kNumCategories>> projection_scale;
  // A projection's barrier parameter (fixed, the monotone rule). Empty: nlp::projection_mu(env)
  // (scenario.hpp).
  std::optional<double> projection_mu;
  // A projection's last steps (feasibility_step.hpp): once Ipopt's iterate violates the
  // constraints by at most projection_correct_below (but more than constraint_tol), Ipopt stops
  // and up to projection_corrections Gauss-Newton steps, each counted as an iteration, take the
  // iterate onto the constraints' linearization (the smallest move in the projection's scaled
  // units). Should they leave it infeasible, Ipopt goes on from the least violated of the points.
  // 0: Ipopt to the end. Near a feasible point each step squares the violation, where Ipopt's own
  // steps also move along the constraints towards the projection's optimum and leave a violation
  // of the same order for 2-3 iterations (docs/nlp.md, "Projections of a learned guess").
  double projection_correct_below = 1e-2;
  int projection_corrections = 2;
  // With project_only: no stop at the first feasible iterate, no Gauss-Newton steps and no
  // refinement; Ipopt minimizes the projection's objective (the distance to the guess plus
  // projection_cost_weight times the costs) under the constraints to its tolerance or max_iter.
  // Training targets, usually cheaper than the guess's projection, that stay near the guess
  // (stride train gen --mode proximal, which takes the exact Hessian for it: weights/README.md).
  bool projection_to_convergence = false;
  // How Ipopt solves the KKT system with the L-BFGS Hessian: true, "extended" (the low-rank
  // factors as extra rows and columns of the one sparse factorization, one back-solve per step);
  // false, Ipopt's default "sherman-morrison" (a factorization of the diagonal part and 2 x
  // history extra back-solves every iteration), 1.5-1.8 times slower per iteration (docs/nlp.md).
  bool low_rank_extended = true;
  LinearSolver linear_solver = LinearSolver::kSparseLdl;
  // An Ipopt options file read after the options above (they can be overridden there, e.g. to
  // try MUMPS settings); empty: none. Ipopt's own default, ./ipopt.opt, is never read, so the
  // directory a planner is started in cannot change how it plans.
  std::string ipopt_options_file;
  int print_level = 0;
  // Time limit of one solve() (wall clock, all phases together), checked after every iteration;
  // reached: status max_iter.
  double time_limit_s = 30.0;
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
  bool refined = false;        // a projection continued with the costs (refine_above_cost)
  int corrections = 0;         // a projection's Gauss-Newton steps (projection_correct_below)
  Eigen::VectorXd x;           // the last iterate (the solution when converged)
  // Per iteration k = 0..iterations (k = 0: the starting point, after Ipopt's bound push): the
  // largest constraint or bound violation of the iterate and its cost (the problem's costs,
  // whatever the phase optimizes). The learned-initializer statistics read convergence from it.
  std::vector<double> trace_violation, trace_cost;
};

class Solver {
 public:
  Solver(Formulation& nlp, const SolverOptions& options = {});
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // Solves from x0 (size nlp.num_variables()) for the formulation's current task.
  const SolveResult& solve(const Eigen::Ref<const Eigen::VectorXd>& x0);
  // Runs one iteration of each kind of Ipopt run solve() makes with these options (the
  // projection's, the L-BFGS one's, and with exact_hessian and costs, or a projection's
  // refine_above_cost, the Newton one's), from x0,
  // so that the KKT matrices' analyses (SparseLdl's, cached per pattern and thread) exist before
  // a solve's first iteration, and Ipopt's algorithm objects for a solve of one kind (a
  // projection, an L-BFGS solve; the exact-Hessian route alternates two kinds, so Ipopt rebuilds
  // its objects in every such solve and only the analyses are saved; with MUMPS, which analyses
  // at every rebuild, nothing is): call it on the thread that will solve. Later solves give the same results as without it. Returns its wall time in ms;
  // result() holds its last run's outcome until the next solve.
  double prepare(const Eigen::Ref<const Eigen::VectorXd>& x0);
  const SolveResult& result() const;
  // The problem's bounds changed in which variables are fixed or which rows are bounded
  // (Formulation::pin_prefix, unpin): Ipopt re-uses its problem's structure between solves of one
  // kind (warm_start_same_structure), so the next solve builds it again.
  void bounds_structure_changed();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stride::nlp
