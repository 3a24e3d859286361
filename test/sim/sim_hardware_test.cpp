// Tests of the simulation target end to end: MIT command frames sent on the loopback buses'
// controller ends, the robot in ODE, replies and the IMU read back as the control code would.
#include "stride/sim/sim_hardware.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <vector>

#include "stride/can/protocol.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/model/model.hpp"

namespace stride::sim {
namespace {

const config::Board& board() {
  static const config::Board b = config::load_board(STRIDE_SOURCE_DIR "/boards/anymal_c");
  return b;
}

const config::Calibration& calibration() {
  static const config::Calibration c =
      config::load_calibration(STRIDE_SOURCE_DIR "/calib/anymal_c_sim");
  return c;
}

// A minimal joint-space PD "controller" speaking CAN: enter motor mode on the first tick, then
// one impedance command per drive per tick toward the nominal stance. Records every reply frame.
class PdOverCan {
 public:
  PdOverCan(SimHardware* hw, double kp, double kd) : hw_(hw), kp_(kp), kd_(kd) {
    ranges_ = protocol_ranges(board());
    replies_.reserve(1 << 16);
  }

  void tick(bool record) {
    for (int j = 0; j < core::kNumJoints; ++j) {
      const config::JointConfig& jc = board().joints[j];
      can_frame f;
      if (ticks_ == 0) {
        can::make_special_frame(jc.drive_id, can::CommandKind::kEnterMotorMode, &f);
      } else {
        can::MotorCommand c;
        c.position = jc.sign * (jc.nominal_stance_rad - calibration().joint_zero_offsets_rad[j]);
        c.kp = kp_;
        c.kd = kd_;
        can::encode_command(ranges_, jc.drive_id, c, &f);
      }
      hw_->bus(jc.bus).send(f);
    }
    hw_->wait_next_tick();
    ++ticks_;
    std::array<can_frame, 16> rx;
    for (int b = 0; b < hw_->num_buses(); ++b) {
      const int n = hw_->bus(b).receive(rx.data(), nullptr, static_cast<int>(rx.size()));
      received_ += n;
      for (int k = 0; k < n; ++k) {
        if (record) replies_.push_back(rx[k]);
        const can::ReplyResult r = can::decode_reply(ranges_, rx[k]);
        if (!r.ok()) ++bad_frames_;
        if (r.ok() && r.reply.drive_id == 3 && b == 0) last_lf_kfe_tick_ = ticks_;
      }
    }
  }

  const std::vector<can_frame>& replies() const { return replies_; }
  std::int64_t received() const { return received_; }
  std::int64_t bad_frames() const { return bad_frames_; }
  std::int64_t last_lf_kfe_tick() const { return last_lf_kfe_tick_; }

 private:
  SimHardware* hw_;
  double kp_, kd_;
  can::ProtocolRanges ranges_{};
  std::vector<can_frame> replies_;
  std::int64_t ticks_ = 0, received_ = 0, bad_frames_ = 0, last_lf_kfe_tick_ = -1;
};

SimParams standing_params() {
  SimParams p;
  p.initial = InitialState::kStanding;
  return p;
}

model::JointVector nominal_stance() {
  model::JointVector q;
  for (int j = 0; j < model::kNj; ++j) q[j] = board().joints[j].nominal_stance_rad;
  return q;
}

TEST(SimHardwareTest, BusesAndPeriod) {
  SimHardware hw(board(), calibration(), SimParams{}, DriveFaults{}, 1);
  EXPECT_EQ(hw.num_buses(), 4);
  EXPECT_STREQ(hw.bus(0).name(), "can0");
  EXPECT_STREQ(hw.bus(3).name(), "can3");
  EXPECT_EQ(hw.substeps_per_tick(), 5);
  EXPECT_EQ(hw.now_ns(), 0);
  hw.wait_next_tick();
  EXPECT_EQ(hw.now_ns(), 2'500'000);
  EXPECT_NEAR(hw.truth().time_s(), 0.0025, 1e-15);
  EXPECT_STREQ(hw.target_name(), "sim");
}

TEST(SimHardwareTest, StandsAtNominalHeightWithPdOverCan) {
  SimHardware hw(board(), calibration(), standing_params(), DriveFaults{}, 7);
  // Stiff PD (no gravity feed-forward): the joints sag by load / kp.
  PdOverCan ctl(&hw, 400.0, 5.0);
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 800; ++i) ctl.tick(false);  // 2 s
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const model::Model m = model::build_model(board().urdf);
  const double nominal = model::standing_configuration(m, nominal_stance())[2];
  const double height = hw.truth().base_position().z();
  std::cout << "standing: base z " << height << " m, model standing height " << nominal
            << " m, real-time factor " << 2.0 / wall << "\n  joint error "
            << (hw.truth().joint_positions() - nominal_stance()).transpose() << "\n  foot z "
            << hw.truth().foot_position(0).transpose() << " | "
            << hw.truth().foot_position(2).transpose() << "\n  torques "
            << hw.truth().applied_joint_torques().transpose() << "\n";
  EXPECT_NEAR(height, nominal, 0.02);
  EXPECT_LT((hw.truth().joint_positions() - nominal_stance()).cwiseAbs().maxCoeff(), 0.1);
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    EXPECT_TRUE(hw.truth().foot_contacts()[leg].in_contact) << leg;
    EXPECT_GT(hw.truth().foot_contacts()[leg].force_world.z(), 30.0) << leg;
  }
  // Every command and the enter-motor-mode frames got one reply each.
  EXPECT_EQ(ctl.received(), 800 * 12);
  EXPECT_EQ(ctl.bad_frames(), 0);
}

TEST(SimHardwareTest, DeterministicTruthAndReplyBytes) {
  auto run = [](std::vector<can_frame>* replies, model::ConfigVector* q, model::TangentVector* v) {
    DriveFaults faults;
    faults.reply_drop_rate = 0.05;
    SimHardware hw(board(), calibration(), standing_params(), faults, 42);
    PdOverCan ctl(&hw, 150.0, 3.0);
    for (int i = 0; i < 400; ++i) ctl.tick(true);  // 1 s
    *replies = ctl.replies();
    *q = hw.truth().configuration();
    *v = hw.truth().velocity();
  };
  std::vector<can_frame> r1, r2;
  model::ConfigVector q1, q2;
  model::TangentVector v1, v2;
  run(&r1, &q1, &v1);
  run(&r2, &q2, &v2);
  ASSERT_EQ(r1.size(), r2.size());
  EXPECT_LT(r1.size(), 400u * 12u);  // some were dropped
  EXPECT_EQ(std::memcmp(r1.data(), r2.data(), r1.size() * sizeof(can_frame)), 0);
  EXPECT_EQ(std::memcmp(q1.data(), q2.data(), sizeof(double) * q1.size()), 0);
  EXPECT_EQ(std::memcmp(v1.data(), v2.data(), sizeof(double) * v1.size()), 0);
}

TEST(SimHardwareTest, DriveDeathStopsRepliesAndTorque) {
  DriveFaults faults;
  const int lf_kfe = core::joint_index("LF_KFE");
  faults.death_time_s[lf_kfe] = 0.5;
  SimHardware hw(board(), calibration(), standing_params(), faults, 3);
  PdOverCan ctl(&hw, 200.0, 4.0);
  for (int i = 0; i < 400; ++i) ctl.tick(false);
  // Replies stop at the first period that ends at or after 0.5 s (tick 200).
  EXPECT_EQ(ctl.last_lf_kfe_tick(), 199);
  EXPECT_EQ(hw.truth().applied_joint_torques()[lf_kfe], 0.0);
  EXPECT_TRUE(hw.drives().status(lf_kfe).dead);
  EXPECT_EQ(ctl.received(), 400 * 12 - 201);
}

TEST(SimHardwareTest, ReplyDelayShiftsReplies) {
  DriveFaults faults;
  faults.reply_delay_ticks = 2;
  SimHardware hw(board(), calibration(), standing_params(), faults, 3);
  PdOverCan ctl(&hw, 200.0, 4.0);
  ctl.tick(false);
  ctl.tick(false);
  EXPECT_EQ(ctl.received(), 0);
  ctl.tick(false);
  EXPECT_EQ(ctl.received(), 12);
}

TEST(SimHardwareTest, GarbageFramesAreInjected) {
  DriveFaults faults;
  faults.garbage_frames = true;
  faults.garbage_period_ticks = 10;
  SimHardware hw(board(), calibration(), standing_params(), faults, 3);
  PdOverCan ctl(&hw, 200.0, 4.0);
  for (int i = 0; i < 30; ++i) ctl.tick(false);
  // 3 injections x 4 buses: wrong DLC, unknown ID, duplicate.
  EXPECT_EQ(hw.drives().stats().garbage_sent, 12u);
  EXPECT_EQ(ctl.received(), 30 * 12 + 12);
  EXPECT_EQ(ctl.bad_frames(), 4);  // only the wrong-DLC ones fail the decoder itself
}

TEST(SimHardwareTest, ImuAtRestReadsGravity) {
  SimHardware hw(board(), calibration(), SimParams{}, DriveFaults{}, 5);  // lying, settled
  double sum[3] = {0, 0, 0}, gyro = 0.0;  // gyro: mean |x rate|, noise sigma 3.7e-3 rad/s
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    hw.wait_next_tick();
    app::ImuSample s;
    ASSERT_TRUE(hw.read_imu(&s));
    EXPECT_FALSE(hw.read_imu(&s));
    EXPECT_EQ(s.stamp_ns, hw.now_ns());
    for (int k = 0; k < 3; ++k) sum[k] += s.specific_force[k];
    gyro += std::abs(s.angular_velocity[0]) / n;
  }
  EXPECT_NEAR(sum[2] / n, 9.81, 0.02);
  EXPECT_NEAR(sum[0] / n, 0.0, 0.05);
  EXPECT_NEAR(sum[1] / n, 0.0, 0.05);
  EXPECT_LT(gyro, 0.005);
}

// The World constructor sizes ODE's step arena and contact obstack for the worst case, so not even
// the first tick (first step, first contacts) allocates, lying or standing.
TEST(SimHardwareTest, WaitNextTickDoesNotAllocate) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  for (InitialState init : {InitialState::kStanding, InitialState::kLying}) {
    SimParams params;
    params.initial = init;
    DriveFaults faults;
    faults.reply_drop_rate = 0.1;
    faults.reply_delay_ticks = 1;
    faults.garbage_frames = true;
    SimHardware hw(board(), calibration(), params, faults, 9);
    PdOverCan ctl(&hw, 400.0, 5.0);  // lying: the PD pulls the legs through many contacts
    std::uint64_t allocs = 0, frees = 0;
    // The whole tick, from the very first, including the test controller (its encode, send,
    // receive and decode are allocation-free too).
    for (int i = 0; i < 600; ++i) {
      core::AllocationScope scope;
      ctl.tick(false);
      allocs += scope.count();
      frees += scope.deallocation_count();
    }
    EXPECT_EQ(allocs, 0u);
    EXPECT_EQ(frees, 0u);
  }
}

}  // namespace
}  // namespace stride::sim
