#include "stride/can/loopback_transport.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <cstring>

namespace stride::can {
namespace {

can_frame frame(canid_t id, std::uint8_t dlc, std::uint8_t fill) {
  can_frame f{};
  f.can_id = id;
  f.can_dlc = dlc;
  std::memset(f.data, fill, dlc <= 8 ? dlc : 8);
  return f;
}

TEST(LoopbackBusTest, CarriesFramesBothWaysWithSimulatedTime) {
  LoopbackBus bus(8, "can0");
  bus.set_time_ns(1'000);
  ASSERT_TRUE(bus.controller_end().send(frame(0x01, 8, 0xAA)));
  bus.set_time_ns(2'000);
  ASSERT_TRUE(bus.drive_end().send(frame(0x00, 6, 0x55)));

  can_frame out[4];
  std::int64_t stamps[4];
  ASSERT_EQ(bus.drive_end().receive(out, stamps, 4), 1);
  EXPECT_EQ(out[0].can_id, 0x01u);
  EXPECT_EQ(out[0].can_dlc, 8);
  EXPECT_EQ(out[0].data[7], 0xAA);
  EXPECT_EQ(stamps[0], 1'000);

  ASSERT_EQ(bus.controller_end().receive(out, stamps, 4), 1);
  EXPECT_EQ(out[0].can_dlc, 6);
  EXPECT_EQ(stamps[0], 2'000);
  EXPECT_EQ(bus.controller_end().receive(out, stamps, 4), 0);  // nothing echoed back to sender

  EXPECT_STREQ(bus.controller_end().name(), "can0");
  EXPECT_EQ(bus.controller_end().stats().tx_ok, 1u);
  EXPECT_EQ(bus.controller_end().stats().rx, 1u);
}

TEST(LoopbackBusTest, PreservesOrderAcrossWrapAround) {
  LoopbackBus bus(3);
  can_frame out[3];
  std::uint8_t next = 0;
  std::uint8_t expect = 0;
  for (int round = 0; round < 10; ++round) {
    ASSERT_TRUE(bus.controller_end().send(frame(0x10, 1, next++)));
    ASSERT_TRUE(bus.controller_end().send(frame(0x10, 1, next++)));
    const int n = bus.drive_end().receive(out, nullptr, 3);  // null timestamps are allowed
    ASSERT_EQ(n, 2);
    for (int i = 0; i < n; ++i) EXPECT_EQ(out[i].data[0], expect++);
  }
}

TEST(LoopbackBusTest, RefusesAndCountsWhenQueueIsFull) {
  LoopbackBus bus(2);
  Transport& tx = bus.controller_end();
  EXPECT_TRUE(tx.send(frame(1, 8, 0)));
  EXPECT_TRUE(tx.send(frame(2, 8, 0)));
  EXPECT_FALSE(tx.send(frame(3, 8, 0)));
  EXPECT_EQ(tx.stats().tx_ok, 2u);
  EXPECT_EQ(tx.stats().tx_queue_full, 1u);
  can_frame out[1];
  EXPECT_EQ(bus.drive_end().receive(out, nullptr, 1), 1);  // respects max
  EXPECT_EQ(out[0].can_id, 1u);
  EXPECT_TRUE(tx.send(frame(4, 8, 0)));  // room again
}

TEST(LoopbackBusTest, RejectsFramesLongerThanEightBytes) {
  LoopbackBus bus(2);
  EXPECT_FALSE(bus.controller_end().send(frame(1, 9, 0)));
  EXPECT_EQ(bus.controller_end().stats().other_errors, 1u);
  EXPECT_EQ(bus.controller_end().stats().tx_ok, 0u);
}

TEST(LoopbackBusTest, CountsInjectedErrorFramesWithoutReturningThem) {
  LoopbackBus bus(8);
  can_frame busoff = frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, 8, 0);
  can_frame passive = frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8, 0);
  passive.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  can_frame overflow = frame(CAN_ERR_FLAG | CAN_ERR_CRTL, 8, 0);
  overflow.data[1] = CAN_ERR_CRTL_RX_OVERFLOW;
  can_frame ack = frame(CAN_ERR_FLAG | CAN_ERR_ACK, 8, 0);
  for (const can_frame& f : {busoff, passive, frame(0x00, 6, 1), overflow, ack}) {
    ASSERT_TRUE(bus.drive_end().send(f));
  }
  can_frame out[8];
  ASSERT_EQ(bus.controller_end().receive(out, nullptr, 8), 1);
  EXPECT_EQ(out[0].can_dlc, 6);
  const TransportStats s = bus.controller_end().stats();
  EXPECT_EQ(s.rx, 1u);
  EXPECT_EQ(s.bus_off, 1u);
  EXPECT_EQ(s.error_passive, 1u);
  EXPECT_EQ(s.controller_problems, 1u);
  EXPECT_EQ(s.other_errors, 1u);
}

}  // namespace
}  // namespace stride::can
