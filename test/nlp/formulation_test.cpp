// The NLP formulation: variable counts against the paper's formula, and every constraint block's
// Jacobian and every cost term's gradient against central finite differences at random points.
#include "stride/nlp/formulation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "stride/config/board.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/terrain/height_map.hpp"

#include "anymal_robot.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() { return test_support::anymal_robot(); }

int paper_count(double horizon, int steps, bool timing) {
  return static_cast<int>(std::lround(12 * horizon / 0.1)) + 20 * steps + 120 + (timing ? 2 * steps : 0);
}

// The paper's N = 12 T/dt + 20 S + 120 (+ 2 S) holds exactly for this layout: 12 per base node
// with T/dt + 1 nodes (12 T/dt + 12); per foot with k swings, 3 per foothold (k + 1) and 5 per
// apex (8 k + 3), 6 per free force node (2 per stance, plus t = 0 and t = T: 12 k + 24), that
// is 20 k + 27 per foot, 20 S + 108 for four; and 2 switch times per step. The paper's flat
// figure, 848, is this with timing (T = 3.5 s, S = 14). Its pallet figure, 952, is not what the
// formula gives for 5.5 s and 16 steps (1100, or 1132 with timing, TOWR's own count on a block);
// 952 is the formula at T = 4.0 s with timing (480 + 320 + 120 + 32): the paper's pallet problem
// must have used a 4.0 s horizon for that count.
TEST(FormulationTest, VariableCountsFollowThePaperFormula) {
  const terrain::HeightMap flat;
  ProblemSpec spec = flat_spec();
  spec.variant = Variant::kFull;
  EXPECT_EQ(Formulation(spec, robot(), flat).num_variables(), 848);
  EXPECT_EQ(paper_count(3.5, 14, true), 848);
  spec.variant = Variant::kFixPhases;
  EXPECT_EQ(Formulation(spec, robot(), flat).num_variables(), 820);
  const terrain::HeightMap pallet(terrain::TerrainKind::kSinglePallet);
  ProblemSpec ps = pallet_spec(terrain::TerrainKind::kSinglePallet);
  ps.variant = Variant::kFull;
  EXPECT_EQ(Formulation(ps, robot(), pallet).num_variables(), paper_count(5.5, 16, true));
  ps.variant = Variant::kFixPhases;
  EXPECT_EQ(Formulation(ps, robot(), pallet).num_variables(), paper_count(5.5, 16, false));
  EXPECT_EQ(paper_count(4.0, 16, true), 952);
  // Fixed footholds: only the apex heights of the feet remain (1 per step).
  ps.variant = Variant::kFixFeet;
  const Formulation ff(ps, robot(), pallet);
  EXPECT_EQ(ff.variable_counts()[1], 16);
  EXPECT_EQ(ff.variable_counts()[3], 0);
}

void expect_derivatives_match(Formulation& nlp, std::mt19937& rng) {
  const int n = nlp.num_variables(), m = nlp.num_constraints();
  Eigen::VectorXd x(n);
  nlp.heuristic(x);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // A random point inside the bounds near the heuristic (times stay inside their windows).
  for (int i = 0; i < n; ++i) {
    const double lo = nlp.x_lower()[i], hi = nlp.x_upper()[i];
    double v = x[i] + 0.05 * u(rng) * (std::abs(x[i]) + 1.0);
    if (lo > -1e19 && hi < 1e19) v = lo + (hi - lo) * (0.5 + 0.4 * u(rng));
    x[i] = std::clamp(v, lo, hi);
  }
  const int nnz = nlp.jacobian_nonzeros();
  std::vector<int> rows(nnz), cols(nnz);
  nlp.jacobian_structure(rows.data(), cols.data());
  std::vector<double> vals(nnz);
  nlp.jacobian_values(x.data(), vals.data());
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(m, n), fd(m, n);
  for (int k = 0; k < nnz; ++k) j(rows[k], cols[k]) += vals[k];
  Eigen::VectorXd gp(m), gm(m);
  const double h = 1e-6;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    nlp.constraints(xp.data(), gp.data());
    nlp.constraints(xm.data(), gm.data());
    fd.col(i) = (gp - gm) / (2 * h);
  }
  for (const Block& b : nlp.constraint_blocks()) {
    if (b.count == 0) continue;
    const Eigen::MatrixXd d = j.middleRows(b.first, b.count) - fd.middleRows(b.first, b.count);
    const double scale = 1.0 + fd.middleRows(b.first, b.count).cwiseAbs().maxCoeff();
    EXPECT_LT(d.cwiseAbs().maxCoeff(), 1e-5 * scale) << b.name;
  }
  // Every nonzero of the finite-difference Jacobian is inside the pattern.
  Eigen::MatrixXi in_pattern = Eigen::MatrixXi::Zero(m, n);
  for (int k = 0; k < nnz; ++k) in_pattern(rows[k], cols[k]) = 1;
  int outside = 0;
  for (int r = 0; r < m; ++r)
    for (int c = 0; c < n; ++c) outside += (std::abs(fd(r, c)) > 1e-7 && !in_pattern(r, c));
  EXPECT_EQ(outside, 0);
  for (int t = 0; t < nlp.num_cost_terms(); ++t) {
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(n);
    nlp.cost_term(t, x.data(), grad.data());
    double worst = 0.0, scale = 1.0;
    for (int i = 0; i < n; ++i) {
      Eigen::VectorXd xp = x, xm = x;
      xp[i] += h;
      xm[i] -= h;
      const double g = (nlp.cost_term(t, xp.data(), nullptr) - nlp.cost_term(t, xm.data(), nullptr)) / (2 * h);
      worst = std::max(worst, std::abs(g - grad[i]));
      scale = std::max(scale, std::abs(g));
    }
    EXPECT_LT(worst, 1e-5 * scale) << nlp.cost_term_name(t);
  }
  Eigen::VectorXd total(n);
  nlp.cost_gradient(x.data(), total.data());
  EXPECT_TRUE(total.allFinite());
}

class FormulationDerivativeTest : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(FormulationDerivativeTest, JacobianAndGradientsMatchFiniteDifferences) {
  const auto [env_index, variant_index] = GetParam();
  const auto env = static_cast<terrain::TerrainKind>(env_index);
  ProblemSpec spec = env == terrain::TerrainKind::kFlat ? flat_spec() : pallet_spec(env);
  spec.horizon = env == terrain::TerrainKind::kFlat ? 2.0 : 3.0;  // smaller: dense FD is O(n^2 m)
  spec.steps = 8;
  spec.variant = static_cast<Variant>(variant_index);
  spec.costs = default_costs();
  spec.costs.swing_velocity = 0.01;  // off by default on the pallets; every term is checked
  const terrain::HeightMap map(env, {0.6, 0.1, 0.2}, 0.03);
  Formulation nlp(spec, robot(), map);
  Task task;
  task.start = Eigen::Vector3d(-0.3, 0.1, 0.2);
  task.goal = Eigen::Vector3d(0.7, 0.05, 0.1);
  nlp.set_task(task);
  std::mt19937 rng(11 + env_index * 3 + variant_index);
  for (int k = 0; k < 2; ++k) expect_derivatives_match(nlp, rng);
}

INSTANTIATE_TEST_SUITE_P(AllEnvsAndVariants, FormulationDerivativeTest,
                         ::testing::Combine(::testing::Values(0, 1, 2), ::testing::Values(0, 1, 2)));

// The step-edge cost counts the footholds a plan chooses, not the ones the task fixes (the first
// stance of each foot): moving a fixed foothold onto an edge leaves it unchanged, moving a free
// one there raises it.
TEST(FormulationTest, EdgeCostLeavesOutTheFootholdsTheTaskFixes) {
  const terrain::PalletPose pallet{};
  const terrain::HeightMap map(terrain::TerrainKind::kSinglePallet, pallet);
  const ProblemSpec spec = scenario_spec(terrain::TerrainKind::kSinglePallet, true);
  ASSERT_GT(spec.costs.edge, 0.0);
  Formulation nlp(spec, robot(), map);
  nlp.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, {-1.0, 0.0, 0.0}, pallet));
  Eigen::VectorXd x(nlp.num_variables());
  nlp.heuristic(x);
  int edge = -1;
  for (int t = 0; t < nlp.num_cost_terms(); ++t) {
    if (nlp.cost_term_name(t) == "edge") edge = t;
  }
  ASSERT_GE(edge, 0);
  // The footholds' x, y slots: fixed (bounds equal) or free; pairs in layout order.
  std::vector<int> fixed;
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  for (int i = 0; i + 1 < nlp.num_variables(); ++i) {
    if (category[i] != VariableCategory::kFoot || category[i + 1] != VariableCategory::kFoot) continue;
    const bool fx = nlp.x_lower()[i] == nlp.x_upper()[i], fy = nlp.x_lower()[i + 1] == nlp.x_upper()[i + 1];
    if (fx && fy) fixed.push_back(i);
  }
  ASSERT_EQ(fixed.size(), 4u);  // one per foot
  const double base = nlp.cost_term(edge, x.data(), nullptr);
  // A point on the pallet's near edge, on the line y = 0.
  double edge_x = 0.0, nearest = 1e9;
  for (double u = -1.0; u <= 1.0; u += 0.001) {
    const double d = map.edge_distance(u, 0.0);
    if (d < nearest) {
      nearest = d;
      edge_x = u;
    }
  }
  ASSERT_LT(nearest, 1e-3);
  auto moved_to_edge = [&](int i) {
    Eigen::VectorXd y = x;
    y[i] = edge_x;
    y[i + 1] = 0.0;
    return nlp.cost_term(edge, y.data(), nullptr);
  };
  for (int i : fixed) EXPECT_DOUBLE_EQ(moved_to_edge(i), base) << "fixed foothold at variable " << i;
  // Free footholds count: moving one onto the edge raises the cost (every adjacent pair of foot
  // variables is tried; swing apexes and the mixed pairs leave it, so only a floor is checked).
  int raised = 0;
  for (int i = 0; i + 1 < nlp.num_variables(); ++i) {
    if (category[i] != VariableCategory::kFoot || category[i + 1] != VariableCategory::kFoot) continue;
    if (std::find(fixed.begin(), fixed.end(), i) != fixed.end()) continue;
    if (moved_to_edge(i) > base + 10.0) ++raised;
  }
  EXPECT_GE(raised, spec.steps);  // one foothold per step at least
}

// A guess whose base orientation is off by 0.05 (every node's values and rates, as a regression's
// error at a corner task): clamped to the task's fixed start and goal states it jumps between
// them and the next nodes; eased into them first, the error fades and the orientation costs less.
// Nothing else moves, a guess that meets the fixed states is left as it is, nothing allocates.
TEST(FormulationTest, EaseIntoFixedBaseStatesFadesAnOffsetInsteadOfJumping) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  const terrain::PalletPose pallet{};
  const terrain::HeightMap map(terrain::TerrainKind::kSinglePallet, pallet);
  Formulation nlp(scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), map);
  nlp.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, {-1.0, 0.3, 0.4}, pallet));
  Eigen::VectorXd x(nlp.num_variables());
  nlp.heuristic(x);
  Eigen::VectorXd same = x;
  {
    core::AllocationScope scope;
    nlp.ease_into_fixed_base_states(same, 0.3);
    EXPECT_EQ(scope.count(), 0);
  }
  EXPECT_EQ((same - x).lpNorm<Eigen::Infinity>(), 0.0);
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  Eigen::VectorXd off = x;
  for (int i = 0; i < off.size(); ++i) {
    if (category[i] == VariableCategory::kBaseAngular) off[i] += 0.05;
  }
  Eigen::VectorXd eased = off;
  nlp.ease_into_fixed_base_states(eased, 0.3);
  const auto clamp = [&](Eigen::VectorXd v) { return Eigen::VectorXd(v.cwiseMax(nlp.x_lower()).cwiseMin(nlp.x_upper())); };
  const Eigen::VectorXd clamped_only = clamp(off), clamped_eased = clamp(eased);
  // The clamp moves only the fixed states themselves.
  for (int i = 0; i < x.size(); ++i) {
    if (clamped_eased[i] != eased[i]) {
      EXPECT_EQ(nlp.x_lower()[i], nlp.x_upper()[i]) << i;
    }
  }
  int angular = -1;
  for (int t = 0; t < nlp.num_cost_terms(); ++t) {
    if (nlp.cost_term_name(t) == "base_angular_velocity") angular = t;
  }
  ASSERT_GE(angular, 0);
  const double jump = nlp.cost_term(angular, clamped_only.data(), nullptr);
  const double faded = nlp.cost_term(angular, clamped_eased.data(), nullptr);
  EXPECT_LT(faded, 0.5 * jump) << jump << " -> " << faded;
  int moved = 0;
  for (int i = 0; i < x.size(); ++i) {
    if (category[i] != VariableCategory::kBaseAngular) {
      EXPECT_EQ(eased[i], off[i]) << i;
    } else if (eased[i] != off[i]) {
      ++moved;
    }
  }
  EXPECT_GT(moved, 0);
  EXPECT_THROW(nlp.ease_into_fixed_base_states(eased, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace stride::nlp
