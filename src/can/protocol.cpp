#include "stride/can/protocol.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace stride::can {
namespace {

constexpr std::uint8_t kSpecialPrefix = 0xFF;
constexpr std::uint8_t kEnterByte = 0xFC;
constexpr std::uint8_t kExitByte = 0xFD;
constexpr std::uint8_t kZeroByte = 0xFE;

constexpr std::uint32_t full_scale(int bits) { return (1u << bits) - 1u; }

bool range_ok(double min, double max) {
  return std::isfinite(min) && std::isfinite(max) && min < max;
}

// The value a NaN field is replaced with: 0, or the range end nearest to 0.
double safe_value(double min, double max) { return std::clamp(0.0, min, max); }

// Clamps and quantizes one field, recording what had to change.
std::uint32_t pack_field(double x, double min, double max, int bits, std::uint8_t field,
                         EncodeReport* report) {
  if (std::isnan(x)) {
    report->nan_mask |= field;
    x = safe_value(min, max);
  } else if (x < min || x > max) {
    report->clamped_mask |= field;
  }
  return float_to_uint(x, min, max, bits);
}

bool is_special_payload(const can_frame& frame) {
  for (int i = 0; i < 7; ++i) {
    if (frame.data[i] != kSpecialPrefix) return false;
  }
  const std::uint8_t last = frame.data[7];
  return last == kEnterByte || last == kExitByte || last == kZeroByte;
}

DecodeError check_data_frame(const can_frame& frame) {
  if (frame.can_id & CAN_ERR_FLAG) return DecodeError::kErrorFrame;
  if (frame.can_id & CAN_RTR_FLAG) return DecodeError::kRemoteFrame;
  if (frame.can_id & CAN_EFF_FLAG) return DecodeError::kExtendedId;
  return DecodeError::kNone;
}

}  // namespace

const char* validate_ranges(const ProtocolRanges& r) {
  if (!range_ok(r.p_min, r.p_max)) return "position range (p_min < p_max, both finite)";
  if (!range_ok(r.v_min, r.v_max)) return "velocity range (v_min < v_max, both finite)";
  if (!range_ok(r.kp_min, r.kp_max)) return "kp range (kp_min < kp_max, both finite)";
  if (!range_ok(r.kd_min, r.kd_max)) return "kd range (kd_min < kd_max, both finite)";
  if (!range_ok(r.t_min, r.t_max)) return "torque range (t_min < t_max, both finite)";
  return nullptr;
}

void EncodeStats::add(const EncodeReport& report) {
  ++commands;
  clamped_fields += static_cast<std::uint64_t>(std::popcount(report.clamped_mask));
  nan_fields += static_cast<std::uint64_t>(std::popcount(report.nan_mask));
  if (report.special_alias_avoided) ++special_aliases_avoided;
}

std::uint32_t float_to_uint(double x, double min, double max, int bits) {
  if (!(max > min)) return 0;  // also catches NaN bounds
  if (std::isnan(x)) x = safe_value(min, max);
  x = std::clamp(x, min, max);
  const double scale = static_cast<double>(full_scale(bits));
  // After the clamp the product is in [0, scale], so the cast cannot overflow; the extra min()
  // guards against (x - min) / (max - min) rounding to slightly above 1.
  const double code = std::round((x - min) / (max - min) * scale);
  return std::min(static_cast<std::uint32_t>(code), full_scale(bits));
}

double uint_to_float(std::uint32_t u, double min, double max, int bits) {
  const std::uint32_t top = full_scale(bits);
  u = std::min(u, top);
  // The end codes map to the exact bounds, free of rounding in the multiply.
  if (u == top) return max;
  if (u == 0) return min;
  return min + static_cast<double>(u) * (max - min) / static_cast<double>(top);
}

EncodeReport encode_command(const ProtocolRanges& r, std::uint32_t drive_id, const MotorCommand& c,
                            can_frame* out) {
  EncodeReport report;
  const std::uint32_t p =
      pack_field(c.position, r.p_min, r.p_max, kPositionBits, kFieldPosition, &report);
  const std::uint32_t v =
      pack_field(c.velocity, r.v_min, r.v_max, kVelocityBits, kFieldVelocity, &report);
  std::uint32_t kp = pack_field(c.kp, r.kp_min, r.kp_max, kKpBits, kFieldKp, &report);
  const std::uint32_t kd = pack_field(c.kd, r.kd_min, r.kd_max, kKdBits, kFieldKd, &report);
  std::uint32_t t = pack_field(c.torque, r.t_min, r.t_max, kTorqueBits, kFieldTorque, &report);
  if (report.nan_mask & kFieldPosition) {
    kp = float_to_uint(safe_value(r.kp_min, r.kp_max), r.kp_min, r.kp_max, kKpBits);
  }

  std::memset(out, 0, sizeof(*out));
  out->can_id = drive_id & CAN_SFF_MASK;
  out->can_dlc = kCommandDlc;
  out->data[0] = static_cast<std::uint8_t>(p >> 8);
  out->data[1] = static_cast<std::uint8_t>(p & 0xFF);
  out->data[2] = static_cast<std::uint8_t>(v >> 4);
  out->data[3] = static_cast<std::uint8_t>(((v & 0xF) << 4) | (kp >> 8));
  out->data[4] = static_cast<std::uint8_t>(kp & 0xFF);
  out->data[5] = static_cast<std::uint8_t>(kd >> 4);
  out->data[6] = static_cast<std::uint8_t>(((kd & 0xF) << 4) | (t >> 8));
  out->data[7] = static_cast<std::uint8_t>(t & 0xFF);

  // With every field at full scale and torque at 0xFFC..0xFFE the drive would read the frame as
  // enter motor mode / exit / set zero: lower the torque to 0xFFB, one step under the smallest
  // aliasing code (a loss of 1 to 3 LSB at the very end of the torque range).
  if (is_special_payload(*out)) {
    t = 0xFFB;
    out->data[7] = static_cast<std::uint8_t>(t & 0xFF);
    report.special_alias_avoided = true;
  }
  return report;
}

const char* to_string(DecodeError error) {
  switch (error) {
    case DecodeError::kNone:
      return "ok";
    case DecodeError::kBadDlc:
      return "wrong DLC (reply: 6, 7 or 8; command: 8)";
    case DecodeError::kExtendedId:
      return "extended (29-bit) ID";
    case DecodeError::kRemoteFrame:
      return "remote (RTR) frame";
    case DecodeError::kErrorFrame:
      return "CAN error frame";
    case DecodeError::kSpecialFrame:
      return "special (enter/exit/zero) frame";
  }
  return "unknown decode error";
}

ReplyResult decode_reply(const ProtocolRanges& r, const can_frame& frame) {
  ReplyResult result;
  result.error = check_data_frame(frame);
  if (!result.ok()) return result;
  if (frame.can_dlc < kMinReplyDlc || frame.can_dlc > kMaxReplyDlc) {
    result.error = DecodeError::kBadDlc;
    return result;
  }
  const std::uint8_t* d = frame.data;
  const std::uint32_t p = (static_cast<std::uint32_t>(d[1]) << 8) | d[2];
  const std::uint32_t v = (static_cast<std::uint32_t>(d[3]) << 4) | (d[4] >> 4);
  const std::uint32_t t = (static_cast<std::uint32_t>(d[4] & 0xF) << 8) | d[5];
  MotorReply& reply = result.reply;
  reply.drive_id = d[0];
  reply.position = uint_to_float(p, r.p_min, r.p_max, kPositionBits);
  reply.velocity = uint_to_float(v, r.v_min, r.v_max, kVelocityBits);
  reply.torque = uint_to_float(t, r.t_min, r.t_max, kTorqueBits);
  if (frame.can_dlc >= 7) reply.byte6 = d[6];
  if (frame.can_dlc >= 8) reply.byte7 = d[7];
  return result;
}

void encode_reply(const ProtocolRanges& r, std::uint32_t can_id, const MotorReply& reply,
                  can_frame* out) {
  const std::uint32_t p = float_to_uint(reply.position, r.p_min, r.p_max, kPositionBits);
  const std::uint32_t v = float_to_uint(reply.velocity, r.v_min, r.v_max, kVelocityBits);
  const std::uint32_t t = float_to_uint(reply.torque, r.t_min, r.t_max, kTorqueBits);
  std::memset(out, 0, sizeof(*out));
  out->can_id = can_id & CAN_SFF_MASK;
  out->can_dlc = 6;
  out->data[0] = reply.drive_id;
  out->data[1] = static_cast<std::uint8_t>(p >> 8);
  out->data[2] = static_cast<std::uint8_t>(p & 0xFF);
  out->data[3] = static_cast<std::uint8_t>(v >> 4);
  out->data[4] = static_cast<std::uint8_t>(((v & 0xF) << 4) | (t >> 8));
  out->data[5] = static_cast<std::uint8_t>(t & 0xFF);
  if (reply.byte6) {
    out->data[6] = *reply.byte6;
    out->can_dlc = 7;
    if (reply.byte7) {
      out->data[7] = *reply.byte7;
      out->can_dlc = 8;
    }
  }
}

CommandResult decode_command(const ProtocolRanges& r, const can_frame& frame) {
  CommandResult result;
  result.error = check_data_frame(frame);
  if (!result.ok()) return result;
  if (frame.can_dlc != kCommandDlc) {
    result.error = DecodeError::kBadDlc;
    return result;
  }
  if (is_special_payload(frame)) {
    result.error = DecodeError::kSpecialFrame;
    return result;
  }
  const std::uint8_t* d = frame.data;
  const std::uint32_t p = (static_cast<std::uint32_t>(d[0]) << 8) | d[1];
  const std::uint32_t v = (static_cast<std::uint32_t>(d[2]) << 4) | (d[3] >> 4);
  const std::uint32_t kp = (static_cast<std::uint32_t>(d[3] & 0xF) << 8) | d[4];
  const std::uint32_t kd = (static_cast<std::uint32_t>(d[5]) << 4) | (d[6] >> 4);
  const std::uint32_t t = (static_cast<std::uint32_t>(d[6] & 0xF) << 8) | d[7];
  result.drive_id = frame.can_id & CAN_SFF_MASK;
  result.command.position = uint_to_float(p, r.p_min, r.p_max, kPositionBits);
  result.command.velocity = uint_to_float(v, r.v_min, r.v_max, kVelocityBits);
  result.command.kp = uint_to_float(kp, r.kp_min, r.kp_max, kKpBits);
  result.command.kd = uint_to_float(kd, r.kd_min, r.kd_max, kKdBits);
  result.command.torque = uint_to_float(t, r.t_min, r.t_max, kTorqueBits);
  return result;
}

CommandKind classify_command(const can_frame& frame) {
  if (check_data_frame(frame) != DecodeError::kNone || frame.can_dlc != kCommandDlc) {
    return CommandKind::kInvalid;
  }
  if (!is_special_payload(frame)) return CommandKind::kCommand;
  switch (frame.data[7]) {
    case kEnterByte:
      return CommandKind::kEnterMotorMode;
    case kExitByte:
      return CommandKind::kExitMotorMode;
    default:
      return CommandKind::kSetZero;
  }
}

void make_special_frame(std::uint32_t drive_id, CommandKind kind, can_frame* out) {
  std::memset(out, 0, sizeof(*out));
  out->can_id = drive_id & CAN_SFF_MASK;
  out->can_dlc = kCommandDlc;
  std::memset(out->data, kSpecialPrefix, 7);
  switch (kind) {
    case CommandKind::kEnterMotorMode:
      out->data[7] = kEnterByte;
      break;
    case CommandKind::kSetZero:
      out->data[7] = kZeroByte;
      break;
    default:
      out->data[7] = kExitByte;
      break;
  }
}

}  // namespace stride::can
