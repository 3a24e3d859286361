// Allocation counting: each way of reaching the heap is counted on the calling thread (once),
// including allocations made inside libc, and nothing else is. Counts are read into locals
// before asserting, since GoogleTest's assertions allocate.
#include "stride/core/alloc_counter.hpp"

#include <gtest/gtest.h>
#include <malloc.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <thread>
#include <vector>

#include "stride/core/fixed_vector.hpp"
#include "stride/core/triple_buffer.hpp"

namespace stride::core {
namespace {

// Keeps the compiler from eliding a new/delete or malloc/free pair (allowed since C++14).
void escape(void* p) { asm volatile("" : : "g"(p) : "memory"); }

// Runs during static initialisation, before main and before GoogleTest exists.
const std::uint64_t kCountedBeforeMain = [] {
  AllocationScope scope;
  int* p = new int(1);
  escape(p);
  delete p;
  return scope.count();
}();

TEST(AllocCounterTest, HooksAreLinked) { EXPECT_TRUE(allocation_hooks_linked()); }

TEST(AllocCounterTest, CountsBeforeMain) { EXPECT_EQ(kCountedBeforeMain, 1u); }

TEST(AllocCounterTest, NewCountsExactlyOnce) {
  AllocationScope scope;
  int* p = new int(3);
  escape(p);
  const std::uint64_t after_new = scope.count();
  delete p;
  const std::uint64_t frees = scope.deallocation_count();
  // Exactly one: operator new must not count itself and then again through malloc.
  EXPECT_EQ(after_new, 1u);
  EXPECT_EQ(frees, 1u);
}

TEST(AllocCounterTest, EveryOperatorNewFormCounts) {
  AllocationScope scope;
  int* a = new int[4];
  escape(a);
  delete[] a;
  struct alignas(64) Wide {
    char c[64];
  };
  Wide* w = new Wide;
  escape(w);
  delete w;
  Wide* wa = new Wide[2];
  escape(wa);
  delete[] wa;
  int* n = new (std::nothrow) int;
  escape(n);
  delete n;
  Wide* wn = new (std::nothrow) Wide;
  escape(wn);
  delete wn;
  const std::uint64_t allocations = scope.count();
  const std::uint64_t frees = scope.deallocation_count();
  EXPECT_EQ(allocations, 5u);
  EXPECT_EQ(frees, 5u);
}

TEST(AllocCounterTest, NothrowNewReturnsNullOnExhaustion) {
  volatile std::size_t impossible = static_cast<std::size_t>(-1) / 2;
  AllocationScope scope;
  void* p = ::operator new(impossible, std::nothrow);
  const std::uint64_t allocations = scope.count();
  EXPECT_EQ(p, nullptr);
  EXPECT_EQ(allocations, 1u);  // an attempt is counted: it took the allocator's path
  EXPECT_THROW(::operator delete(::operator new(impossible)), std::bad_alloc);
}

TEST(AllocCounterTest, CAllocatorCounts) {
  AllocationScope scope;
  void* m = std::malloc(100);
  escape(m);
  void* c = std::calloc(10, 10);
  escape(c);
  m = std::realloc(m, 10'000);
  escape(m);
  void* al = std::aligned_alloc(64, 128);
  escape(al);
  void* pm = nullptr;
  const int pm_err = posix_memalign(&pm, 64, 128);
  escape(pm);
  void* mem = memalign(64, 128);
  escape(mem);
  const std::uint64_t allocations = scope.count();
  std::free(m);
  std::free(c);
  std::free(al);
  std::free(pm);
  std::free(mem);
  std::free(nullptr);  // not a deallocation
  const std::uint64_t frees = scope.deallocation_count();
  EXPECT_EQ(pm_err, 0);
  EXPECT_EQ(allocations, 6u);
  EXPECT_EQ(frees, 5u);
}

TEST(AllocCounterTest, PosixMemalignRejectsBadAlignmentWithoutCounting) {
  AllocationScope scope;
  void* p = nullptr;
  const int err = posix_memalign(&p, 3, 16);
  const std::uint64_t allocations = scope.count();
  EXPECT_EQ(err, EINVAL);
  EXPECT_EQ(p, nullptr);
  EXPECT_EQ(allocations, 0u);
}

TEST(AllocCounterTest, AllocationsInsideLibcCount) {
  // strdup and open_memstream call malloc inside libc; glibc routes those calls to the
  // executable's malloc, which is what makes C libraries' allocations visible.
  AllocationScope scope;
  char* s = strdup("control loop");
  escape(s);
  const std::uint64_t after_strdup = scope.count();
  std::free(s);

  char* buf = nullptr;
  std::size_t len = 0;
  AllocationScope stream_scope;
  FILE* f = open_memstream(&buf, &len);
  ASSERT_NE(f, nullptr);
  std::fputs("x", f);
  std::fclose(f);
  const std::uint64_t stream_allocations = stream_scope.count();
  std::free(buf);

  EXPECT_GE(after_strdup, 1u);
  EXPECT_GE(stream_allocations, 1u);
}

TEST(AllocCounterTest, VectorReserveCounts) {
  std::vector<double> v;
  AllocationScope scope;
  v.reserve(1000);
  const std::uint64_t allocations = scope.count();
  EXPECT_EQ(allocations, 1u);
}

TEST(AllocCounterTest, FixedSizeWorkDoesNotAllocate) {
  FixedVector<std::array<double, 3>, 4> contacts;
  TripleBuffer<std::array<double, 12>> plan;
  volatile double sink = 0.0;
  AllocationScope scope;
  for (int tick = 0; tick < 1000; ++tick) {
    std::array<double, 12> q{};
    for (int j = 0; j < 12; ++j) q[j] = 0.1 * j + tick;
    double dot = 0.0;
    for (int j = 0; j < 12; ++j) dot += q[j] * q[j];
    contacts.clear();
    for (int foot = 0; foot < 4; ++foot) {
      if (!contacts.push_back({dot, q[foot], 0.0})) break;
    }
    plan.write_buffer() = q;
    plan.publish();
    if (plan.update()) sink = sink + plan.read_buffer()[3] + contacts.back()[0];
  }
  const std::uint64_t allocations = scope.count();
  const std::uint64_t frees = scope.deallocation_count();
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(frees, 0u);
  EXPECT_NE(sink, 0.0);
}

TEST(AllocCounterTest, OtherThreadsCountInTotalOnly) {
  constexpr int kAllocations = 10;
  std::atomic<int> stage{0};
  std::uint64_t worker_count = 0;
  std::thread worker([&] {
    while (stage.load() != 1) std::this_thread::yield();
    AllocationScope scope;
    for (int i = 0; i < kAllocations; ++i) {
      int* p = new int(i);
      escape(p);
      delete p;
    }
    worker_count = scope.count();
    stage.store(2);
  });

  // Thread creation allocates on this thread; start measuring only once the worker is running.
  const std::uint64_t total_before = total_allocation_count();
  AllocationScope scope;
  stage.store(1);
  while (stage.load() != 2) std::this_thread::yield();
  const std::uint64_t mine = scope.count();
  const std::uint64_t total_after = total_allocation_count();
  worker.join();

  EXPECT_EQ(worker_count, static_cast<std::uint64_t>(kAllocations));
  EXPECT_EQ(mine, 0u);
  EXPECT_GE(total_after - total_before, static_cast<std::uint64_t>(kAllocations));
}

}  // namespace
}  // namespace stride::core
