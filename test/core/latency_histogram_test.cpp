// LatencyHistogram: percentiles within the bin error of the exact nearest-rank values over the
// 0.1 us .. 10 ms range, exact max/min/mean, merge and reset, no allocation when recording.
#include "stride/core/latency_histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "stride/core/alloc_counter.hpp"

namespace stride::core {
namespace {

// Nearest rank, as LatencyHistogram defines it.
std::int64_t exact_percentile(std::vector<std::int64_t> v, double p) {
  std::sort(v.begin(), v.end());
  auto rank = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(v.size())));
  rank = std::clamp<std::size_t>(rank, 1, v.size());
  return v[rank - 1];
}

double relative_error(std::int64_t got, std::int64_t want) {
  return std::abs(static_cast<double>(got - want)) / static_cast<double>(want);
}

TEST(LatencyHistogramTest, EmptyReportsZero) {
  auto h = std::make_unique<LatencyHistogram>();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->p50_ns(), 0);
  EXPECT_EQ(h->max_ns(), 0);
  EXPECT_EQ(h->mean_ns(), 0.0);
}

TEST(LatencyHistogramTest, BinsAreContiguousAndNarrow) {
  // Every bin starts where the previous one ends, and is at most 1/64 of its lower edge wide.
  for (int i = 1; i < LatencyHistogram::kNumBins - 1; ++i) {
    const std::int64_t lo = LatencyHistogram::bin_lower_ns(i);
    ASSERT_EQ(lo, LatencyHistogram::bin_lower_ns(i - 1) + LatencyHistogram::bin_width_ns(i - 1))
        << "bin " << i;
    ASSERT_LE(LatencyHistogram::bin_width_ns(i) * 64, std::max<std::int64_t>(lo, 64)) << i;
    ASSERT_EQ(LatencyHistogram::bin_index(lo), i);
    ASSERT_EQ(LatencyHistogram::bin_index(lo + LatencyHistogram::bin_width_ns(i) - 1), i);
  }
  EXPECT_EQ(LatencyHistogram::bin_index(LatencyHistogram::kMaxTrackedNs),
            LatencyHistogram::kNumBins - 2);
  EXPECT_EQ(LatencyHistogram::bin_index(LatencyHistogram::kMaxTrackedNs + 1),
            LatencyHistogram::kNumBins - 1);
}

TEST(LatencyHistogramTest, UniformMicroseconds) {
  auto h = std::make_unique<LatencyHistogram>();
  for (std::int64_t us = 1; us <= 1000; ++us) h->record(us * 1000);
  EXPECT_EQ(h->count(), 1000u);
  EXPECT_LE(relative_error(h->p50_ns(), 500'000), 0.01);
  EXPECT_LE(relative_error(h->p99_ns(), 990'000), 0.01);
  EXPECT_EQ(h->max_ns(), 1'000'000);
  EXPECT_EQ(h->min_ns(), 1'000);
  EXPECT_DOUBLE_EQ(h->mean_ns(), 500'500.0);
  EXPECT_EQ(h->percentile_ns(100.0), 1'000'000);
  EXPECT_EQ(h->percentile_ns(0.0), 1'000);
}

TEST(LatencyHistogramTest, LogUniformWithinTwoPercent) {
  // 0.1 us .. 10 ms, spread evenly over the decades, against exact percentiles.
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> exponent(2.0, 7.0);
  std::vector<std::int64_t> samples;
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 0; i < 100'000; ++i) {
    const auto ns = static_cast<std::int64_t>(std::pow(10.0, exponent(rng)));
    samples.push_back(ns);
    h->record(ns);
  }
  for (double p : {1.0, 10.0, 25.0, 50.0, 75.0, 90.0, 99.0, 99.9}) {
    const std::int64_t want = exact_percentile(samples, p);
    EXPECT_LE(relative_error(h->percentile_ns(p), want), 0.02) << "p" << p;
  }
  EXPECT_EQ(h->max_ns(), *std::max_element(samples.begin(), samples.end()));
  EXPECT_EQ(h->min_ns(), *std::min_element(samples.begin(), samples.end()));
}

TEST(LatencyHistogramTest, SingleValueIsExact) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 0; i < 10; ++i) h->record(2'345'678);
  // Clamping to [min, max] makes a one-valued histogram exact at every percentile.
  EXPECT_EQ(h->p50_ns(), 2'345'678);
  EXPECT_EQ(h->p99_ns(), 2'345'678);
}

TEST(LatencyHistogramTest, TailIsSeenByP99) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 0; i < 980; ++i) h->record(10'000);
  for (int i = 0; i < 20; ++i) h->record(2'000'000);
  EXPECT_LE(relative_error(h->p50_ns(), 10'000), 0.01);
  EXPECT_LE(relative_error(h->p99_ns(), 2'000'000), 0.01);
}

TEST(LatencyHistogramTest, OverflowKeepsExactMax) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(1'000);
  const std::int64_t huge = LatencyHistogram::kMaxTrackedNs * 4;
  h->record(huge);
  EXPECT_EQ(h->overflow_count(), 1u);
  EXPECT_EQ(h->max_ns(), huge);
  EXPECT_EQ(h->percentile_ns(100.0), huge);
  EXPECT_EQ(h->p99_ns(), huge);
}

TEST(LatencyHistogramTest, NegativeIsRecordedAsZero) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(-5);
  EXPECT_EQ(h->count(), 1u);
  EXPECT_EQ(h->min_ns(), 0);
  EXPECT_EQ(h->max_ns(), 0);
}

TEST(LatencyHistogramTest, MergeEqualsRecordingEverything) {
  auto a = std::make_unique<LatencyHistogram>();
  auto b = std::make_unique<LatencyHistogram>();
  auto all = std::make_unique<LatencyHistogram>();
  for (std::int64_t v = 100; v < 5'000'000; v += 3'333) {
    (v % 2 ? *a : *b).record(v);
    all->record(v);
  }
  a->merge(*b);
  EXPECT_EQ(a->count(), all->count());
  EXPECT_EQ(a->min_ns(), all->min_ns());
  EXPECT_EQ(a->max_ns(), all->max_ns());
  EXPECT_DOUBLE_EQ(a->mean_ns(), all->mean_ns());
  for (double p : {10.0, 50.0, 99.0}) EXPECT_EQ(a->percentile_ns(p), all->percentile_ns(p));

  auto empty = std::make_unique<LatencyHistogram>();
  empty->merge(*all);
  EXPECT_EQ(empty->min_ns(), all->min_ns());
}

TEST(LatencyHistogramTest, ResetForgetsEverything) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record(5'000);
  h->record(7'000);
  h->reset();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->max_ns(), 0);
  h->record(3'000);
  EXPECT_EQ(h->min_ns(), 3'000);
  EXPECT_EQ(h->max_ns(), 3'000);
}

TEST(LatencyHistogramTest, RecordingDoesNotAllocate) {
  ASSERT_TRUE(allocation_hooks_linked());
  auto h = std::make_unique<LatencyHistogram>();
  AllocationScope scope;
  for (std::int64_t v = 1; v < 100'000'000; v = v * 3 + 1) h->record(v);
  const std::int64_t p99 = h->p99_ns();
  const std::uint64_t allocations = scope.count();
  EXPECT_EQ(allocations, 0u);
  EXPECT_GT(p99, 0);
}

}  // namespace
}  // namespace stride::core
