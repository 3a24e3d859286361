// The one time base of the onboard software: CLOCK_MONOTONIC in integer nanoseconds (never steps
// with NTP or the wall clock), absolute-deadline sleeping, and the periodic timer that paces the
// control loop without accumulating drift.
#pragma once

#include <cstdint>

namespace stride::core {

inline constexpr std::int64_t kNsPerUs = 1'000;
inline constexpr std::int64_t kNsPerMs = 1'000'000;
inline constexpr std::int64_t kNsPerS = 1'000'000'000;

// Monotonic time in ns since an arbitrary origin (boot).
std::int64_t now_ns() noexcept;

// Sleeps until the monotonic clock reaches t_ns (returns at once if it already has). Resumes
// after signals, so it never returns early.
void sleep_until_ns(std::int64_t t_ns) noexcept;

// Deadlines at start + k * period. Deadlines are absolute, so jitter in one cycle does not shift
// the following ones.
class PeriodicTimer {
 public:
  // The first deadline is start_ns + period_ns; start_ns defaults to now.
  explicit PeriodicTimer(std::int64_t period_ns) noexcept;
  PeriodicTimer(std::int64_t period_ns, std::int64_t start_ns) noexcept;

  // Sleeps until the next deadline. Returns the number of cycles skipped: deadlines that were
  // a period or more in the past when called (0 when on time). They are skipped, not caught
  // up, so a long overrun does not cause a burst of back-to-back cycles; a call late by less than
  // one period returns at once and reports 0.
  std::int64_t wait_next() noexcept;

  // The deadline the next wait_next() sleeps until.
  std::int64_t next_deadline_ns() const noexcept { return next_ns_; }
  std::int64_t period_ns() const noexcept { return period_ns_; }
  // Missed cycles summed over all calls.
  std::int64_t total_overruns() const noexcept { return total_overruns_; }

 private:
  std::int64_t period_ns_;
  std::int64_t next_ns_;
  std::int64_t total_overruns_ = 0;
};

}  // namespace stride::core
