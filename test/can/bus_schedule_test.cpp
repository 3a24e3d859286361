#include "stride/can/bus_schedule.hpp"

#include <gtest/gtest.h>

#include <cstring>

namespace stride::can {
namespace {

constexpr ProtocolRanges kRanges{-12.5, 12.5, -50.0, 50.0, 0.0, 500.0, 0.0, 5.0, -18.0, 18.0};

BusScheduleConfig three_drives(int timeout = 3) {
  BusScheduleConfig c;
  c.num_drives = 3;
  c.drives[0] = {0x01, kRanges};
  c.drives[1] = {0x02, kRanges};
  c.drives[2] = {0x03, kRanges};
  c.reply_timeout_ticks = timeout;
  return c;
}

// A reply from `drive`, on the default reply CAN ID (0) unless told otherwise.
can_frame reply(std::uint8_t drive, double position, std::uint8_t dlc = 6,
                std::uint32_t can_id = 0x000) {
  MotorReply r;
  r.drive_id = drive;
  r.position = position;
  can_frame f;
  encode_reply(kRanges, can_id, r, &f);
  f.can_dlc = dlc;
  return f;
}

void command_all(BusSchedule& s) {
  for (int i = 0; i < s.num_drives(); ++i) ASSERT_TRUE(s.on_command_sent(s.drive_id(i)));
}

TEST(BusScheduleTest, ValidatesConfig) {
  EXPECT_EQ(validate(three_drives()), nullptr);
  BusScheduleConfig c = three_drives();
  c.num_drives = 4;
  EXPECT_NE(validate(c), nullptr);
  c = three_drives();
  c.drives[2].id = 0x01;
  EXPECT_NE(validate(c), nullptr);
  c = three_drives(0);
  EXPECT_NE(validate(c), nullptr);
  c = three_drives();
  c.drives[1].ranges.p_max = c.drives[1].ranges.p_min;
  EXPECT_NE(validate(c), nullptr);
  c.num_drives = 0;
  EXPECT_NE(validate(c), nullptr);
  c = three_drives();
  c.drives[0].id = 0;  // 0 names no drive
  EXPECT_NE(validate(c), nullptr);
  c = three_drives();
  c.reply_can_id = 0x800;  // not a standard ID
  EXPECT_NE(validate(c), nullptr);
  c.reply_can_id = 0x7FF;
  EXPECT_EQ(validate(c), nullptr);
  c.reply_can_id = 0x02;  // drive 0x02 would take the replies as its commands
  EXPECT_NE(validate(c), nullptr);
}

TEST(BusScheduleTest, ValidateMessagesSayWhatIsAllowed) {
  BusScheduleConfig c = three_drives();
  c.num_drives = 4;
  EXPECT_STREQ(validate(c), "num_drives must be 1 to 3 (a bus carries up to 3 drives at 400 Hz)");
  c = three_drives();
  c.drives[2].id = 0x01;
  EXPECT_STREQ(validate(c), "drive IDs on one bus must all be different");
  c = three_drives();
  c.reply_can_id = 0x800;
  EXPECT_STREQ(validate(c), "reply_can_id must be a standard CAN ID, 0 to 0x7FF");
}

TEST(BusScheduleTest, StoresValidRepliesWithTickAndTimestamp) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x02, 1.0), 5'000), FrameClass::kValid);
  const int i = s.index_of(0x02);
  ASSERT_EQ(i, 1);
  EXPECT_TRUE(s.latest(i).valid);
  EXPECT_NEAR(s.latest(i).reply.position, 1.0, 25.0 / 65535);
  EXPECT_EQ(s.latest(i).timestamp_ns, 5'000);
  EXPECT_EQ(s.latest(i).tick, s.tick());
  EXPECT_TRUE(s.replied_this_tick(i));
  EXPECT_FALSE(s.replied_this_tick(0));
  EXPECT_FALSE(s.latest(0).valid);
  EXPECT_EQ(s.stats().valid, 1u);
  // Replies of DLC 7 and 8 are valid too.
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0, 7), 0), FrameClass::kValid);
  EXPECT_EQ(s.on_frame(reply(0x03, 0.0, 8), 0), FrameClass::kValid);
}

TEST(BusScheduleTest, CountsWrongDlc) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0, 5), 0), FrameClass::kWrongDlc);
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0, 9), 0), FrameClass::kWrongDlc);
  EXPECT_EQ(s.stats().wrong_dlc, 2u);
  EXPECT_FALSE(s.latest(0).valid);                                 // never passed on as data
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kValid);  // a good one still counts
}

TEST(BusScheduleTest, CountsUnknownIds) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x07, 0.0), 0), FrameClass::kUnknownId);
  EXPECT_EQ(s.stats().unknown_id, 1u);
  EXPECT_FALSE(s.on_command_sent(0x07));
}

TEST(BusScheduleTest, CountsForeignCanIdsEvenWithADriveIdInData0) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  // Another node on 0x001 whose first byte happens to be drive 0x01's ID: not a reply.
  EXPECT_EQ(s.on_frame(reply(0x01, 1.0, 6, 0x001), 0), FrameClass::kForeignId);
  // Whatever its DLC: a foreign frame is not ours to judge.
  EXPECT_EQ(s.on_frame(reply(0x02, 1.0, 3, 0x7FF), 0), FrameClass::kForeignId);
  // Stray bits above the 11-bit ID do not alias onto the reply ID.
  can_frame f = reply(0x03, 1.0);
  f.can_id = 0x800;
  EXPECT_EQ(s.on_frame(f, 0), FrameClass::kForeignId);
  EXPECT_EQ(s.stats().foreign_id, 3u);
  EXPECT_EQ(s.stats().valid, 0u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(s.latest(i).valid) << i;  // never passed on as data
    EXPECT_FALSE(s.replied_this_tick(i)) << i;
  }
  // The real reply still counts (a foreign frame does not make it a duplicate).
  EXPECT_EQ(s.on_frame(reply(0x01, 0.5), 0), FrameClass::kValid);
  EXPECT_NEAR(s.latest(0).reply.position, 0.5, 1e-3);
}

TEST(BusScheduleTest, AcceptsRepliesOnlyOnTheConfiguredReplyId) {
  BusScheduleConfig c = three_drives();
  c.reply_can_id = 0x010;
  ASSERT_EQ(validate(c), nullptr);
  BusSchedule s(c);
  s.begin_tick();
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kForeignId);  // on 0x000
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0, 6, 0x010), 0), FrameClass::kValid);
  EXPECT_EQ(s.stats().foreign_id, 1u);
  EXPECT_EQ(s.stats().valid, 1u);
}

TEST(BusScheduleTest, CountsDuplicatesAndKeepsTheFirst) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x01, 1.0), 10), FrameClass::kValid);
  EXPECT_EQ(s.on_frame(reply(0x01, 2.0), 20), FrameClass::kDuplicate);
  EXPECT_EQ(s.stats().duplicate, 1u);
  EXPECT_NEAR(s.latest(0).reply.position, 1.0, 1e-3);
  EXPECT_EQ(s.latest(0).timestamp_ns, 10);
  s.begin_tick();  // a new tick opens a new window
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x01, 2.0), 30), FrameClass::kValid);
}

TEST(BusScheduleTest, CountsStaleRepliesFromUncommandedDrives) {
  BusSchedule s(three_drives());
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kStale);  // before any tick
  s.begin_tick();
  ASSERT_TRUE(s.on_command_sent(0x01));
  EXPECT_EQ(s.on_frame(reply(0x02, 0.0), 0), FrameClass::kStale);  // 0x02 not commanded
  s.begin_tick();
  // 0x01 was commanded last tick: its late reply is still accepted.
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kValid);
  s.begin_tick();
  // Two ticks after the last command: stale.
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kStale);
  EXPECT_EQ(s.stats().stale, 3u);
}

TEST(BusScheduleTest, CountsMalformedFrames) {
  BusSchedule s(three_drives());
  s.begin_tick();
  command_all(s);
  can_frame f = reply(0x01, 0.0);
  f.can_id = CAN_ERR_FLAG | 0x40;
  EXPECT_EQ(s.on_frame(f, 0), FrameClass::kMalformed);
  f.can_id = 0x000 | CAN_RTR_FLAG;
  EXPECT_EQ(s.on_frame(f, 0), FrameClass::kMalformed);
  f.can_id = 0x000 | CAN_EFF_FLAG;
  EXPECT_EQ(s.on_frame(f, 0), FrameClass::kMalformed);
  EXPECT_EQ(s.stats().malformed, 3u);
  EXPECT_FALSE(s.latest(0).valid);
}

TEST(BusScheduleTest, LatchesTimeoutAfterConfiguredSilentTicks) {
  BusSchedule s(three_drives(3));
  // Tick 1: everyone answers.
  s.begin_tick();
  command_all(s);
  for (std::uint8_t id : {0x01, 0x02, 0x03})
    ASSERT_EQ(s.on_frame(reply(id, 0.0), 0), FrameClass::kValid);
  // Drive 0x02 goes silent; the others keep answering.
  for (int silent = 1; silent <= 3; ++silent) {
    s.begin_tick();
    EXPECT_FALSE(s.faulted(1)) << "after " << silent - 1 << " silent ticks";
    command_all(s);
    ASSERT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kValid);
    ASSERT_EQ(s.on_frame(reply(0x03, 0.0), 0), FrameClass::kValid);
  }
  s.begin_tick();  // closes the third silent tick
  EXPECT_EQ(s.missed_ticks(1), 3);
  EXPECT_TRUE(s.faulted(1));
  EXPECT_FALSE(s.faulted(0));
  EXPECT_FALSE(s.faulted(2));
  EXPECT_TRUE(s.any_fault());
  EXPECT_EQ(s.stats().timeouts, 1u);
  EXPECT_EQ(s.stats().missed_replies, 3u);

  // Latched: a reply alone does not clear it.
  command_all(s);
  EXPECT_EQ(s.on_frame(reply(0x02, 0.0), 0), FrameClass::kValid);
  s.begin_tick();
  EXPECT_TRUE(s.faulted(1));
  EXPECT_EQ(s.missed_ticks(1), 0);
  s.reset_fault(1);
  EXPECT_FALSE(s.faulted(1));
  EXPECT_FALSE(s.any_fault());
  EXPECT_EQ(s.stats().timeouts, 1u);
}

TEST(BusScheduleTest, ReplyResetsTheSilentCount) {
  BusSchedule s(three_drives(3));
  for (int tick = 0; tick < 20; ++tick) {
    s.begin_tick();
    command_all(s);
    // Drive 0x01 answers every other tick only: never 3 in a row missing.
    if (tick % 2 == 0) s.on_frame(reply(0x01, 0.0), 0);
    s.on_frame(reply(0x02, 0.0), 0);
    s.on_frame(reply(0x03, 0.0), 0);
  }
  EXPECT_FALSE(s.any_fault());
  EXPECT_GT(s.stats().missed_replies, 0u);
}

TEST(BusScheduleTest, UncommandedDrivesDoNotTimeOut) {
  BusSchedule s(three_drives(3));
  for (int tick = 0; tick < 10; ++tick) s.begin_tick();  // e.g. before motor mode is entered
  EXPECT_FALSE(s.any_fault());
  EXPECT_EQ(s.stats().missed_replies, 0u);
}

TEST(BusScheduleTest, RepliesArrivingOneTickLateAreNotMissed) {
  // Receive-then-send order: the reply read in tick k answers the command of tick k-1.
  BusSchedule s(three_drives(3));
  s.begin_tick();
  command_all(s);
  for (int tick = 0; tick < 10; ++tick) {
    s.begin_tick();
    for (std::uint8_t id : {0x01, 0x02, 0x03})
      ASSERT_EQ(s.on_frame(reply(id, 0.0), 0), FrameClass::kValid);
    command_all(s);
  }
  EXPECT_FALSE(s.any_fault());
  EXPECT_EQ(s.stats().missed_replies, 3u);  // only the very first tick, before any reply
}

TEST(BusScheduleTest, InvalidConfigHasNoDrives) {
  BusScheduleConfig c = three_drives();
  c.drives[1].id = 0x01;
  BusSchedule s(c);
  EXPECT_EQ(s.num_drives(), 0);
  s.begin_tick();
  EXPECT_EQ(s.on_frame(reply(0x01, 0.0), 0), FrameClass::kUnknownId);
}

}  // namespace
}  // namespace stride::can
