// Bin arithmetic of LatencyHistogram: integer shifts only, no logarithms on the recording path.
#include "stride/core/latency_histogram.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace stride::core {

// For a value with bit width w > kSubBinBits + 1, shift s = w - kSubBinBits - 1 leaves v >> s in
// [kSubBins, 2 * kSubBins); index = s * kSubBins + (v >> s) makes consecutive octaves contiguous
// and values below 2 * kSubBins map to themselves (s = 0).
int LatencyHistogram::bin_index(std::int64_t ns) noexcept {
  if (ns <= 0) return 0;
  if (ns > kMaxTrackedNs) return kNumBins - 1;
  const auto v = static_cast<std::uint64_t>(ns);
  const int shift = std::max(0, static_cast<int>(std::bit_width(v)) - kSubBinBits - 1);
  return static_cast<int>(shift * kSubBins + static_cast<std::int64_t>(v >> shift));
}

std::int64_t LatencyHistogram::bin_lower_ns(int index) noexcept {
  if (index < 2 * kSubBins) return index;
  if (index >= kNumBins - 1) return kMaxTrackedNs + 1;
  const int shift = static_cast<int>(index / kSubBins) - 1;
  const std::int64_t mantissa = index - shift * kSubBins;  // in [kSubBins, 2 * kSubBins)
  return mantissa << shift;
}

std::int64_t LatencyHistogram::bin_width_ns(int index) noexcept {
  if (index < 2 * kSubBins) return 1;
  if (index >= kNumBins - 1) return std::numeric_limits<std::int64_t>::max() - kMaxTrackedNs;
  return std::int64_t{1} << (index / kSubBins - 1);
}

void LatencyHistogram::record(std::int64_t ns) noexcept {
  ns = std::max<std::int64_t>(ns, 0);
  ++bins_[bin_index(ns)];
  if (count_ == 0) {
    min_ = max_ = ns;
  } else {
    min_ = std::min(min_, ns);
    max_ = std::max(max_, ns);
  }
  ++count_;
  sum_ += static_cast<std::uint64_t>(ns);
}

void LatencyHistogram::reset() noexcept {
  bins_.fill(0);
  count_ = 0;
  min_ = max_ = 0;
  sum_ = 0;
}

void LatencyHistogram::merge(const LatencyHistogram& other) noexcept {
  if (other.count_ == 0) return;
  for (int i = 0; i < kNumBins; ++i) bins_[i] += other.bins_[i];
  if (count_ == 0) {
    min_ = other.min_;
    max_ = other.max_;
  } else {
    min_ = std::min(min_, other.min_);
    max_ = std::max(max_, other.max_);
  }
  count_ += other.count_;
  sum_ += other.sum_;
}

std::int64_t LatencyHistogram::percentile_ns(double p) const noexcept {
  if (count_ == 0) return 0;
  if (!(p > 0.0)) return min_;  // also catches NaN
  if (p >= 100.0) return max_;
  auto rank = static_cast<std::uint64_t>(std::ceil(p / 100.0 * static_cast<double>(count_)));
  rank = std::clamp<std::uint64_t>(rank, 1, count_);
  std::uint64_t seen = 0;
  for (int i = 0; i < kNumBins; ++i) {
    seen += bins_[i];
    if (seen >= rank) {
      if (i == kNumBins - 1) return max_;  // overflow bin: the only value known there is max
      // Middle of the bin halves the worst-case error against reporting an edge.
      const std::int64_t mid = bin_lower_ns(i) + (bin_width_ns(i) - 1) / 2;
      return std::clamp(mid, min_, max_);
    }
  }
  return max_;
}

double LatencyHistogram::mean_ns() const noexcept {
  if (count_ == 0) return 0.0;
  return static_cast<double>(sum_) / static_cast<double>(count_);
}

}  // namespace stride::core
