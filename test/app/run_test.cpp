// build/stride itself, run as a user runs it: the verbs' exit codes and messages, and the stand
// scenario end to end on the simulation target (CAN loopback, ODE), judged by its JSON report.
#include <gtest/gtest.h>

#include "stride_cli.hpp"
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::string log_root() {
  const auto dir = std::filesystem::temp_directory_path() / "stride_run_test";
  std::filesystem::create_directories(dir);
  return dir.string();
}

TEST(CheckVerbTest, AcceptsTheShippedBoard) {
  const Output o = run_stride("check --board boards/anymal_c --calib calib/anymal_c_sim");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_NE(o.out.find("30.229 kg"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("can3"), std::string::npos) << o.out;
}

TEST(CheckVerbTest, RejectsABadBoardNamingFileKeyAndValue) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "stride_check_bad_board";
  fs::remove_all(dir);
  fs::copy("boards/anymal_c", dir);
  std::string yaml = read_file((dir / "board.yaml").string());
  const auto at = yaml.find("control_rate_hz: 400");
  ASSERT_NE(at, std::string::npos);
  yaml.replace(at, 20, "control_rate_hz: 40000");
  std::ofstream((dir / "board.yaml").string()) << yaml;
  const Output o = run_stride("check --board " + dir.string());
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.out.find("board.yaml"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("control_rate_hz"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("40000"), std::string::npos) << o.out;
}

TEST(CliTest, EveryVerbHasHelpAndBadOptionsExitTwo) {
  for (const char* verb : {"run", "check", "bench", "sim-serve"}) {
    const Output help = run_stride(std::string(verb) + " --help");
    EXPECT_EQ(help.exit_code, 0) << verb;
    EXPECT_NE(help.out.find("usage: stride"), std::string::npos) << verb;
    const Output bad = run_stride(std::string(verb) + " --no-such-option");
    EXPECT_EQ(bad.exit_code, 2) << verb;
    EXPECT_NE(bad.out.find("--no-such-option"), std::string::npos) << bad.out;
  }
  const Output fault = run_stride("run --fault drive-silent:XX_KFE@6");
  EXPECT_EQ(fault.exit_code, 2);
  EXPECT_NE(fault.out.find("unknown joint 'XX_KFE'"), std::string::npos) << fault.out;
}

Output run_json(const std::string& args) {
  return run_stride("run --json --log-root " + log_root() + " " + args);
}

void expect_clean_loop(const Output& o) {
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0") << o.out;
  EXPECT_EQ(json_value(o.out, "heap_frees_in_loop"), "0");
  EXPECT_EQ(json_value(o.out, "alloc_hooks_linked"), "true");
}

TEST(StandScenarioTest, StandsUpOverCanAndHoldsWithJointPd) {
  const Output o = run_json("--scenario stand --controller pd --duration 12 --seed 3");
  ASSERT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "success"), "true");
  EXPECT_EQ(json_value(o.out, "fell"), "false");
  EXPECT_EQ(json_value(o.out, "final_state"), "STAND");
  EXPECT_EQ(json_value(o.out, "state_source"), "none") << "joint PD needs no base state";
  EXPECT_LT(std::abs(json_number(o.out, "base_height_error_m")), 0.02) << o.out;
  EXPECT_EQ(json_value(o.out, "timeouts"), "0");
  EXPECT_LE(json_number(o.out, "joint_limit_excess_rad"), 0.0) << "standing stays inside the limits";
  expect_clean_loop(o);
  const std::string dir = json_value(o.out, "log_dir");
  ASSERT_TRUE(std::filesystem::exists(dir + "/can.log")) << dir;
  ASSERT_TRUE(std::filesystem::exists(dir + "/run.csv"));
  ASSERT_TRUE(std::filesystem::exists(dir + "/report.json"));
  // candump format: (seconds.micro) ifname ID#DATA
  const std::string can = read_file(dir + "/can.log");
  EXPECT_TRUE(std::regex_search(can, std::regex(R"(^\(\d{10}\.\d{6}\) can0 [0-9A-F]{3}#[0-9A-F]{16}\n)")))
      << can.substr(0, 200);
  // Every frame sent and received is in the log, none dropped.
  EXPECT_EQ(json_number(o.out, "log_lines"),
            json_number(o.out, "frames_tx") + json_number(o.out, "frames_rx"));
  EXPECT_EQ(json_value(o.out, "log_lines_dropped"), "0");
}

// Detected after the board's reply_timeout_ticks (5: 12.5 ms, half the drives' own CAN watchdog),
// then DAMP; at the end the drives leave motor mode, all but the dead one confirming it.
TEST(StandScenarioTest, SilentDriveIsDetectedWithinFiveTicksAndDamps) {
  const Output o = run_json("--scenario stand --duration 9 --fault drive-silent:LF_KFE@6");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "DAMP");
  EXPECT_EQ(json_value(o.out, "kind"), "drive_timeout");
  EXPECT_EQ(json_value(o.out, "joint"), "LF_KFE");
  EXPECT_EQ(json_value(o.out, "bus"), "can0");
  const double delay = json_number(o.out, "detection_delay_ticks");
  EXPECT_GE(delay, 0.0);
  EXPECT_LE(delay, 5.0) << o.out;
  EXPECT_EQ(json_value(o.out, "from_state"), "DAMP") << o.out;
  EXPECT_EQ(json_value(o.out, "end_state"), "OFF") << o.out;
  EXPECT_NE(o.out.find("\"exit_unconfirmed\": [\"LF_KFE\"]"), std::string::npos) << o.out;
  // Its knee gives way: the base sinks below the board's collapsed height, not tilted over, and
  // is not at a controlled rest.
  EXPECT_EQ(json_value(o.out, "collapsed"), "true") << o.out;
  EXPECT_EQ(json_value(o.out, "fell"), "false") << o.out;
  EXPECT_EQ(json_value(o.out, "rest"), "false") << o.out;
  // The controlled joints settle inside their limits (the dead drive's joint is passive).
  EXPECT_LE(json_number(o.out, "joint_limit_excess_rad"), 0.01) << o.out;
  EXPECT_LE(json_number(o.out, "joint_stop_excess_rad"), 0.01) << o.out;
  expect_clean_loop(o);
}

TEST(StandScenarioTest, GarbageFramesAreCountedAndChangeNothing) {
  const Output clean = run_json("--scenario stand --controller pd --duration 6 --seed 5");
  const Output dirty =
      run_json("--scenario stand --controller pd --duration 6 --seed 5 --fault garbage-frames");
  EXPECT_EQ(dirty.exit_code, 0) << dirty.out;
  EXPECT_GT(json_number(dirty.out, "errors"), 0.0) << dirty.out;
  EXPECT_EQ(json_value(clean.out, "errors"), "0");
  // The controller saw exactly what it sees without the garbage.
  EXPECT_EQ(read_file(json_value(clean.out, "log_dir") + "/run.csv"),
            read_file(json_value(dirty.out, "log_dir") + "/run.csv"));
}

TEST(StandScenarioTest, SameSeedGivesByteIdenticalLogsAndAnotherSeedDoesNot) {
  const std::string args = "--controller pd --duration 3 --drop-rate 0.02 --seed ";
  const Output a = run_json(args + "11");
  const Output b = run_json(args + "11");
  const Output c = run_json(args + "12");
  const std::string da = json_value(a.out, "log_dir"), db = json_value(b.out, "log_dir");
  ASSERT_NE(da, db) << "each run gets its own directory";
  EXPECT_EQ(read_file(da + "/run.csv"), read_file(db + "/run.csv"));
  EXPECT_EQ(read_file(da + "/can.log"), read_file(db + "/can.log"));
  EXPECT_FALSE(read_file(da + "/can.log").empty());
  EXPECT_NE(read_file(da + "/can.log"), read_file(json_value(c.out, "log_dir") + "/can.log"))
      << "the seed drives the reply drops";
}

TEST(WbcScenarioTest, HoldsTheStanceAndRidesOutALateralPushWithoutAStep) {
  const Output o = run_json("--scenario stand --duration 8 --fault push:80N@4");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "WBC");
  EXPECT_EQ(json_value(o.out, "state_source"), "estimator") << "the robot's own estimate, by default";
  EXPECT_LT(std::abs(json_number(o.out, "base_height_error_m")), 0.02) << o.out;
  EXPECT_LE(json_number(o.out, "foot_slip_max_m"), 0.02) << o.out;
  expect_clean_loop(o);
}

TEST(WbcScenarioTest, TracksTheBaseSwayWithinOneCentimetreAndOneDegree) {
  const Output o = run_json("--scenario sway --duration 12");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_LT(json_number(o.out, "base_pos_rms_m"), 0.01) << o.out;
  EXPECT_LT(json_number(o.out, "base_rot_rms_deg"), 1.0) << o.out;
  EXPECT_EQ(json_value(o.out, "wbc_qp_failures"), "0");
  expect_clean_loop(o);
}

TEST(WbcScenarioTest, TrotsInPlaceForTenSecondsWithinThreeCentimetres) {
  const Output o = run_json("--scenario trot_in_place --duration 15");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "fell"), "false");
  EXPECT_LE(json_number(o.out, "trot_height_deviation_m"), 0.03) << o.out;
  // Both two- and four-foot stance phases happened and were timed.
  EXPECT_NE(o.out.find("\"stance_feet\": 2"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("\"stance_feet\": 4"), std::string::npos);
  expect_clean_loop(o);
  // run.csv logs each leg's contact phase: "-" outside WBC, and every leg swings and stands.
  std::istringstream csv(read_file(json_value(o.out, "log_dir") + "/run.csv"));
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  ASSERT_NE(line.find(",state,phase_LF,phase_RF,phase_LH,phase_RH,f_LF_x,f_LF_y,f_LF_z"),
            std::string::npos) << line;
  // The state's column, from the header: the phases and forces follow it.
  std::size_t state_column = 0;
  {
    std::stringstream header(line);
    std::size_t k = 0;
    for (std::string c; std::getline(header, c, ','); ++k) {
      if (c == "state") state_column = k;
    }
  }
  ASSERT_GT(state_column, 0u) << line;
  std::array<std::set<std::string>, 4> seen;
  std::array<double, 4> max_fz{};
  std::set<std::string> outside;
  while (std::getline(csv, line)) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
    ASSERT_GE(cells.size(), state_column + 17) << line;
    const std::size_t first_phase = state_column + 1;  // 4 phases, then 4 x 3 force components
    const std::string& state = cells[state_column];
    for (int leg = 0; leg < 4; ++leg) {
      const std::string& phase = cells[first_phase + leg];
      (state == "WBC" ? seen[leg] : outside).insert(phase);
      // The planned contact force: the foot's share of the weight in stance, none in swing.
      const double fz = std::stod(cells[first_phase + 4 + 3 * leg + 2]);
      if (phase == "swing") {
        EXPECT_EQ(fz, 0.0) << line;
      }
      if (phase == "stance" && state == "WBC") max_fz[leg] = std::max(max_fz[leg], fz);
    }
  }
  EXPECT_EQ(outside, std::set<std::string>{"-"});
  for (int leg = 0; leg < 4; ++leg) {
    EXPECT_TRUE(seen[leg].count("swing") && seen[leg].count("stance")) << "leg " << leg;
    EXPECT_GT(max_fz[leg], 50.0) << "leg " << leg;  // some of the robot's weight (~500 N)
  }
}

// A plan that is not converged and feasible is never walked: with a kinematic box of zero size
// no plan exists, and the robot holds its stance under the whole-body controller, no fault, with
// the refusal in the report.
TEST(WbcScenarioTest, AnUnwalkablePlanIsRefusedAndTheStanceHeld) {
  const Output o = run_json("--scenario flat --box 0,0,0 --duration 6");
  EXPECT_EQ(o.exit_code, 1) << o.out;
  EXPECT_EQ(json_value(o.out, "failure"), "the plan did not converge") << o.out;
  EXPECT_EQ(json_value(o.out, "walked"), "false") << o.out;
  EXPECT_NE(json_value(o.out, "refused").find("not walkable"), std::string::npos) << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "WBC");
  EXPECT_NE(o.out.find("\"faults\": []"), std::string::npos) << o.out;
  EXPECT_LE(json_number(o.out, "foot_slip_max_m"), 0.02) << o.out;
  expect_clean_loop(o);
}

TEST(WbcScenarioTest, TracksAnOptimizedFlatGroundTrotToTheGoal) {
  const Output o = run_json("--scenario flat --task -1.5,0,0 --duration 9");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_NE(o.out.find("\"status\": \"converged\""), std::string::npos) << o.out;
  EXPECT_LE(json_number(o.out, "goal_error_m"), 0.10) << o.out;
  // It walked there: the base ends 1.5 m from where it stood.
  EXPECT_NEAR(json_number(o.out, "base_drift_m"), 1.5, 0.1) << o.out;
  EXPECT_EQ(json_value(o.out, "wbc_qp_failures"), "0");
  EXPECT_EQ(json_value(o.out, "final_state"), "WBC");
  expect_clean_loop(o);
}

// The learned plan of a flat task (x, y, yaw) walks to its goal with the named run-report counter
// engaged.
void expect_walks_with(double x, double y, double yaw, const std::string& counter) {
  char task[64];
  std::snprintf(task, sizeof task, "%.2f,%.2f,%.2f", x, y, yaw);
  const Output o = run_json(std::string("--scenario flat --task ") + task + " --init learned");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "WBC") << o.out;
  EXPECT_GT(json_number(o.out, counter), 0) << o.out;
  EXPECT_NEAR(json_number(o.out, "base_drift_m"), std::hypot(x, y), 0.1) << o.out;
  expect_clean_loop(o);
}

// A plan whose front swing foot lands at a corner of the kinematic box, 0.58 m from its hip (full
// reach 0.57 m): its reference is held within reach (knee 0.5 rad from straight), so the knee is
// not driven into its limit (without the limit: joint_limit RF_KFE at 5.4 s, DAMP), and the
// robot walks to the goal.
TEST(WbcScenarioTest, KeepsASwingFootPlannedBeyondTheLegsReachWithinIt) {
  expect_walks_with(-1.47, -0.04, 0.44, "reach_limited_ticks");
}

// A plan whose right front foot lands 0.58 m from its hip and then raises the base (0.516 ->
// 0.543 m) while that leg stands: the base reference is held down by the leg's excess over its
// reach, so the stance knee does not straighten into its limit (without: joint_limit RF_KFE at
// 7.09 s, DAMP), and the robot walks to the goal.
TEST(WbcScenarioTest, HoldsTheBaseDownWhileAStanceLegIsStretchedPastItsReach) {
  expect_walks_with(-1.30, 0.64, -0.45, "base_lowered_ticks");
}

// The same walk planned from the shipped learned initializer (weights/trot_flat.bin): the
// projection of its guess is the plan, in far fewer iterations than the heuristic's solve.
TEST(WbcScenarioTest, TracksAPlanFromTheLearnedInitializer) {
  const Output o = run_json("--scenario flat --task -1.0,0,0.2 --duration 9 --init learned");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "init"), "learned") << o.out;
  EXPECT_NE(o.out.find("\"status\": \"converged\""), std::string::npos) << o.out;
  EXPECT_LE(json_number(o.out, "iterations"), 40) << o.out;  // the heuristic's solve takes ~90
  EXPECT_LE(json_number(o.out, "goal_error_m"), 0.10) << o.out;
  EXPECT_EQ(json_value(o.out, "wbc_qp_failures"), "0");
  expect_clean_loop(o);
}

// The robot target runs the whole-body controller on its estimator (here it stops at the CAN
// sockets: this kernel has none); the simulator's truth is refused there.
TEST(WbcScenarioTest, RobotTargetRunsTheWbcOnItsEstimatorOnly) {
  const Output truth = run_stride("run --target robot --scenario sway --state-source sim_truth");
  EXPECT_EQ(truth.exit_code, 2) << truth.out;
  EXPECT_NE(truth.out.find("the robot has no simulator"), std::string::npos) << truth.out;
  const Output o = run_stride("run --target robot --scenario sway");
  EXPECT_NE(o.exit_code, 2) << "past the options: " << o.out;
  EXPECT_NE(o.out.find("no CAN support"), std::string::npos) << o.out;
}

// A silent IMU is a fault within a few samples: DAMP, named in the report.
TEST(WbcScenarioTest, ASilentImuIsAFault) {
  const Output o = run_json("--scenario stand --duration 8 --fault imu-silent@6");
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "DAMP") << o.out;
  EXPECT_NE(o.out.find("\"kind\": \"imu_silent\""), std::string::npos) << o.out;
  EXPECT_LT(json_number(o.out, "detected_at_s"), 6.02) << o.out;
}

// Every whole-body scenario on the estimator and on the simulator's truth succeeds, and the
// estimate stays within 1 cm and a quarter of a degree of the truth standing.
TEST(WbcScenarioTest, TheEstimatorKeepsTheStanceAsTheTruthDoes) {
  for (const char* source : {"estimator", "sim_truth"}) {
    const Output o = run_json(std::string("--scenario stand --duration 8 --state-source ") + source);
    EXPECT_EQ(o.exit_code, 0) << o.out;
    EXPECT_EQ(json_value(o.out, "state_source"), source);
  }
  const Output o = run_json("--scenario stand --duration 8");
  EXPECT_LT(json_number(o.out, "position_drift_m"), 0.01) << o.out;  // the filter's, first
  EXPECT_LT(json_number(o.out, "roll_pitch_max_deg"), 0.2) << o.out;
  EXPECT_EQ(json_value(o.out, "status"), "running") << o.out;
}

}  // namespace

// A low-friction patch (mu 0.1, 8 cm about LF's fourth foothold of the flat walk, seed 1): the
// foot slides on it while the gait says stance; the filter's gating leaves it out (speed-refused
// measurements and re-anchors well above the dry walk's) and the estimate recovers: at the end
// of the walk within the walking goals (docs/estimator.md, "Slip").
TEST(WbcScenarioTest, TheFilterLeavesASlippingFootOutAndTheEstimateRecovers) {
  // Open loop: the patch lies under a foothold of the plan as first made (a replan's footholds
  // may move off it).
  const Output dry = run_json("--scenario flat --seed 1 --replan off");
  const Output icy = run_json("--scenario flat --seed 1 --replan off --slip-patch 1.495,0.21,0.08,0.1");
  ASSERT_EQ(icy.exit_code, 0) << icy.out;
  EXPECT_EQ(json_value(icy.out, "success"), "true") << icy.out;
  EXPECT_GE(json_number(icy.out, "stance_slide_max_m"), 0.08) << "the foot slid on the patch: " << icy.out;
  EXPECT_GE(json_number(icy.out, "reanchors"), json_number(dry.out, "reanchors") + 4) << icy.out << dry.out;
  EXPECT_GE(json_number(icy.out, "slip_refused"), json_number(dry.out, "slip_refused") + 30) << icy.out;
  EXPECT_LE(json_number(icy.out, "position_drift_m"), 0.015) << "1 % of the 1.5 m walk: " << icy.out;
  EXPECT_LE(json_number(icy.out, "roll_pitch_max_deg"), 0.2) << icy.out;
  EXPECT_LE(json_number(icy.out, "velocity_rms_m_s"), 0.03) << icy.out;
}
