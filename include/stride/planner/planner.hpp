// The planner: one place that turns a task into a plan. It holds the problem of a terrain (its
// spec, the terrain's height map, the TOWR formulation), the initializer (the heuristic or the
// learned MLP), the one policy that derives the solver's options from what is asked (which
// Hessian, projection or costed solve, refinement of costly projections), and the solver, built
// once and re-used for every task. stride run, plan, train and bench nlp all plan through it.
// Construction allocates (Ipopt, the KKT analyses); a solve allocates inside Ipopt, so it runs on
// the planner thread or in offline tools, never on the control thread.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "stride/nlp/formulation.hpp"
#include "stride/nlp/solver.hpp"
#include "stride/terrain/height_map.hpp"

namespace stride::learn {
class LearnedInitializer;
}

namespace stride::planner {

enum class Init : std::uint8_t { kHeuristic, kLearned };
const char* init_name(Init init);  // "heuristic", "learned"

// How the initial guess becomes the plan: the costed solve (kFull), its projection onto the
// constraints, stopped at the first feasible iterate (kProject), or that projection's objective
// (the distance to the guess plus some of the costs) minimized to convergence (kProximal).
enum class Mode : std::uint8_t { kFull, kProject, kProximal };

enum class Hessian : std::uint8_t { kAuto, kLimitedMemory, kExact };

struct PlannerConfig {
  terrain::TerrainKind env = terrain::TerrainKind::kFlat;
  terrain::PalletPose pallet;  // where the planner believes the pallet is
  bool costs = true;           // the paper's analytic costs; false: feasibility only (TOWR)
  nlp::Variant variant = nlp::Variant::kFull;
  Init init = Init::kHeuristic;
  std::string weights;           // kLearned: a weights file; empty: the ones built into the binary
  std::optional<Mode> mode;      // empty: kProject for a learned guess, kFull for the heuristic
  // kProject of a learned guess with costs: a projected plan costlier than this goes on with the
  // costed solve (nlp::SolverOptions::refine_above_cost). Empty: the weights' own threshold
  // (LearnedInitializer::refine_above_cost); infinity: never.
  std::optional<double> refine_above;
  Hessian hessian = Hessian::kAuto;  // kAuto: planner::uses_exact_hessian
  // The kinematic box's half extents in place of the board's, uncapped (experiments only; the
  // learned initializers were trained with the board's).
  std::optional<Eigen::Vector3d> box_half;
  // Passed to the solver as they are (nlp::SolverOptions has their meaning).
  int max_iter = 100;
  int print_level = 0;
  nlp::LinearSolver linear_solver = nlp::LinearSolver::kSparseLdl;
  bool low_rank_extended = true;
  std::string ipopt_options_file;
  double proximity_weight = 10.0;
  std::optional<double> projection_cost_weight;  // empty: nlp::projection_cost_weight(env)
  // Replanning while walking (Planner::replan, docs/replanning.md): the projection of the
  // executed plan, capped at this many iterations and this wall time (s; the robot's planner
  // must answer before the hand-over; lockstep simulation leaves it at its default so that runs
  // repeat).
  int replan_max_iter = 30;
  double replan_time_limit_s = 30.0;
};

// A replan's inputs: the hand-over instant (a base node time) and the feet measured in stance
// (in the plan's frame, planner::to_plan_frame), each pinned where it stands when its stance in
// force at now_s lasts past handover_s.
struct ReplanInput {
  double now_s = 0.0, handover_s = 0.0;
  std::array<bool, 4> stance{};
  std::array<Eigen::Vector3d, 4> foot{};
};

// The largest differences between two plans at one instant: base position (m), velocity (m/s),
// orientation (rad, Euler angles), angular rate (rad/s, Euler rates) and feet not measured in
// stance (m).
struct PlanJump {
  double position = 0.0, velocity = 0.0, angle = 0.0, angular_rate = 0.0, foot = 0.0;
};
PlanJump plan_jump(nlp::Formulation& nlp, const Eigen::Ref<const Eigen::VectorXd>& a,
                   const Eigen::Ref<const Eigen::VectorXd>& b, double t,
                   const std::array<bool, 4>& skip_feet = {});

// The mode a configuration plans in (PlannerConfig::mode, or its default for the initializer).
Mode mode_of(const PlannerConfig& config);
// Whether a solve in `mode` takes the exact Hessian: asked for, or under kAuto with costs either
// a proximal projection (Newton steps converge on its objective, L-BFGS's iterates crawl) or the
// costed solve where nlp::costed_solve_uses_exact_hessian says so (docs/nlp.md).
bool uses_exact_hessian(Hessian choice, terrain::TerrainKind env, bool costs, Mode mode);
// The one policy from a configuration to the solver's options. `learned` is the initializer when
// there is one (its cost threshold feeds the refinement).
nlp::SolverOptions solver_options(const PlannerConfig& config, const nlp::ProblemSpec& spec,
                                  const learn::LearnedInitializer* learned);
// The problem's spec for a configuration: nlp::scenario_spec with the variant and box.
nlp::ProblemSpec problem_spec(const PlannerConfig& config);

class Planner {
 public:
  // Throws std::invalid_argument naming the setting when the configuration is inconsistent (a
  // learned guess for a variant or box it was not trained for), std::runtime_error when the
  // weights cannot be loaded or do not match the problem.
  Planner(const PlannerConfig& config, const nlp::RobotParams& robot);
  ~Planner();
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  // The task as the command line gives it (X, Y, YAW; nlp/scenario.hpp). Throws
  // std::invalid_argument naming the component, its value and the allowed range.
  void set_task(const Eigen::Vector3d& task);
  const Eigen::Vector3d& task() const { return task_; }
  // The pallet where the planner now believes it is (seen by the camera): the terrain, the
  // problem, the initializer and the solver are built again for it (allocates; the planner
  // thread's, between solves); set_task() next. Throws std::invalid_argument on flat ground.
  void set_pallet(const terrain::PalletPose& pallet);
  // The initializer's guess for the current task, and the time it took (ms).
  double guess(Eigen::Ref<Eigen::VectorXd> x0);
  // Solves from x0 for the current task.
  const nlp::SolveResult& solve(const Eigen::Ref<const Eigen::VectorXd>& x0);
  // solve(), or with max_iter 0 no solver at all: the guess as it is (the learned one eased into
  // the task's start and goal and its footholds snapped; learn/initializer.hpp), its status
  // max_iter and its cost and violation measured.
  const nlp::SolveResult& solve_or_guess(const Eigen::Ref<const Eigen::VectorXd>& x0);
  // set_task, guess and solve in one.
  const nlp::SolveResult& plan(const Eigen::Vector3d& task);
  // Replans the executed plan `executed` (a solution of the current task) from in.handover_s on:
  // the problem pinned on [0, handover_s] (nlp::Formulation::pin_prefix), the measured stance
  // feet pinned where they stand, then the projection from there onto the constraints (the
  // nearest feasible plan to the executed one; replan_max_iter, replan_time_limit_s; the
  // replanning solver is built on the first call, on this thread). The pins stay until the next
  // set_task or replan.
  const nlp::SolveResult& replan(const Eigen::Ref<const Eigen::VectorXd>& executed, const ReplanInput& in);
  // nlp::Solver::prepare for this planner's solver (before the first solve, on its thread).
  double prepare(const Eigen::Ref<const Eigen::VectorXd>& x0);
  // Whether a result may be walked: converged, and feasible to the solver's tolerance.
  bool walkable(const nlp::SolveResult& result) const;
  // The guess that started the last plan() (its size: the problem's variables).
  const Eigen::VectorXd& last_guess() const { return x0_; }

  const PlannerConfig& config() const { return config_; }
  const nlp::SolverOptions& options() const { return options_; }
  nlp::Formulation& problem() { return *problem_; }
  const nlp::Formulation& problem() const { return *problem_; }
  const terrain::HeightMap& height_map() const { return map_; }
  // The learned initializer, or null for the heuristic.
  const learn::LearnedInitializer* learned() const { return learned_.get(); }

 private:
  // The problem, the initializer, the options and the solver for a configuration and terrain.
  struct Parts {
    std::unique_ptr<nlp::Formulation> problem;
    std::unique_ptr<learn::LearnedInitializer> learned;
    nlp::SolverOptions options;
    std::unique_ptr<nlp::Solver> solver;
  };
  Parts make_parts(const PlannerConfig& config, const terrain::HeightMap& map) const;
  void adopt(Parts&& parts);

  PlannerConfig config_;
  nlp::RobotParams robot_;
  terrain::HeightMap map_;
  std::unique_ptr<nlp::Formulation> problem_;
  std::unique_ptr<learn::LearnedInitializer> learned_;
  nlp::SolverOptions options_;
  std::unique_ptr<nlp::Solver> solver_;
  std::unique_ptr<nlp::Solver> replan_solver_;  // built by the first replan(), for problem_
  Eigen::Vector3d task_ = Eigen::Vector3d::Zero();
  Eigen::VectorXd x0_;
  nlp::SolveResult guess_result_;
};

}  // namespace stride::planner
