// The Ipopt bridge: a TNLP that forwards to Formulation, per-iteration timing from Ipopt's
// intermediate callback, and the status mapping.
#include "stride/nlp/solver.hpp"

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <vector>

#include "stride/core/clock.hpp"
#include "stride/nlp/feasibility_step.hpp"
#include "stride/nlp/lagrangian_hessian.hpp"
#include "stride/nlp/scenario.hpp"
#include "ma27_shim.hpp"

// Ipopt 3.11 times each step of its algorithm (TimedTask: CpuTime and SysTime at every start and
// end) with getrusage(), and unlike 3.14 (timing_statistics no) it cannot be told not to: 27400
// calls in an 88-iteration pallet solve, 310 an iteration. On this VM a call is a system call of
// 1.3 us. While a Solver runs Ipopt where nothing reads CPU time (Impl::quiet_timing: no output
// at print level 3 or above, which prints the run's CPU totals, no timing statistics, no output
// file that would hold them, and max_cpu_time out of reach; Ipopt's only other use of CpuTime is
// that limit's check, and the time limit is the adapter's wall clock), getrusage(RUSAGE_SELF) on
// that thread answers zeros without the system call, for whoever calls it on that thread inside
// the solve. Every other call (other threads, other times, other `who`) goes to the kernel.
// A getrusage defined in the executable takes precedence over libc's for the shared libraries
// (Ipopt's references resolve to it), as alloc_hooks.cpp's malloc does. The raw system call fills
// glibc's struct rusage only where the two layouts agree (64-bit long and time_t: x86-64).
static_assert(sizeof(long) == 8 && sizeof(time_t) == 8, "getrusage: the kernel's struct rusage is glibc's only on LP64");
namespace stride::nlp {
namespace {
thread_local bool quiet_rusage __attribute__((tls_model("initial-exec"))) = false;
thread_local std::uint64_t quiet_rusage_calls __attribute__((tls_model("initial-exec"))) = 0;

// Sets quiet_rusage for a scope.
class QuietRusage {
 public:
  explicit QuietRusage(bool on) : before_(quiet_rusage) { quiet_rusage = on; }
  ~QuietRusage() { quiet_rusage = before_; }
  QuietRusage(const QuietRusage&) = delete;
  QuietRusage& operator=(const QuietRusage&) = delete;

 private:
  bool before_;
};

// A projection that may go on with the costs (SolverOptions::refine_above_cost): the Lagrangian's
// Hessian is built for it, prepare() runs its Newton iteration, solve() refines costly plans.
bool refines_projections(const SolverOptions& o, const Formulation& nlp) {
  return o.project_only && !o.projection_to_convergence && std::isfinite(o.refine_above_cost) &&
         nlp.spec().costs.any();
}
}  // namespace

std::uint64_t quiet_getrusage_calls() { return quiet_rusage_calls; }
}  // namespace stride::nlp

extern "C" int getrusage(int who, struct rusage* usage) noexcept {
  if (stride::nlp::quiet_rusage && who == RUSAGE_SELF && usage != nullptr) {
    ++stride::nlp::quiet_rusage_calls;
    std::memset(usage, 0, sizeof *usage);
    return 0;
  }
  return static_cast<int>(syscall(SYS_getrusage, who, usage));
}

namespace stride::nlp {

const char* status_name(SolveStatus status) {
  switch (status) {
    case SolveStatus::kConverged:
      return "converged";
    case SolveStatus::kMaxIter:
      return "max_iter";
    case SolveStatus::kInfeasible:
      return "infeasible";
    case SolveStatus::kError:
      return "error";
  }
  return "error";
}

const char* linear_solver_name(LinearSolver solver) {
  return solver == LinearSolver::kSparseLdl ? "ldl" : "mumps";
}

SolveStatus map_ipopt_status(int s) {
  switch (static_cast<Ipopt::ApplicationReturnStatus>(s)) {
    case Ipopt::Solve_Succeeded:
    case Ipopt::Solved_To_Acceptable_Level:
    case Ipopt::Feasible_Point_Found:
      return SolveStatus::kConverged;
    case Ipopt::Maximum_Iterations_Exceeded:
    case Ipopt::Maximum_CpuTime_Exceeded:
      return SolveStatus::kMaxIter;
    // Ipopt gave up on feasibility: locally infeasible, restoration failed, or the iterates ran
    // away (a task the formulation cannot reach).
    case Ipopt::Infeasible_Problem_Detected:
    case Ipopt::Restoration_Failed:
    case Ipopt::Diverging_Iterates:
      return SolveStatus::kInfeasible;
    case Ipopt::Search_Direction_Becomes_Too_Small:
    case Ipopt::User_Requested_Stop:
    case Ipopt::Error_In_Step_Computation:
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
    case Ipopt::Invalid_Problem_Definition:
    case Ipopt::Invalid_Option:
    case Ipopt::Invalid_Number_Detected:
    case Ipopt::Unrecoverable_Exception:
    case Ipopt::NonIpopt_Exception_Thrown:
    case Ipopt::Insufficient_Memory:
    case Ipopt::Internal_Error:
      return SolveStatus::kError;
  }
  return SolveStatus::kError;
}

namespace {

class Adapter : public Ipopt::TNLP {
 public:
  Adapter(Formulation& nlp, double tol, int max_iter)
      : nlp_(nlp), x0_(nlp.num_variables()), start_(nlp.num_variables()), x_(nlp.num_variables()),
        best_x_(nlp.num_variables()), g_(nlp.num_constraints()), tol_(tol) {
    trace_violation_.reserve(max_iter + 2);
    trace_cost_.reserve(max_iter + 2);
  }
  const std::vector<double>& trace_violation() const { return trace_violation_; }
  const std::vector<double>& trace_cost() const { return trace_cost_; }
  // Stop at the first iterate that violates the constraints by at most below (the tolerance, or
  // where a projection's Gauss-Newton steps take over).
  void set_stop_when_feasible(bool stop, double below) {
    stop_when_feasible_ = stop;
    stop_below_ = below;
  }
  void set_time_limit(double seconds) { time_limit_ns_ = static_cast<std::int64_t>(seconds * 1e9); }
  bool timed_out() const { return timed_out_; }
  // Whether the solve's time is up (and then timed_out() from now on).
  bool past_time_limit() {
    if (core::now_ns() - t_start_ > time_limit_ns_) timed_out_ = true;
    return timed_out_;
  }

  Eigen::VectorXd& x0() { return x0_; }        // the projection's anchor (the guess)
  Eigen::VectorXd& start() { return start_; }  // where the next Ipopt run starts
  const Eigen::VectorXd& x() const { return x_; }
  const Eigen::VectorXd& x_scale() const { return x_scale_; }
  double last_violation() const { return last_violation_; }
  // A step made outside Ipopt (a projection's Gauss-Newton step): the current point and one more
  // iteration in the trace.
  void set_x(const Eigen::VectorXd& x) { x_ = x; }  // the result, no trace entry
  void record_step(const Eigen::VectorXd& x) {
    eval_g(x.size(), x.data(), true, static_cast<Ipopt::Index>(g_.size()), g_.data());
    x_ = x;
    const std::int64_t t = core::now_ns();
    if (++iterations_ == 1) t_first_ = t;
    t_last_ = t;
    trace_violation_.push_back(last_violation_);
    trace_cost_.push_back(last_cost_);
  }
  void start_clock() {
    t_start_ = core::now_ns();
    t_first_ = t_last_ = t_start_;
    timed_out_ = false;
    iterations_ = 0;
    iteration_offset_ = 0;
    keep_start_ = false;
    objective_ = 0.0;
    best_cost_ = std::numeric_limits<double>::infinity();
    trace_violation_.clear();
    trace_cost_.clear();
    last_violation_ = last_cost_ = std::numeric_limits<double>::infinity();
  }
  // Phase 1 (feasibility) has no objective; phase 2 counts its iterations after phase 1's.
  // keep_start: the new phase's iteration 0 (its start after Ipopt's bound push) does not replace
  // the trace's entry of the previous phase's last iterate (a refinement: that iterate was a
  // feasible plan, and convergence is read from the trace).
  void set_phase(bool with_cost, bool keep_start = false) {
    with_cost_ = with_cost;
    iteration_offset_ = iterations_;
    keep_start_ = keep_start && iterations_ > 0;
  }
  // The cheapest point within the tolerance that Ipopt evaluated in the costed phase (trial
  // points included: a feasible point is a valid plan whether or not the line search kept it).
  bool has_best() const { return std::isfinite(best_cost_); }
  const Eigen::VectorXd& best_x() const { return best_x_; }
  double best_cost() const { return best_cost_; }
  void keep_if_best(const Eigen::VectorXd& x) {
    const bool saved = with_cost_;
    with_cost_ = true;
    eval_g(x.size(), x.data(), true, static_cast<Ipopt::Index>(g_.size()), g_.data());
    with_cost_ = saved;
  }
  std::int64_t t_start() const { return t_start_; }
  std::int64_t t_first() const { return t_first_; }
  std::int64_t t_last() const { return t_last_; }
  int iterations() const { return iterations_; }
  double objective() const { return objective_; }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac, Ipopt::Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = nlp_.num_variables();
    m = nlp_.num_constraints();
    nnz_jac = nlp_.jacobian_nonzeros();
    nnz_h = hessian_ ? hessian_->nonzeros() : 0;
    style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* xl, Ipopt::Number* xu, Ipopt::Index m,
                       Ipopt::Number* gl, Ipopt::Number* gu) override {
    std::copy_n(nlp_.x_lower().data(), n, xl);
    std::copy_n(nlp_.x_upper().data(), n, xu);
    std::copy_n(nlp_.g_lower().data(), m, gl);
    std::copy_n(nlp_.g_upper().data(), m, gu);
    return true;
  }
  bool get_scaling_parameters(Ipopt::Number& obj_scaling, bool& use_x_scaling, Ipopt::Index n,
                              Ipopt::Number* x_scaling, bool& use_g_scaling, Ipopt::Index m,
                              Ipopt::Number* g_scaling) override {
    obj_scaling = obj_scaling_;
    use_x_scaling = use_g_scaling = true;
    nlp_.scaling(x_scaling, g_scaling);
    // A projection's own variable scaling (SolverOptions::projection_scale): the proximity's.
    if (proximity_weight_ > 0.0) std::copy_n(x_scale_.data(), n, x_scaling);
    return true;
  }
  void set_obj_scaling(double s) { obj_scaling_ = s; }
  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool, Ipopt::Number*,
                          Ipopt::Number*, Ipopt::Index, bool, Ipopt::Number*) override {
    if (init_x) std::copy_n(start_.data(), n, x);
    return true;
  }
  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number& f) override {
    if (proximity_weight_ > 0.0) {
      f = 0.0;
      for (int i = 0; i < n; ++i) {
        const double d = x_scale_[i] * (x[i] - x0_[i]);
        f += 0.5 * proximity_weight_ * d * d;
      }
      if (has_costs_ && proximity_cost_weight_ > 0.0) f += proximity_cost_weight_ * nlp_.cost(x);
    } else {
      f = with_cost_ ? nlp_.cost(x) : 0.0;
    }
    return std::isfinite(f);
  }
  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* g) override {
    if (proximity_weight_ > 0.0) {
      if (has_costs_ && proximity_cost_weight_ > 0.0) {
        nlp_.cost_gradient(x, g);
        for (int i = 0; i < n; ++i) g[i] *= proximity_cost_weight_;
      } else {
        std::fill(g, g + n, 0.0);
      }
      for (int i = 0; i < n; ++i) g[i] += proximity_weight_ * x_scale_[i] * x_scale_[i] * (x[i] - x0_[i]);
    } else if (with_cost_) {
      nlp_.cost_gradient(x, g);
    } else {
      std::fill(g, g + n, 0.0);
    }
    return true;
  }
  // Projection objective: the scaled squared distance from the starting point (0: off) plus
  // cost_weight times the problem's costs.
  void set_proximity(double weight, double cost_weight) {
    proximity_weight_ = weight;
    proximity_cost_weight_ = cost_weight;
  }
  // A projection's variable scaling: Formulation::scaling times the factor of each variable's
  // category (SolverOptions::projection_scale). Set once, when the Solver is built.
  void set_projection_scale(const std::array<double, kNumCategories>& scale) {
    const int n = nlp_.num_variables();
    x_scale_.resize(n);
    std::vector<double> gs(nlp_.num_constraints());
    nlp_.scaling(x_scale_.data(), gs.data());
    const std::vector<VariableCategory>& category = nlp_.variable_categories();
    for (int i = 0; i < n; ++i) x_scale_[i] *= scale[static_cast<int>(category[i])];
  }
  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    nlp_.constraints(x, g);
    // The violation and cost of every evaluated point: the last one before an iteration's
    // callback is the accepted iterate (the trace); feasible ones in the costed phase are plans.
    const Eigen::VectorXd &gl = nlp_.g_lower(), &gu = nlp_.g_upper();
    const Eigen::VectorXd &xl = nlp_.x_lower(), &xu = nlp_.x_upper();
    double v = 0.0;
    for (int i = 0; i < m; ++i) v = std::max({v, gl[i] - g[i], g[i] - gu[i]});
    for (int i = 0; i < n; ++i) v = std::max({v, xl[i] - x[i], x[i] - xu[i]});
    const double c = has_costs_ ? nlp_.cost(x) : 0.0;
    last_violation_ = v;
    last_cost_ = c;
    if (with_cost_ && v <= tol_ && c < best_cost_) {
      best_cost_ = c;
      std::copy_n(x, n, best_x_.data());
    }
    return true;
  }
  bool eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Index,
                  Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      nlp_.jacobian_structure(rows, cols);
    } else {
      nlp_.jacobian_values(x, values);
    }
    return true;
  }
  // SolverOptions::exact_hessian: the Lagrangian's Hessian, analytic (lagrangian_hessian.hpp).
  void set_hessian(LagrangianHessian* h) { hessian_ = h; }
  bool eval_h(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number* lambda, bool, Ipopt::Index, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    if (hessian_ == nullptr) return false;
    if (values == nullptr) {
      std::copy(hessian_->rows().begin(), hessian_->rows().end(), rows);
      std::copy(hessian_->cols().begin(), hessian_->cols().end(), cols);
      return true;
    }
    // The objective of eval_f: the projection's (proximity on the diagonal plus a share of the
    // costs) or the costs or nothing.
    if (proximity_weight_ > 0.0) {
      if (diagonal_.size() != static_cast<size_t>(n)) diagonal_.resize(n);
      for (int i = 0; i < n; ++i) diagonal_[i] = proximity_weight_ * x_scale_[i] * x_scale_[i];
      const double cw = has_costs_ && proximity_cost_weight_ > 0.0 ? proximity_cost_weight_ : 0.0;
      hessian_->values(x, obj_factor, lambda, cw, diagonal_.data(), values);
    } else {
      hessian_->values(x, obj_factor, lambda, with_cost_ ? 1.0 : 0.0, nullptr, values);
    }
    return true;
  }
  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index iter, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    const std::int64_t t = core::now_ns();
    if (iteration_offset_ + iter == 1) t_first_ = t;
    t_last_ = t;
    iterations_ = iteration_offset_ + iter;
    // Iteration 0 of a later phase is the previous phase's last iterate: overwrite it (unless
    // set_phase said keep_start).
    if (!(keep_start_ && iter == 0)) {
      trace_violation_.resize(iterations_ + 1, last_violation_);
      trace_cost_.resize(iterations_ + 1, last_cost_);
      trace_violation_[iterations_] = last_violation_;
      trace_cost_[iterations_] = last_cost_;
    }
    if (past_time_limit()) return false;
    return !(stop_when_feasible_ && last_violation_ <= stop_below_);
  }
  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number obj,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    std::copy_n(x, n, x_.data());
    objective_ = obj;
  }

 private:
  Formulation& nlp_;
  Eigen::VectorXd x0_, start_, x_;
  std::int64_t t_start_ = 0, t_first_ = 0, t_last_ = 0;
  std::int64_t time_limit_ns_ = std::numeric_limits<std::int64_t>::max();
  bool timed_out_ = false;
  int iterations_ = 0, iteration_offset_ = 0;
  double objective_ = 0.0;
  double obj_scaling_ = 1.0;
  bool with_cost_ = true;
  bool keep_start_ = false;
  Eigen::VectorXd best_x_;
  std::vector<double> g_;
  double best_cost_ = 0.0, tol_ = 1e-4, stop_below_ = 1e-4;
  bool has_costs_ = nlp_.spec().costs.any();
  bool stop_when_feasible_ = false;
  LagrangianHessian* hessian_ = nullptr;
  std::vector<double> diagonal_;  // the projection's proximity Hessian
  double proximity_weight_ = 0.0, proximity_cost_weight_ = 0.0;
  Eigen::VectorXd x_scale_;
  double last_violation_ = 0.0, last_cost_ = 0.0;
  std::vector<double> trace_violation_, trace_cost_;
};

}  // namespace

struct Solver::Impl {
  Formulation& nlp;
  SolverOptions options;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<Adapter> adapter;
  SolveResult result;
  std::unique_ptr<LagrangianHessian> hessian;  // exact_hessian only
  std::unique_ptr<FeasibilityStep> correction;  // a projection's Gauss-Newton steps
  Eigen::VectorXd corrected, least_violated;     // their points
  // Ipopt builds its algorithm objects (the mu strategy among them) on OptimizeTNLP;
  // ReOptimizeTNLP with warm_start_same_structure keeps them for a re-solve of the same problem
  // (the pattern never changes); a change of solve kind (projection: monotone mu; otherwise
  // adaptive) needs the rebuild. MUMPS's symbolic analysis is redone on every Ipopt run all the
  // same (Ipopt 3.11 resets its linear solver's structure flag on every initialization: print
  // level 7 shows MUMPS-1 at the start of each run).
  // The same for a change of Hessian (exact_hessian: L-BFGS for feasibility, then exact). The
  // key leaves out the mu strategy: for a given Solver (fixed options) each key has one.
  std::optional<std::pair<bool, bool>> built_for;  // (projection, exact Hessian); empty: nothing built
  bool quiet_timing = false;  // nothing reads Ipopt's CPU times (the getrusage above); set after Initialize
  Ipopt::ApplicationReturnStatus optimize(Ipopt::SmartPtr<Ipopt::TNLP>& tnlp, bool projection,
                                          bool exact = false) {
    const std::pair<bool, bool> kind{projection, exact};
    const bool same = built_for == kind;
    Ipopt::OptionsList& o = *app->Options();
    o.SetStringValue("warm_start_same_structure", same ? "yes" : "no");
    // (the constructor made sure no options file holds this option)
    o.SetStringValue("hessian_approximation", exact ? "exact" : "limited-memory");
    built_for = kind;
    set_sparse_ldl_ordering(exact ? SparseLdl::Ordering::kNestedDissection : SparseLdl::Ordering::kAmd);
    const QuietRusage quiet(quiet_timing);
    const int before = adapter->iterations();
    const Ipopt::ApplicationReturnStatus rs = same ? app->ReOptimizeTNLP(tnlp) : app->OptimizeTNLP(tnlp);
    // A new build that stopped at its starting point (a projection's start near enough for the
    // Gauss-Newton steps) never factorized: a warm start of the same structure would find no
    // augmented system, so the next run builds again.
    if (!same && adapter->iterations() == before) built_for.reset();
    return rs;
  }
  Impl(Formulation& f, const SolverOptions& o) : nlp(f), options(o) {}
};

Solver::Solver(Formulation& nlp, const SolverOptions& options)
    : impl_(std::make_unique<Impl>(nlp, options)) {
  Impl& s = *impl_;
  s.app = IpoptApplicationFactory();
  Ipopt::OptionsList& o = *s.app->Options();
  o.SetIntegerValue("print_level", options.print_level);
  o.SetStringValue("sb", "yes");  // no banner
  if (options.print_level >= 5) o.SetStringValue("print_timing_statistics", "yes");
  o.SetIntegerValue("max_iter", options.max_iter);
  o.SetNumericValue("tol", options.tol);
  o.SetNumericValue("constr_viol_tol", options.constraint_tol);
  o.SetNumericValue("acceptable_constr_viol_tol", options.constraint_tol);
  o.SetNumericValue("dual_inf_tol", 1e2);
  o.SetNumericValue("compl_inf_tol", 1e-2);
  // The time limit is the adapter's (wall clock from the call to solve(), all phases): Ipopt 3.11's
  // max_cpu_time counts from the first OptimizeTNLP, so a re-used Solver (ReOptimizeTNLP) hit it
  // after 30 s in total and every later solve stopped at once.
  o.SetNumericValue("max_cpu_time", 1e9);
  o.SetStringValue("jacobian_approximation", "exact");
  o.SetStringValue("hessian_approximation", options.exact_hessian ? "exact" : "limited-memory");
  if (options.linear_solver == LinearSolver::kSparseLdl) {
    // SparseLdl (sparse_ldl.hpp) through Ipopt's MA27 interface (ma27_shim.cpp). Its pivots are
    // not scaled or exchanged, so the constraints' block is always regularized (delta_c > 0,
    // Ipopt's smallest: 1e-8 mu^0.25), which keeps the KKT matrix quasi-definite where the
    // Hessian block is convex; without it the zero pivots of equality rows made Ipopt
    // refactorize with a perturbation in about one factorization in ten, and two of 8 flat
    // tasks took 52-54 iterations instead of 32-43 (README, "The KKT solver").
    register_sparse_ldl();
    o.SetStringValue("linear_solver", "ma27");
    o.SetStringValue("linear_system_scaling", "none");
    o.SetStringValue("perturb_always_cd", "yes");
    o.SetNumericValue("ma27_pivtolmax", 1e-8);  // = ma27_pivtol: no pivot threshold to raise (ma27_shim.cpp)
  } else {
    o.SetStringValue("linear_solver", "mumps");
  }
  o.SetStringValue("nlp_scaling_method", "user-scaling");
  // The search direction from one back-solve, without Ipopt's residual check and iterative
  // refinement (at least one extra back-solve and two KKT matrix-vector products through its
  // compound matrices per direction). The adaptive barrier's probing solves skip them already.
  // Measured with SparseLdl, interleaved runs (the costed solve from the heuristic, sampled tasks
  // of seed 77): single pallet 20 tasks 685-713 -> 573-617 ms, the same iterations (88.5 /
  // 88.4); 40 tasks each, median / mean cost / over 50: single pallet 6.72 / 7.72 / 0 -> 6.54 /
  // 7.47 / 0, double 9.72 / 28.3 / 4 -> 10.17 / 24.2 / 3 (an L-BFGS costed solve ends on its
  // budget, so single plans move either way), 674 -> 562 ms; flat ground (exact route) 30 tasks
  // 30.6 -> 30.2 iterations, 142-174 -> 115-141 ms, every plan's cost the same to 1e-3. The
  // refinements' Newton runs on the pallets (refine_above_cost; the 35 + 21 outlier projections of
  // seed 3003's 1000 tasks each): 25 and 20 plans under the threshold with it, 25 and 19 without.
  o.SetStringValue("fast_step_computation", "yes");
  o.SetStringValue("mu_strategy", "adaptive");
  o.SetStringValue("limited_memory_aug_solver", options.low_rank_extended ? "extended" : "sherman-morrison");
  const std::array<double, kNumCategories> scale =
      options.projection_scale.value_or(projection_scale(nlp.spec().env));
  for (int c = 0; c < kNumCategories; ++c) {
    if (!std::isfinite(scale[c]) || scale[c] <= 0.0) {
      char what[160];
      std::snprintf(what, sizeof what,
                    "nlp: projection_scale for %s is %g; allowed: a finite number > 0",
                    category_name(static_cast<VariableCategory>(c)), scale[c]);
      throw std::invalid_argument(what);
    }
  }
  if (!(std::isfinite(options.projection_correct_below) && options.projection_correct_below >= 0.0)) {
    throw std::invalid_argument("nlp: projection_correct_below is " + std::to_string(options.projection_correct_below) +
                                "; allowed: a finite number >= 0 (0: no Gauss-Newton steps)");
  }
  if (options.projection_corrections < 1) {
    throw std::invalid_argument("nlp: projection_corrections is " + std::to_string(options.projection_corrections) +
                                "; allowed: 1 or more (projection_correct_below 0 turns the steps off)");
  }
  if (options.projection_mu && !(std::isfinite(*options.projection_mu) && *options.projection_mu > 0.0)) {
    throw std::invalid_argument("nlp: projection_mu is " + std::to_string(*options.projection_mu) +
                                "; allowed: a finite number > 0");
  }
  if (!options.ipopt_options_file.empty()) {
    std::ifstream probe(options.ipopt_options_file);
    if (!probe) {
      throw std::invalid_argument("nlp: cannot read the Ipopt options file " + options.ipopt_options_file);
    }
  }
  // Initialize("") reads no file (Initialize() would read ./ipopt.opt). What a file sets cannot be
  // overwritten later (Ipopt reads it without clobbering), so it also overrides the settings
  // solve() makes per kind of solve (test OptionsFileOverridesThePerSolveSettings).
  if (s.app->Initialize(options.ipopt_options_file) != Ipopt::Solve_Succeeded) {
    throw std::runtime_error("nlp: Ipopt failed to initialize" +
                             (options.ipopt_options_file.empty()
                                  ? std::string()
                                  : " (check the options file " + options.ipopt_options_file + ")"));
  }
  // Whether anything reads Ipopt's CPU times, from the settings in force (an options file may have
  // changed them): the console from print level 3 (J_SUMMARY: the run's CPU totals), the timing
  // statistics, an output file at file level 3 or above, or a reachable max_cpu_time.
  {
    Ipopt::Index level = 0, file_level = 0;
    std::string statistics, file;
    Ipopt::Number cpu_limit = 0.0;
    o.GetIntegerValue("print_level", level, "");
    o.GetStringValue("print_timing_statistics", statistics, "");
    o.GetStringValue("output_file", file, "");
    o.GetIntegerValue("file_print_level", file_level, "");
    o.GetNumericValue("max_cpu_time", cpu_limit, "");
    s.quiet_timing = level < 3 && statistics == "no" && (file.empty() || file_level < 3) && cpu_limit >= 999999.0;
  }
  // The Hessian is stride's to choose per Ipopt run (exact_hessian: L-BFGS for the feasibility
  // phase, then the exact one; the Lagrangian's Hessian is only built for it), so an options
  // file must not set hessian_approximation: a setting it made cannot be overwritten.
  // (SetStringValue reports success either way; a setting that did not take shows on reading it
  // back, so both values are tried.)
  for (const char* value : {"limited-memory", "exact", options.exact_hessian ? "exact" : "limited-memory"}) {
    o.SetStringValue("hessian_approximation", value);
    std::string now;
    o.GetStringValue("hessian_approximation", now, "");
    if (now != value) {
      throw std::invalid_argument("nlp: the Ipopt options file " + options.ipopt_options_file +
                                  " sets hessian_approximation; choose the Hessian with --hessian"
                                  " (limited-memory or exact) instead");
    }
  }
  s.adapter = new Adapter(nlp, options.constraint_tol, options.max_iter);
  s.adapter->set_time_limit(options.time_limit_s);
  s.adapter->set_projection_scale(scale);
  if (options.projection_to_convergence && !options.project_only) {
    throw std::invalid_argument("nlp: projection_to_convergence is set without project_only;"
                                " allowed: with project_only (a projection run to convergence)");
  }
  if (options.project_only && !options.projection_to_convergence &&
      options.projection_correct_below > options.constraint_tol) {
    s.correction = std::make_unique<FeasibilityStep>(nlp, s.adapter->x_scale());
    s.corrected.resize(nlp.num_variables());
    s.least_violated.resize(nlp.num_variables());
  }
  if (options.exact_hessian || refines_projections(options, nlp)) {
    s.hessian = std::make_unique<LagrangianHessian>(nlp);
    s.adapter->set_hessian(s.hessian.get());
  }
  s.result.x = Eigen::VectorXd::Zero(nlp.num_variables());
}

Solver::~Solver() = default;

double Solver::prepare(const Eigen::Ref<const Eigen::VectorXd>& x0) {
  SolverOptions& o = impl_->options;
  const SolverOptions kept = o;
  const std::int64_t t0 = core::now_ns();
  o.max_iter = 1;
  o.projection_correct_below = 0.0;  // Ipopt's iteration (a start near the constraints would skip it)
  try {
    solve(x0);  // the projection, or the L-BFGS run (the first phase of every costed solve)
    const bool costed_newton = kept.exact_hessian && !kept.project_only && impl_->nlp.spec().costs.any();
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
  Adapter& a = *s.adapter;
  Ipopt::OptionsList& o = *s.app->Options();
  const bool costs = s.nlp.spec().costs.any();
  const bool project = s.options.project_only;
  // The phases are for L-BFGS (its iterates drift off the constraints with costs); with the exact
  // Hessian the costed run converges, from the feasible point L-BFGS finds first (README).
  const bool exact = s.options.exact_hessian;
  const bool two_phase = costs && s.options.two_phase && !project && !exact;
  const bool exact_after_feasible = costs && !project && exact && s.options.two_phase;
  a.x0() = x0;
  a.start() = x0;
  // (projection_to_convergence: neither the stop rule nor the steps; s.correction is null then.)
  const bool stops_when_feasible = project && !s.options.projection_to_convergence;
  const bool correcting = project && s.correction != nullptr &&
                          s.options.projection_correct_below > s.options.constraint_tol;
  a.set_stop_when_feasible(stops_when_feasible,
                           correcting ? s.options.projection_correct_below : s.options.constraint_tol);
  // A projection starts next to a solution, often on active inequalities: a small fixed barrier and
  // small variable-bound pushes keep Ipopt from first moving it into the interior (measured on four
  // single-pallet tasks from learned guesses: 8-13 iterations instead of 12-14; adaptive mu with
  // small pushes, or a smaller mu_init, took more). The inequality slacks start 3e-2 (scaled
  // units) inside instead: with 1e-6 the first steps were cut to a fraction by the
  // fraction-to-boundary rule (alpha_pr 0.1..0.5), because the guess's nearly active rows (swing
  // clearance 0.4 mm off its bound, the kinematic box) had their slacks on the bound and the
  // first step, repairing the dynamics, moves those rows towards it. Measured on 200 held-out tasks each (shipped nets, seed 1001), converged
  // within 5 iterations: single pallet 19.5 -> 40.5 %, double 5.5 -> 13 %, flat 40 -> 49 %, the
  // same outliers; 1e-2 and 5e-2 gave less (31 %, 31 % single), 1e-1 none, and pushing the
  // variable bounds as well changed nothing.
  o.SetStringValue("mu_strategy", project ? "monotone" : "adaptive");
  // No MC64 permutation in MUMPS's analysis (Ipopt's default 7 lets MUMPS choose; it chose 5, a
  // weighted matching), and zero constraint multipliers at the start instead of Ipopt's
  // least-squares estimate (one factorization less before the first iteration). The analysis
  // runs at the start of every Ipopt run (see Impl::optimize) and the matching was most of it:
  // CPU time 25-30 -> 6-7 ms on the single pallet. Projections (5-10 iterations, where this was a
  // fifth of a learned plan): the same iteration counts on 200 held-out tasks each, median plan
  // 80 -> 70 ms single, 89 -> 79 double, 54 -> 47 flat. Costed solves (bench nlp): first
  // iteration / mean 1.6x flat and 1.6x on the pallets instead of 3.2x and 3.4x; flat ground's
  // exact route 30 -> 22 iterations (0.61 -> 0.45 s); 200 held-out double-pallet tasks from the
  // heuristic: converged 81 -> 80.5 %, outliers 19 -> 19.5 %, median cost 9.15 -> 9.53 (an
  // L-BFGS costed solve ends on its iteration budget, so single plans move either way). Before
  // flat ground's costed solve took the exact Hessian, its L-BFGS plan for -1.5,0,0 moved from
  // cost 11.8 to 15.4 with these settings and its walk tripped a knee's velocity limit; the exact
  // route's plan, where Ipopt converges, is a local optimum (11.63 -> 11.68: another one, or its
  // tolerance), which the tracking test walks.
  o.SetIntegerValue("mumps_permuting_scaling", 0);
  o.SetNumericValue("mu_init", project ? s.options.projection_mu.value_or(projection_mu(s.nlp.spec().env)) : 0.1);
  o.SetNumericValue("constr_mult_init_max", 0.0);
  for (const char* name : {"bound_push", "bound_frac"}) o.SetNumericValue(name, project ? 1e-6 : 1e-2);
  for (const char* name : {"slack_bound_push", "slack_bound_frac"}) o.SetNumericValue(name, project ? 3e-2 : 1e-2);
  a.set_proximity(project ? s.options.proximity_weight : 0.0, s.options.projection_cost_weight);
  a.start_clock();
  Ipopt::SmartPtr<Ipopt::TNLP> tnlp = Ipopt::GetRawPtr(s.adapter);
  // Phase 1: feasibility only (no objective), which the limited-memory method solves in a few
  // iterations from the heuristic. Phase 2: the costs from that feasible point for a bounded number
  // of iterations; with costs the quasi-Newton Lagrangian converges slowly and its iterates drift
  // off the constraints (violations 1e-3..1e-1 after 100 iterations from the heuristic). Phase 3:
  // feasibility again from where phase 2 ended, a few iterations, which keeps most of the cost
  // reduction. The result is the cheapest feasible point of the three phases (phase 2's trial points
  // included): feasible to the tolerance with the cost reduced, not a certified optimum.
  o.SetIntegerValue("max_iter", s.options.max_iter);
  a.set_phase(!two_phase && !project && !exact_after_feasible);
  // exact_hessian: feasibility by L-BFGS (7-30 iterations from the heuristic), then the costs with
  // the exact Hessian from that point. Started at the heuristic, the exact Newton steps spent
  // their first 40 iterations heavily regularized (lg(rg) 4-6: the Lagrangian's Hessian is far
  // from convex there) before they converged (flat: 54 iterations, 2.5 s, against 15 + 18 now).
  const bool first_exact = exact && !exact_after_feasible;
  Ipopt::ApplicationReturnStatus rs = s.optimize(tnlp, project, first_exact);
  int corrections = 0;
  // A projection stopped near the constraints (not by the time limit, which stops it the same
  // way): Gauss-Newton steps onto them (SolverOptions::projection_correct_below), and Ipopt again,
  // to the tolerance, from the least violated point should they not get there. Without the
  // iterations or the time for that, the result is the least violated point, and max_iter.
  if (correcting && rs == Ipopt::User_Requested_Stop && !a.timed_out() &&
      a.last_violation() > s.options.constraint_tol &&
      a.last_violation() <= s.options.projection_correct_below) {
    Eigen::VectorXd& x = s.corrected;
    x = a.x();
    s.least_violated = x;
    double least = a.last_violation();
    while (corrections < s.options.projection_corrections && a.iterations() < s.options.max_iter &&
           a.last_violation() > s.options.constraint_tol && !a.past_time_limit()) {
      if (s.correction->step(x) < 0) break;  // no usable step from here (x unchanged)
      a.record_step(x);
      ++corrections;
      if (a.last_violation() < least) {
        least = a.last_violation();
        s.least_violated = x;
      }
    }
    if (a.last_violation() > s.options.constraint_tol) {
      if (a.iterations() < s.options.max_iter && !a.past_time_limit()) {
        a.start() = s.least_violated;
        a.set_phase(false, true);
        a.set_stop_when_feasible(true, s.options.constraint_tol);
        o.SetIntegerValue("max_iter", s.options.max_iter - a.iterations());
        rs = s.optimize(tnlp, project, first_exact);
      } else {
        a.set_x(s.least_violated);
        rs = Ipopt::Maximum_Iterations_Exceeded;
      }
    }
  }
  // The Newton phase only from a feasible point with time and iterations left (otherwise the
  // result is phase 1's, and its status says why).
  bool exact_ran = false;
  const auto feasible_with_budget = [&] {
    return a.iterations() < s.options.max_iter && !a.timed_out() &&
           s.nlp.max_violation(a.x().data()) <= s.options.constraint_tol;
  };
  // The costs with the exact Hessian from the current (feasible) point, for the rest of max_iter;
  // the cheaper feasible plan of the two is kept. keep_start: the trace keeps that point's entry.
  const auto newton_from_here = [&](bool keep_start) {
    exact_ran = true;
    a.start() = a.x();
    a.set_phase(true, keep_start);
    a.keep_if_best(a.x());
    o.SetIntegerValue("max_iter", s.options.max_iter - a.iterations());
    // A fixed barrier schedule from mu 3e-2: measured on 8 flat tasks (stride plan), 27-51
    // iterations in all against 35-62 with the adaptive rule (the same costs); mu_init 0.1:
    // 26-60, 1e-2: 33-56, 1e-3: 45, 1e-4: 61-63 on the first task. Bound pushes 1e-2 or 1e-4:
    // the same.
    o.SetStringValue("mu_strategy", "monotone");
    o.SetNumericValue("mu_init", 3e-2);
    for (const char* name : {"bound_push", "bound_frac", "slack_bound_push", "slack_bound_frac"}) {
      o.SetNumericValue(name, 1e-2);
    }
    rs = s.optimize(tnlp, false, true);
    a.keep_if_best(a.x());
  };
  if (exact_after_feasible && feasible_with_budget()) newton_from_here(false);
  // A projection that ended on a costly feasible plan (SolverOptions::refine_above_cost): the
  // costs from there, the projection's objective and stop rule off.
  if (refines_projections(s.options, s.nlp) && feasible_with_budget() &&
      s.nlp.cost(a.x().data()) > s.options.refine_above_cost) {
    a.set_stop_when_feasible(false, s.options.constraint_tol);
    a.set_proximity(0.0, 0.0);  // the costs alone, in Formulation::scaling
    newton_from_here(true);
  }
  const int polish = std::min(s.options.polish_iterations, s.options.max_iter / 4);
  if (two_phase && a.iterations() + polish < s.options.max_iter) {
    a.start() = a.x();
    a.set_phase(true);
    a.keep_if_best(a.x());
    o.SetIntegerValue("max_iter", s.options.max_iter - polish - a.iterations());
    s.optimize(tnlp, project);
    a.start() = a.x();
    a.set_phase(false);
    o.SetIntegerValue("max_iter", s.options.max_iter - a.iterations());
    rs = s.optimize(tnlp, project);
    a.keep_if_best(a.x());
  }
  const std::int64_t t_end = core::now_ns();
  SolveResult& r = s.result;
  r.ipopt_status = static_cast<int>(rs);
  r.status = a.timed_out() ? SolveStatus::kMaxIter : map_ipopt_status(r.ipopt_status);
  r.iterations = a.iterations();
  r.refined = project && exact_ran;
  r.corrections = corrections;
  r.solve_ms = (t_end - s.adapter->t_start()) / 1e6;
  r.first_iter_ms = r.iterations > 0 ? (s.adapter->t_first() - s.adapter->t_start()) / 1e6 : r.solve_ms;
  r.mean_iter_ms = r.iterations > 0 ? r.solve_ms / r.iterations : r.solve_ms;
  r.x = a.x();
  r.trace_violation = a.trace_violation();
  r.trace_cost = a.trace_cost();
  r.cost = s.nlp.cost(r.x.data());
  r.max_violation = s.nlp.max_violation(r.x.data());
  // (A projection that ends feasible is converged, its refinement's Newton run or a timeout
  // notwithstanding: the plan is the projected one or a cheaper feasible one; see below.)
  // (A projection run to convergence is converged only where Ipopt says so: its result is the
  // objective's optimum, not just a feasible point.)
  if (stops_when_feasible && r.ipopt_status == Ipopt::User_Requested_Stop &&
      r.max_violation <= s.options.constraint_tol) {
    r.status = SolveStatus::kConverged;  // stopped at the first feasible iterate, as asked
  }
  if (costs && (!project || exact_ran) && a.has_best() &&
      (r.max_violation > s.options.constraint_tol || a.best_cost() < r.cost)) {
    r.x = a.best_x();
    r.cost = s.nlp.cost(r.x.data());
    r.max_violation = s.nlp.max_violation(r.x.data());
  }
  // Converged means feasible to the tolerance, whatever Ipopt says about optimality.
  if (r.status == SolveStatus::kConverged && r.max_violation > s.options.constraint_tol) {
    r.status = SolveStatus::kInfeasible;
  }
  if (r.status == SolveStatus::kMaxIter && r.max_violation <= s.options.constraint_tol &&
      ((!project && !s.nlp.spec().costs.any()) || stops_when_feasible)) {
    r.status = SolveStatus::kConverged;  // a feasibility problem is solved when it is feasible
  }
  // The exact route's Newton phase ended short of Ipopt's optimum (its iteration budget, or an
  // Ipopt failure) on a feasible plan, the cheapest feasible point it saw: converged, as a plan
  // from L-BFGS's phases is (feasible, the costs reduced, not a certified optimum); ipopt_status
  // keeps Ipopt's word. A timeout stays max_iter.
  if (exact_ran && !a.timed_out() && r.status != SolveStatus::kConverged &&
      r.max_violation <= s.options.constraint_tol) {
    r.status = SolveStatus::kConverged;
  }
  double fmax = 0.0;
  const double T = s.nlp.spec().horizon;
  for (int k = 0; k <= 1000; ++k) {
    const State st = s.nlp.sample(r.x.data(), T * k / 1000.0);
    for (int f = 0; f < kNumFeet; ++f) fmax = std::max(fmax, st.force[f].norm());
  }
  r.max_force_n = fmax;
  return r;
}

const SolveResult& Solver::result() const { return impl_->result; }

}  // namespace stride::nlp
