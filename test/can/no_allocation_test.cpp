// The real-time paths of the can module (codec, loopback bus, bus schedule, log append) must not
// touch the heap once constructed: the control loop runs them 400 times a second.
#include <gtest/gtest.h>

#include <cstring>

#include "stride/can/bus_schedule.hpp"
#include "stride/can/candump_log.hpp"
#include "stride/can/loopback_transport.hpp"
#include "stride/can/protocol.hpp"
#include "stride/core/alloc_counter.hpp"

namespace stride::can {
namespace {

constexpr ProtocolRanges kRanges{-12.5, 12.5, -50.0, 50.0, 0.0, 500.0, 0.0, 5.0, -18.0, 18.0};

TEST(CanNoAllocationTest, SimulatedTicksDoNotAllocate) {
  ASSERT_TRUE(core::allocation_hooks_linked())
      << "the allocation hooks are not linked into this test binary: the count would be 0";

  BusScheduleConfig config;
  config.num_drives = 3;
  for (int i = 0; i < 3; ++i) config.drives[i] = {static_cast<std::uint8_t>(i + 1), kRanges};
  BusSchedule schedule(config);
  LoopbackBus bus(16, "can0");
  CandumpWriter log(1 << 18);  // 2400 lines of about 45 bytes, no flush
  EncodeStats encode_stats;

  const core::AllocationScope scope;
  for (int tick = 0; tick < 400; ++tick) {
    bus.set_time_ns(tick * 2'500'000LL);
    schedule.begin_tick();
    for (int i = 0; i < 3; ++i) {
      can_frame cmd;
      const MotorCommand c{0.1 * tick, 1.0, 50.0, 1.0, tick % 7 == 0 ? 1e9 : 0.5};
      encode_stats.add(encode_command(kRanges, schedule.drive_id(i), c, &cmd));
      if (bus.controller_end().send(cmd)) schedule.on_command_sent(schedule.drive_id(i));
      log.append(cmd, bus.time_ns(), "can0");
    }
    // The simulated drives answer every command.
    can_frame rx[8];
    const int n = bus.drive_end().receive(rx, nullptr, 8);
    for (int k = 0; k < n; ++k) {
      const CommandResult got = decode_command(kRanges, rx[k]);
      MotorReply reply;
      reply.drive_id = static_cast<std::uint8_t>(got.drive_id);
      reply.position = got.command.position;
      can_frame out;
      encode_reply(kRanges, 0x000, reply, &out);
      bus.drive_end().send(out);
    }
    std::int64_t stamps[8];
    const int m = bus.controller_end().receive(rx, stamps, 8);
    for (int k = 0; k < m; ++k) {
      schedule.on_frame(rx[k], stamps[k]);
      log.append(rx[k], stamps[k], "can0");
    }
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(scope.deallocation_count(), 0u);
  // And the loop did what it should, so the zero above is not vacuous.
  EXPECT_EQ(schedule.stats().valid, 3u * 400u);
  EXPECT_FALSE(schedule.any_fault());
  EXPECT_GT(encode_stats.clamped_fields, 0u);
  EXPECT_EQ(log.lines_appended(), 2u * 3u * 400u);
}

}  // namespace
}  // namespace stride::can
