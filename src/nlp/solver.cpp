// The solve's phases (docs/nlp.md, "The solver"): one Ipopt run per phase on the same adapter, the
// iterations counted across them.
//   costed, L-BFGS (two_phase): feasibility, then the costs for a bounded number of iterations
//     (their iterates drift off the constraints), then feasibility again from there; the result
//     is the cheapest feasible point of the three (the costed phase's trial points included).
//   costed, exact Hessian: feasibility by L-BFGS, then the costs by Newton steps from that point.
//   projection (project_only): the distance to the guess (and a share of the costs) until the
//     first feasible iterate, its last steps by Gauss-Newton, and a costly result refined by the
//     Newton phase (refine_above_cost).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "ma27_shim.hpp"
#include "rusage_interposer.hpp"
#include "solver_impl.hpp"
#include "stride/core/clock.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::nlp {

bool refines_projections(const SolverOptions& o, const Formulation& nlp) {
  return o.project_only && !o.projection_to_convergence && std::isfinite(o.refine_above_cost) &&
         nlp.spec().costs.any();
}

Ipopt::ApplicationReturnStatus Solver::Impl::optimize(Ipopt::SmartPtr<Ipopt::TNLP>& tnlp,
                                                      bool projection, bool exact) {
  const std::pair<bool, bool> kind{projection, exact};
  const bool same = built_for == kind;
  Ipopt::OptionsList& o = *app->Options();
  o.SetStringValue("warm_start_same_structure", same ? "yes" : "no");
  // (the constructor made sure no options file holds this option)
  o.SetStringValue("hessian_approximation", exact ? "exact" : "limited-memory");
  built_for = kind;
  set_sparse_ldl_ordering(exact ? SparseLdl::Ordering::kNestedDissection
                                : SparseLdl::Ordering::kAmd);
  const QuietRusage quiet(quiet_timing);
  const int before = adapter->iterations();
  const Ipopt::ApplicationReturnStatus rs =
      same ? app->ReOptimizeTNLP(tnlp) : app->OptimizeTNLP(tnlp);
  // A new build that stopped at its starting point (a projection's start near enough for the
  // Gauss-Newton steps) never factorized: a warm start of the same structure would find no
  // augmented system, so the next run builds again.
  if (!same && adapter->iterations() == before) built_for.reset();
  return rs;
}

// The first run's barrier, bound pushes and multipliers (docs/nlp.md, "The solver"; the Newton
// phase sets its own).
void Solver::Impl::set_run_options(bool project) {
  Ipopt::OptionsList& o = *app->Options();
  // A projection starts next to a solution, often on active inequalities: a small fixed barrier and
  // small variable-bound pushes keep Ipopt from first moving it into the interior; the inequality
  // slacks start 3e-2 (scaled units) inside, so that the first step is not cut short by the
  // fraction-to-boundary rule on the guess's nearly active rows.
  o.SetStringValue("mu_strategy", project ? "monotone" : "adaptive");
  // No MC64 matching in MUMPS's analysis (most of the analysis, which runs at every Ipopt run), and
  // zero constraint multipliers at the start (one factorization less before the first iteration).
  o.SetIntegerValue("mumps_permuting_scaling", 0);
  o.SetNumericValue("mu_init",
                    project ? options.projection_mu.value_or(projection_mu(nlp.spec().env)) : 0.1);
  o.SetNumericValue("constr_mult_init_max", 0.0);
  for (const char* name : {"bound_push", "bound_frac"})
    o.SetNumericValue(name, project ? 1e-6 : 1e-2);
  for (const char* name : {"slack_bound_push", "slack_bound_frac"})
    o.SetNumericValue(name, project ? 3e-2 : 1e-2);
}

// A projection stopped near the constraints (not by the time limit, which stops it the same way):
// Gauss-Newton steps onto them (SolverOptions::projection_correct_below), and Ipopt again, to the
// tolerance, from the least violated point should they not get there. Without the iterations or
// the time for that, the result is the least violated point, and max_iter. Returns the steps made.
int Solver::Impl::correct_projection(Ipopt::SmartPtr<Ipopt::TNLP>& tnlp, bool project,
                                     bool first_exact, Ipopt::ApplicationReturnStatus& rs) {
  IpoptAdapter& a = *adapter;
  if (!(rs == Ipopt::User_Requested_Stop && !a.timed_out() &&
        a.last_violation() > options.constraint_tol &&
        a.last_violation() <= options.projection_correct_below)) {
    return 0;
  }
  int corrections = 0;
  Eigen::VectorXd& x = corrected;
  x = a.x();
  least_violated = x;
  double least = a.last_violation();
  while (corrections < options.projection_corrections && a.iterations() < options.max_iter &&
         a.last_violation() > options.constraint_tol && !a.past_time_limit()) {
    if (correction->step(x) < 0) break;  // no usable step from here (x unchanged)
    a.record_step(x);
    ++corrections;
    if (a.last_violation() < least) {
      least = a.last_violation();
      least_violated = x;
    }
  }
  if (a.last_violation() > options.constraint_tol) {
    if (a.iterations() < options.max_iter && !a.past_time_limit()) {
      a.start() = least_violated;
      a.set_phase(false, true);
      a.set_stop_when_feasible(true, options.constraint_tol);
      app->Options()->SetIntegerValue("max_iter", options.max_iter - a.iterations());
      rs = optimize(tnlp, project, first_exact);
    } else {
      a.set_x(least_violated);
      rs = Ipopt::Maximum_Iterations_Exceeded;
    }
  }
  return corrections;
}

// The Newton phase only from a feasible point with time and iterations left (otherwise the result
// is the previous phase's, and its status says why).
bool Solver::Impl::feasible_with_budget() const {
  const IpoptAdapter& a = *adapter;
  return a.iterations() < options.max_iter && !a.timed_out() &&
         nlp.max_violation(a.x().data()) <= options.constraint_tol;
}

// The costs with the exact Hessian from the current (feasible) point, for the rest of max_iter; the
// cheaper feasible plan of the two is kept. keep_start: the trace keeps that point's entry.
void Solver::Impl::newton_from_here(Ipopt::SmartPtr<Ipopt::TNLP>& tnlp, bool keep_start,
                                    Ipopt::ApplicationReturnStatus& rs) {
  IpoptAdapter& a = *adapter;
  Ipopt::OptionsList& o = *app->Options();
  a.start() = a.x();
  a.set_phase(true, keep_start);
  a.keep_if_best(a.x());
  o.SetIntegerValue("max_iter", options.max_iter - a.iterations());
  // A fixed barrier schedule from mu 3e-2 (docs/nlp.md, "The Hessian").
  o.SetStringValue("mu_strategy", "monotone");
  o.SetNumericValue("mu_init", 3e-2);
  for (const char* name : {"bound_push", "bound_frac", "slack_bound_push", "slack_bound_frac"}) {
    o.SetNumericValue(name, 1e-2);
  }
  rs = optimize(tnlp, false, true);
  a.keep_if_best(a.x());
}

// L-BFGS's costed phase and its feasibility phase after it, the latter with polish_iterations.
void Solver::Impl::polish(Ipopt::SmartPtr<Ipopt::TNLP>& tnlp, bool project,
                          Ipopt::ApplicationReturnStatus& rs) {
  IpoptAdapter& a = *adapter;
  Ipopt::OptionsList& o = *app->Options();
  const int polish = std::min(options.polish_iterations, options.max_iter / 4);
  if (a.iterations() + polish >= options.max_iter) return;
  a.start() = a.x();
  a.set_phase(true);
  a.keep_if_best(a.x());
  o.SetIntegerValue("max_iter", options.max_iter - polish - a.iterations());
  optimize(tnlp, project);
  a.start() = a.x();
  a.set_phase(false);
  o.SetIntegerValue("max_iter", options.max_iter - a.iterations());
  rs = optimize(tnlp, project);
  a.keep_if_best(a.x());
}

// The result: the last iterate or the cheapest feasible point seen, its status by what the caller
// needs (a feasible plan), the timings and the largest force.
void Solver::Impl::finish(Ipopt::ApplicationReturnStatus rs, const Route& route) {
  const IpoptAdapter& a = *adapter;
  const std::int64_t t_end = core::now_ns();
  SolveResult& r = result;
  const double tol = options.constraint_tol;
  r.ipopt_status = static_cast<int>(rs);
  r.status = a.timed_out() ? SolveStatus::kMaxIter : map_ipopt_status(r.ipopt_status);
  r.iterations = a.iterations();
  r.refined = route.project && route.exact_ran;
  r.corrections = route.corrections;
  r.solve_ms = (t_end - a.t_start()) / 1e6;
  r.first_iter_ms = r.iterations > 0 ? (a.t_first() - a.t_start()) / 1e6 : r.solve_ms;
  r.mean_iter_ms = r.iterations > 0 ? r.solve_ms / r.iterations : r.solve_ms;
  r.x = a.x();
  r.trace_violation = a.trace_violation();
  r.trace_cost = a.trace_cost();
  r.cost = nlp.cost(r.x.data());
  r.max_violation = nlp.max_violation(r.x.data());
  // A projection that ends feasible is converged, its refinement's Newton run or a timeout
  // notwithstanding (the plan is the projected one or a cheaper feasible one, below). A projection
  // run to convergence is converged only where Ipopt says so (its result is the objective's
  // optimum, not just a feasible point).
  if (route.stops_when_feasible && r.ipopt_status == Ipopt::User_Requested_Stop &&
      r.max_violation <= tol) {
    r.status = SolveStatus::kConverged;  // stopped at the first feasible iterate, as asked
  }
  if (route.costs && (!route.project || route.exact_ran) && a.has_best() &&
      (r.max_violation > tol || a.best_cost() < r.cost)) {
    r.x = a.best_x();
    r.cost = nlp.cost(r.x.data());
    r.max_violation = nlp.max_violation(r.x.data());
  }
  // Converged means feasible to the tolerance, whatever Ipopt says about optimality.
  if (r.status == SolveStatus::kConverged && r.max_violation > tol)
    r.status = SolveStatus::kInfeasible;
  if (r.status == SolveStatus::kMaxIter && r.max_violation <= tol &&
      ((!route.project && !nlp.spec().costs.any()) || route.stops_when_feasible)) {
    r.status = SolveStatus::kConverged;  // a feasibility problem is solved when it is feasible
  }
  // The Newton phase ended short of Ipopt's optimum (its iteration budget, or an Ipopt failure) on
  // a feasible plan, the cheapest feasible point it saw: converged, as a plan from L-BFGS's phases
  // is (feasible, the costs reduced, not a certified optimum); ipopt_status keeps Ipopt's word. A
  // timeout stays max_iter.
  if (route.exact_ran && !a.timed_out() && r.status != SolveStatus::kConverged &&
      r.max_violation <= tol) {
    r.status = SolveStatus::kConverged;
  }
  double fmax = 0.0;
  const double T = nlp.spec().horizon;
  for (int k = 0; k <= 1000; ++k) {
    const State st = nlp.sample(r.x.data(), T * k / 1000.0);
    for (int f = 0; f < kNumFeet; ++f) fmax = std::max(fmax, st.force[f].norm());
  }
  r.max_force_n = fmax;
}

double Solver::prepare(const Eigen::Ref<const Eigen::VectorXd>& x0) {
  SolverOptions& o = impl_->options;
  const SolverOptions kept = o;
  const std::int64_t t0 = core::now_ns();
  o.max_iter = 1;
  o.projection_correct_below =
      0.0;  // Ipopt's iteration (a start near the constraints would skip it)
  try {
    solve(x0);  // the projection, or the L-BFGS run (the first phase of every costed solve)
    const bool costed_newton =
        kept.exact_hessian && !kept.project_only && impl_->nlp.spec().costs.any();
    if (costed_newton || refines_projections(kept, impl_->nlp)) {
      o.project_only = false;  // the Newton run alone
      o.exact_hessian = true;
      o.two_phase = false;
      solve(x0);
    }
  } catch (...) {
    o = kept;
    throw;
  }
  o = kept;
  return (core::now_ns() - t0) / 1e6;
}

const SolveResult& Solver::solve(const Eigen::Ref<const Eigen::VectorXd>& x0) {
  Impl& s = *impl_;
  if (x0.size() != s.nlp.num_variables()) {
    throw std::invalid_argument("nlp: a start point of " + std::to_string(x0.size()) +
                                " values for a problem of " +
                                std::to_string(s.nlp.num_variables()) + " variables");
  }
  IpoptAdapter& a = *s.adapter;
  const bool costs = s.nlp.spec().costs.any();
  const bool project = s.options.project_only;
  // The phases are for L-BFGS (its iterates drift off the constraints with costs); with the exact
  // Hessian the costed run converges, from the feasible point L-BFGS finds first.
  const bool exact = s.options.exact_hessian;
  const bool two_phase = costs && s.options.two_phase && !project && !exact;
  const bool exact_after_feasible = costs && !project && exact && s.options.two_phase;
  a.x0() = x0;
  a.start() = x0;
  // (projection_to_convergence: neither the stop rule nor the steps; s.correction is null then.)
  const bool stops_when_feasible = project && !s.options.projection_to_convergence;
  const bool correcting = project && s.correction != nullptr &&
                          s.options.projection_correct_below > s.options.constraint_tol;
  a.set_stop_when_feasible(stops_when_feasible, correcting ? s.options.projection_correct_below
                                                           : s.options.constraint_tol);
  s.set_run_options(project);
  a.set_proximity(project ? s.options.proximity_weight : 0.0, s.options.projection_cost_weight);
  a.start_clock();
  Ipopt::SmartPtr<Ipopt::TNLP> tnlp = Ipopt::GetRawPtr(s.adapter);
  // The first phase: feasibility (L-BFGS's and the exact route's), the costs (a costed solve
  // without phases), or the projection.
  s.app->Options()->SetIntegerValue("max_iter", s.options.max_iter);
  a.set_phase(!two_phase && !project && !exact_after_feasible);
  // Started at the heuristic, exact Newton steps are heavily regularized for their first tens of
  // iterations (docs/nlp.md, "The Hessian"): the exact route's feasibility phase is L-BFGS's.
  const bool first_exact = exact && !exact_after_feasible;
  Ipopt::ApplicationReturnStatus rs = s.optimize(tnlp, project, first_exact);
  const int corrections = correcting ? s.correct_projection(tnlp, project, first_exact, rs) : 0;
  bool exact_ran = false;
  if (exact_after_feasible && s.feasible_with_budget()) {
    s.newton_from_here(tnlp, false, rs);
    exact_ran = true;
  }
  // A projection that ended on a costly feasible plan (SolverOptions::refine_above_cost): the
  // costs from there, the projection's objective and stop rule off.
  if (refines_projections(s.options, s.nlp) && s.feasible_with_budget() &&
      s.nlp.cost(a.x().data()) > s.options.refine_above_cost) {
    a.set_stop_when_feasible(false, s.options.constraint_tol);
    a.set_proximity(0.0, 0.0);  // the costs alone, in Formulation::scaling
    s.newton_from_here(tnlp, true, rs);
    exact_ran = true;
  }
  if (two_phase) s.polish(tnlp, project, rs);
  s.finish(rs, {costs, project, stops_when_feasible, exact_ran, corrections});
  return s.result;
}

const SolveResult& Solver::result() const { return impl_->result; }

void Solver::bounds_structure_changed() { impl_->built_for.reset(); }

}  // namespace stride::nlp
