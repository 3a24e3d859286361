// libFuzzer target for the receive path: arbitrary bytes become CAN frames (the DLC taken from a
// byte, so DLCs above 8 are exercised too) fed to the reply decoder and a bus schedule, and the
// whole input is also parsed as a candump line. Checks that nothing reads out of bounds (run it
// with ASan/UBSan), that decoded values stay inside their ranges, and that every frame is
// counted exactly once. Not a unit test (not *_test.cpp). Build and run from the repo root:
//   clang++ -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined -Iinclude \
//     test/can/fuzz_reply_decoder.cpp src/can/protocol.cpp src/can/bus_schedule.cpp \
//     src/can/candump_log.cpp -o build-can/fuzz_reply_decoder
//   ./build-can/fuzz_reply_decoder -max_total_time=30 -max_len=512 build-can/fuzz_corpus
#include <linux/can.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "stride/can/bus_schedule.hpp"
#include "stride/can/candump_log.hpp"
#include "stride/can/protocol.hpp"

namespace {

using namespace stride::can;

constexpr ProtocolRanges kRanges{-12.5, 12.5, -50.0, 50.0, 0.0, 500.0, 0.0, 5.0, -18.0, 18.0};

void check(bool ok) {
  if (!ok) std::abort();
}

bool within(double x, double min, double max) { return x >= min && x <= max; }

std::uint64_t total(const BusScheduleStats& s) {
  return s.valid + s.foreign_id + s.wrong_dlc + s.unknown_id + s.duplicate + s.stale + s.malformed;
}

// Layout of one 14-byte record: [control][dlc][can_id x4][data x8]. control bit 0 starts a tick,
// bits 1-3 mark a command sent to drive 1..3.
constexpr std::size_t kRecord = 14;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  BusScheduleConfig config;
  config.num_drives = 3;
  config.drives[0] = {0x01, kRanges};
  config.drives[1] = {0x02, kRanges};
  config.drives[2] = {0x03, kRanges};
  BusSchedule schedule(config);
  check(schedule.num_drives() == 3);

  std::uint64_t frames = 0;
  for (std::size_t at = 0; at + kRecord <= size; at += kRecord) {
    const std::uint8_t* r = data + at;
    if (r[0] & 1) schedule.begin_tick();
    for (int d = 0; d < 3; ++d) {
      if (r[0] & (2u << d)) schedule.on_command_sent(static_cast<std::uint8_t>(d + 1));
    }
    can_frame frame;
    std::memset(&frame, 0, sizeof(frame));
    frame.can_dlc = r[1];
    std::memcpy(&frame.can_id, r + 2, 4);
    std::memcpy(frame.data, r + 6, 8);

    const ReplyResult decoded = decode_reply(kRanges, frame);
    if (decoded.ok()) {
      check(frame.can_dlc >= 6 && frame.can_dlc <= 8);
      check(within(decoded.reply.position, kRanges.p_min, kRanges.p_max));
      check(within(decoded.reply.velocity, kRanges.v_min, kRanges.v_max));
      check(within(decoded.reply.torque, kRanges.t_min, kRanges.t_max));
      check(decoded.reply.byte6.has_value() == (frame.can_dlc >= 7));
      check(decoded.reply.byte7.has_value() == (frame.can_dlc == 8));
      // Re-encoding what was decoded gives back the same bytes: the codes are exact.
      can_frame again;
      encode_reply(kRanges, frame.can_id, decoded.reply, &again);
      check(std::memcmp(again.data, frame.data, frame.can_dlc) == 0);
    }
    const FrameClass c = schedule.on_frame(frame, static_cast<std::int64_t>(at));
    check(c != FrameClass::kValid || decoded.ok());
    ++frames;
    check(total(schedule.stats()) == frames);

    // The command side too: a decoded command re-encodes to the same bytes.
    const CommandResult cmd = decode_command(kRanges, frame);
    if (cmd.ok()) {
      can_frame again;
      const EncodeReport report = encode_command(kRanges, cmd.drive_id, cmd.command, &again);
      check(!report.changed());
      check(std::memcmp(again.data, frame.data, 8) == 0);
    }
  }

  // Any input as a candump line: parsing never overruns, and what parses formats back to a line
  // that parses to the same frame.
  CandumpRecord rec;
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  if (parse_candump_line(line, &rec) == CandumpParseError::kNone) {
    char buf[kCandumpMaxLine];
    const std::size_t n =
        format_candump_line(rec.frame, rec.timestamp_ns, rec.interface, buf, sizeof(buf));
    if (n > 0) {
      CandumpRecord back;
      check(parse_candump_line(std::string_view(buf, n), &back) == CandumpParseError::kNone);
      check(back.frame.can_id == rec.frame.can_id && back.frame.can_dlc == rec.frame.can_dlc);
    }
  }
  return 0;
}
