// The twelve simulated MIT-mode joint drives: each listens on its bus's drive side (the drive end
// of a can::LoopbackBus in simulation, a SocketCAN socket in stride sim-serve), keeps the latest
// impedance command, produces its torque at every physics
// substep and answers every command frame with a quantized reply on the host's CAN ID
// (board.protocol.reply_can_id), its own ID in data[0], as the MIT firmware does. What is modelled
// of the timing: a real drive answers about 0.2 ms after the command with its state at that
// moment, so the simulator sends the replies at the start of each control period (before the
// physics substeps), with the joint state at that instant, stamped 0.2 ms after the period
// starts; the controller reads them at its next tick. Not modelled: bus arbitration and transfer
// time, encoder latency and filtering, the current loop (the torque is the commanded impedance
// law, clamped, applied at once). Fault injection (reply delay, drops, drive death, garbage
// frames) is deterministic (seeded). Fixed-size: nothing allocates after construction.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <random>

#include "stride/can/protocol.hpp"
#include "stride/can/transport.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/model/model.hpp"

namespace stride::sim {

// Bus time from the start of a control period (when the commands are taken) to the replies:
// what an MIT drive takes to answer a command.
inline constexpr std::int64_t kReplyLatencyNs = 200'000;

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
  // Every garbage_period_ticks periods, one garbage frame on every bus that carried a reply in
  // that period, cycling through kGarbageKinds kinds: a wrong DLC, an unknown drive ID in
  // data[0], an exact duplicate (sent after the real reply), an error frame (CAN_ERR_FLAG, a
  // controller RX warning: the transport counts it and never returns it), a remote frame
  // (CAN_RTR_FLAG), an extended-ID frame (CAN_EFF_FLAG) and a frame on a foreign standard CAN ID
  // whose data[0] is the real drive's ID. All but the error frame are the last real reply with
  // only that one thing changed, so nothing else can give them away; a can::BusSchedule rejects
  // every one that reaches it.
  bool garbage_frames = false;
  int garbage_period_ticks = 20;  // >= 1
};

inline constexpr int kGarbageKinds = 7;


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
  // `drive_ends` are the drives' side of the board's buses in order (board.buses.size() of
  // them): where commands arrive and replies leave. Allocates here only. Throws
  // std::invalid_argument naming the value if the board or the faults are out of range.
  Drives(const config::Board& board, const config::Calibration& calibration,
         const DriveFaults& faults, std::uint64_t seed, can::Transport* const* drive_ends);

  // Start of a control period: read every command frame waiting on the drive ends.
  void consume_commands(double time_s);
  // At every physics substep: the torques (URDF sign, kJointNames order) for the joint state.
  void compute_torques(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                       double time_s, model::JointVector* tau_urdf);
  // Right after consume_commands(), before the substeps: one reply per command frame received
  // (after the fault model), with the drive's position, velocity and torque now (the torque is
  // the one applied at the last substep), quantized by the codec; then the garbage frames.
  void send_replies(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                    double time_s);

  // The drive of `joint` stops answering from time_s on (a fault timed at run time).
  void set_death_time(int joint, double time_s) { faults_.death_time_s[joint] = time_s; }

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
  std::uint32_t reply_can_id_ = 0;
  DriveFaults faults_;
  std::array<int, core::kNumJoints> sign_{};
  std::array<double, core::kNumJoints> offset_{};
  std::array<double, core::kNumJoints> torque_limit_{};
  std::array<std::uint32_t, core::kNumJoints> drive_id_{};
  std::array<int, core::kNumJoints> bus_of_{};
  std::array<int, core::kNumJoints> pending_replies_{};  // command frames awaiting a reply
  std::array<bool, core::kNumJoints> zero_requested_{};
  std::array<can::Transport*, kMaxBuses> buses_{};
  int num_buses_ = 0;
  std::array<DriveStatus, core::kNumJoints> status_{};
  std::array<can_frame, kMaxBuses> last_reply_{};
  std::array<bool, kMaxBuses> replied_this_tick_{};         // a reply went out on the bus this tick
  std::array<std::uint8_t, kMaxBuses> unknown_drive_id_{};  // an ID no drive on the bus has
  std::array<Pending, kMaxPending> pending_{};
  int pending_head_ = 0, pending_size_ = 0;
  std::uint64_t tick_ = 0;
  int garbage_kind_ = 0;
  std::mt19937_64 rng_;
  DriveStats stats_;
};

}  // namespace stride::sim
