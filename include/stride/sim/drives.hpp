// The twelve simulated MIT-mode joint drives: each listens on its bus's drive end of a
// can::LoopbackBus, keeps the latest impedance command, produces its torque at every physics
// substep and answers every command frame with a quantized reply, exactly as the real drives do
// on SocketCAN. Fault injection (reply delay, drops, drive death, garbage frames) is deterministic
// (seeded). Fixed-size: nothing allocates after construction.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <random>

#include "stride/can/loopback_transport.hpp"
#include "stride/can/protocol.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/model/model.hpp"

namespace stride::sim {

// Drives answer on this CAN ID (the host's), with their own ID in data[0].
inline constexpr std::uint32_t kReplyCanId = 0;

struct DriveFaults {
  int reply_delay_ticks = 0;     // replies leave this many control periods late (0..8)
  double reply_drop_rate = 0.0;  // probability that one reply is lost
  // Per joint (kJointNames order): after this simulated time the drive is dead: no replies, zero
  // torque.
  std::array<double, core::kNumJoints> death_time_s = [] {
    std::array<double, core::kNumJoints> a{};
    a.fill(std::numeric_limits<double>::infinity());
    return a;
  }();
  // Every garbage_period_ticks periods, one garbage frame on every bus, cycling through a reply
  // with a wrong DLC, a reply from an unknown drive ID and a duplicate of a valid reply.
  bool garbage_frames = false;
  int garbage_period_ticks = 20;
};

// board.protocol as the codec's ranges.
can::ProtocolRanges protocol_ranges(const config::Board& board);

// What one drive has, for tests and reports.
struct DriveStatus {
  bool motor_mode = false;
  bool dead = false;
  can::MotorCommand command;   // latest, in drive coordinates
  double torque_urdf = 0.0;    // last torque applied, URDF sign
  std::uint64_t commands = 0;  // command frames accepted
  std::uint64_t replies = 0;   // reply frames sent
  std::uint64_t dropped = 0;   // replies dropped by the fault model
};

struct DriveStats {
  std::uint64_t rejected_frames = 0;  // frames on a drive end that no drive could use
  std::uint64_t garbage_sent = 0;
};

class Drives {
 public:
  // `buses` are the board's buses in order (board.buses.size() of them). Allocates here only.
  Drives(const config::Board& board, const config::Calibration& calibration,
         const DriveFaults& faults, std::uint64_t seed, can::LoopbackBus* const* buses);

  // Start of a control period: read every command frame waiting on the drive ends.
  void consume_commands(double time_s);
  // At every physics substep: the torques (URDF sign, kJointNames order) for the joint state.
  void compute_torques(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                       double time_s, model::JointVector* tau_urdf);
  // End of the period: one reply per command frame received this period (after the fault model),
  // with the drive's position, velocity and torque now, quantized by the codec.
  void send_replies(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                    double time_s);

  const DriveStatus& status(int joint) const { return status_[joint]; }
  const DriveStats& stats() const { return stats_; }

 private:
  struct Pending {
    can_frame frame;
    std::uint64_t release_tick;
    int bus;
  };
  static constexpr int kMaxPending = 512;
  static constexpr int kMaxBuses = 8;

  bool is_dead(int joint, double time_s) const { return time_s >= faults_.death_time_s[joint]; }
  void push_pending(const can_frame& frame, int bus);

  can::ProtocolRanges ranges_;
  DriveFaults faults_;
  std::array<int, core::kNumJoints> sign_{};
  std::array<double, core::kNumJoints> offset_{};
  std::array<double, core::kNumJoints> torque_limit_{};
  std::array<std::uint32_t, core::kNumJoints> drive_id_{};
  std::array<int, core::kNumJoints> bus_of_{};
  std::array<int, core::kNumJoints> pending_replies_{};  // command frames awaiting a reply
  std::array<bool, core::kNumJoints> zero_requested_{};
  std::array<can::LoopbackBus*, kMaxBuses> buses_{};
  int num_buses_ = 0;
  std::array<DriveStatus, core::kNumJoints> status_{};
  std::array<can_frame, kMaxBuses> last_reply_{};
  std::array<bool, kMaxBuses> has_last_reply_{};
  std::array<Pending, kMaxPending> pending_{};
  int pending_head_ = 0, pending_size_ = 0;
  std::uint64_t tick_ = 0;
  int garbage_kind_ = 0;
  std::mt19937_64 rng_;
  DriveStats stats_;
};

}  // namespace stride::sim
