// Simulated MIT-mode drives on the loopback buses. See include/stride/sim/drives.hpp.
#include "stride/sim/drives.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace stride::sim {
namespace {

// Uniform in [0, 1) from the top 53 bits: the same numbers on every standard library, unlike
// std::uniform_real_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace

can::ProtocolRanges protocol_ranges(const config::Board& board) {
  const config::DriveProtocol& p = board.protocol;
  return can::ProtocolRanges{p.position_rad.min,
                             p.position_rad.max,
                             p.velocity_rad_s.min,
                             p.velocity_rad_s.max,
                             p.kp.min,
                             p.kp.max,
                             p.kd.min,
                             p.kd.max,
                             p.torque_nm.min,
                             p.torque_nm.max};
}

Drives::Drives(const config::Board& board, const config::Calibration& calibration,
               const DriveFaults& faults, std::uint64_t seed, can::LoopbackBus* const* buses)
    : ranges_(protocol_ranges(board)), faults_(faults), rng_(seed) {
  num_buses_ = static_cast<int>(board.buses.size());
  if (num_buses_ > kMaxBuses) throw std::invalid_argument("sim: too many CAN buses");
  if (faults_.reply_delay_ticks < 0 || faults_.reply_delay_ticks > 8) {
    throw std::invalid_argument("sim: reply_delay_ticks must be 0..8");
  }
  for (int b = 0; b < num_buses_; ++b) buses_[b] = buses[b];
  for (int j = 0; j < core::kNumJoints; ++j) {
    const config::JointConfig& jc = board.joints[j];
    sign_[j] = jc.sign;
    offset_[j] = calibration.joint_zero_offsets_rad[j];
    torque_limit_[j] = jc.torque_limit_nm;
    drive_id_[j] = jc.drive_id;
    bus_of_[j] = jc.bus;
  }
}

void Drives::consume_commands(double time_s) {
  std::array<can_frame, 32> frames;
  for (int b = 0; b < num_buses_; ++b) {
    can::Transport& end = buses_[b]->drive_end();
    for (int n; (n = end.receive(frames.data(), nullptr, static_cast<int>(frames.size()))) > 0;) {
      for (int k = 0; k < n; ++k) {
        const can_frame& f = frames[k];
        const can::CommandKind kind = can::classify_command(f);
        int joint = -1;
        for (int j = 0; j < core::kNumJoints; ++j) {
          if (bus_of_[j] == b && drive_id_[j] == (f.can_id & CAN_SFF_MASK)) joint = j;
        }
        if (kind == can::CommandKind::kInvalid || joint < 0) {
          ++stats_.rejected_frames;
          continue;
        }
        DriveStatus& st = status_[joint];
        if (is_dead(joint, time_s)) continue;
        switch (kind) {
          case can::CommandKind::kEnterMotorMode:
            // The firmware starts motor mode limp (no stiffness, no torque) until commanded.
            st.motor_mode = true;
            st.command = can::MotorCommand{};
            break;
          case can::CommandKind::kExitMotorMode:
            st.motor_mode = false;
            st.command = can::MotorCommand{};
            break;
          case can::CommandKind::kSetZero:
            // The encoder's zero moves to the current position: the URDF angle read as 0 now.
            // Applied at reply time, where the position is known (see send_replies).
            st.command = can::MotorCommand{};
            zero_requested_[joint] = true;
            break;
          case can::CommandKind::kCommand: {
            const can::CommandResult r = can::decode_command(ranges_, f);
            if (!r.ok()) {
              ++stats_.rejected_frames;
              continue;
            }
            st.command = r.command;
            ++st.commands;
            break;
          }
          case can::CommandKind::kInvalid:
            break;
        }
        // Every accepted frame (special frames too, as the MIT firmware does) gets one reply.
        ++pending_replies_[joint];
      }
    }
  }
}

void Drives::compute_torques(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                             double time_s, model::JointVector* tau_urdf) {
  for (int j = 0; j < core::kNumJoints; ++j) {
    DriveStatus& st = status_[j];
    st.dead = is_dead(j, time_s);
    double tau_drive = 0.0;
    if (st.motor_mode && !st.dead) {
      const double q = sign_[j] * (q_urdf[j] - offset_[j]);
      const double qd = sign_[j] * qd_urdf[j];
      const can::MotorCommand& c = st.command;
      tau_drive = c.kp * (c.position - q) + c.kd * (c.velocity - qd) + c.torque;
      tau_drive = std::clamp(tau_drive, -torque_limit_[j], torque_limit_[j]);
    }
    st.torque_urdf = sign_[j] * tau_drive;
    (*tau_urdf)[j] = st.torque_urdf;
  }
}

void Drives::push_pending(const can_frame& frame, int bus) {
  if (pending_size_ == kMaxPending) return;  // cannot happen with delay <= 8 and 12 drives
  int tail = pending_head_ + pending_size_;
  if (tail >= kMaxPending) tail -= kMaxPending;
  pending_[tail] =
      Pending{frame, tick_ + static_cast<std::uint64_t>(faults_.reply_delay_ticks), bus};
  ++pending_size_;
}

void Drives::send_replies(const model::JointVector& q_urdf, const model::JointVector& qd_urdf,
                          double time_s) {
  for (int j = 0; j < core::kNumJoints; ++j) {
    DriveStatus& st = status_[j];
    const int count = pending_replies_[j];
    pending_replies_[j] = 0;
    if (is_dead(j, time_s)) continue;
    if (zero_requested_[j]) {
      offset_[j] = q_urdf[j];
      zero_requested_[j] = false;
    }
    can::MotorReply reply;
    reply.drive_id = static_cast<std::uint8_t>(drive_id_[j]);
    reply.position = sign_[j] * (q_urdf[j] - offset_[j]);
    reply.velocity = sign_[j] * qd_urdf[j];
    reply.torque = sign_[j] * st.torque_urdf;
    for (int k = 0; k < count; ++k) {
      // Draw for every reply, dropped or not, so that the random sequence does not depend on the
      // drop rate's effect on earlier ticks.
      const bool drop = uniform01(rng_) < faults_.reply_drop_rate;
      if (drop) {
        ++st.dropped;
        continue;
      }
      can_frame f;
      can::encode_reply(ranges_, kReplyCanId, reply, &f);
      push_pending(f, bus_of_[j]);
      ++st.replies;
    }
  }
  while (pending_size_ > 0 && pending_[pending_head_].release_tick <= tick_) {
    const Pending& p = pending_[pending_head_];
    buses_[p.bus]->drive_end().send(p.frame);
    last_reply_[p.bus] = p.frame;
    has_last_reply_[p.bus] = true;
    if (++pending_head_ == kMaxPending) pending_head_ = 0;
    --pending_size_;
  }
  if (faults_.garbage_frames && faults_.garbage_period_ticks > 0 &&
      tick_ % static_cast<std::uint64_t>(faults_.garbage_period_ticks) ==
          static_cast<std::uint64_t>(faults_.garbage_period_ticks - 1)) {
    for (int b = 0; b < num_buses_; ++b) {
      if (!has_last_reply_[b]) continue;
      can_frame f = last_reply_[b];
      switch (garbage_kind_) {
        case 0:
          f.can_dlc = 4;  // wrong DLC
          break;
        case 1:
          f.data[0] = 0x7F;  // no drive has this ID
          break;
        default:
          break;  // an exact duplicate of the last reply
      }
      buses_[b]->drive_end().send(f);
      ++stats_.garbage_sent;
    }
    garbage_kind_ = (garbage_kind_ + 1) % 3;
  }
  ++tick_;
}

}  // namespace stride::sim
