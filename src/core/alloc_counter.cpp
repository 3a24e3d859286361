// Query side of allocation counting. The detail:: functions are weak defaults for binaries
// without the hooks object; when it is linked, its strong definitions replace these.
#include "stride/core/alloc_counter.hpp"

namespace stride::core {
namespace detail {

[[gnu::weak]] bool hooks_linked() noexcept { return false; }
[[gnu::weak]] std::uint64_t hooked_thread_allocations() noexcept { return 0; }
[[gnu::weak]] std::uint64_t hooked_total_allocations() noexcept { return 0; }
[[gnu::weak]] std::uint64_t hooked_thread_deallocations() noexcept { return 0; }
[[gnu::weak]] std::uint64_t hooked_total_deallocations() noexcept { return 0; }

}  // namespace detail

bool allocation_hooks_linked() noexcept { return detail::hooks_linked(); }
std::uint64_t thread_allocation_count() noexcept { return detail::hooked_thread_allocations(); }
std::uint64_t total_allocation_count() noexcept { return detail::hooked_total_allocations(); }
std::uint64_t thread_deallocation_count() noexcept { return detail::hooked_thread_deallocations(); }
std::uint64_t total_deallocation_count() noexcept { return detail::hooked_total_deallocations(); }

}  // namespace stride::core
