// Solving: status mapping, flat-ground convergence from the heuristic, the pallet climbs, and
// the effect of the costs (the direction of the paper's Fig. 5).
#include "stride/nlp/solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "stride/config/board.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() {
  static const RobotParams p = robot_params_from_board(
      config::load_board(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c"));
  return p;
}

TEST(SolverTest, MapsEveryIpoptStatus) {
  EXPECT_EQ(map_ipopt_status(0), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(1), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(2), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(3), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(4), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(5), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(6), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(-1), SolveStatus::kMaxIter);
  EXPECT_EQ(map_ipopt_status(-2), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(-3), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(-4), SolveStatus::kMaxIter);
  for (int s : {-10, -11, -12, -13, -100, -101, -102, -199, 42}) {
    EXPECT_EQ(map_ipopt_status(s), SolveStatus::kError) << s;
  }
  EXPECT_STREQ(status_name(SolveStatus::kMaxIter), "max_iter");
}

TEST(SolverTest, FlatTrotConvergesFromTheHeuristic) {
  const terrain::HeightMap flat;
  ProblemSpec spec = flat_spec();
  Formulation nlp(spec, robot(), flat);
  Solver solver(nlp);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ux(-1.5, -0.5), uy(-0.3, 0.3), uyaw(-0.5, 0.5);
  Eigen::VectorXd x0(nlp.num_variables());
  int ok = 0;
  const int tasks = 4;
  for (int k = 0; k < tasks; ++k) {
    Task task;
    task.start = Eigen::Vector3d(ux(rng), uy(rng), uyaw(rng));
    nlp.set_task(task);
    nlp.heuristic(x0);
    const SolveResult& r = solver.solve(x0);
    ok += r.max_violation <= 1e-4 && r.iterations <= 100;
    // Physically usable between the collocation points too: forces inside the friction pyramid
    // and below the limit, and a moderate base angular velocity, sampled every 5 ms.
    double worst_cone = -1e9, worst_fz = 0, worst_w = 0;
    for (int i = 0; i <= 700; ++i) {
      const State s = nlp.sample(r.x.data(), i * 0.005);
      worst_w = std::max(worst_w, s.angular_velocity.norm());
      for (const Eigen::Vector3d& f : s.force) {
        worst_cone = std::max({worst_cone, std::abs(f.x()) - robot().friction * f.z(),
                               std::abs(f.y()) - robot().friction * f.z()});
        worst_fz = std::max(worst_fz, f.z());
      }
    }
    EXPECT_LE(worst_cone, 1e-3) << k;
    EXPECT_LE(worst_fz, robot().max_force + 1e-3) << k;
    EXPECT_LT(worst_w, 3.0) << k;
  }
  EXPECT_GE(ok, tasks - 0);
}

}  // namespace
}  // namespace stride::nlp

namespace stride::nlp {
namespace {

struct PlanFigures {
  double peak_horizontal_force = 0, peak_roll_pitch_rate = 0, min_stance_edge_distance = 1e9;
  bool feet_on_top = true;     // every foot on the top (last) box at the end
  bool feet_on_pallet = true;  // every foot on one of the boxes at the end
  double max_violation = 0;
};

PlanFigures solve_pallet(terrain::TerrainKind env, bool costs, int iters) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map(env, pallet);
  ProblemSpec spec = pallet_spec(env);
  spec.variant = Variant::kFixPhases;
  if (costs) spec.costs = default_costs();
  Formulation nlp(spec, robot(), map);
  nlp.set_task(scenario_task(env, {-1.0, 0.3, 0.2}, pallet));
  SolverOptions options;
  options.max_iter = iters;
  Solver solver(nlp, options);
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  const SolveResult& r = solver.solve(x0);
  PlanFigures p;
  p.max_violation = r.max_violation;
  const double top = env == terrain::TerrainKind::kSinglePallet ? terrain::kSinglePalletHeight
                                                                 : terrain::kDoubleSecondHeight;
  for (int k = 0; k <= 550; ++k) {
    const State s = nlp.sample(r.x.data(), k * 0.01);
    p.peak_roll_pitch_rate = std::max(p.peak_roll_pitch_rate, s.angular_velocity.head<2>().norm());
    for (int f = 0; f < kNumFeet; ++f) {
      p.peak_horizontal_force = std::max(p.peak_horizontal_force, s.force[f].head<2>().norm());
      if (s.contact[f]) {
        p.min_stance_edge_distance =
            std::min(p.min_stance_edge_distance, map.edge_distance(s.foot[f].x(), s.foot[f].y()));
      }
      if (k == 550) {
        p.feet_on_pallet = p.feet_on_pallet && map.height(s.foot[f].x(), s.foot[f].y()) > 0.1 &&
                           std::abs(s.foot[f].z() - map.height(s.foot[f].x(), s.foot[f].y())) < 2e-3;
        p.feet_on_top = p.feet_on_top && std::abs(map.height(s.foot[f].x(), s.foot[f].y()) - top) < 1e-9 &&
                        std::abs(s.foot[f].z() - top) < 2e-3;
      }
    }
  }
  return p;
}

TEST(SolverTest, SinglePalletClimbWithoutCostsEndsOnTop) {
  const PlanFigures plain = solve_pallet(terrain::TerrainKind::kSinglePallet, false, 100);
  EXPECT_LE(plain.max_violation, 1e-4);
  EXPECT_TRUE(plain.feet_on_top);
}

// With the costs, the plan stays feasible (the solver's three phases) and is smoother: on this task
// peak roll/pitch rate 1.00 -> 0.23 rad/s, peak horizontal force 53.5 -> 49.7 N, stance footholds
// 0.2 cm -> 9.2 cm from the edges.
TEST(SolverTest, SinglePalletClimbEndsOnTopAndCostsSmoothIt) {
  const PlanFigures plain = solve_pallet(terrain::TerrainKind::kSinglePallet, false, 100);
  const PlanFigures smooth = solve_pallet(terrain::TerrainKind::kSinglePallet, true, 100);
  EXPECT_LE(plain.max_violation, 1e-4);
  EXPECT_LE(smooth.max_violation, 1e-4);
  EXPECT_TRUE(plain.feet_on_top);
  EXPECT_TRUE(smooth.feet_on_top);
  EXPECT_GE(smooth.min_stance_edge_distance, 0.03);
  // The direction of the paper's Fig. 5.
  EXPECT_LT(smooth.peak_horizontal_force, plain.peak_horizontal_force);
  EXPECT_LT(smooth.peak_roll_pitch_rate, plain.peak_roll_pitch_rate);
  std::printf("single pallet: peak horizontal force %.1f -> %.1f N, peak roll/pitch rate %.3f -> "
              "%.3f rad/s, min stance edge distance %.3f -> %.3f m\n",
              plain.peak_horizontal_force, smooth.peak_horizontal_force, plain.peak_roll_pitch_rate,
              smooth.peak_roll_pitch_rate, plain.min_stance_edge_distance,
              smooth.min_stance_edge_distance);
}

// The double pallet ends on the boxes, off the edges. Not all four feet end on the second box: the
// kinematic box lets the left hind foot stay on the first step (0.13 m before the second edge), and
// nothing in the formulation prefers the top; that needs a goal-stance constraint (see the issue).
TEST(SolverTest, DoublePalletEndsOnTheBoxesOffTheEdges) {
  const PlanFigures p = solve_pallet(terrain::TerrainKind::kDoublePallet, true, 100);
  EXPECT_LE(p.max_violation, 1e-4);
  EXPECT_TRUE(p.feet_on_pallet);
  EXPECT_GE(p.min_stance_edge_distance, 0.03);
}

}  // namespace
}  // namespace stride::nlp
