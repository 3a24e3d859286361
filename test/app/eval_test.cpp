// stride eval, the paper's Fig. 7 as a suite: a slice of it (three flat tasks, the learned
// initializer capped at 5 iterations) walks every task, resumes without walking again, draws
// fig7.png, and refuses the seed the shipped net was trained on, a disturbance it cannot apply
// and a second suite in a directory another one writes.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "stride_cli.hpp"

namespace {

TEST(EvalTest, AFlatSliceWalksEveryTaskAndResumes) {
  const std::string out = ::testing::TempDir() + "stride_eval_flat";
  std::filesystem::remove_all(out);
  const std::string args = "eval --env flat --tasks 3 --seed 1001 --iterations 5 --init learned --jobs 2 --json --out " + out;
  const Output first = run_stride(args);
  ASSERT_EQ(first.exit_code, 0) << first.out;
  EXPECT_EQ(json_value(first.out, "runs"), "3") << first.out;
  EXPECT_EQ(json_value(first.out, "successes"), "3") << first.out;
  EXPECT_TRUE(std::filesystem::exists(out + "/fig7.png"));
  EXPECT_TRUE(std::filesystem::exists(out + "/eval.json"));
  const Output again = run_stride(args);
  EXPECT_EQ(again.exit_code, 0) << again.out;
  EXPECT_NE(again.out.find("already in"), std::string::npos) << again.out;
  EXPECT_EQ(json_value(again.out, "successes"), "3") << again.out;
}

// A second suite writing into a directory another one holds is refused, saying which.
TEST(EvalTest, OneSuiteAtATimePerDirectory) {
  const std::string out = ::testing::TempDir() + "stride_eval_locked";
  std::filesystem::remove_all(out);
  std::filesystem::create_directories(out);
  const int fd = ::open((out + "/.lock").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const Output o = run_stride("eval --env flat --tasks 1 --iterations 5 --init learned --out " + out);
  ::close(fd);
  EXPECT_EQ(o.exit_code, 1) << o.out;
  EXPECT_NE(o.out.find("another stride eval"), std::string::npos) << o.out;
  EXPECT_FALSE(std::filesystem::exists(out + "/eval.json"));
}

TEST(EvalTest, RefusesTheNetsTrainingSeed) {
  const Output o = run_stride("eval --env single_pallet --tasks 1 --seed 47 --out " + ::testing::TempDir() + "stride_eval_47");
  EXPECT_EQ(o.exit_code, 2) << o.out;
  EXPECT_NE(o.out.find("held-out"), std::string::npos) << o.out;
}

// A disturbance the terrain or the obstacle source cannot carry is refused, naming it.
TEST(EvalTest, RefusesDisturbancesItCannotApply) {
  const std::string out = " --out " + ::testing::TempDir() + "stride_eval_refused";
  for (const std::string& args : {std::string("eval --env flat --disturbances wet_box"),
                                  std::string("eval --env double_pallet --disturbances none,sighting"),
                                  std::string("eval --env double_pallet --disturbances push,push"),
                                  std::string("eval --env double_pallet --disturbances wind")}) {
    const Output o = run_stride(args + out);
    EXPECT_EQ(o.exit_code, 2) << args << ": " << o.out;
    EXPECT_NE(o.out.find("--disturbances"), std::string::npos) << o.out;
  }
  for (const std::string& args : {std::string("eval --env flat --replan off,off"), std::string("eval --env flat --replan 50"),
                                  std::string("eval --env flat --replan 2.5")}) {
    const Output o = run_stride(args + out);
    EXPECT_EQ(o.exit_code, 2) << args << ": " << o.out;
    EXPECT_NE(o.out.find("--replan"), std::string::npos) << o.out;
  }
}

}  // namespace
