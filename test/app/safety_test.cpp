// Stopping safely, on real stride processes: a SIGINT or SIGTERM leads to the controlled stop
// and a whole run directory; every run ends lowered with each drive's exit confirmed; a stuck
// control thread is caught by the watchdog; hostile paths reach no shell; every fault is
// applied; options the target or scenario does not use are refused; lost replies are ridden out
// while a dead drive is still caught.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "stride_cli.hpp"

extern char** environ;

namespace stride {
namespace {

// build/stride with argv as given (no shell), its stdout and stderr into `out_file`.
pid_t spawn_stride(const std::vector<std::string>& args, const std::string& out_file) {
  std::vector<std::string> all{STRIDE_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

int wait_exit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1000 + WTERMSIG(status);
}

// This process's scratch directory (tests of other checkouts may run at the same time), removed
// when the tests end.
std::string scratch_root() { return ::testing::TempDir() + "stride_safety_" + std::to_string(::getpid()) + "/"; }

class ScratchCleanup : public ::testing::Environment {
 public:
  void TearDown() override { std::filesystem::remove_all(scratch_root()); }
};
const ::testing::Environment* const kScratchCleanup = ::testing::AddGlobalTestEnvironment(new ScratchCleanup);

Output run_argv(const std::vector<std::string>& args) {
  std::filesystem::create_directories(scratch_root());
  const std::string out = scratch_root() + "out.txt";
  Output o;
  const pid_t pid = spawn_stride(args, out);
  if (pid < 0) return o;
  o.exit_code = wait_exit(pid);
  o.out = read_file(out);
  return o;
}

// A fresh path under this process's scratch root (the root made, the path itself not).
std::string scratch(const std::string& name) {
  std::filesystem::create_directories(scratch_root());
  const std::string dir = scratch_root() + name;
  std::filesystem::remove_all(dir);
  return dir;
}

// A long run, signalled once it walks: the stop lowers the robot, every drive confirms leaving
// motor mode, the run directory is whole, and the exit status names the signal.
void expect_signal_stops_cleanly(int signal, int expected_exit, const char* name) {
  const std::string root = scratch(name);
  const std::string out = root + ".out";
  const pid_t pid = spawn_stride({"run", "--scenario", "stand", "--duration", "600", "--json", "--log-root", root}, out);
  ASSERT_GT(pid, 0);
  // Past the motor-mode handshake whatever the machine's load (the stand-up takes 4 s of simulated
  // time, well under a second of wall time on a quiet machine).
  std::this_thread::sleep_for(std::chrono::milliseconds(4000));
  ASSERT_EQ(::kill(pid, signal), 0);
  const int code = wait_exit(pid);
  const std::string o = read_file(out);
  EXPECT_EQ(code, expected_exit) << o;
  EXPECT_EQ(json_value(o, "stop_reason"), name) << o;
  const std::string from = json_value(o, "from_state");
  EXPECT_TRUE(from == "WBC" || from == "STAND" || from == "STAND_UP") << o;
  EXPECT_EQ(json_value(o, "lowered"), "true") << o;
  // Lowered to board.yaml's safety.rest_height_m (0.2 m) over its 2 s before leaving motor mode.
  EXPECT_NEAR(json_number(o, "rest_base_height_m"), 0.2, 0.02) << o;
  EXPECT_GE(json_number(o, "off_at_s") - json_number(o, "requested_at_s"), 2.0) << o;
  EXPECT_EQ(json_value(o, "rest"), "true") << o;
  EXPECT_EQ(json_value(o, "end_state"), "OFF") << o;
  EXPECT_NE(o.find("\"exit_unconfirmed\": []"), std::string::npos) << o;
  EXPECT_EQ(json_value(o, "heap_allocs_in_loop"), "0") << o;
  const std::string dir = json_value(o, "log_dir");
  ASSERT_FALSE(dir.empty()) << o;
  for (const char* f : {"report.json", "run.csv", "can.log", "plot.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  }
  // The CAN log ends with the exit frames (data FF..FF FD), every drive's reply after it.
  const std::string can = read_file(dir + "/can.log");
  EXPECT_NE(can.find("#FFFFFFFFFFFFFFFD"), std::string::npos);
  EXPECT_EQ(can.back(), '\n') << "the log is whole";
}

TEST(SafetyTest, SigintStopsWithTheControlledStopAndAWholeRunDirectory) {
  expect_signal_stops_cleanly(SIGINT, 130, "SIGINT");
}

TEST(SafetyTest, SigtermStopsWithTheControlledStopAndAWholeRunDirectory) {
  expect_signal_stops_cleanly(SIGTERM, 143, "SIGTERM");
}

// A control thread held up 0.3 s (as by a hung driver): caught by the watchdog (100 ms in
// board.yaml), a fault, DAMP, and the stop; the run fails and says so.
TEST(SafetyTest, TheWatchdogCatchesAStuckControlThread) {
  const Output o = run_argv({"run", "--scenario", "stand", "--duration", "6", "--realtime", "--json",
                             "--fault", "stall:0.3@5", "--log-root", scratch("watchdog")});
  EXPECT_EQ(o.exit_code, 1) << o.out;
  EXPECT_EQ(json_value(o.out, "stop_reason"), "watchdog") << o.out;
  EXPECT_NE(o.out.find("\"kind\": \"watchdog\""), std::string::npos) << o.out;
  EXPECT_EQ(json_value(o.out, "end_state"), "OFF") << o.out;
  EXPECT_EQ(json_value(o.out, "deadlines"), "wall_clock") << o.out;
  EXPECT_GE(json_number(o.out, "skipped_periods"), 100) << "0.3 s of periods passed in the stall";
}

// gnuplot gets argv, never a shell, and runs in the plot's directory: a log root and a plan
// directory with quotes and a command in their names run nothing.
TEST(SafetyTest, HostilePathsReachNoShell) {
  const std::string base = scratch("hostile");
  std::filesystem::create_directories(base);
  const std::string pwned = base + "/PWNED";
  const std::string evil = base + "/x';touch " + pwned + ";'\"$(touch " + pwned + ")\"";
  const Output run = run_argv({"run", "--scenario", "stand", "--controller", "pd", "--duration", "5", "--json",
                               "--log-root", evil});
  EXPECT_EQ(run.exit_code, 0) << run.out;
  int plotted = 0;  // (the report's log_dir has the quotes escaped: look in the directory itself)
  for (const auto& entry : std::filesystem::directory_iterator(evil)) {
    plotted += std::filesystem::exists(entry.path() / "plot.png");
  }
  EXPECT_EQ(plotted, 1) << run.out;
  const Output plan = run_argv({"plan", "--env", "flat", "--task", "-1,0,0", "--init", "learned", "--out", evil + "-plan"});
  EXPECT_EQ(plan.exit_code, 0) << plan.out;
  EXPECT_TRUE(std::filesystem::exists(evil + "-plan/plot.png")) << plan.out;
  EXPECT_FALSE(std::filesystem::exists(pwned)) << "a shell ran the path";
}

// Every --fault is applied and reported: two silent drives, each detected; 12 timed-out drives
// (replies 5 periods late) all listed.
TEST(SafetyTest, EveryFaultIsAppliedAndReported) {
  const Output o = run_argv({"run", "--scenario", "stand", "--duration", "8", "--json", "--log-root", scratch("faults"),
                             "--fault", "drive-silent:LF_KFE@5", "--fault", "drive-silent:RH_HFE@6"});
  EXPECT_EQ(o.exit_code, 0) << o.out;
  EXPECT_NE(o.out.find("\"joint\": \"LF_KFE\""), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("\"joint\": \"RH_HFE\""), std::string::npos) << o.out;
  const Output late = run_argv({"run", "--scenario", "stand", "--duration", "3", "--json", "--log-root",
                                scratch("late"), "--reply-delay", "5"});
  int timeouts = 0;
  for (std::size_t at = late.out.find("drive_timeout"); at != std::string::npos;
       at = late.out.find("drive_timeout", at + 1)) {
    ++timeouts;
  }
  EXPECT_EQ(timeouts, 12) << late.out;
  EXPECT_EQ(json_value(late.out, "faults_dropped"), "0") << late.out;
  const Output twice = run_argv({"run", "--fault", "drive-silent:LF_KFE@5", "--fault", "drive-silent:LF_KFE@6"});
  EXPECT_EQ(twice.exit_code, 2) << twice.out;
  EXPECT_NE(twice.out.find("made silent twice"), std::string::npos) << twice.out;
}

// A fault may be timed from the planned walk's start (--fault KIND@walk+SECONDS): a silent drive
// so timed is injected at the walk's start plus its offset and caught within 5 ticks, and a push
// so timed is the same run, byte for byte, as the push at that instant of the run.
TEST(SafetyTest, AFaultTimedFromTheWalkFallsAtTheWalksStartPlusItsOffset) {
  const std::vector<std::string> walk{"run", "--scenario", "flat", "--init", "learned", "--task", "-1.0,0.3,0.2",
                                      "--duration", "6", "--json"};
  auto with = [&walk](std::initializer_list<std::string> more) {
    std::vector<std::string> args = walk;
    args.insert(args.end(), more);
    return args;
  };
  const Output silent = run_argv(with({"--log-root", scratch("walk_silent"), "--fault", "drive-silent:LF_KFE@walk+0.5"}));
  const double walk_start = json_number(silent.out, "walk_start_s");
  ASSERT_GT(walk_start, 3.0) << silent.out;  // after the stand-up
  EXPECT_NEAR(json_number(silent.out, "injected_at_s"), walk_start + 0.5, 1e-9) << silent.out;
  EXPECT_LE(json_number(silent.out, "detection_delay_ticks"), 5) << silent.out;
  EXPECT_EQ(json_value(silent.out, "final_state"), "DAMP") << silent.out;

  char at[32];
  std::snprintf(at, sizeof at, "push:80N@%.4f", walk_start + 1.0);
  const std::string rel = scratch("walk_push_rel"), abs = scratch("walk_push_abs");
  const Output relative = run_argv(with({"--log-root", rel, "--fault", "push:80N@walk+1"}));
  const Output absolute = run_argv(with({"--log-root", abs, "--fault", at}));
  EXPECT_EQ(json_number(relative.out, "walk_start_s"), walk_start) << relative.out;
  const std::string a = read_file(json_value(relative.out, "log_dir") + "/run.csv");
  const std::string b = read_file(json_value(absolute.out, "log_dir") + "/run.csv");
  ASSERT_FALSE(a.empty()) << relative.out;
  EXPECT_TRUE(a == b) << "the push at walk+1 and at " << at << " differ";
  const Output unpushed = run_argv(with({"--log-root", scratch("walk_unpushed")}));
  EXPECT_FALSE(a == read_file(json_value(unpushed.out, "log_dir") + "/run.csv")) << "the push changed nothing";
}

// What a target or scenario would ignore is refused, naming the option; config files that are
// not regular files are refused with their path.
TEST(SafetyTest, OptionsWithoutEffectAreRefused) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"run", "--target", "robot", "--controller", "pd", "--friction", "0.5"},
        {"run", "--target", "robot", "--controller", "pd", "--terrain", "single_pallet"},
        {"run", "--scenario", "stand", "--task", "nan,0,0"},
        {"run", "--scenario", "sway", "--init", "learned"},
        {"run", "--scenario", "stand", "--fault", "push:100N@walk+1"},
        {"run", "--scenario", "flat", "--fault", "push:100N@walk+x"},
        {"run", "--scenario", "flat", "--fault", "push:100Nx@1"},
        {"run", "--terrain", "single_pallet", "--pallet", "1e300,0,0"},
        {"run", "--terrain", "single_pallet", "--pallet", "1,0,1e308"},
        {"plan", "--env", "flat", "--task", "-1,0,0", "--weights", "weights/trot_flat.bin"}}) {
    const Output o = run_argv(args);
    EXPECT_EQ(o.exit_code, 2) << args[1] << " " << args.back() << ": " << o.out;
    EXPECT_NE(o.out.find("--"), std::string::npos) << o.out;
  }
  const std::string dir = scratch("fifo");
  std::filesystem::create_directories(dir + "/board");
  std::filesystem::copy_file(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c/robot.urdf", dir + "/board/robot.urdf");
  ASSERT_EQ(::mkfifo((dir + "/board/board.yaml").c_str(), 0644), 0);
  const Output fifo = run_argv({"check", "--board", dir + "/board"});
  EXPECT_EQ(fifo.exit_code, 1) << fifo.out;
  EXPECT_NE(fifo.out.find(dir + "/board/board.yaml"), std::string::npos) << fifo.out;
  EXPECT_NE(fifo.out.find("not a regular file"), std::string::npos) << fifo.out;
  std::filesystem::remove(dir + "/board/board.yaml");
  std::filesystem::create_directories(dir + "/board/board.yaml");
  const Output directory = run_argv({"check", "--board", dir + "/board"});
  EXPECT_EQ(directory.exit_code, 1) << directory.out;
  EXPECT_NE(directory.out.find("is a directory"), std::string::npos) << directory.out;
}

// 2 % of the drives' replies lost at random for a minute, standing and walking a flat plan: no
// drive is taken for dead (a dead one still is, within 5 ticks: SilentDriveIsDetected...).
TEST(SafetyTest, TwoPercentLostRepliesForAMinuteTripNothing) {
  for (const char* scenario : {"stand", "flat"}) {
    const Output o = run_argv({"run", "--scenario", scenario, "--duration", "60", "--drop-rate", "0.02",
                               "--seed", "7", "--json", "--log-root", scratch(scenario)});
    EXPECT_EQ(o.exit_code, 0) << o.out;
    EXPECT_GT(json_number(o.out, "missed_replies"), 4000) << o.out;
    EXPECT_NE(o.out.find("\"faults\": []"), std::string::npos) << o.out;
  }
}

// At friction 0.3 the feet slide as the robot rises: the stand-up follows them slowly and holds.
TEST(SafetyTest, StandsUpAndHoldsAtFrictionPointThree) {
  for (const char* controller : {"pd", "wbc"}) {
    const Output o = run_argv({"run", "--scenario", "stand", "--controller", controller, "--friction", "0.3",
                               "--duration", "10", "--json", "--log-root", scratch("friction")});
    EXPECT_EQ(o.exit_code, 0) << controller << "\n" << o.out;
    EXPECT_NEAR(json_number(o.out, "base_height_m"), json_number(o.out, "nominal_height_m"), 0.02) << o.out;
  }
}

// A CPU the board names but this computer lacks: a start-up error naming it, before anything
// moves (the board itself may be right for the robot's computer).
TEST(SafetyTest, ABoardsCpuThisComputerLacksIsAStartUpError) {
  const std::string board = scratch("board_cpu63");
  std::filesystem::create_directories(board);
  std::filesystem::copy(STRIDE_SOURCE_DIR "/boards/anymal_c", board, std::filesystem::copy_options::recursive);
  std::string yaml = read_file(board + "/board.yaml");
  const auto replace = [&yaml](const std::string& from, const std::string& to) {
    const std::size_t at = yaml.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    yaml.replace(at, from.size(), to);
  };
  replace("  cpus: 4\n", "  cpus: 64\n");
  replace("  control: {priority: 90, cpu: 1}", "  control: {priority: 90, cpu: 63}");
  std::FILE* f = std::fopen((board + "/board.yaml").c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fputs(yaml.c_str(), f);
  std::fclose(f);
  const Output o = run_argv({"run", "--scenario", "stand", "--realtime", "--duration", "2", "--board", board,
                             "--log-root", scratch("cpu63")});
  EXPECT_EQ(o.exit_code, 1) << o.out;
  EXPECT_NE(o.out.find("threads.control.cpu is 63"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("but this computer has"), std::string::npos) << o.out;
}

}  // namespace
}  // namespace stride
