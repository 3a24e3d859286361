// Monotonic clock, absolute sleeps and the periodic timer's deadline and overrun bookkeeping.
// Only ordering guarantees are asserted (a sleep never returns before its deadline), never how
// long anything took.
#include "stride/core/clock.hpp"

#include <gtest/gtest.h>

namespace stride::core {
namespace {

TEST(ClockTest, NowIsMonotonic) {
  std::int64_t prev = now_ns();
  EXPECT_GT(prev, 0);
  for (int i = 0; i < 10000; ++i) {
    const std::int64_t t = now_ns();
    ASSERT_GE(t, prev);
    prev = t;
  }
}

TEST(ClockTest, SleepUntilNeverReturnsEarly) {
  const std::int64_t deadline = now_ns() + 2 * kNsPerMs;
  sleep_until_ns(deadline);
  EXPECT_GE(now_ns(), deadline);
}

TEST(ClockTest, SleepUntilPastDeadlineReturns) {
  const std::int64_t before = now_ns();
  sleep_until_ns(before - kNsPerS);
  sleep_until_ns(0);
  EXPECT_GE(now_ns(), before);
}

TEST(PeriodicTimerTest, DeadlinesStayOnTheGrid) {
  constexpr std::int64_t kPeriod = 1 * kNsPerMs;
  const std::int64_t start = now_ns();
  PeriodicTimer timer(kPeriod, start);
  EXPECT_EQ(timer.next_deadline_ns(), start + kPeriod);
  for (int k = 1; k <= 5; ++k) {
    const std::int64_t deadline = timer.next_deadline_ns();
    const std::int64_t missed = timer.wait_next();
    EXPECT_GE(now_ns(), deadline);
    EXPECT_GE(missed, 0);
    // Whatever happened, the next deadline is a whole number of periods after start.
    EXPECT_EQ((timer.next_deadline_ns() - start) % kPeriod, 0);
    EXPECT_GT(timer.next_deadline_ns(), deadline);
  }
}

TEST(PeriodicTimerTest, ReportsSkippedCyclesAfterOverrun) {
  constexpr std::int64_t kPeriod = 1 * kNsPerMs;
  const std::int64_t start = now_ns();
  PeriodicTimer timer(kPeriod, start);
  // Call at least 10 periods after the first deadline (start + 1 period): the deadlines 1..10
  // periods after start are then all at least a period in the past.
  sleep_until_ns(start + 11 * kPeriod);
  const std::int64_t missed = timer.wait_next();
  EXPECT_GE(missed, 10);
  EXPECT_EQ(timer.total_overruns(), missed);
  EXPECT_EQ(timer.next_deadline_ns(), start + (missed + 2) * kPeriod);
  EXPECT_GT(timer.next_deadline_ns(), start + 11 * kPeriod);
}

TEST(PeriodicTimerTest, OnTimeCallReportsNoOverrun) {
  // A start far enough ahead that the call cannot be late.
  const std::int64_t start = now_ns() + 50 * kNsPerMs;
  PeriodicTimer timer(kNsPerMs, start);
  EXPECT_EQ(timer.wait_next(), 0);
  EXPECT_GE(now_ns(), start + kNsPerMs);
  EXPECT_EQ(timer.total_overruns(), 0);
}

}  // namespace
}  // namespace stride::core
