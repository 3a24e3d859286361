// The "MIT mode" drive protocol (Mini Cheetah motor controller, CubeMars AK drives): packing of
// command frames, unpacking of reply frames, and the special mode frames. Pure functions on
// `can_frame`, no allocation, no exceptions: this runs inside the 400 Hz control tick.
#pragma once

#include <linux/can.h>

#include <cstdint>
#include <optional>

namespace stride::can {

// Bit widths of the packed fields (both directions use the same widths for p, v, t).
inline constexpr int kPositionBits = 16;
inline constexpr int kVelocityBits = 12;
inline constexpr int kKpBits = 12;
inline constexpr int kKdBits = 12;
inline constexpr int kTorqueBits = 12;

inline constexpr std::uint8_t kCommandDlc = 8;
inline constexpr std::uint8_t kMinReplyDlc = 6;
inline constexpr std::uint8_t kMaxReplyDlc = 8;

// Physical ranges that the 16/12-bit fields are scaled to. They are a property of the drive
// firmware (its P_MIN, P_MAX, ... constants) and come from the board file; the caller fills them.
// The reply's current/torque field uses t_min/t_max.
struct ProtocolRanges {
  double p_min, p_max;    // rad
  double v_min, v_max;    // rad/s
  double kp_min, kp_max;  // Nm/rad
  double kd_min, kd_max;  // Nm s/rad
  double t_min, t_max;    // Nm (or A, if the firmware reports current)
};

// nullptr if every range is finite with min < max, else which range is wrong (a static string).
// For start-up validation of the board file.
const char* validate_ranges(const ProtocolRanges& ranges);

// One impedance command: tau = kp (position - q) + kd (velocity - qd) + torque.
struct MotorCommand {
  double position = 0.0;
  double velocity = 0.0;
  double kp = 0.0;
  double kd = 0.0;
  double torque = 0.0;
};

// Bit masks naming the fields of a command in EncodeReport.
enum CommandField : std::uint8_t {
  kFieldPosition = 1u << 0,
  kFieldVelocity = 1u << 1,
  kFieldKp = 1u << 2,
  kFieldKd = 1u << 3,
  kFieldTorque = 1u << 4,
};

// What encoding had to change. A non-zero nan_mask means the controller produced garbage: the
// safety monitor should treat it as a fault; encoding only guarantees the frame sent is harmless.
struct EncodeReport {
  std::uint8_t clamped_mask = 0;  // fields outside [min, max] (including +-inf), clamped
  std::uint8_t nan_mask = 0;      // fields that were NaN, replaced by their safe value
  // The packed bytes would have read as an enter/exit/zero special frame (all fields at full
  // scale and torque 3 steps or less below it); torque was lowered to keep it a plain command.
  bool special_alias_avoided = false;

  bool changed() const { return clamped_mask != 0 || nan_mask != 0 || special_alias_avoided; }
};

// Running totals of EncodeReport, for the run report.
struct EncodeStats {
  std::uint64_t commands = 0;
  std::uint64_t clamped_fields = 0;
  std::uint64_t nan_fields = 0;
  std::uint64_t special_aliases_avoided = 0;

  void add(const EncodeReport& report);
};

// Float <-> unsigned with `bits` bits over [min, max]. Clamps first, so values outside the range
// saturate instead of wrapping; both ends are exact (min -> 0, max -> 2^bits - 1). NaN maps to the
// code of 0 clamped into the range. A degenerate range (max <= min) encodes as 0.
std::uint32_t float_to_uint(double x, double min, double max, int bits);
double uint_to_float(std::uint32_t u, double min, double max, int bits);

// Packs a command for drive `drive_id` (standard 11-bit ID). The safe value of a NaN field is 0
// clamped into its range: no stiffness, no damping, no feed-forward, so the drive goes limp rather
// than doing something. A NaN position also forces kp to its safe value, because a stiffness
// toward a made-up target (0) would yank the joint.
EncodeReport encode_command(const ProtocolRanges& ranges, std::uint32_t drive_id,
                            const MotorCommand& command, can_frame* out);

// Why a received frame is not a usable reply (or a command, for the drive side).
enum class DecodeError : std::uint8_t {
  kNone = 0,
  kBadDlc,        // reply: DLC not 6, 7 or 8; command: DLC not 8
  kExtendedId,    // the protocol uses 11-bit IDs only
  kRemoteFrame,   // RTR carries no data
  kErrorFrame,    // a controller error frame is not drive data
  kSpecialFrame,  // decode_command only: an enter/exit/zero frame, see classify_command
};

const char* to_string(DecodeError error);

// A drive's answer. The optional bytes are firmware-specific (CubeMars AK: data[6] temperature,
// data[7] error code); they are kept raw, the board file says how to read them.
struct MotorReply {
  std::uint8_t drive_id = 0;  // data[0], not the CAN ID (drives answer on the host's ID)
  double position = 0.0;
  double velocity = 0.0;
  double torque = 0.0;
  std::optional<std::uint8_t> byte6;
  std::optional<std::uint8_t> byte7;
};

struct ReplyResult {
  DecodeError error = DecodeError::kNone;
  MotorReply reply;

  bool ok() const { return error == DecodeError::kNone; }
};

// Unpacks a reply; never reads past data[can_dlc - 1] nor past data[7].
ReplyResult decode_reply(const ProtocolRanges& ranges, const can_frame& frame);

// The simulated drives use the same codec from the other side.
void encode_reply(const ProtocolRanges& ranges, std::uint32_t can_id, const MotorReply& reply,
                  can_frame* out);

struct CommandResult {
  DecodeError error = DecodeError::kNone;
  std::uint32_t drive_id = 0;
  MotorCommand command;

  bool ok() const { return error == DecodeError::kNone; }
};

CommandResult decode_command(const ProtocolRanges& ranges, const can_frame& frame);

// Special frames: FF FF FF FF FF FF FF xx.
enum class CommandKind : std::uint8_t {
  kCommand,         // a plain impedance command
  kEnterMotorMode,  // ... FC
  kExitMotorMode,   // ... FD
  kSetZero,         // ... FE
  kInvalid,         // not a DLC-8 standard data frame
};

CommandKind classify_command(const can_frame& frame);

// Fills a special frame for drive `drive_id`. `kind` must be one of the three special kinds;
// anything else writes an exit-motor-mode frame, the safe choice.
void make_special_frame(std::uint32_t drive_id, CommandKind kind, can_frame* out);

}  // namespace stride::can
