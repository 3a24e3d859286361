// Latency histogram for per-stage timing (p50/p99/max in `bench` and `run --json`). Fixed bins in
// the object itself, so record() never allocates and a histogram can live in real-time code.
// Bins are exact up to 127 ns, then 64 linear sub-bins per power of two (as HdrHistogram does):
// a bin is at most 1/64 of its lower edge wide, so a reported percentile is within 0.8% of a
// recorded value from 1 ns up to kMaxTrackedNs (about 17 s). Larger values go to an overflow bin
// and are still reflected exactly in max and mean.
// Not thread-safe: one histogram per writing thread, merge() for reports.
#pragma once

#include <array>
#include <cstdint>

namespace stride::core {

class LatencyHistogram {
 public:
  static constexpr int kSubBinBits = 6;
  static constexpr std::int64_t kSubBins = std::int64_t{1} << kSubBinBits;  // 64 per octave
  static constexpr int kMaxBits = 34;
  static constexpr std::int64_t kMaxTrackedNs = (std::int64_t{1} << kMaxBits) - 1;
  // Index of kMaxTrackedNs plus one, then the overflow bin.
  static constexpr int kNumBins = (kMaxBits - kSubBinBits - 1) * kSubBins + 2 * kSubBins + 1;

  LatencyHistogram() noexcept { reset(); }

  // Negative durations (a caller's bug or a clock mix-up) are recorded as 0.
  void record(std::int64_t ns) noexcept;

  void reset() noexcept;
  // Adds other's samples to this one, as if they had been recorded here.
  void merge(const LatencyHistogram& other) noexcept;

  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t overflow_count() const noexcept { return bins_[kNumBins - 1]; }

  // Nearest-rank percentile, p in [0, 100]: the smallest recorded value such that at least p% of
  // the samples are at or below it, to within bin width; clamped to [min, max]. 0 when empty.
  std::int64_t percentile_ns(double p) const noexcept;
  std::int64_t p50_ns() const noexcept { return percentile_ns(50.0); }
  std::int64_t p99_ns() const noexcept { return percentile_ns(99.0); }
  // Exact. 0 when empty.
  std::int64_t min_ns() const noexcept { return count_ ? min_ : 0; }
  std::int64_t max_ns() const noexcept { return count_ ? max_ : 0; }
  // Exact (from the sum of the recorded values). 0 when empty.
  double mean_ns() const noexcept;

  // Bin layout, public for tests and for exporting the raw histogram.
  static int bin_index(std::int64_t ns) noexcept;
  static std::int64_t bin_lower_ns(int index) noexcept;
  static std::int64_t bin_width_ns(int index) noexcept;

 private:
  std::array<std::uint64_t, kNumBins> bins_;
  std::uint64_t count_ = 0;
  std::int64_t min_ = 0;
  std::int64_t max_ = 0;
  // 128 bits: 2^64 ns is 584 years, but a sum of many samples of seconds must not wrap either.
  unsigned __int128 sum_ = 0;
};

}  // namespace stride::core
