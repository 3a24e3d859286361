// The variable layout's fingerprint, categories and the rigid frame change the learned
// initializer relies on.
#include <gtest/gtest.h>

#include <random>

#include "stride/config/board.hpp"
#include "stride/nlp/formulation.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/nlp/solver.hpp"

#include "anymal_robot.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() { return test_support::anymal_robot(); }

TEST(LayoutTest, HashTellsLayoutsApartAndIgnoresTaskAndCosts) {
  const terrain::HeightMap flat;
  const terrain::HeightMap single(terrain::TerrainKind::kSinglePallet);
  const terrain::HeightMap dbl(terrain::TerrainKind::kDoublePallet);
  Formulation a(scenario_spec(terrain::TerrainKind::kFlat, true), robot(), flat);
  Formulation b(scenario_spec(terrain::TerrainKind::kFlat, false), robot(), flat);
  EXPECT_EQ(a.layout_hash(), b.layout_hash());  // costs do not change the layout
  const std::uint64_t before = a.layout_hash();
  a.set_task(scenario_task(terrain::TerrainKind::kFlat, Eigen::Vector3d(-1.0, 0.3, 0.2), {}));
  EXPECT_EQ(a.layout_hash(), before);
  ProblemSpec fixed = flat_spec();
  fixed.variant = Variant::kFixPhases;
  EXPECT_NE(Formulation(fixed, robot(), flat).layout_hash(), before);
  ProblemSpec longer = flat_spec();
  longer.horizon = 3.6;
  EXPECT_NE(Formulation(longer, robot(), flat).layout_hash(), before);
  const Formulation s(scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), single);
  const Formulation d(scenario_spec(terrain::TerrainKind::kDoublePallet, true), robot(), dbl);
  EXPECT_EQ(s.num_variables(), d.num_variables());
  EXPECT_NE(s.layout_hash(), d.layout_hash());  // same size, another environment
}

TEST(LayoutTest, CategoriesMatchTheCounts) {
  const terrain::HeightMap map(terrain::TerrainKind::kSinglePallet);
  const Formulation f(scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), map);
  std::array<int, kNumCategories> n{};
  for (VariableCategory c : f.variable_categories()) ++n[static_cast<int>(c)];
  const std::array<int, 4> counts = f.variable_counts();
  EXPECT_EQ(n[0] + n[1], counts[0]);
  EXPECT_EQ(n[0], n[1]);  // 6 linear and 6 angular slots per base node
  EXPECT_EQ(n[2], counts[1]);
  EXPECT_EQ(n[3], counts[2]);
  EXPECT_EQ(n[4], counts[3]);
  EXPECT_STREQ(category_name(VariableCategory::kTiming), "timing");
}

// Moving the pallet and the task together moves the heuristic guess by the same rigid transform,
// and every constraint except the world-axis friction pyramid keeps its value.
TEST(LayoutTest, TransformIsTheRigidMotionOfTheWholeProblem) {
  const terrain::PalletPose origin{0.0, 0.0, 0.0}, moved{1.7, -0.6, 0.4};
  const terrain::HeightMap m0(terrain::TerrainKind::kSinglePallet, origin), m1(terrain::TerrainKind::kSinglePallet, moved);
  const ProblemSpec spec = scenario_spec(terrain::TerrainKind::kSinglePallet, true);
  Formulation f0(spec, robot(), m0), f1(spec, robot(), m1);
  const Eigen::Vector3d task(-1.1, 0.35, -0.2);
  f0.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, task, origin));
  f1.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, task, moved));
  const int n = f0.num_variables();
  Eigen::VectorXd x0(n), x1(n);
  f0.heuristic(x0);
  f1.heuristic(x1);
  Eigen::VectorXd moved_x = x0;
  f0.transform(moved_x, moved.x, moved.y, moved.yaw);
  EXPECT_LT((moved_x - x1).cwiseAbs().maxCoeff(), 1e-9);

  // A random point near the guess: constraints agree before and after the move.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  Eigen::VectorXd y = x0;
  for (int i = 0; i < n; ++i) y[i] += u(rng);
  y = y.cwiseMax(f0.x_lower()).cwiseMin(f0.x_upper());
  Eigen::VectorXd z = y;
  f0.transform(z, moved.x, moved.y, moved.yaw);
  Eigen::VectorXd g0(f0.num_constraints()), g1(f1.num_constraints());
  f0.constraints(y.data(), g0.data());
  f1.constraints(z.data(), g1.data());
  for (const Block& b : f0.constraint_blocks()) {
    if (b.name == "friction" || b.name == "force_hull") continue;  // pyramids in world axes
    if (b.name == "dynamics") {
      // Residuals are world-frame vectors (force and moment balance, 3 rows each): they rotate.
      for (int r = b.first; r < b.first + b.count; r += 3) {
        EXPECT_NEAR(g0.segment<3>(r).norm(), g1.segment<3>(r).norm(), 1e-7) << r;
      }
      continue;
    }
    const double d = (g0.segment(b.first, b.count) - g1.segment(b.first, b.count)).cwiseAbs().maxCoeff();
    EXPECT_LT(d, 1e-7) << b.name;
  }
  EXPECT_NEAR(f0.cost(y.data()), f1.cost(z.data()), 1e-6 * (1 + std::abs(f0.cost(y.data()))));
  // And back: the inverse rotation, then the inverse translation -R^T d.
  const double c = std::cos(moved.yaw), s = std::sin(moved.yaw);
  Eigen::VectorXd there = y;
  f0.transform(there, moved.x, moved.y, moved.yaw);
  f0.transform(there, -(c * moved.x + s * moved.y), -(-s * moved.x + c * moved.y), -moved.yaw);
  EXPECT_LT((there - y).cwiseAbs().maxCoeff(), 1e-9);
}

// A foothold on a step edge goes to the level its height names, off the edge, onto the terrain.
TEST(LayoutTest, SnapMovesFootholdsOffEdgesToTheLevelTheirHeightNames) {
  const terrain::HeightMap map(terrain::TerrainKind::kSinglePallet, {0.0, 0.0, 0.0});
  Formulation f(scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), map);
  f.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, Eigen::Vector3d(-1.0, 0.0, 0.0), {0.0, 0.0, 0.0}));
  Eigen::VectorXd x(f.num_variables());
  f.heuristic(x);
  f.snap_footholds(x, 0.08);
  // Find two variable footholds (a foot node's x, y, z slots in a row) and put them on the front
  // edge (u = -0.6): one meant to be on top, one below.
  std::vector<int> feet;
  const auto& cat = f.variable_categories();
  for (int v = 0; v + 2 < f.num_variables() && feet.size() < 6; ++v) {
    if (cat[v] == VariableCategory::kFoot && cat[v + 1] == VariableCategory::kFoot &&
        cat[v + 2] == VariableCategory::kFoot && std::abs(x[v] + 0.9) < 0.6 && std::abs(x[v + 1]) < 0.4 &&
        x[v + 2] < 0.01 && f.x_lower()[v] < f.x_upper()[v]) {
      feet.push_back(v);
      v += 2;
    }
  }
  ASSERT_GE(feet.size(), 2u);
  const int a = feet[0], b = feet[1];
  x[a] = -0.6;
  x[a + 2] = 0.12;  // nearer the top (0.165)
  x[b] = -0.61;
  x[b + 2] = 0.03;  // nearer the ground
  EXPECT_GE(f.snap_footholds(x, 0.08), 2);
  EXPECT_GE(map.edge_distance(x[a], x[a + 1]), 0.08 - 1e-9);
  EXPECT_NEAR(x[a + 2], 0.165, 1e-3);
  EXPECT_GT(x[a], -0.6);
  EXPECT_GE(map.edge_distance(x[b], x[b + 1]), 0.08 - 1e-9);
  EXPECT_NEAR(x[b + 2], 0.0, 1e-3);
  EXPECT_LT(x[b], -0.6);
  // Footholds far from edges and on the terrain stay.
  const Eigen::VectorXd before = x;
  EXPECT_EQ(f.snap_footholds(x, 0.08), 0);
  EXPECT_EQ(x, before);
}

TEST(LayoutTest, SolverTraceStartsAtTheGuessAndEndsAtTheResult) {
  const terrain::HeightMap flat;
  Formulation f(scenario_spec(terrain::TerrainKind::kFlat, false), robot(), flat);
  f.set_task(scenario_task(terrain::TerrainKind::kFlat, Eigen::Vector3d(-0.8, 0.1, 0.1), {}));
  Eigen::VectorXd x0(f.num_variables());
  f.heuristic(x0);
  SolverOptions o;
  o.project_only = true;
  Solver solver(f, o);
  const SolveResult& r = solver.solve(x0);
  ASSERT_EQ(r.status, SolveStatus::kConverged);
  ASSERT_EQ(static_cast<int>(r.trace_violation.size()), r.iterations + 1);
  EXPECT_GT(r.trace_violation.front(), 1e-2);  // the heuristic is far from feasible
  EXPECT_LE(r.trace_violation.back(), 1e-4);
  // Projection stops at the first feasible iterate.
  for (int k = 0; k < r.iterations; ++k) EXPECT_GT(r.trace_violation[k], 1e-4) << k;
  EXPECT_LE(r.max_violation, 1e-4);  // Ipopt's returned point (bound relaxation undone)
}

}  // namespace
}  // namespace stride::nlp
