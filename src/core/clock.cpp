// CLOCK_MONOTONIC time and TIMER_ABSTIME sleeping for the control loop.
#include "stride/core/clock.hpp"

#include <time.h>

#include <cerrno>

namespace stride::core {

std::int64_t now_ns() noexcept {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t t_ns) noexcept {
  if (t_ns <= 0) return;
  timespec ts;
  ts.tv_sec = static_cast<time_t>(t_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(t_ns % kNsPerS);
  // With TIMER_ABSTIME, retrying after EINTR with the same deadline is exact (no remainder to
  // recompute). clock_nanosleep returns the error instead of setting errno.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

PeriodicTimer::PeriodicTimer(std::int64_t period_ns) noexcept
    : PeriodicTimer(period_ns, now_ns()) {}

PeriodicTimer::PeriodicTimer(std::int64_t period_ns, std::int64_t start_ns) noexcept
    : period_ns_(period_ns > 0 ? period_ns : 1), next_ns_(start_ns + period_ns_) {}

std::int64_t PeriodicTimer::wait_next() noexcept {
  const std::int64_t now = now_ns();
  std::int64_t missed = 0;
  if (now >= next_ns_ + period_ns_) {
    // Deadlines next_ns_, next_ns_ + period, ... up to now have all passed; target the last one
    // that has not yet passed by more than a period, so the cycle runs now and stays on the grid.
    missed = (now - next_ns_) / period_ns_;
    next_ns_ += missed * period_ns_;
    total_overruns_ += missed;
  }
  sleep_until_ns(next_ns_);
  next_ns_ += period_ns_;
  return missed;
}

}  // namespace stride::core
