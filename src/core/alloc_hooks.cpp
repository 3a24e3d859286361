// Allocation-counting hooks, linked only into the executable and the test binaries (the
// stride_alloc_hooks object library). They replace global operator new/delete in all their forms
// and interpose the C allocator: a malloc defined in the executable takes precedence over libc's
// for every caller, glibc's own internal callers (strdup, fopen, ...) and C libraries such as
// Ipopt's and ODE's included, and glibc supports this. Each call counts once and forwards to
// glibc's allocator through its __libc_* entry points, so the heap is still glibc's.
//
// Constraints that shape this file:
// - No dlsym(RTLD_NEXT): it can allocate, and it recurses into malloc before it has an answer.
// - Callable before main and before static initialisers, and on any thread from its first
//   instruction: the counters are constant-initialised (no constructor to run) and the per-thread
//   one is initial-exec TLS, which lives in the static TLS block that glibc sets up with the
//   thread, so touching it never calls __tls_get_addr or allocates.
// - Never allocates itself, takes no locks: a relaxed atomic add for the total.
// - operator new goes to __libc_malloc directly, not through malloc, so it counts once.
#include <malloc.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>

#include "stride/core/alloc_counter.hpp"

extern "C" {
// glibc's exported allocator entry points (GLIBC_2.2.5); declared here as no header does.
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* ptr, std::size_t size);
void __libc_free(void* ptr);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void* __libc_valloc(std::size_t size);
void* __libc_pvalloc(std::size_t size);
}

namespace {

struct ThreadCounts {
  std::uint64_t allocations;
  std::uint64_t deallocations;
};

__attribute__((tls_model("initial-exec"))) constinit thread_local ThreadCounts t_counts = {0, 0};
constinit std::atomic<std::uint64_t> g_allocations{0};
constinit std::atomic<std::uint64_t> g_deallocations{0};

inline void count_allocation() noexcept {
  ++t_counts.allocations;
  g_allocations.fetch_add(1, std::memory_order_relaxed);
}

inline void count_deallocation(const void* ptr) noexcept {
  if (ptr == nullptr) return;
  ++t_counts.deallocations;
  g_deallocations.fetch_add(1, std::memory_order_relaxed);
}

bool is_power_of_two(std::size_t v) noexcept { return v != 0 && (v & (v - 1)) == 0; }

// operator new semantics: retry through the new-handler; without one, throw std::bad_alloc or,
// for the nothrow forms, return null. The nothrow forms do not throw and catch internally, since
// allocating the exception would itself count. Counted once however many retries.
template <bool kThrow, class Allocate>
void* new_with_handler(std::size_t size, Allocate allocate) noexcept(!kThrow) {
  count_allocation();
  if (size == 0) size = 1;  // distinct non-null pointers for zero-size requests
  for (;;) {
    if (void* p = allocate(size)) return p;
    std::new_handler handler = std::get_new_handler();
    if constexpr (kThrow) {
      if (handler == nullptr) throw std::bad_alloc();
      handler();
    } else {
      if (handler == nullptr) return nullptr;
      try {
        handler();
      } catch (...) {
        return nullptr;
      }
    }
  }
}

template <bool kThrow>
void* new_impl(std::size_t size) noexcept(!kThrow) {
  return new_with_handler<kThrow>(size, [](std::size_t n) { return __libc_malloc(n); });
}

template <bool kThrow>
void* new_aligned_impl(std::size_t size, std::align_val_t alignment) noexcept(!kThrow) {
  return new_with_handler<kThrow>(size, [alignment](std::size_t n) {
    return __libc_memalign(static_cast<std::size_t>(alignment), n);
  });
}

void delete_impl(void* ptr) noexcept {
  count_deallocation(ptr);
  __libc_free(ptr);
}

}  // namespace

// ---- Query side (strong definitions over the weak defaults in alloc_counter.cpp) ----

namespace stride::core::detail {

bool hooks_linked() noexcept { return true; }
std::uint64_t hooked_thread_allocations() noexcept { return t_counts.allocations; }
std::uint64_t hooked_total_allocations() noexcept {
  return g_allocations.load(std::memory_order_relaxed);
}
std::uint64_t hooked_thread_deallocations() noexcept { return t_counts.deallocations; }
std::uint64_t hooked_total_deallocations() noexcept {
  return g_deallocations.load(std::memory_order_relaxed);
}

}  // namespace stride::core::detail

// ---- C allocator ----
// Exception specifications match glibc's declarations (__THROW is noexcept(true) in C++).

extern "C" {

void* malloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_malloc(size);
}

void* calloc(std::size_t count, std::size_t size) noexcept {
  count_allocation();
  return __libc_calloc(count, size);
}

void* realloc(void* ptr, std::size_t size) noexcept {
  // realloc(p, 0) frees p (glibc returns null); anything else may allocate.
  if (ptr != nullptr && size == 0) {
    count_deallocation(ptr);
  } else {
    count_allocation();
  }
  return __libc_realloc(ptr, size);
}

void free(void* ptr) noexcept {
  count_deallocation(ptr);
  __libc_free(ptr);
}

void* memalign(std::size_t alignment, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(alignment, size);
}

void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(alignment, size);
}

int posix_memalign(void** memptr, std::size_t alignment, std::size_t size) noexcept {
  if (alignment % sizeof(void*) != 0 || !is_power_of_two(alignment)) return EINVAL;
  count_allocation();
  const int saved_errno = errno;  // posix_memalign reports through its result, not errno
  void* p = __libc_memalign(alignment, size);
  errno = saved_errno;
  if (p == nullptr) return ENOMEM;
  *memptr = p;
  return 0;
}

void* valloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_valloc(size);
}

void* pvalloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_pvalloc(size);
}

}  // extern "C"

// ---- C++ global allocation functions ----

void* operator new(std::size_t size) { return new_impl<true>(size); }
void* operator new[](std::size_t size) { return new_impl<true>(size); }
void* operator new(std::size_t size, std::align_val_t alignment) {
  return new_aligned_impl<true>(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment) {
  return new_aligned_impl<true>(size, alignment);
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return new_impl<false>(size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return new_impl<false>(size);
}
void* operator new(std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return new_aligned_impl<false>(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return new_aligned_impl<false>(size, alignment);
}

void operator delete(void* ptr) noexcept { delete_impl(ptr); }
void operator delete[](void* ptr) noexcept { delete_impl(ptr); }
void operator delete(void* ptr, const std::nothrow_t&) noexcept { delete_impl(ptr); }
void operator delete[](void* ptr, const std::nothrow_t&) noexcept { delete_impl(ptr); }
void operator delete(void* ptr, std::size_t) noexcept { delete_impl(ptr); }
void operator delete[](void* ptr, std::size_t) noexcept { delete_impl(ptr); }
void operator delete(void* ptr, std::align_val_t) noexcept { delete_impl(ptr); }
void operator delete[](void* ptr, std::align_val_t) noexcept { delete_impl(ptr); }
void operator delete(void* ptr, std::align_val_t, const std::nothrow_t&) noexcept {
  delete_impl(ptr);
}
void operator delete[](void* ptr, std::align_val_t, const std::nothrow_t&) noexcept {
  delete_impl(ptr);
}
void operator delete(void* ptr, std::size_t, std::align_val_t) noexcept { delete_impl(ptr); }
void operator delete[](void* ptr, std::size_t, std::align_val_t) noexcept { delete_impl(ptr); }
