// Replanning on the executed plan's time axis: a replan with nothing changed gives the plan back,
// one after a stance foot moved converges and meets the executed plan at the hand-over.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "../nlp/anymal_robot.hpp"
#include "stride/planner/planner.hpp"

namespace stride::planner {
namespace {

struct Case {
  terrain::TerrainKind env;
  Eigen::Vector3d task;
};

// The largest difference of two plans on [0, t_h] (every 10 ms): base and feet.
double prefix_difference(nlp::Formulation& nlp, const Eigen::VectorXd& a, const Eigen::VectorXd& b, double t_h,
                         const std::array<bool, 4>& skip = {}) {
  double d = 0.0;
  for (double t = 0.0; t <= t_h + 1e-9; t += 0.01) {
    const PlanJump j = plan_jump(nlp, a, b, t, skip);
    d = std::max({d, j.position, j.angle, j.foot});
  }
  return d;
}

class ReplanTest : public ::testing::TestWithParam<Case> {};

TEST_P(ReplanTest, NothingChangedGivesThePlanBackAndAMovedStanceFootStaysContinuous) {
  PlannerConfig config;
  config.env = GetParam().env;
  config.init = Init::kLearned;
  Planner planner(config, nlp::test_support::anymal_robot());
  const nlp::SolveResult& first = planner.plan(GetParam().task);
  ASSERT_TRUE(planner.walkable(first));
  const Eigen::VectorXd x = first.x;
  nlp::Formulation& nlp = planner.problem();

  ReplanInput in;
  in.now_s = 1.3;
  in.handover_s = 1.5;
  const nlp::SolveResult& same = planner.replan(x, in);
  std::printf("replan, nothing changed: %s, %d iterations, %.1f ms, cost %.4f (plan %.4f)\n",
              nlp::status_name(same.status), same.iterations, same.solve_ms, same.cost, first.cost);
  EXPECT_TRUE(planner.walkable(same));
  EXPECT_LE(same.iterations, 30);
  EXPECT_LT(prefix_difference(nlp, x, same.x, in.handover_s), 1e-9);
  const Eigen::VectorXd same_x = same.x;
  // Nothing changed: the rest of the plan moves little.
  double after = 0.0;
  for (double t = in.handover_s; t <= nlp.spec().horizon; t += 0.01) {
    after = std::max(after, plan_jump(nlp, x, same_x, t).position);
  }
  std::printf("  base after the hand-over moved at most %.4f m\n", after);
  EXPECT_LT(after, 0.05);

  // A foot in stance at now and past the hand-over, measured 3 cm off its planned foothold.
  const nlp::State s_now = nlp.sample(x.data(), in.now_s), s_h = nlp.sample(x.data(), in.handover_s);
  int moved = -1;
  for (int f = 0; f < 4 && moved < 0; ++f) {
    if (s_now.contact[f] && s_h.contact[f]) moved = f;
  }
  ASSERT_GE(moved, 0);
  in.stance[moved] = true;
  in.foot[moved] = s_now.foot[moved] + Eigen::Vector3d(0.03, -0.02, 0.0);
  const nlp::SolveResult& r = planner.replan(x, in);
  std::printf("replan, foot %d 3.6 cm off: %s, %d iterations, %.1f ms\n", moved, nlp::status_name(r.status),
              r.iterations, r.solve_ms);
  EXPECT_TRUE(planner.walkable(r));
  std::array<bool, 4> skip{};
  skip[moved] = true;
  const PlanJump j = plan_jump(nlp, x, r.x, in.handover_s, skip);
  std::printf("  at the hand-over: base %.2g m, %.2g m/s, %.2g rad; feet %.2g m\n", j.position, j.velocity,
              j.angle, j.foot);
  EXPECT_LT(prefix_difference(nlp, x, r.x, in.handover_s, skip), 1e-9);
  EXPECT_LT(j.velocity, 1e-9);
  EXPECT_LT(j.angular_rate, 1e-9);
  EXPECT_NEAR((nlp.sample(r.x.data(), in.handover_s).foot[moved] - in.foot[moved]).norm(), 0.0, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(
    Terrains, ReplanTest,
    ::testing::Values(Case{terrain::TerrainKind::kFlat, Eigen::Vector3d(-1.0, 0.3, 0.2)},
                      Case{terrain::TerrainKind::kDoublePallet, Eigen::Vector3d(-1.0, 0.1, 0.1)}));

}  // namespace
}  // namespace stride::planner
