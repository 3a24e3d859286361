#include "stride/can/candump_log.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>

namespace stride::can {
namespace {

can_frame frame(canid_t id, std::initializer_list<std::uint8_t> bytes) {
  can_frame f{};
  f.can_id = id;
  f.can_dlc = static_cast<std::uint8_t>(bytes.size());
  std::memcpy(f.data, bytes.begin(), bytes.size());
  return f;
}

std::string format(const can_frame& f, std::int64_t ns, const char* iface = "can0") {
  char buf[kCandumpMaxLine];
  const std::size_t n = format_candump_line(f, ns, iface, buf, sizeof(buf));
  return std::string(buf, n);
}

constexpr std::int64_t kStamp = 1'700'000'000'123'456'789;  // ns; logged as .123456

TEST(CandumpFormatTest, MatchesCandumpLogLine) {
  EXPECT_EQ(format(frame(0x123, {0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77}), kStamp),
            "(1700000000.123456) can0 123#0011223344556677\n");
  // Uppercase hex, 3-digit standard IDs with leading zeros.
  EXPECT_EQ(format(frame(0x00A, {0xAB, 0xCD}), kStamp), "(1700000000.123456) can0 00A#ABCD\n");
  // Seconds padded to 10 digits, microseconds to 6.
  EXPECT_EQ(format(frame(0x7FF, {}), 42'000'001'000), "(0000000042.000001) can0 7FF#\n");
}

TEST(CandumpFormatTest, WritesExtendedErrorAndRemoteFrames) {
  EXPECT_EQ(format(frame(0x1ABCDEF0 | CAN_EFF_FLAG, {0x01}), kStamp),
            "(1700000000.123456) can0 1ABCDEF0#01\n");
  EXPECT_EQ(format(frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, {0, 0, 0, 0, 0, 0, 0, 0}), kStamp),
            "(1700000000.123456) can0 20000040#0000000000000000\n");
  can_frame rtr = frame(0x123 | CAN_RTR_FLAG, {});
  EXPECT_EQ(format(rtr, kStamp), "(1700000000.123456) can0 123#R\n");
  rtr.can_dlc = 4;
  EXPECT_EQ(format(rtr, kStamp), "(1700000000.123456) can0 123#R4\n");
  can_frame dlc = frame(0x123, {1, 2, 3, 4, 5, 6, 7, 8});
  dlc.len8_dlc = 0xF;
  EXPECT_EQ(format(dlc, kStamp), "(1700000000.123456) can0 123#0102030405060708_F\n");
}

TEST(CandumpFormatTest, RefusesBadInterfaceNamesAndSmallBuffers) {
  char buf[kCandumpMaxLine];
  const can_frame f = frame(0x1, {1});
  EXPECT_EQ(format_candump_line(f, 0, "", buf, sizeof(buf)), 0u);
  EXPECT_EQ(format_candump_line(f, 0, "name_of_16_chars", buf, sizeof(buf)), 0u);
  EXPECT_EQ(format_candump_line(f, 0, "can 0", buf, sizeof(buf)), 0u);
  EXPECT_EQ(format_candump_line(f, 0, "can0", buf, 10), 0u);
  EXPECT_EQ(format(f, -5), "(0000000000.000000) can0 001#01\n");
}

TEST(CandumpParseTest, ReadsCandumpLines) {
  CandumpRecord r;
  ASSERT_EQ(parse_candump_line("(1700000000.123456) can0 123#0011223344556677\n", &r),
            CandumpParseError::kNone);
  EXPECT_EQ(r.timestamp_ns, 1'700'000'000'123'456'000);
  EXPECT_STREQ(r.interface, "can0");
  EXPECT_EQ(r.frame.can_id, 0x123u);
  EXPECT_EQ(r.frame.can_dlc, 8);
  EXPECT_EQ(r.frame.data[7], 0x77);

  // Lowercase hex, extended ID, padded device name, candump -x direction field.
  ASSERT_EQ(parse_candump_line("(1.5)   vcan10 1abcdef0#ff R\r\n", &r), CandumpParseError::kNone);
  EXPECT_EQ(r.timestamp_ns, 1'500'000'000);
  EXPECT_STREQ(r.interface, "vcan10");
  EXPECT_EQ(r.frame.can_id, 0x1ABCDEF0u | CAN_EFF_FLAG);
  EXPECT_EQ(r.frame.can_dlc, 1);
  EXPECT_EQ(r.frame.data[0], 0xFF);

  ASSERT_EQ(parse_candump_line("(0.000001) can0 20000004#0010000000000000", &r),
            CandumpParseError::kNone);
  EXPECT_EQ(r.frame.can_id, CAN_ERR_FLAG | CAN_ERR_CRTL);
  EXPECT_EQ(r.frame.data[1], 0x10);

  ASSERT_EQ(parse_candump_line("(0.0) can0 123#R3", &r), CandumpParseError::kNone);
  EXPECT_EQ(r.frame.can_id, 0x123u | CAN_RTR_FLAG);
  EXPECT_EQ(r.frame.can_dlc, 3);
}

TEST(CandumpParseTest, DropsStrayFlagBitsSoLinesFormatBackTheSame) {
  // Found by the fuzzer: bit 31 (EFF) set next to the error flag used to survive the parse.
  CandumpRecord r;
  ASSERT_EQ(parse_candump_line("(5.0) q AA44A30A#04", &r), CandumpParseError::kNone);
  EXPECT_EQ(r.frame.can_id, 0x2A44A30Au);
  ASSERT_EQ(parse_candump_line("(5.0) q DA44A30A#04", &r), CandumpParseError::kNone);
  EXPECT_EQ(r.frame.can_id, 0x1A44A30Au | CAN_EFF_FLAG);
}

TEST(CandumpParseTest, RejectsMalformedLines) {
  CandumpRecord r;
  EXPECT_EQ(parse_candump_line("", &r), CandumpParseError::kBadTimestamp);
  EXPECT_EQ(parse_candump_line("1700000000.1 can0 123#00", &r), CandumpParseError::kBadTimestamp);
  EXPECT_EQ(parse_candump_line("(17x.1) can0 123#00", &r), CandumpParseError::kBadTimestamp);
  EXPECT_EQ(parse_candump_line("(1.1)", &r), CandumpParseError::kBadInterface);
  EXPECT_EQ(parse_candump_line("(1.1) can0 12#00", &r), CandumpParseError::kBadId);
  EXPECT_EQ(parse_candump_line("(1.1) can0 G23#00", &r), CandumpParseError::kBadId);
  EXPECT_EQ(parse_candump_line("(1.1) can0 123#0", &r), CandumpParseError::kBadData);
  EXPECT_EQ(parse_candump_line("(1.1) can0 123#0g", &r), CandumpParseError::kBadData);
  EXPECT_EQ(parse_candump_line("(1.1) can0 123#000102030405060708", &r),
            CandumpParseError::kBadData);
  EXPECT_EQ(parse_candump_line("(1.1) can0 123##1AA", &r), CandumpParseError::kCanFd);
  EXPECT_STRNE(to_string(CandumpParseError::kBadId), to_string(CandumpParseError::kNone));
}

TEST(CandumpParseTest, RoundTripsEveryFrameKind) {
  can_frame len8 = frame(0x7FF, {0xDE, 0xAD, 0xBE, 0xEF, 0, 1, 2, 3});
  len8.len8_dlc = 9;
  can_frame rtr = frame(0x010 | CAN_RTR_FLAG, {});
  rtr.can_dlc = 8;
  const can_frame frames[] = {
      frame(0x000, {}),
      frame(0x001, {0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00}),
      frame(0x1FFFFFFF | CAN_EFF_FLAG, {1, 2, 3}),
      frame(CAN_ERR_FLAG | CAN_ERR_PROT | CAN_ERR_BUSERROR, {0, 0, 0x08, 0x0A, 0, 0, 9, 0}),
      rtr,
      len8,
  };
  std::int64_t ns = 1'700'000'000'000'000'000;
  for (const can_frame& f : frames) {
    ns += 2'500'000;  // 400 Hz; a whole number of microseconds, so the log loses nothing
    const std::string line = format(f, ns, "can3");
    CandumpRecord r;
    ASSERT_EQ(parse_candump_line(line, &r), CandumpParseError::kNone) << line;
    EXPECT_EQ(r.timestamp_ns, ns) << line;
    EXPECT_STREQ(r.interface, "can3");
    EXPECT_EQ(r.frame.can_id, f.can_id) << line;
    EXPECT_EQ(r.frame.can_dlc, f.can_dlc) << line;
    EXPECT_EQ(r.frame.len8_dlc, f.len8_dlc) << line;
    if (!(f.can_id & CAN_RTR_FLAG)) {
      EXPECT_EQ(std::memcmp(r.frame.data, f.data, f.can_dlc), 0) << line;
    }
    EXPECT_EQ(format(r.frame, r.timestamp_ns, r.interface), line);
  }
}

// Reads everything from a pipe's read end (non-blocking once drained).
std::string slurp(int fd) {
  std::string out;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

TEST(CandumpWriterTest, FlushesAppendedLinesInOrder) {
  CandumpWriter w(4096);
  ASSERT_TRUE(w.append(frame(0x001, {0xAA}), 1'000'000'000, "can0"));
  ASSERT_TRUE(w.append(frame(0x002, {0xBB}), 2'000'000'000, "can1"));
  EXPECT_EQ(w.lines_appended(), 2u);
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const std::string expected = "(0000000001.000000) can0 001#AA\n(0000000002.000000) can1 002#BB\n";
  EXPECT_EQ(w.flush(fds[1]), static_cast<long>(expected.size()));
  ::close(fds[1]);
  EXPECT_EQ(slurp(fds[0]), expected);
  ::close(fds[0]);
  EXPECT_EQ(w.pending_bytes(), 0u);
}

TEST(CandumpWriterTest, DropsWholeLinesWhenFullAndWrapsCleanly) {
  const std::string line = format(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0);
  // Room for two and a half lines: the third is dropped whole, never truncated.
  CandumpWriter w(line.size() * 5 / 2);
  EXPECT_TRUE(w.append(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0, "can0"));
  EXPECT_TRUE(w.append(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0, "can0"));
  EXPECT_FALSE(w.append(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0, "can0"));
  EXPECT_EQ(w.lines_dropped(), 1u);

  std::FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  EXPECT_EQ(w.flush(file), static_cast<long>(2 * line.size()));
  // Now the write position is mid-buffer: the next lines wrap around its end.
  for (int round = 0; round < 5; ++round) {
    EXPECT_TRUE(w.append(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0, "can0"));
    EXPECT_TRUE(w.append(frame(0x001, {1, 2, 3, 4, 5, 6, 7, 8}), 0, "can0"));
    EXPECT_EQ(w.flush(file), static_cast<long>(2 * line.size()));
  }
  std::rewind(file);
  std::string content;
  char buf[256];
  while (std::fgets(buf, sizeof(buf), file) != nullptr) {
    EXPECT_EQ(std::string(buf), line);
    content += buf;
  }
  std::fclose(file);
  EXPECT_EQ(content.size(), 12 * line.size());
}

TEST(CandumpWriterTest, AppendedLogParsesBack) {
  CandumpWriter w(1 << 16);
  for (int i = 0; i < 100; ++i) {
    ASSERT_TRUE(w.append(frame(static_cast<canid_t>(i), {static_cast<std::uint8_t>(i)}),
                         1'000'000'000LL + i * 2'500'000LL, "can0"));
  }
  std::FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  ASSERT_GT(w.flush(file), 0);
  std::rewind(file);
  char buf[256];
  int i = 0;
  while (std::fgets(buf, sizeof(buf), file) != nullptr) {
    CandumpRecord r;
    ASSERT_EQ(parse_candump_line(buf, &r), CandumpParseError::kNone) << buf;
    EXPECT_EQ(r.frame.can_id, static_cast<canid_t>(i));
    EXPECT_EQ(r.frame.data[0], i);
    EXPECT_EQ(r.timestamp_ns, 1'000'000'000LL + i * 2'500'000LL);
    ++i;
  }
  std::fclose(file);
  EXPECT_EQ(i, 100);
}

}  // namespace
}  // namespace stride::can
