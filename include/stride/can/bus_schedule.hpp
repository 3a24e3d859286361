// The per-bus bookkeeping of the 400 Hz exchange: which drives were commanded, which replies came
// back, and which drives have gone quiet. Every received frame is classified (valid reply, foreign
// CAN ID, wrong DLC, unknown drive, duplicate, stale, malformed) and counted; only valid replies
// are stored. MIT-mode drives all answer on the host's CAN ID (reply_can_id) and name themselves in
// data[0], so a frame is a reply only if it arrives on that ID.
// A drive that stays silent for reply_timeout_ticks commanded ticks is latched as faulted until
// reset. Fixed size, no allocation after construction, no exceptions after construction.
#pragma once

#include <linux/can.h>

#include <array>
#include <cstdint>
#include <span>

#include "stride/can/protocol.hpp"

namespace stride::can {

inline constexpr int kMaxDrivesPerBus = 3;

struct DriveConfig {
  std::uint8_t id = 0;  // command CAN ID (1..255), and data[0] of its replies
  ProtocolRanges ranges{};
};

struct BusScheduleConfig {
  std::array<DriveConfig, kMaxDrivesPerBus> drives{};
  int num_drives = 0;
  int reply_timeout_ticks = 3;     // 7.5 ms at 400 Hz
  std::uint32_t reply_can_id = 0;  // the host's standard CAN ID, on which every drive answers
};

// nullptr if the config is usable, else what is wrong and what is allowed (a static string):
// drive count, drive IDs, reply CAN ID, ranges, timeout.
const char* validate(const BusScheduleConfig& config);

enum class FrameClass : std::uint8_t {
  kValid,      // stored as the drive's latest reply
  kForeignId,  // a standard data frame on a CAN ID other than reply_can_id (whatever its data[0])
  kWrongDlc,   // a standard data frame on reply_can_id whose DLC is not 6, 7 or 8
  kUnknownId,  // data[0] names no drive on this bus
  kDuplicate,  // a second reply from the same drive within one tick
  kStale,      // a reply from a drive that was not commanded this tick or the last
  kMalformed,  // error, remote or extended-ID frame
};

const char* to_string(FrameClass c);

struct BusScheduleStats {
  std::uint64_t ticks = 0;
  std::uint64_t valid = 0;
  std::uint64_t foreign_id = 0;
  std::uint64_t wrong_dlc = 0;
  std::uint64_t unknown_id = 0;
  std::uint64_t duplicate = 0;
  std::uint64_t stale = 0;
  std::uint64_t malformed = 0;
  std::uint64_t missed_replies = 0;  // commanded ticks that ended without a reply
  std::uint64_t timeouts = 0;        // times a drive became faulted
};

// The latest valid reply of one drive and when it came.
struct DriveReply {
  MotorReply reply;
  std::int64_t timestamp_ns = 0;
  std::uint64_t tick = 0;  // tick number (see BusSchedule::tick) it arrived in
  bool valid = false;      // false until the first reply
};

class BusSchedule {
 public:
  // `config` must pass validate(); an invalid one leaves the schedule with no drives (every reply
  // then counts as kUnknownId), so that start-up code checks validate() and reports its message.
  explicit BusSchedule(const BusScheduleConfig& config);

  // Starts a tick: closes the previous one (missed replies, timeouts) and opens a new window.
  void begin_tick();

  // Records that a command frame went out to drive `id` this tick (call only when send() returned
  // true: a command that never left cannot be answered). False if `id` is not on this bus.
  bool on_command_sent(std::uint8_t id);

  // Classifies one received frame; stores it if it is a valid reply.
  FrameClass on_frame(const can_frame& frame, std::int64_t timestamp_ns);

  int num_drives() const { return num_drives_; }
  // Index of drive `id` in the config, or -1.
  int index_of(std::uint8_t id) const;
  std::uint8_t drive_id(int index) const { return drives_[index].config.id; }

  const DriveReply& latest(int index) const { return drives_[index].latest; }
  bool replied_this_tick(int index) const { return drives_[index].replied_this_tick; }
  // Consecutive commanded ticks without a reply, up to the last begin_tick().
  int missed_ticks(int index) const { return drives_[index].missed; }

  bool faulted(int index) const { return drives_[index].faulted; }
  bool any_fault() const;
  // Clears a latched fault (an explicit operator or state-machine decision, never automatic).
  void reset_fault(int index);
  void reset_faults();

  std::uint64_t tick() const { return tick_; }
  const BusScheduleStats& stats() const { return stats_; }

 private:
  struct Drive {
    DriveConfig config;
    DriveReply latest;
    bool commanded_this_tick = false;
    bool commanded_last_tick = false;
    bool replied_this_tick = false;
    int missed = 0;
    bool faulted = false;
  };

  std::array<Drive, kMaxDrivesPerBus> drives_{};
  int num_drives_ = 0;
  int reply_timeout_ticks_ = 3;
  std::uint32_t reply_can_id_ = 0;
  std::uint64_t tick_ = 0;  // 0 before the first begin_tick()
  BusScheduleStats stats_;
};

}  // namespace stride::can
