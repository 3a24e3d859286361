// Single-producer/single-consumer triple buffer: the writer always has a slot to fill and the
// reader always has a complete value to read, neither ever waits for the other, and the reader
// sees the newest published value (intermediate values may be skipped). Used between threads
// where only the latest value matters (plan to the control thread, estimate to the planner).
#pragma once

#include <atomic>
#include <cstdint>
#include <new>
#include <type_traits>

namespace stride::core {

template <class T>
class TripleBuffer {
  static_assert(std::is_copy_assignable_v<T>, "TripleBuffer<T> needs a copy-assignable T");

 public:
  // All three slots start as copies of `initial`, so read_buffer() is valid before any publish.
  explicit TripleBuffer(const T& initial = T{}) : slots_{{initial}, {initial}, {initial}} {}

  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  // Writer side. The slot is the writer's until publish(); its contents are whatever was in it
  // before (a value two or more publishes old), so write every field.
  T& write_buffer() noexcept { return slots_[write_].value; }

  // Hands the written slot to the reader and takes the spare one. Returns true if the previous
  // value was never read (it has now been dropped), which a writer may count.
  bool publish() noexcept {
    // release: the slot's contents are visible to the reader that takes it.
    // acquire: the reader has finished with the slot we get back before we write into it.
    const std::uint8_t old = middle_.exchange(write_ | kFresh, std::memory_order_acq_rel);
    write_ = old & kIndexMask;
    return (old & kFresh) != 0;
  }

  // Reader side. Takes the newest published value if there is one; false leaves read_buffer()
  // unchanged.
  bool update() noexcept {
    // Cheap check first so that an idle reader does not bounce the cache line.
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    // acquire pairs with publish()'s release; release hands our old slot back to the writer.
    const std::uint8_t old = middle_.exchange(read_, std::memory_order_acq_rel);
    read_ = old & kIndexMask;
    return true;
  }

  const T& read_buffer() const noexcept { return slots_[read_].value; }

 private:
  static constexpr std::uint8_t kIndexMask = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;  // the middle slot holds an unread value

  // One cache line per slot and per side, so the writer filling its slot does not slow the
  // reader reading its own.
  static constexpr std::size_t kLine = 64;
  struct alignas(kLine) Slot {
    T value;
  };

  Slot slots_[3];
  alignas(kLine) std::atomic<std::uint8_t> middle_{1};  // slot 1 is the spare, not fresh
  alignas(kLine) std::uint8_t write_ = 0;               // writer-owned
  alignas(kLine) std::uint8_t read_ = 2;                // reader-owned
  static_assert(std::atomic<std::uint8_t>::is_always_lock_free);
};

}  // namespace stride::core
