// The Gauss-Newton step onto the constraints (feasibility_step.hpp), the projections that end
// with it (SolverOptions::projection_correct_below), and the projection run to convergence
// without it (SolverOptions::projection_to_convergence).
#include "stride/nlp/feasibility_step.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "stride/config/board.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/nlp/solver.hpp"

#include "anymal_robot.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() { return test_support::anymal_robot(); }

// A projection's options with the steps' limit and count.
SolverOptions projection(double correct_below, int corrections = 2) {
  SolverOptions options;
  options.project_only = true;
  options.projection_correct_below = correct_below;
  options.projection_corrections = corrections;
  return options;
}

// The single pallet's problem with costs, for a task by its step, and a feasible plan of it (the
// heuristic's projection, Ipopt to the tolerance without the steps).
struct PalletPlan {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map{terrain::TerrainKind::kSinglePallet, pallet};
  Formulation nlp{scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), map};
  Eigen::VectorXd guess, feasible, x_scale, g_scale;
  explicit PalletPlan(const Eigen::Vector3d& task) {
    nlp.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, task, pallet));
    guess.resize(nlp.num_variables());
    nlp.heuristic(guess);
    Solver solver(nlp, projection(0.0));
    const SolveResult& r = solver.solve(guess);
    EXPECT_EQ(r.status, SolveStatus::kConverged);
    EXPECT_EQ(r.corrections, 0);
    feasible = r.x;
    x_scale.resize(nlp.num_variables());
    g_scale.resize(nlp.num_constraints());
    nlp.scaling(x_scale.data(), g_scale.data());
  }
  // The feasible plan moved by size in every free variable (scaled units, random signs).
  Eigen::VectorXd moved(double size, unsigned seed) const {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Eigen::VectorXd x = feasible;
    for (int i = 0; i < x.size(); ++i) {
      if (nlp.x_lower()[i] == nlp.x_upper()[i]) continue;
      x[i] = std::clamp(x[i] + size * u(rng) / x_scale[i], nlp.x_lower()[i], nlp.x_upper()[i]);
    }
    return x;
  }
};

// Near a feasible point a step leaves about the square of the violation (the linearization's
// error), keeps the fixed variables and the bounds, and allocates nothing. (Moved by 1e-5 and
// 1e-4 in every variable, the plan violates its dynamics by 2e-2 and 0.2: the splines' nodes
// carry the accelerations; the steps left 1e-7 and 2e-5.)
TEST(FeasibilityStepTest, SquaresASmallViolationWithoutAllocating) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  PalletPlan plan({-1.0, 0.3, 0.2});
  FeasibilityStep step(plan.nlp, plan.x_scale);
  for (const double size : {1e-5, 1e-4}) {
    Eigen::VectorXd x = plan.moved(size, 7);
    const double before = plan.nlp.max_violation(x.data());
    ASSERT_GT(before, 1e-4) << size;  // the tolerance of a converged plan
    int held = 0;
    {
      core::AllocationScope scope;
      held = step.step(x);
      EXPECT_EQ(scope.count(), 0);
    }
    const double after = plan.nlp.max_violation(x.data());
    EXPECT_GT(held, 0);
    EXPECT_LT(after, 1e-4) << size << ": " << before << " -> " << after;
    EXPECT_LT(after, 1e-2 * before) << size << ": " << before << " -> " << after;
    for (int i = 0; i < x.size(); ++i) {
      const double lo = plan.nlp.x_lower()[i], hi = plan.nlp.x_upper()[i];
      if (lo == hi) {
        EXPECT_EQ(x[i], lo) << i;
      } else {
        EXPECT_GE(x[i], lo) << i;
        EXPECT_LE(x[i], hi) << i;
      }
    }
  }
}

// An inequality row past either of its bounds is held to the bound it is past (a row below its
// lower bound must not be sent to its upper one), and a step brings the rows on both sides back
// (measured: 12 rows below, 2 above, the worst 2.4e-4 past -> 4.7e-9).
TEST(FeasibilityStepTest, InequalityRowsPastEitherBoundReturnToIt) {
  PalletPlan plan({-1.0, 0.3, 0.2});
  Formulation& nlp = plan.nlp;
  const Eigen::VectorXd &gl = nlp.g_lower(), &gu = nlp.g_upper();
  Eigen::VectorXd x = plan.moved(1e-4, 7);
  Eigen::VectorXd g(nlp.num_constraints());
  nlp.constraints(x.data(), g.data());
  std::vector<int> below, above;
  double worst_before = 0.0;
  for (int i = 0; i < g.size(); ++i) {
    if (gl[i] == gu[i]) continue;
    if (g[i] < gl[i] - 1e-6) below.push_back(i);
    if (g[i] > gu[i] + 1e-6) above.push_back(i);
    worst_before = std::max({worst_before, gl[i] - g[i], g[i] - gu[i]});
  }
  ASSERT_FALSE(below.empty());
  ASSERT_FALSE(above.empty());
  FeasibilityStep step(nlp, plan.x_scale);
  ASSERT_GT(step.step(x), 0);
  nlp.constraints(x.data(), g.data());
  double worst_after = 0.0;
  for (const int i : below) worst_after = std::max(worst_after, gl[i] - g[i]);
  for (const int i : above) worst_after = std::max(worst_after, g[i] - gu[i]);
  EXPECT_LT(worst_after, 1e-2 * worst_before) << below.size() << " rows below, " << above.size() << " above";
  // Each on the bound it was past, not pushed to the other one.
  for (const int i : below) EXPECT_NEAR(g[i], gl[i], 1e-2 * worst_before) << i;
  for (const int i : above) EXPECT_NEAR(g[i], gu[i], 1e-2 * worst_before) << i;
}

// The move is the smallest in the metric: pricing one category ten times higher, the step moves
// it less (and the rest more) for the same repair.
TEST(FeasibilityStepTest, MovesAPricierCategoryLess) {
  PalletPlan plan({-0.8, -0.2, -0.1});
  const std::vector<VariableCategory>& category = plan.nlp.variable_categories();
  const Eigen::VectorXd start = plan.moved(1e-4, 11);
  auto force_move = [&](const Eigen::VectorXd& x_scale) {
    FeasibilityStep step(plan.nlp, x_scale);
    Eigen::VectorXd x = start;
    step.step(x);
    EXPECT_LT(plan.nlp.max_violation(x.data()), 1e-4);
    double force = 0.0, other = 0.0;
    for (int i = 0; i < x.size(); ++i) {
      const double d = std::abs(x[i] - start[i]) * plan.x_scale[i];
      double& c = category[i] == VariableCategory::kForce ? force : other;
      c += d * d;
    }
    return std::pair{std::sqrt(force), std::sqrt(other)};
  };
  Eigen::VectorXd pricier = plan.x_scale;
  for (int i = 0; i < pricier.size(); ++i) {
    if (category[i] == VariableCategory::kForce) pricier[i] *= 10.0;
  }
  const auto [force_plain, other_plain] = force_move(plan.x_scale);
  const auto [force_pricier, other_pricier] = force_move(pricier);
  EXPECT_LT(force_pricier, 0.5 * force_plain);
  EXPECT_GT(other_pricier, other_plain);
  EXPECT_THROW(FeasibilityStep(plan.nlp, plan.x_scale.head(3)), std::invalid_argument);
}

// A projection stops Ipopt once its iterate is near the constraints and ends with the steps: a
// feasible plan, the steps counted as iterations in the trace, in fewer iterations than Ipopt
// alone from the same guess (a feasible plan moved off the constraints, as a learned guess is).
TEST(FeasibilityStepTest, ProjectionEndsWithStepsInFewerIterations) {
  PalletPlan plan({-1.0, 0.3, 0.2});
  const Eigen::VectorXd guess = plan.moved(1e-4, 3);
  Solver plain(plan.nlp, projection(0.0));
  const SolveResult without = plain.solve(guess);
  SolverOptions options = projection(1e-2);
  Solver corrected(plan.nlp, options);
  const SolveResult& with = corrected.solve(guess);
  ASSERT_EQ(with.status, SolveStatus::kConverged);
  EXPECT_GE(with.corrections, 1);
  EXPECT_LE(with.corrections, options.projection_corrections);
  EXPECT_LE(with.max_violation, options.constraint_tol);
  EXPECT_LT(with.iterations, without.iterations);
  ASSERT_EQ(with.trace_violation.size(), static_cast<size_t>(with.iterations) + 1);
  EXPECT_EQ(with.trace_violation.back(), with.max_violation);
  // The iterate the steps started from: near the constraints, not within the tolerance.
  const double handed_over = with.trace_violation[with.iterations - with.corrections];
  EXPECT_LE(handed_over, 1e-2);
  EXPECT_GT(handed_over, options.constraint_tol);
  // Bad settings are errors naming the option.
  const auto refused = [&](const SolverOptions& bad, const char* name) {
    try {
      Solver solver(plan.nlp, bad);
      ADD_FAILURE() << "no error for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  for (const double bad : {-1e-3, std::numeric_limits<double>::quiet_NaN()}) {
    refused(projection(bad), "projection_correct_below");
  }
  refused(projection(1e-2, 0), "projection_corrections");
}

// Run to convergence, a projection goes on past the first feasible iterate to the optimum of its
// objective (the distance to the guess plus the costs, at stride train gen --mode proximal's
// weights): Ipopt's own convergence, no Gauss-Newton steps and no refinement (even with a
// refinement threshold every plan exceeds), and a plan cheaper than the first feasible one; the
// dearer the costs against the distance, the cheaper (measured from this guess: 6.302 at the
// first feasible iterate, 6.299 at weight 20, 5.656 at 200: the distance holds it at 20).
TEST(FeasibilityStepTest, ProjectionToConvergenceMinimizesItsObjective) {
  PalletPlan plan({-1.0, 0.3, 0.2});
  const Eigen::VectorXd guess = plan.moved(1e-3, 3);
  SolverOptions options = projection(1e-2);
  options.projection_cost_weight = 20.0;
  options.exact_hessian = true;
  Solver first_feasible(plan.nlp, options);
  const SolveResult stopped = first_feasible.solve(guess);
  ASSERT_EQ(stopped.status, SolveStatus::kConverged);
  options.projection_to_convergence = true;
  options.refine_above_cost = 0.0;
  const auto converged = [&](double cost_weight) {
    options.projection_cost_weight = cost_weight;
    Solver proximal(plan.nlp, options);
    const SolveResult r = proximal.solve(guess);
    EXPECT_EQ(r.status, SolveStatus::kConverged) << "ipopt " << r.ipopt_status << ", " << r.iterations << " iterations";
    EXPECT_EQ(r.ipopt_status, 0) << cost_weight;  // Ipopt's Solve_Succeeded, not a stop when feasible
    EXPECT_EQ(r.corrections, 0);
    EXPECT_FALSE(r.refined);
    EXPECT_LE(r.max_violation, options.constraint_tol);
    return r;
  };
  const SolveResult at20 = converged(20.0);
  EXPECT_GT(at20.iterations, stopped.iterations);
  const SolveResult at200 = converged(200.0);
  EXPECT_LT(at200.cost, at20.cost - 0.3);
  EXPECT_LT(at200.cost, stopped.cost - 0.3);
  // Out of iterations on a feasible iterate short of the optimum: max_iter, not converged (the
  // same run cut at the first feasible iterate after the stop rule's).
  int cut = stopped.iterations + 1;
  while (cut < at20.iterations && !(at20.trace_violation[cut] <= options.constraint_tol)) ++cut;
  ASSERT_LT(cut, at20.iterations);
  options.projection_cost_weight = 20.0;
  options.max_iter = cut;
  Solver short_of_it(plan.nlp, options);
  const SolveResult& cut_short = short_of_it.solve(guess);
  ASSERT_LE(cut_short.max_violation, options.constraint_tol);
  EXPECT_EQ(cut_short.status, SolveStatus::kMaxIter);
  // Without project_only the option means nothing: an error naming it.
  SolverOptions costed;
  costed.projection_to_convergence = true;
  try {
    Solver solver(plan.nlp, costed);
    ADD_FAILURE() << "no error for projection_to_convergence without project_only";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("projection_to_convergence"), std::string::npos) << e.what();
  }
}

// Steps that leave the iterate infeasible hand it back to Ipopt, which goes on to the tolerance
// from the least violated point. Here Ipopt hands over at once (a limit of 100: its starting
// point is near enough) a guess too far for one step (moved by 3e-3: violation 6.7, after the
// step 0.3).
TEST(FeasibilityStepTest, FallsBackToIpoptWhenTheStepsFallShort) {
  PalletPlan plan({-1.0, 0.3, 0.2});
  const Eigen::VectorXd guess = plan.moved(3e-3, 7);
  const SolverOptions options = projection(100.0, 1);
  Solver solver(plan.nlp, options);
  // First a guess the step alone projects: Ipopt stops at its starting point without a
  // factorization, and the Solver's next Ipopt run must build its structures again.
  const SolveResult& near = solver.solve(plan.moved(1e-5, 7));
  ASSERT_EQ(near.status, SolveStatus::kConverged);
  EXPECT_EQ(near.iterations, 1);
  EXPECT_EQ(near.corrections, 1);
  const SolveResult& r = solver.solve(guess);
  ASSERT_EQ(r.status, SolveStatus::kConverged)
      << "ipopt " << r.ipopt_status << ", " << r.iterations << " iterations, " << r.corrections
      << " steps, violation " << r.max_violation;
  EXPECT_EQ(r.corrections, 1);
  EXPECT_LE(r.max_violation, options.constraint_tol);
  ASSERT_EQ(r.trace_violation.size(), static_cast<size_t>(r.iterations) + 1);
  EXPECT_GT(r.trace_violation[1], options.constraint_tol);  // the step's point
  EXPECT_LT(r.trace_violation[1], r.trace_violation[0]);
  EXPECT_GT(r.iterations, 1);  // Ipopt's iterations after it
  EXPECT_EQ(r.trace_violation.back(), r.max_violation);
}

// Out of iterations after a step that falls short: max_iter, and the result is the least violated
// point (the step's, 0.3 against the guess's 6.7). Out of time when Ipopt stops: no steps.
TEST(FeasibilityStepTest, OutOfIterationsOrTimeEndsAtTheLeastViolatedPoint) {
  PalletPlan plan({-1.0, 0.3, 0.2});
  const Eigen::VectorXd guess = plan.moved(3e-3, 7);
  const double start = plan.nlp.max_violation(guess.data());
  SolverOptions options = projection(100.0);
  options.max_iter = 1;
  Solver one_step(plan.nlp, options);
  const SolveResult& r = one_step.solve(guess);
  EXPECT_EQ(r.status, SolveStatus::kMaxIter);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(r.corrections, 1);
  EXPECT_GT(r.max_violation, options.constraint_tol);
  EXPECT_LT(r.max_violation, 0.1 * start);
  EXPECT_EQ(r.max_violation, r.trace_violation[1]);
  options.max_iter = 100;
  options.time_limit_s = 1e-9;
  Solver no_time(plan.nlp, options);
  const SolveResult& late = no_time.solve(guess);
  EXPECT_EQ(late.status, SolveStatus::kMaxIter);
  EXPECT_EQ(late.corrections, 0);
}

}  // namespace
}  // namespace stride::nlp
