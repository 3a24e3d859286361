// Heap-allocation counting, so that tests and run reports can prove the control loop allocates
// nothing. The counting itself lives in the stride_alloc_hooks object (src/core/alloc_hooks.cpp),
// which replaces global operator new/delete and interposes malloc and friends; it is linked only
// into the executable and the test binaries. Without it every count here stays 0 and
// allocation_hooks_linked() is false: a test that asserts zero allocations must check that first,
// or it passes vacuously.
#pragma once

#include <cstdint>

namespace stride::core {

// True when the hooks object is linked into this binary.
bool allocation_hooks_linked() noexcept;

// Allocations (operator new of every form, malloc, calloc, realloc to a non-zero size,
// aligned_alloc, posix_memalign, memalign, valloc, pvalloc) made by the calling thread since it
// started, including those made inside C libraries.
std::uint64_t thread_allocation_count() noexcept;
// The same over all threads since the process started.
std::uint64_t total_allocation_count() noexcept;
// Frees of non-null pointers (operator delete, free, realloc to 0) by the calling thread: a free
// in the loop takes the allocator's locks just as an allocation does.
std::uint64_t thread_deallocation_count() noexcept;
std::uint64_t total_deallocation_count() noexcept;

// Counts the calling thread's allocations and frees from construction on. Not thread-safe to
// share: query it on the thread that made it.
class AllocationScope {
 public:
  AllocationScope() noexcept
      : allocations_at_start_(thread_allocation_count()),
        deallocations_at_start_(thread_deallocation_count()) {}

  std::uint64_t count() const noexcept { return thread_allocation_count() - allocations_at_start_; }
  std::uint64_t deallocation_count() const noexcept {
    return thread_deallocation_count() - deallocations_at_start_;
  }

 private:
  std::uint64_t allocations_at_start_;
  std::uint64_t deallocations_at_start_;
};

namespace detail {
// The interface between the query API and the hooks: alloc_counter.cpp defines weak versions
// (hooks absent: false / 0), alloc_hooks.cpp strong ones that the linker prefers.
bool hooks_linked() noexcept;
std::uint64_t hooked_thread_allocations() noexcept;
std::uint64_t hooked_total_allocations() noexcept;
std::uint64_t hooked_thread_deallocations() noexcept;
std::uint64_t hooked_total_deallocations() noexcept;
}  // namespace detail

}  // namespace stride::core
