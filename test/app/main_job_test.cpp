// The main job end to end, as `make run` runs it: the double pallet with its default task, the
// learned guess, the base state from the estimator, the boxes from the camera and replanning at
// 5 Hz. The report must say so, climb, and carry the timeline, the threads' latency table
// (timings themselves are the benchmarks', not asserted) and the picture.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "stride_cli.hpp"

namespace {

TEST(MainJobTest, TheDoublePalletClimbOnItsOwnSenses) {
  const std::string root = ::testing::TempDir() + "stride_main_job";
  std::filesystem::remove_all(root);
  const Output o = run_stride("run --scenario double_pallet --seed 1 --json --log-root " + root);
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "success"), "true") << json_value(o.out, "failure");
  EXPECT_EQ(json_value(o.out, "state_source"), "estimator");
  EXPECT_EQ(json_value(o.out, "source"), "apriltag");
  EXPECT_EQ(json_value(o.out, "init"), "learned");
  EXPECT_EQ(json_value(o.out, "status"), "converged");
  EXPECT_EQ(json_value(o.out, "feet_on_top"), "4");
  EXPECT_LT(json_number(o.out, "goal_error_m"), 0.10);
  EXPECT_LT(json_number(o.out, "planned_error_m"), 0.02);
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0");
  // Replanning while walking (5 Hz): every replan taken over, none late in lockstep, no jump.
  EXPECT_GT(json_number(o.out, "taking_over"), 10.0);
  EXPECT_EQ(json_value(o.out, "late"), "0");
  EXPECT_LT(json_number(o.out, "max_reference_jump_m"), 1e-3);
  // The phases in order, and the walk's events in theirs.
  std::size_t at = 0;
  for (const char* phase : {"INIT", "STAND_UP", "STAND", "WBC", "LOWERING", "EXITING", "OFF"}) {
    const std::size_t next = o.out.find(std::string("{\"phase\": \"") + phase + "\"", at);
    ASSERT_NE(next, std::string::npos) << phase << " missing or out of order";
    at = next;
  }
  const double seen = json_number(o.out, "first_tags_seen_s"), asked = json_number(o.out, "plan_requested_s"),
               wbc = json_number(o.out, "wbc_start_s"), walk = json_number(o.out, "walk_start_s");
  EXPECT_LE(seen, asked);
  EXPECT_LT(asked, wbc);
  EXPECT_LE(wbc, walk);
  // The threads' table: control, smoother, perception, planner.
  const std::string threads = o.out.substr(o.out.find("\"threads\""));
  for (const char* thread : {"\"control\"", "\"smoother\"", "\"perception\"", "\"planner\""}) {
    EXPECT_NE(threads.find(thread), std::string::npos) << thread;
  }
  EXPECT_NE(threads.find("\"missed_deadlines\""), std::string::npos);
  const std::string dir = json_value(o.out, "log_dir");
  for (const char* f : {"report.json", "run.csv", "can.log", "plot.png", "plan.csv", "imu.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  }
}

}  // namespace
