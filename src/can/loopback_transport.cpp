#include "stride/can/loopback_transport.hpp"

#include <algorithm>
#include <utility>

namespace stride::can {

LoopbackBus::Ring::Ring(int capacity)
    : slots_(std::make_unique<Slot[]>(static_cast<std::size_t>(std::max(capacity, 1)))),
      capacity_(std::max(capacity, 1)) {}

bool LoopbackBus::Ring::push(const can_frame& frame, std::int64_t timestamp_ns) {
  if (size_ == capacity_) return false;
  int tail = head_ + size_;
  if (tail >= capacity_) tail -= capacity_;
  slots_[tail] = Slot{frame, timestamp_ns};
  ++size_;
  return true;
}

bool LoopbackBus::Ring::pop(Slot* out) {
  if (size_ == 0) return false;
  *out = slots_[head_];
  if (++head_ == capacity_) head_ = 0;
  --size_;
  return true;
}

LoopbackBus::LoopbackBus(int capacity_frames, std::string name)
    : capacity_(std::max(capacity_frames, 1)),
      name_(std::move(name)),
      to_drives_(capacity_),
      to_controller_(capacity_),
      controller_(this, &to_drives_, &to_controller_),
      drive_(this, &to_controller_, &to_drives_) {}

bool LoopbackBus::End::send(const can_frame& frame) {
  // The kernel refuses a classic frame longer than 8 bytes (EINVAL); so does the simulator, so
  // that such a bug shows up in simulation first.
  if (frame.can_dlc > CAN_MAX_DLEN) {
    ++stats_.other_errors;
    return false;
  }
  if (!tx_->push(frame, bus_->time_ns_)) {
    ++stats_.tx_queue_full;
    return false;
  }
  ++stats_.tx_ok;
  return true;
}

int LoopbackBus::End::receive(can_frame* out, std::int64_t* timestamp_ns, int max) {
  int n = 0;
  Slot slot;
  while (n < max && rx_->pop(&slot)) {
    // Error frames (injected by a simulated fault) are counted, never handed out as data, as on
    // SocketCAN.
    if (slot.frame.can_id & CAN_ERR_FLAG) {
      count_error_frame(slot.frame, &stats_);
      continue;
    }
    out[n] = slot.frame;
    if (timestamp_ns != nullptr) timestamp_ns[n] = slot.timestamp_ns;
    ++n;
  }
  stats_.rx += static_cast<std::uint64_t>(n);
  return n;
}

}  // namespace stride::can
