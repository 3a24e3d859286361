// TripleBuffer: the reader gets the newest published value, never a torn or older one, with a
// writer and a reader running concurrently.
#include "stride/core/triple_buffer.hpp"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>

namespace stride::core {
namespace {

TEST(TripleBufferTest, ReadsInitialValueBeforeAnyPublish) {
  TripleBuffer<int> b(42);
  EXPECT_FALSE(b.update());
  EXPECT_EQ(b.read_buffer(), 42);
}

TEST(TripleBufferTest, UpdateTakesPublishedValueOnce) {
  TripleBuffer<int> b;
  b.write_buffer() = 7;
  EXPECT_FALSE(b.publish());
  EXPECT_EQ(b.read_buffer(), 0);  // not taken yet
  EXPECT_TRUE(b.update());
  EXPECT_EQ(b.read_buffer(), 7);
  EXPECT_FALSE(b.update());
  EXPECT_EQ(b.read_buffer(), 7);
}

TEST(TripleBufferTest, ReaderGetsNewestAndWriterLearnsOfDrops) {
  TripleBuffer<int> b;
  b.write_buffer() = 1;
  EXPECT_FALSE(b.publish());
  b.write_buffer() = 2;
  EXPECT_TRUE(b.publish());  // 1 was never read
  b.write_buffer() = 3;
  EXPECT_TRUE(b.publish());
  EXPECT_TRUE(b.update());
  EXPECT_EQ(b.read_buffer(), 3);
  EXPECT_FALSE(b.update());
}

TEST(TripleBufferTest, WriterNeverWritesIntoTheReadSlot) {
  TripleBuffer<int> b;
  b.write_buffer() = 1;
  b.publish();
  ASSERT_TRUE(b.update());
  const int* reading = &b.read_buffer();
  for (int i = 2; i < 10; ++i) {
    EXPECT_NE(&b.write_buffer(), reading);
    b.write_buffer() = i;
    b.publish();
  }
  EXPECT_EQ(*reading, 1);
}

// Every field is derived from seq, so a value mixed from two publishes is detected.
struct Payload {
  std::uint64_t seq;
  std::array<std::uint64_t, 31> data;
};

std::uint64_t field(std::uint64_t seq, std::size_t i) { return seq * 0x9E3779B97F4A7C15ull + i; }

TEST(TripleBufferTest, ConcurrentReaderSeesConsistentIncreasingValues) {
  constexpr std::uint64_t kLast = 200'000;
  Payload initial{0, {}};
  for (std::size_t i = 0; i < initial.data.size(); ++i) initial.data[i] = field(0, i);
  TripleBuffer<Payload> b(initial);
  std::atomic<bool> stop{false};

  std::thread writer([&] {
    for (std::uint64_t seq = 1; seq <= kLast && !stop.load(std::memory_order_relaxed); ++seq) {
      Payload& p = b.write_buffer();
      p.seq = seq;
      for (std::size_t i = 0; i < p.data.size(); ++i) p.data[i] = field(seq, i);
      b.publish();
    }
  });

  std::uint64_t last_seen = 0;
  std::uint64_t updates = 0;
  std::uint64_t torn = 0;
  std::uint64_t out_of_order = 0;
  while (last_seen < kLast) {
    if (!b.update()) {
      std::this_thread::yield();
      continue;
    }
    const Payload& p = b.read_buffer();
    ++updates;
    if (p.seq <= last_seen) ++out_of_order;
    for (std::size_t i = 0; i < p.data.size(); ++i) {
      if (p.data[i] != field(p.seq, i)) {
        ++torn;
        break;
      }
    }
    if (torn + out_of_order > 0) break;
    last_seen = p.seq;
  }
  stop = true;
  writer.join();

  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(last_seen, kLast);  // the final value always arrives
  EXPECT_GT(updates, 0u);
}

}  // namespace
}  // namespace stride::core
