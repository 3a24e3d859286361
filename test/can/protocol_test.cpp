#include "stride/can/protocol.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

namespace stride::can {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The ranges of a CubeMars AK80-9 style drive.
ProtocolRanges ak_ranges() {
  return ProtocolRanges{-12.5, 12.5, -50.0, 50.0, 0.0, 500.0, 0.0, 5.0, -18.0, 18.0};
}

// Ranges in which a field's code equals its value, so bytes can be checked by eye.
ProtocolRanges identity_ranges() {
  return ProtocolRanges{0.0, 65535.0, 0.0, 4095.0, 0.0, 4095.0, 0.0, 4095.0, 0.0, 4095.0};
}

// One command field: how to set it, read it back, its range and width.
struct Field {
  const char* name;
  CommandField mask;
  double MotorCommand::*member;
  double min;
  double max;
  int bits;
};

std::vector<Field> fields(const ProtocolRanges& r) {
  return {{"position", kFieldPosition, &MotorCommand::position, r.p_min, r.p_max, kPositionBits},
          {"velocity", kFieldVelocity, &MotorCommand::velocity, r.v_min, r.v_max, kVelocityBits},
          {"kp", kFieldKp, &MotorCommand::kp, r.kp_min, r.kp_max, kKpBits},
          {"kd", kFieldKd, &MotorCommand::kd, r.kd_min, r.kd_max, kKdBits},
          {"torque", kFieldTorque, &MotorCommand::torque, r.t_min, r.t_max, kTorqueBits}};
}

double step(const Field& f) { return (f.max - f.min) / ((1 << f.bits) - 1); }

// Encodes a command whose field `f` is `x` (others 0) and decodes what the drive would see.
double round_trip(const ProtocolRanges& r, const Field& f, double x, EncodeReport* report) {
  MotorCommand c;
  c.*f.member = x;
  can_frame frame;
  *report = encode_command(r, 7, c, &frame);
  const CommandResult decoded = decode_command(r, frame);
  EXPECT_TRUE(decoded.ok()) << to_string(decoded.error);
  return decoded.command.*f.member;
}

TEST(MitProtocolTest, PacksKnownCommandBytesExactly) {
  // Codes p=0x1234 v=0xABC kp=0xDEF kd=0x123 t=0x456, laid out by hand from the packing rule:
  // 12 34 | AB | C<<4|D | EF | 12 | 3<<4|4 | 56.
  const MotorCommand c{4660.0, 2748.0, 3567.0, 291.0, 1110.0};
  can_frame frame;
  const EncodeReport report = encode_command(identity_ranges(), 0x03, c, &frame);
  EXPECT_FALSE(report.changed());
  EXPECT_EQ(frame.can_id, 0x03u);
  EXPECT_EQ(frame.can_dlc, 8);
  const std::uint8_t expected[8] = {0x12, 0x34, 0xAB, 0xCD, 0xEF, 0x12, 0x34, 0x56};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(frame.data[i], expected[i]) << "byte " << i;
}

TEST(MitProtocolTest, PacksZeroCommandOnRealRanges) {
  // Mid-scale: p = round(0.5 * 65535) = 32768 = 0x8000, v = t = round(0.5 * 4095) = 0x800.
  can_frame frame;
  encode_command(ak_ranges(), 0x01, MotorCommand{}, &frame);
  const std::uint8_t expected[8] = {0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(frame.data[i], expected[i]) << "byte " << i;

  // p = max -> FFFF, v = min -> 000, kp = max -> FFF, kd = mid -> 800, t = min -> 000.
  encode_command(ak_ranges(), 0x01, MotorCommand{12.5, -50.0, 500.0, 2.5, -18.0}, &frame);
  const std::uint8_t edges[8] = {0xFF, 0xFF, 0x00, 0x0F, 0xFF, 0x80, 0x00, 0x00};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(frame.data[i], edges[i]) << "byte " << i;
}

TEST(MitProtocolTest, RoundTripsAtRangeEdges) {
  const ProtocolRanges r = ak_ranges();
  for (const Field& f : fields(r)) {
    SCOPED_TRACE(f.name);
    EncodeReport report;
    // Both ends are exact.
    EXPECT_EQ(round_trip(r, f, f.min, &report), f.min);
    EXPECT_FALSE(report.changed());
    EXPECT_EQ(round_trip(r, f, f.max, &report), f.max);
    EXPECT_FALSE(report.changed());
    // Just inside: within half a step, not flagged.
    const double in_lo = f.min + 0.3 * step(f);
    const double in_hi = f.max - 0.3 * step(f);
    EXPECT_NEAR(round_trip(r, f, in_lo, &report), in_lo, 0.5 * step(f));
    EXPECT_EQ(report.clamped_mask, 0);
    EXPECT_NEAR(round_trip(r, f, in_hi, &report), in_hi, 0.5 * step(f));
    EXPECT_EQ(report.clamped_mask, 0);
    // Beyond, and at infinity: clamped to the end, flagged, never wrapped to the other end.
    for (const double x : {f.max + 1e-9, f.max + 100.0, kInf}) {
      EXPECT_EQ(round_trip(r, f, x, &report), f.max) << x;
      EXPECT_EQ(report.clamped_mask, f.mask) << x;
    }
    for (const double x : {f.min - 1e-9, f.min - 100.0, -kInf}) {
      EXPECT_EQ(round_trip(r, f, x, &report), f.min) << x;
      EXPECT_EQ(report.clamped_mask, f.mask) << x;
    }
  }
}

TEST(MitProtocolTest, MapsNanToSafeValueAndReportsIt) {
  const ProtocolRanges r = ak_ranges();
  for (const Field& f : fields(r)) {
    SCOPED_TRACE(f.name);
    EncodeReport report;
    const double safe = std::clamp(0.0, f.min, f.max);
    EXPECT_NEAR(round_trip(r, f, kNan, &report), safe, 0.5 * step(f));
    EXPECT_EQ(report.nan_mask, f.mask);
    EXPECT_EQ(report.clamped_mask, 0);
  }
  // A range that excludes 0: the safe value is the end nearest 0.
  ProtocolRanges shifted = r;
  shifted.kd_min = 1.0;
  EncodeReport report;
  MotorCommand c;
  c.kd = kNan;
  can_frame frame;
  report = encode_command(shifted, 1, c, &frame);
  EXPECT_EQ(decode_command(shifted, frame).command.kd, 1.0);
  EXPECT_EQ(report.nan_mask, kFieldKd);
}

TEST(MitProtocolTest, NanPositionAlsoDropsStiffness) {
  const ProtocolRanges r = ak_ranges();
  MotorCommand c{kNan, 0.0, 300.0, 1.0, 0.0};
  can_frame frame;
  const EncodeReport report = encode_command(r, 1, c, &frame);
  EXPECT_EQ(report.nan_mask, kFieldPosition);
  const CommandResult decoded = decode_command(r, frame);
  EXPECT_EQ(decoded.command.kp, 0.0);
  EXPECT_NEAR(decoded.command.kd, 1.0, 5.0 / 4095);  // damping is kept: it only brakes
}

TEST(MitProtocolTest, CountsReportsInStats) {
  EncodeStats stats;
  EncodeReport a;
  a.clamped_mask = kFieldKp | kFieldTorque;
  EncodeReport b;
  b.nan_mask = kFieldPosition;
  b.special_alias_avoided = true;
  stats.add(a);
  stats.add(b);
  EXPECT_EQ(stats.commands, 2u);
  EXPECT_EQ(stats.clamped_fields, 2u);
  EXPECT_EQ(stats.nan_fields, 1u);
  EXPECT_EQ(stats.special_aliases_avoided, 1u);
}

TEST(MitProtocolTest, QuantizationErrorIsAtMostHalfAStep) {
  const ProtocolRanges r = ak_ranges();
  for (const Field& f : fields(r)) {
    SCOPED_TRACE(f.name);
    const double half = 0.5 * step(f) * (1.0 + 1e-9);
    for (int i = 0; i <= 10007; ++i) {  // not a multiple of the step count: hits between codes
      const double x = f.min + (f.max - f.min) * i / 10007.0;
      const std::uint32_t u = float_to_uint(x, f.min, f.max, f.bits);
      EXPECT_LE(u, (1u << f.bits) - 1);
      ASSERT_LE(std::abs(uint_to_float(u, f.min, f.max, f.bits) - x), half) << x;
    }
  }
}

TEST(MitProtocolTest, CodesAreMonotonicAndCoverFullScale) {
  EXPECT_EQ(float_to_uint(-12.5, -12.5, 12.5, 16), 0u);
  EXPECT_EQ(float_to_uint(12.5, -12.5, 12.5, 16), 65535u);
  EXPECT_EQ(float_to_uint(-18.0, -18.0, 18.0, 12), 0u);
  EXPECT_EQ(float_to_uint(18.0, -18.0, 18.0, 12), 4095u);
  std::uint32_t last = 0;
  for (int i = 0; i <= 1000; ++i) {
    const std::uint32_t u = float_to_uint(-18.0 + 36.0 * i / 1000.0, -18.0, 18.0, 12);
    EXPECT_GE(u, last);
    last = u;
  }
  EXPECT_EQ(float_to_uint(1.0, 2.0, 2.0, 12), 0u);  // degenerate range
}

TEST(MitProtocolTest, NeverEncodesASpecialFrameByAccident) {
  // All fields at full scale and torque 2 steps below: the bytes would read FF..FF FD (exit).
  const ProtocolRanges r = ak_ranges();
  const double t = r.t_max - 2.0 * (r.t_max - r.t_min) / 4095.0;
  can_frame frame;
  const EncodeReport report = encode_command(r, 1, MotorCommand{12.5, 50.0, 500.0, 5.0, t}, &frame);
  EXPECT_TRUE(report.special_alias_avoided);
  EXPECT_EQ(classify_command(frame), CommandKind::kCommand);
  EXPECT_EQ(frame.data[7], 0xFB);
  // Full-scale torque (FF..FF FF) is not special and is left alone.
  const EncodeReport full =
      encode_command(r, 1, MotorCommand{12.5, 50.0, 500.0, 5.0, 18.0}, &frame);
  EXPECT_FALSE(full.special_alias_avoided);
  EXPECT_EQ(frame.data[7], 0xFF);
}

TEST(MitProtocolTest, BuildsAndRecognizesSpecialFrames) {
  struct Case {
    CommandKind kind;
    std::uint8_t last;
  };
  for (const Case c :
       {Case{CommandKind::kEnterMotorMode, 0xFC}, Case{CommandKind::kExitMotorMode, 0xFD},
        Case{CommandKind::kSetZero, 0xFE}}) {
    can_frame frame;
    make_special_frame(0x05, c.kind, &frame);
    EXPECT_EQ(frame.can_id, 0x05u);
    EXPECT_EQ(frame.can_dlc, 8);
    for (int i = 0; i < 7; ++i) EXPECT_EQ(frame.data[i], 0xFF);
    EXPECT_EQ(frame.data[7], c.last);
    EXPECT_EQ(classify_command(frame), c.kind);
    EXPECT_EQ(decode_command(ak_ranges(), frame).error, DecodeError::kSpecialFrame);
  }
  can_frame frame;
  make_special_frame(0x05, CommandKind::kCommand, &frame);  // not special: the safe one, exit
  EXPECT_EQ(classify_command(frame), CommandKind::kExitMotorMode);
  frame.can_dlc = 7;
  EXPECT_EQ(classify_command(frame), CommandKind::kInvalid);
}

can_frame reply_frame(std::uint8_t dlc) {
  can_frame f{};
  f.can_id = 0x000;  // drives answer on the host ID
  f.can_dlc = dlc;
  const std::uint8_t bytes[8] = {0x01, 0x12, 0x34, 0xAB, 0xCD, 0xEF, 0x55, 0x66};
  std::memcpy(f.data, bytes, 8);
  return f;
}

TEST(MitReplyTest, DecodesKnownReplyBytes) {
  // p = 0x1234, v = AB<<4 | C = 0xABC, t = D<<8 | EF = 0xDEF.
  const ReplyResult r = decode_reply(identity_ranges(), reply_frame(6));
  ASSERT_TRUE(r.ok()) << to_string(r.error);
  EXPECT_EQ(r.reply.drive_id, 0x01);
  EXPECT_EQ(r.reply.position, 0x1234);
  EXPECT_EQ(r.reply.velocity, 0xABC);
  EXPECT_EQ(r.reply.torque, 0xDEF);
  EXPECT_FALSE(r.reply.byte6.has_value());
  EXPECT_FALSE(r.reply.byte7.has_value());
}

TEST(MitReplyTest, KeepsOptionalBytesOfLongerReplies) {
  const ReplyResult seven = decode_reply(identity_ranges(), reply_frame(7));
  ASSERT_TRUE(seven.ok());
  ASSERT_TRUE(seven.reply.byte6.has_value());
  EXPECT_EQ(*seven.reply.byte6, 0x55);
  EXPECT_FALSE(seven.reply.byte7.has_value());
  EXPECT_EQ(seven.reply.position, 0x1234);

  const ReplyResult eight = decode_reply(identity_ranges(), reply_frame(8));
  ASSERT_TRUE(eight.ok());
  EXPECT_EQ(*eight.reply.byte6, 0x55);
  EXPECT_EQ(*eight.reply.byte7, 0x66);
  EXPECT_EQ(eight.reply.torque, 0xDEF);
}

TEST(MitReplyTest, RejectsOtherLengthsAndFrameKinds) {
  for (const std::uint8_t dlc : {0, 1, 5, 9, 15, 255}) {
    EXPECT_EQ(decode_reply(ak_ranges(), reply_frame(dlc)).error, DecodeError::kBadDlc) << int{dlc};
  }
  can_frame f = reply_frame(8);
  f.can_id = 0x123 | CAN_EFF_FLAG;
  EXPECT_EQ(decode_reply(ak_ranges(), f).error, DecodeError::kExtendedId);
  f.can_id = 0x001 | CAN_RTR_FLAG;
  EXPECT_EQ(decode_reply(ak_ranges(), f).error, DecodeError::kRemoteFrame);
  f.can_id = CAN_ERR_FLAG | 0x40;
  EXPECT_EQ(decode_reply(ak_ranges(), f).error, DecodeError::kErrorFrame);
  EXPECT_STRNE(to_string(DecodeError::kBadDlc), to_string(DecodeError::kNone));
}

TEST(MitReplyTest, ReplyRoundTripsThroughTheDriveSide) {
  const ProtocolRanges r = ak_ranges();
  MotorReply in;
  in.drive_id = 3;
  in.position = 1.234;
  in.velocity = -7.5;
  in.torque = 4.2;
  in.byte6 = 0x28;
  can_frame frame;
  encode_reply(r, 0x000, in, &frame);
  EXPECT_EQ(frame.can_dlc, 7);
  const ReplyResult out = decode_reply(r, frame);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out.reply.drive_id, 3);
  EXPECT_NEAR(out.reply.position, in.position, 25.0 / 65535 / 2);
  EXPECT_NEAR(out.reply.velocity, in.velocity, 100.0 / 4095 / 2);
  EXPECT_NEAR(out.reply.torque, in.torque, 36.0 / 4095 / 2);
  EXPECT_EQ(out.reply.byte6, in.byte6);
}

TEST(MitProtocolTest, ValidatesRanges) {
  EXPECT_EQ(validate_ranges(ak_ranges()), nullptr);
  ProtocolRanges r = ak_ranges();
  r.v_max = r.v_min;
  EXPECT_NE(validate_ranges(r), nullptr);
  r = ak_ranges();
  r.t_max = kNan;
  EXPECT_NE(validate_ranges(r), nullptr);
}

}  // namespace
}  // namespace stride::can

namespace stride::can {
namespace {

// The reply side at the edges of its three ranges: min and max decode exactly, values beyond
// saturate at them, and one step inside stays one step inside.
TEST(MitReplyTest, RoundTripsAtRangeEdges) {
  const ProtocolRanges r = ak_ranges();
  struct Edge {
    double min, max;
    int bits;
    double MotorReply::*field;
  };
  const Edge edges[] = {{r.p_min, r.p_max, 16, &MotorReply::position},
                        {r.v_min, r.v_max, 12, &MotorReply::velocity},
                        {r.t_min, r.t_max, 12, &MotorReply::torque}};
  for (const Edge& e : edges) {
    const double step = (e.max - e.min) / ((1 << e.bits) - 1);
    const std::pair<double, double> cases[] = {{e.min, e.min},
                                               {e.max, e.max},
                                               {e.min - 10.0, e.min},
                                               {e.max + 10.0, e.max},
                                               {-kInf, e.min},
                                               {kInf, e.max},
                                               {e.min + step, e.min + step},
                                               {e.max - step, e.max - step}};
    for (const auto& [in, expected] : cases) {
      MotorReply reply;
      reply.drive_id = 7;
      reply.*e.field = in;
      can_frame frame;
      encode_reply(r, 0, reply, &frame);
      const ReplyResult back = decode_reply(r, frame);
      ASSERT_TRUE(back.ok());
      EXPECT_EQ(back.reply.drive_id, 7);
      EXPECT_NEAR(back.reply.*e.field, expected, 1e-9 * (1.0 + std::abs(expected)))
          << "bits " << e.bits << " in " << in;
    }
  }
}

}  // namespace
}  // namespace stride::can
