// Replanning while walking, end to end (docs/replanning.md): the replans take over without a jump
// of the controller's reference, the control thread allocates nothing while it takes them, a
// replan that does not converge leaves the plan in force, and --replan off walks as before.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "stride_cli.hpp"

namespace {

std::string log_root() {
  const auto dir = std::filesystem::temp_directory_path() / "stride_replan_test";
  std::filesystem::create_directories(dir);
  return dir.string();
}

Output run_json(const std::string& args) {
  return run_stride("run --json --log-root " + log_root() + " " + args);
}

TEST(ReplanScenarioTest, ReplansTakeOverWithoutAJumpAndWithoutAllocating) {
  const Output o = run_json("--scenario flat --init learned --task -1.0,0.3,0.2 --seed 3");
  ASSERT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "success"), "true") << o.out;
  // 5 Hz over the 3.5 s plan, the last 0.5 s left out.
  EXPECT_GE(json_number(o.out, "requests"), 14) << o.out;
  EXPECT_EQ(json_number(o.out, "published"), json_number(o.out, "requests")) << o.out;
  EXPECT_EQ(json_number(o.out, "taking_over"), json_number(o.out, "published")) << o.out;
  EXPECT_LT(json_number(o.out, "max_reference_jump_m"), 1e-6) << o.out;
  EXPECT_LT(json_number(o.out, "max_reference_jump_rad"), 1e-5) << o.out;
  EXPECT_LT(json_number(o.out, "max_reference_velocity_jump_m_s"), 0.01) << o.out;
  EXPECT_LT(json_number(o.out, "max_swing_foot_jump_m"), 0.005) << o.out;
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0") << o.out;
  EXPECT_EQ(json_value(o.out, "heap_frees_in_loop"), "0") << o.out;
}

TEST(ReplanScenarioTest, AReplanThatDoesNotConvergeLeavesThePlanInForce) {
  // One iteration: the replans that need more (a foot measured off its plan) are refused.
  const Output o = run_json("--scenario flat --init learned --task -1.0,0.3,0.2 --seed 3 --replan-iterations 1");
  ASSERT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "success"), "true") << o.out;
  EXPECT_GT(json_number(o.out, "refused_total"), 0) << o.out;
  EXPECT_NE(o.out.find("\"not walkable: max_iter\""), std::string::npos) << o.out;
  EXPECT_EQ(json_number(o.out, "taking_over"), json_number(o.out, "published")) << o.out;
  EXPECT_EQ(json_number(o.out, "requests"),
            json_number(o.out, "published") + json_number(o.out, "refused_total"))
      << o.out;
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0") << o.out;
}

TEST(ReplanScenarioTest, OffRequestsNothing) {
  const Output o = run_json("--scenario flat --init learned --task -1.0,0.3,0.2 --seed 3 --replan off");
  ASSERT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "success"), "true") << o.out;
  EXPECT_EQ(json_number(o.out, "requests"), 0) << o.out;
  const Output bad = run_stride("run --scenario flat --replan sometimes");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_NE(bad.out.find("--replan"), std::string::npos) << bad.out;
}

}  // namespace
