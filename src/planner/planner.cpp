#include "stride/planner/planner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "stride/core/clock.hpp"
#include "stride/learn/initializer.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::planner {

const char* init_name(Init init) { return init == Init::kLearned ? "learned" : "heuristic"; }

Mode mode_of(const PlannerConfig& config) {
  return config.mode.value_or(config.init == Init::kLearned ? Mode::kProject : Mode::kFull);
}

bool uses_exact_hessian(Hessian choice, terrain::TerrainKind env, bool costs, Mode mode) {
  if (choice != Hessian::kAuto) return choice == Hessian::kExact;
  if (!costs) return false;
  return mode == Mode::kProximal || (mode == Mode::kFull && nlp::costed_solve_uses_exact_hessian(env));
}

nlp::SolverOptions solver_options(const PlannerConfig& config, const nlp::ProblemSpec& spec,
                                  const learn::LearnedInitializer* learned) {
  const Mode mode = mode_of(config);
  nlp::SolverOptions o;
  o.max_iter = config.max_iter;
  o.print_level = config.print_level;
  o.linear_solver = config.linear_solver;
  o.low_rank_extended = config.low_rank_extended;
  o.ipopt_options_file = config.ipopt_options_file;
  o.project_only = mode != Mode::kFull;
  o.projection_to_convergence = mode == Mode::kProximal;
  o.proximity_weight = config.proximity_weight;
  o.projection_cost_weight = config.projection_cost_weight.value_or(nlp::projection_cost_weight(spec.env));
  // A learned projection that lands in a costly basin goes on with the costs (docs/learned_init.md).
  if (mode == Mode::kProject && learned && spec.costs.any()) {
    o.refine_above_cost = config.refine_above.value_or(learned->refine_above_cost());
  }
  o.exact_hessian = uses_exact_hessian(config.hessian, spec.env, spec.costs.any(), mode);
  return o;
}

nlp::ProblemSpec problem_spec(const PlannerConfig& config) {
  nlp::ProblemSpec spec = nlp::scenario_spec(config.env, config.costs);
  spec.variant = config.variant;
  if (config.box_half) spec.box_half_max.setZero();  // the box as given, uncapped
  return spec;
}

namespace {

nlp::RobotParams robot_for(const PlannerConfig& config, nlp::RobotParams robot) {
  if (config.box_half) robot.box_half = *config.box_half;
  return robot;
}

}  // namespace

Planner::Planner(const PlannerConfig& config, const nlp::RobotParams& robot)
    : config_(config), robot_(robot_for(config, robot)), map_(config.env, config.pallet) {
  if (config.init == Init::kLearned && config.variant != nlp::Variant::kFull) {
    throw std::invalid_argument(std::string("the learned initializers are for the full problem, not the variant ") +
                                nlp::variant_name(config.variant));
  }
  if (config.init == Init::kLearned && config.box_half) {
    throw std::invalid_argument("the learned initializer was trained with the board's kinematic box, not a given one");
  }
  if (config.init != Init::kLearned && !config.weights.empty()) {
    throw std::invalid_argument("weights '" + config.weights + "' given for the heuristic initializer");
  }
  if (config.max_iter < 0) {
    throw std::invalid_argument("max_iter " + std::to_string(config.max_iter) + "; allowed >= 0");
  }
  adopt(make_parts(config_, map_));
}

Planner::Parts Planner::make_parts(const PlannerConfig& config, const terrain::HeightMap& map) const {
  Parts p;
  p.problem = std::make_unique<nlp::Formulation>(problem_spec(config), robot_, map);
  if (config.init == Init::kLearned) {
    p.learned = std::make_unique<learn::LearnedInitializer>(
        config.weights.empty() ? learn::LearnedInitializer::embedded(*p.problem)
                               : learn::LearnedInitializer::from_file(config.weights, *p.problem));
  }
  p.options = solver_options(config, p.problem->spec(), p.learned.get());
  // With max_iter 0 no solve runs (solve_or_guess), but the solver exists for prepare().
  nlp::SolverOptions built = p.options;
  built.max_iter = std::max(built.max_iter, 1);
  p.solver = std::make_unique<nlp::Solver>(*p.problem, built);
  return p;
}

void Planner::adopt(Parts&& parts) {
  solver_.reset();  // it refers to the problem it replaces
  replan_solver_.reset();
  learned_ = std::move(parts.learned);
  problem_ = std::move(parts.problem);
  options_ = parts.options;
  solver_ = std::move(parts.solver);
  x0_.setZero(problem_->num_variables());
}

void Planner::set_pallet(const terrain::PalletPose& pallet) {
  if (config_.env == terrain::TerrainKind::kFlat) {
    throw std::invalid_argument("a pallet pose for flat ground's planner");
  }
  if (pallet.x == config_.pallet.x && pallet.y == config_.pallet.y && pallet.yaw == config_.pallet.yaw) return;
  // Built aside first: a throw leaves the planner as it was.
  PlannerConfig config = config_;
  config.pallet = pallet;
  terrain::HeightMap map(config.env, pallet);
  Parts parts = make_parts(config, map);
  config_ = config;
  map_ = map;
  adopt(std::move(parts));
}

Planner::~Planner() = default;

void Planner::set_task(const Eigen::Vector3d& task) {
  problem_->set_task(nlp::scenario_task(config_.env, task, config_.pallet));
  task_ = task;
}

double Planner::guess(Eigen::Ref<Eigen::VectorXd> x0) {
  const std::int64_t t0 = core::now_ns();
  if (learned_) {
    learned_->guess(task_, config_.pallet, x0);
  } else {
    problem_->heuristic(x0);
  }
  return (core::now_ns() - t0) / 1e6;
}

const nlp::SolveResult& Planner::solve(const Eigen::Ref<const Eigen::VectorXd>& x0) {
  return solver_->solve(x0);
}

const nlp::SolveResult& Planner::solve_or_guess(const Eigen::Ref<const Eigen::VectorXd>& x0) {
  if (config_.max_iter > 0) return solver_->solve(x0);
  nlp::SolveResult& r = guess_result_;
  r = nlp::SolveResult{};
  r.x = x0;
  r.status = nlp::SolveStatus::kMaxIter;
  r.iterations = 0;
  r.cost = problem_->spec().costs.any() ? problem_->cost(r.x.data()) : 0.0;
  r.max_violation = problem_->max_violation(r.x.data());
  return r;
}

const nlp::SolveResult& Planner::plan(const Eigen::Vector3d& task) {
  set_task(task);
  guess(x0_);
  return solver_->solve(x0_);
}

const nlp::SolveResult& Planner::replan(const Eigen::Ref<const Eigen::VectorXd>& executed,
                                        const ReplanInput& in) {
  if (!replan_solver_) {
    // The projection of the executed plan with the measured feet: the nearest feasible plan to
    // the one walked (no refinement), whatever the initializer (docs/replanning.md: the costed
    // solve from a learned plan did not converge in 30 iterations).
    PlannerConfig config = config_;
    config.mode = Mode::kProject;
    config.max_iter = std::max(1, config_.replan_max_iter);
    config.refine_above = std::numeric_limits<double>::infinity();
    nlp::SolverOptions o = solver_options(config, problem_->spec(), nullptr);
    o.two_phase = false;
    o.time_limit_s = config_.replan_time_limit_s;
    replan_solver_ = std::make_unique<nlp::Solver>(*problem_, o);
  }
  x0_ = executed;
  problem_->pin_prefix(x0_.data(), in.handover_s);
  for (int f = 0; f < nlp::kNumFeet; ++f) {
    if (in.stance[f]) problem_->pin_stance_foothold(f, in.now_s, in.handover_s, in.foot[f], x0_.data());
  }
  replan_solver_->bounds_structure_changed();  // other variables pinned than last time
  return replan_solver_->solve(x0_);
}

PlanJump plan_jump(nlp::Formulation& nlp, const Eigen::Ref<const Eigen::VectorXd>& a,
                   const Eigen::Ref<const Eigen::VectorXd>& b, double t,
                   const std::array<bool, 4>& skip_feet) {
  const nlp::State sa = nlp.sample(a.data(), t), sb = nlp.sample(b.data(), t);
  PlanJump j;
  j.position = (sa.com - sb.com).norm();
  j.velocity = (sa.com_velocity - sb.com_velocity).norm();
  j.angle = (sa.euler - sb.euler).norm();
  j.angular_rate = (sa.euler_rate - sb.euler_rate).norm();
  for (int f = 0; f < nlp::kNumFeet; ++f) {
    if (!skip_feet[f]) j.foot = std::max(j.foot, (sa.foot[f] - sb.foot[f]).norm());
  }
  return j;
}

double Planner::prepare(const Eigen::Ref<const Eigen::VectorXd>& x0) { return solver_->prepare(x0); }

bool Planner::walkable(const nlp::SolveResult& r) const {
  return r.status == nlp::SolveStatus::kConverged && r.max_violation <= options_.constraint_tol &&
         r.x.size() == problem_->num_variables() && r.x.allFinite();
}

}  // namespace stride::planner
