#include "stride/can/bus_schedule.hpp"

namespace stride::can {

const char* validate(const BusScheduleConfig& config) {
  if (config.num_drives < 1 || config.num_drives > kMaxDrivesPerBus) {
    return "num_drives must be 1 to 3 (a bus carries up to 3 drives at 400 Hz)";
  }
  if (config.reply_timeout_ticks < 1) return "reply_timeout_ticks must be at least 1";
  if (config.reply_can_id > CAN_SFF_MASK) {
    return "reply_can_id must be a standard CAN ID, 0 to 0x7FF";
  }
  for (int i = 0; i < config.num_drives; ++i) {
    const DriveConfig& d = config.drives[i];
    if (d.id == 0) return "drive IDs must be 1 to 255 (0 is no drive)";
    if (d.id == config.reply_can_id) {
      return "drive IDs must differ from reply_can_id (a drive would take the replies as commands)";
    }
    if (validate_ranges(d.ranges) != nullptr) {
      return "every drive's protocol ranges (position, velocity, kp, kd, torque) must be finite "
             "with min < max";
    }
    for (int j = 0; j < i; ++j) {
      if (config.drives[j].id == d.id) return "drive IDs on one bus must all be different";
    }
  }
  return nullptr;
}

const char* to_string(FrameClass c) {
  switch (c) {
    case FrameClass::kValid:
      return "valid";
    case FrameClass::kForeignId:
      return "foreign CAN ID (not the reply ID)";
    case FrameClass::kWrongDlc:
      return "wrong DLC";
    case FrameClass::kUnknownId:
      return "unknown drive ID";
    case FrameClass::kDuplicate:
      return "duplicate reply";
    case FrameClass::kStale:
      return "stale reply (drive not commanded this tick or the last)";
    case FrameClass::kMalformed:
      return "malformed (error, remote or extended frame)";
  }
  return "unknown frame class";
}

BusSchedule::BusSchedule(const BusScheduleConfig& config) {
  if (validate(config) != nullptr) return;
  num_drives_ = config.num_drives;
  reply_timeout_ticks_ = config.reply_timeout_ticks;
  reply_can_id_ = config.reply_can_id;
  for (int i = 0; i < num_drives_; ++i) drives_[i].config = config.drives[i];
}

void BusSchedule::begin_tick() {
  // Close the tick that just ended. A drive counts as silent for a tick only if it was expected
  // to answer in it: commanded in it or in the one before (a reply may land in the next tick
  // when the bus is busy), and no reply arrived.
  if (tick_ > 0) {
    for (int i = 0; i < num_drives_; ++i) {
      Drive& d = drives_[i];
      const bool expected = d.commanded_this_tick || d.commanded_last_tick;
      if (d.replied_this_tick) {
        d.missed = 0;
      } else if (expected) {
        ++d.missed;
        ++stats_.missed_replies;
        if (d.missed >= reply_timeout_ticks_ && !d.faulted) {
          d.faulted = true;
          ++stats_.timeouts;
        }
      }
    }
  }
  ++tick_;
  ++stats_.ticks;
  for (int i = 0; i < num_drives_; ++i) {
    Drive& d = drives_[i];
    d.commanded_last_tick = d.commanded_this_tick;
    d.commanded_this_tick = false;
    d.replied_this_tick = false;
  }
}

bool BusSchedule::on_command_sent(std::uint8_t id) {
  const int i = index_of(id);
  if (i < 0) return false;
  drives_[i].commanded_this_tick = true;
  return true;
}

FrameClass BusSchedule::on_frame(const can_frame& frame, std::int64_t timestamp_ns) {
  if (frame.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)) {
    ++stats_.malformed;
    return FrameClass::kMalformed;
  }
  // Another node's traffic (or a command echoed back): its data[0] may well equal a drive's ID,
  // so it must be rejected before data[0] is looked at. No flags are left here, so the whole
  // can_id is the 11-bit ID (stray bits above it make it foreign too).
  if (frame.can_id != reply_can_id_) {
    ++stats_.foreign_id;
    return FrameClass::kForeignId;
  }
  if (frame.can_dlc < kMinReplyDlc || frame.can_dlc > kMaxReplyDlc) {
    ++stats_.wrong_dlc;
    return FrameClass::kWrongDlc;
  }
  const int i = index_of(frame.data[0]);
  if (i < 0) {
    ++stats_.unknown_id;
    return FrameClass::kUnknownId;
  }
  Drive& d = drives_[i];
  if (!d.commanded_this_tick && !d.commanded_last_tick) {
    ++stats_.stale;
    return FrameClass::kStale;
  }
  if (d.replied_this_tick) {
    ++stats_.duplicate;
    return FrameClass::kDuplicate;
  }
  const ReplyResult decoded = decode_reply(d.config.ranges, frame);
  if (!decoded.ok()) {  // unreachable after the checks above; kept so the two cannot drift
    ++stats_.malformed;
    return FrameClass::kMalformed;
  }
  d.latest.reply = decoded.reply;
  d.latest.timestamp_ns = timestamp_ns;
  d.latest.tick = tick_;
  d.latest.valid = true;
  d.replied_this_tick = true;
  ++stats_.valid;
  return FrameClass::kValid;
}

int BusSchedule::index_of(std::uint8_t id) const {
  for (int i = 0; i < num_drives_; ++i) {
    if (drives_[i].config.id == id) return i;
  }
  return -1;
}

bool BusSchedule::any_fault() const {
  for (int i = 0; i < num_drives_; ++i) {
    if (drives_[i].faulted) return true;
  }
  return false;
}

void BusSchedule::reset_fault(int index) {
  drives_[index].faulted = false;
  drives_[index].missed = 0;
}

void BusSchedule::reset_faults() {
  for (int i = 0; i < num_drives_; ++i) reset_fault(i);
}

}  // namespace stride::can
