// An in-process CAN bus for the simulator: two ends (controller side, drive side) joined by two
// fixed-capacity rings carrying the same `can_frame` bytes as SocketCAN. Frames are stamped with a
// simulated clock that the lockstep simulator sets, so runs are reproducible. Single-threaded:
// both ends are used from the one simulation/control thread.
#pragma once

#include <linux/can.h>

#include <cstdint>
#include <memory>
#include <string>

#include "stride/can/transport.hpp"

namespace stride::can {

class LoopbackBus {
 public:
  // Capacity is per direction, in frames; like a kernel tx queue, a full ring refuses send().
  // The only allocation happens here.
  explicit LoopbackBus(int capacity_frames = 64, std::string name = "loopback");
  LoopbackBus(const LoopbackBus&) = delete;
  LoopbackBus& operator=(const LoopbackBus&) = delete;

  // What the controller uses: sends commands to the drives, receives their replies.
  Transport& controller_end() { return controller_; }
  // What the simulated drives use: receive commands, send replies.
  Transport& drive_end() { return drive_; }

  // The receive timestamp given to frames sent from now on.
  void set_time_ns(std::int64_t t) { time_ns_ = t; }
  std::int64_t time_ns() const { return time_ns_; }

  int capacity() const { return capacity_; }

 private:
  struct Slot {
    can_frame frame;
    std::int64_t timestamp_ns;
  };

  // Fixed-capacity FIFO of slots.
  class Ring {
   public:
    explicit Ring(int capacity);
    bool push(const can_frame& frame, std::int64_t timestamp_ns);
    bool pop(Slot* out);
    int size() const { return size_; }

   private:
    std::unique_ptr<Slot[]> slots_;
    int capacity_;
    int head_ = 0;  // next to pop
    int size_ = 0;
  };

  class End final : public Transport {
   public:
    End(LoopbackBus* bus, Ring* tx, Ring* rx) : bus_(bus), tx_(tx), rx_(rx) {}
    bool send(const can_frame& frame) override;
    int receive(can_frame* out, std::int64_t* timestamp_ns, int max) override;
    TransportStats stats() const override { return stats_; }
    const char* name() const override { return bus_->name_.c_str(); }

   private:
    LoopbackBus* bus_;
    Ring* tx_;
    Ring* rx_;
    TransportStats stats_;
  };

  int capacity_;
  std::string name_;
  std::int64_t time_ns_ = 0;
  Ring to_drives_;
  Ring to_controller_;
  End controller_;
  End drive_;
};

}  // namespace stride::can
