// Seeing the pallet during a run: the task that puts the plan's start where the robot stands, the
// reasons the plan waits (not seen, too few frames, not standing, a pose too old), and stride run
// planning with the pallet where the simulated camera sees it, deterministically, keeping frames;
// without tags the robot stands and the report says why.
#include "stride/app/perception.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "stride/app/frame_io.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride_cli.hpp"

namespace stride::app {
namespace {

Eigen::Isometry3d base_at(double x, double y, double yaw, double z = 0.5) {
  Eigen::Isometry3d b = Eigen::Isometry3d::Identity();
  b.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.translation() = Eigen::Vector3d(x, y, z);
  return b;
}

TEST(PerceptionTest, TheTaskPutsThePlansStartWhereTheRobotStands) {
  const Eigen::Vector3d com_in_base(0.02, -0.01, 0.0);
  for (const terrain::PalletPose pallet : {terrain::PalletPose{1.2, 0.0, 0.0}, terrain::PalletPose{2.0, -0.4, 0.3}}) {
    // Robots 1.0 and 1.4 m back from the front face, aside, turned (pallet frame), into the world.
    for (const Eigen::Vector3d& in_pallet : {Eigen::Vector3d(-1.6, 0.0, 0.0), Eigen::Vector3d(-2.0, -0.5, 0.2)}) {
      const Eigen::Vector2d xy = Eigen::Rotation2Dd(pallet.yaw) * in_pallet.head<2>() + Eigen::Vector2d(pallet.x, pallet.y);
      const Eigen::Vector3d robot(xy.x(), xy.y(), pallet.yaw + in_pallet.z());
      const Eigen::Isometry3d base = base_at(robot.x(), robot.y(), robot.z());
      std::string why;
      const auto task = Perception::task_for(terrain::TerrainKind::kDoublePallet, pallet, base, com_in_base, &why);
      ASSERT_TRUE(task) << why;
      const nlp::Task t = nlp::scenario_task(terrain::TerrainKind::kDoublePallet, *task, pallet);
      const Eigen::Vector3d com = base * com_in_base;
      EXPECT_NEAR(t.start.x(), com.x(), 1e-12);
      EXPECT_NEAR(t.start.y(), com.y(), 1e-12);
      EXPECT_NEAR(std::remainder(t.start.z() - robot.z(), 2 * M_PI), 0.0, 1e-12);
    }
  }
}

TEST(PerceptionTest, ATaskOutOfRangeIsPulledInOrRefusedSayingWhere) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};  // its front face at x = 0.6
  std::string why;
  // 1.52 m from the face: pulled onto the range's end.
  auto task = Perception::task_for(terrain::TerrainKind::kSinglePallet, pallet, base_at(0.6 - 1.52, 0, 0),
                                   Eigen::Vector3d::Zero(), &why);
  ASSERT_TRUE(task) << why;
  EXPECT_DOUBLE_EQ(task->x(), -1.5);
  // 2 m: refused, with the distance and the range.
  task = Perception::task_for(terrain::TerrainKind::kSinglePallet, pallet, base_at(-1.4, 0, 0), Eigen::Vector3d::Zero(),
                              &why);
  EXPECT_FALSE(task);
  EXPECT_NE(why.find("2.000 m from the pallet's front face; allowed 0.5 to 1.5 m"), std::string::npos) << why;
  task = Perception::task_for(terrain::TerrainKind::kSinglePallet, pallet, base_at(-0.4, 0, 0.8),
                              Eigen::Vector3d::Zero(), &why);
  EXPECT_FALSE(task);
  EXPECT_NE(why.find("faces 45.8 deg off the pallet's axis"), std::string::npos) << why;
}

TEST(PerceptionTest, ThePlanWaitsForASettledFreshPoseAndAStandingRobot) {
  PerceptionConfig config;
  config.frames_to_plan = 5;
  config.pose_max_age_s = 2.0;
  vision::PalletEstimate e;
  BasePoseHistory::Entry now;
  now.valid = true;
  now.state = control::ControlState::kStand;
  now.stamp_ns = 4'000'000'000;
  EXPECT_EQ(Perception::not_ready(e, &now, config), "the pallet not seen yet");
  e.valid = true;
  e.frames = 3;
  e.stamp_s = 3.9;
  EXPECT_EQ(Perception::not_ready(e, &now, config), "the pallet seen in 3 of the 5 frames the plan waits for");
  e.frames = 5;
  EXPECT_EQ(Perception::not_ready(e, nullptr, config), "no base pose");
  now.state = control::ControlState::kStandUp;
  EXPECT_EQ(Perception::not_ready(e, &now, config), "the robot not standing yet (STAND_UP)");
  now.state = control::ControlState::kStand;
  EXPECT_EQ(Perception::not_ready(e, &now, config), "");
  e.stamp_s = 1.5;  // out of view since: 2.5 s old
  EXPECT_EQ(Perception::not_ready(e, &now, config),
            "the pallet's pose is 2.50 s old; the planner takes none older than 2.00 s (board.yaml "
            "camera.pose_max_age_s)");
}

BasePoseHistory::Entry entry_at(std::int64_t stamp_ns) {
  BasePoseHistory::Entry e;
  e.stamp_ns = stamp_ns;
  e.valid = true;
  e.state = control::ControlState::kStand;
  e.world_from_base = base_at(stamp_ns * 1e-9, -stamp_ns * 1e-9, 0.1);
  return e;
}

// The tick nearest a frame's exposure, within the tolerance, from a ring that wraps; a reader
// beside a writer never gets a torn entry.
TEST(PerceptionTest, TheBasePoseHistoryGivesTheTickNearestAStamp) {
  class NoHardware final : public hal::Hardware {
   public:
    int num_buses() const override { return 0; }
    can::Transport& bus(int) override { std::abort(); }
    std::int64_t now_ns() override { return 0; }
    std::int64_t wait_next_tick() override { return 0; }
    const char* target_name() const override { return "none"; }
  } hw;
  BasePoseHistory h(hw);
  EXPECT_FALSE(h.latest());
  for (int k = 0; k < 600; ++k) h.push(entry_at(k * 2'500'000LL));  // wraps the 256 slots twice
  ASSERT_TRUE(h.latest());
  EXPECT_EQ(h.latest()->stamp_ns, 599 * 2'500'000LL);
  const auto near = h.at(500 * 2'500'000LL + 1'000'000, 5'000'000);
  ASSERT_TRUE(near);
  EXPECT_EQ(near->stamp_ns, 500 * 2'500'000LL);
  EXPECT_NEAR(near->world_from_base.translation().x(), 1.25, 1e-12);
  EXPECT_FALSE(h.at(100 * 2'500'000LL, 5'000'000)) << "overwritten long ago";
  EXPECT_FALSE(h.at(700 * 2'500'000LL, 5'000'000)) << "beyond the tolerance of the newest";

  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::int64_t k = 600; !done.load(); ++k) h.push(entry_at(k * 2'500'000LL));
  });
  int reads = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto e = h.latest();
    if (!e) continue;
    ++reads;
    ASSERT_NEAR(e->world_from_base.translation().x(), e->stamp_ns * 1e-9, 1e-12) << "a torn entry";
    ASSERT_NEAR(e->world_from_base.translation().y(), -e->stamp_ns * 1e-9, 1e-12) << "a torn entry";
  }
  done.store(true);
  writer.join();
  EXPECT_GT(reads, 1000);
}

std::string run_dir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "stride_perception_" + name + "_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  return dir;
}

// The pallet moved from where the scenario puts it by default: the plan is made for where the
// camera sees it, within the goals (1 cm, 1 degree standing), and walked; frames are kept.
TEST(PerceptionTest, PlansWithThePalletWhereTheCameraSeesIt) {
  const std::string root = run_dir("moved");
  const Output o = run_stride("run --scenario single_pallet --pallet 1.35,0.1,0.08 --task -1.1,0.05,0.05 --init learned "
                              "--no-smoother --duration 5 --save-frames 2 --json --log-root " + root);
  EXPECT_EQ(json_value(o.out, "source"), "apriltag") << o.out;
  EXPECT_EQ(json_value(o.out, "base_pose_source"), "estimator") << o.out;
  EXPECT_EQ(json_value(o.out, "plan_requested"), "true") << o.out;
  EXPECT_LT(json_number(o.out, "planned_error_m"), 0.01) << o.out;
  EXPECT_LT(json_number(o.out, "planned_yaw_error_deg"), 1.0) << o.out;
  EXPECT_EQ(json_value(o.out, "walked"), "true") << o.out;
  EXPECT_EQ(json_value(o.out, "dropped"), "0") << o.out;
  EXPECT_EQ(json_value(o.out, "lockstep_timeouts"), "0") << o.out;
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0") << o.out;
  // The timeline: the phases in order, the plan asked for once standing, before the hand-over.
  const std::size_t stand_up = o.out.find("{\"phase\": \"STAND_UP\""), stand = o.out.find("{\"phase\": \"STAND\""),
                    wbc = o.out.find("{\"phase\": \"WBC\"");
  ASSERT_NE(wbc, std::string::npos) << o.out;
  EXPECT_LT(stand_up, stand);
  EXPECT_LT(stand, wbc);
  EXPECT_GT(json_number(o.out, "wbc_start_s"), json_number(o.out, "plan_requested_s")) << o.out;
  EXPECT_GE(json_number(o.out, "plan_requested_s"), json_number(o.out.substr(stand), "start_s")) << o.out;
  const std::string threads = o.out.substr(o.out.find("\"threads\""));
  EXPECT_GT(json_number(threads.substr(threads.find("\"perception\"")), "count"), 30.0) << threads;
  const std::string frames = json_value(o.out, "log_dir") + "/frames/";
  for (const char* f : {"first_detection.png", "plan_request.png", "last_detection.png", "raw_0000.pgm", "raw_0001.pgm"}) {
    EXPECT_TRUE(std::filesystem::exists(frames + f)) << f;
  }
  const vision::GrayImage raw = read_frame(frames + "raw_0001.pgm");
  EXPECT_EQ(raw.width(), 640);
  EXPECT_EQ(raw.height(), 480);
}

// A first sighting made off on purpose (--sighting-error, the suites' disturbance): the plan is
// asked for with the pallet 5 cm along its heading and 5 degrees off; the camera's own estimate
// stays where the pallet is.
TEST(PerceptionTest, AFirstSightingMadeOffIsWhatThePlannerGets) {
  const Output o = run_stride("run --scenario double_pallet --init learned --sighting-error 0.05,5 --no-smoother "
                              "--duration 4 --json --log-root " + run_dir("sighting"));
  EXPECT_EQ(json_value(o.out, "plan_requested"), "true") << o.out;
  EXPECT_NEAR(json_number(o.out, "planned_error_m"), 0.05, 0.006) << o.out;
  EXPECT_NEAR(json_number(o.out, "planned_yaw_error_deg"), 5.0, 0.4) << o.out;
  const std::string seen = o.out.substr(o.out.find("\"seen\""));
  EXPECT_LT(json_number(seen, "error_m"), 0.01) << seen;
  EXPECT_LT(json_number(seen, "yaw_error_deg"), 0.4) << seen;
}

// The same seed: the same frames, detections, pose and run, the smoother's corrections included
// (in lockstep its solves are bounded by iterations alone and the ticks wait for them).
TEST(PerceptionTest, TheSameSeedGivesTheSameFramesAndPose) {
  std::string dirs[2], outs[2];
  for (int i = 0; i < 2; ++i) {
    const std::string root = run_dir("seed" + std::to_string(i));
    const Output o = run_stride("run --scenario double_pallet --seed 5 --duration 4 --save-frames 3 "
                                "--json --log-root " + root);
    dirs[i] = json_value(o.out, "log_dir");
    outs[i] = o.out;
    ASSERT_FALSE(dirs[i].empty()) << o.out;
  }
  for (const char* f : {"frames/raw_0002.pgm", "frames/first_detection.png", "run.csv", "can.log"}) {
    const std::string a = read_file(dirs[0] + "/" + f);
    EXPECT_GT(a.size(), 1000u) << f;
    EXPECT_EQ(a, read_file(dirs[1] + "/" + f)) << f;
  }
  EXPECT_EQ(json_value(outs[0], "plan_requested"), "true") << outs[0];
  for (const char* key : {"frames_with_tags", "accepted", "plan_requested_at_s"}) {
    EXPECT_EQ(json_value(outs[0], key), json_value(outs[1], key)) << key;
  }
  const std::size_t a = outs[0].find("\"seen\""), b = outs[1].find("\"seen\"");
  ASSERT_NE(a, std::string::npos);
  EXPECT_EQ(outs[0].substr(a, 200), outs[1].substr(b, 200));
}

// Nothing to see: the robot keeps standing, the run fails saying why, and stops as every run does.
TEST(PerceptionTest, WithoutTagsTheRobotStandsAndTheReportSaysWhy) {
  const Output o = run_stride("run --scenario single_pallet --no-tags --no-smoother --duration 5 --json --log-root " +
                              run_dir("notags"));
  EXPECT_EQ(o.exit_code, 1) << o.out;
  EXPECT_EQ(json_value(o.out, "failure"), "the plan was never asked for: the pallet not seen yet") << o.out;
  EXPECT_EQ(json_value(o.out, "final_state"), "STAND") << o.out;
  EXPECT_EQ(json_value(o.out, "frames_with_tags"), "0") << o.out;
  EXPECT_EQ(json_value(o.out, "rest"), "true") << o.out;
  EXPECT_EQ(json_value(o.out, "end_state"), "OFF") << o.out;
  EXPECT_EQ(json_value(o.out, "heap_allocs_in_loop"), "0") << o.out;
}

TEST(PerceptionTest, OptionsOutsideTheirUseAreRefused) {
  for (const char* args : {"run --scenario flat --obstacle-source apriltag", "run --scenario stand --save-frames 3",
                           "run --scenario single_pallet --obstacle-source given --save-frames 2",
                           "run --scenario single_pallet --obstacle-source given --no-tags",
                           "run --scenario single_pallet --save-frames 301",
                           "run --scenario flat --sighting-error 0.05,5",
                           "run --scenario double_pallet --obstacle-source given --sighting-error 0.05,5",
                           "run --scenario double_pallet --sighting-error 0.5,5",
                           "run --scenario double_pallet --sighting-error 0.05",
                           "run --scenario flat --box-friction 0.4",
                           "run --scenario double_pallet --target robot --box-friction 0.4"}) {
    const Output o = run_stride(args);
    EXPECT_EQ(o.exit_code, 2) << args << "\n" << o.out;
  }
}

}  // namespace
}  // namespace stride::app
