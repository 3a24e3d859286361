// Replanning on the executed plan's time axis: a replan with nothing changed gives the plan back,
// one after a stance foot moved converges and meets the executed plan at the hand-over; the
// planner thread's answers through the mailbox.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include <vector>

#include "../nlp/anymal_robot.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/planner/plan_mailbox.hpp"
#include "stride/planner/planner.hpp"
#include "stride/planner/planner_thread.hpp"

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

namespace stride::planner {
namespace {

// The planner thread's side: a replan asked for through the mailbox's slot (as the control thread
// asks, allocating nothing) comes back as a table equal to the plan in force up to the hand-over
// and marked with it; a replan of a plan the planner did not make is refused and leaves the
// mailbox's newest plan as it was.
TEST(ReplanThreadTest, AnswersThroughTheMailboxAndRefusesAPlanItDidNotMake) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  const double dt = 0.0025;
  PlanMailbox mailbox(dt);
  PlannerConfig config;
  config.init = Init::kLearned;
  Planner planner(config, nlp::test_support::anymal_robot());
  PlannerThread thread(planner, mailbox, Placement{Eigen::Vector3d(0.3, -0.2, 0.0), 0.1, 0.03});
  thread.request(Eigen::Vector3d(-1.0, 0.3, 0.2));
  mailbox.wait_answered();
  ASSERT_TRUE(mailbox.take());
  const std::uint32_t first = mailbox.plan().id();
  EXPECT_EQ(mailbox.plan().handover_s(), 0.0);
  // A copy of the first plan's base up to the hand-over (the take below hands its slot back).
  const double handover = 1.5;
  const int n = static_cast<int>(handover / dt);
  std::vector<Eigen::Vector3d> base(n + 1);
  for (int k = 0; k <= n; ++k) base[k] = mailbox.plan().at(k * dt).base_position;

  std::uint32_t id = 0;
  {
    core::AllocationScope scope;
    ReplanRequest& r = mailbox.replan_slot();
    r.executing = first;
    r.now_s = 1.3;
    r.handover_s = handover;
    r.stance = {};
    id = mailbox.request_replan();
    EXPECT_EQ(scope.count(), 0u) << "asking allocates nothing";
  }
  mailbox.wait_answered();
  {
    core::AllocationScope scope;
    EXPECT_EQ(mailbox.published_id(), id);
    ASSERT_TRUE(mailbox.take());
    EXPECT_EQ(scope.count(), 0u) << "taking allocates nothing";
  }
  const wbc::PlanTable& replan = mailbox.plan();
  EXPECT_EQ(replan.id(), id);
  EXPECT_EQ(replan.handover_s(), handover);
  double diff = 0.0;
  for (int k = 0; k <= n; ++k) diff = std::max(diff, (replan.at(k * dt).base_position - base[k]).norm());
  EXPECT_LT(diff, 1e-9);
  ReplanStats stats = thread.replan_stats();
  EXPECT_EQ(stats.requests, 1u);
  EXPECT_EQ(stats.published, 1u);

  // A plan in force the planner never made (its id unknown): refused, nothing published.
  mailbox.replan_slot().executing = 999;
  const std::uint32_t stranger = mailbox.request_replan();
  mailbox.wait_answered();
  EXPECT_NE(mailbox.published_id(), stranger);
  EXPECT_EQ(mailbox.published_id(), id);
  EXPECT_FALSE(mailbox.take()) << "the plan in force stays";
  stats = thread.replan_stats();
  EXPECT_EQ(stats.requests, 2u);
  EXPECT_EQ(stats.published, 1u);
  EXPECT_EQ(stats.refused.count("the plan in force is not one the planner made"), 1u);
}

}  // namespace
}  // namespace stride::planner
