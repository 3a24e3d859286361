// The one interface the control code uses to reach a CAN bus. SocketCAN (the robot) and the
// loopback bus (the simulator) implement it with the same `can_frame` bytes, so nothing above this
// layer knows which target it runs on. Both calls are non-blocking and allocation-free.
#pragma once

#include <linux/can.h>

#include <cstdint>

namespace stride::can {

struct TransportStats {
  std::uint64_t tx_ok = 0;
  std::uint64_t tx_queue_full = 0;  // send() refused because the tx queue was full
  std::uint64_t rx = 0;             // data frames handed out by receive()
  std::uint64_t rx_dropped = 0;     // frames lost before receive() (socket or ring overflow)
  // Bus errors, from error frames (never returned as data). One error frame may count in several.
  std::uint64_t bus_off = 0;
  std::uint64_t error_passive = 0;        // controller reached rx or tx error-passive
  std::uint64_t controller_problems = 0;  // any other controller problem (overflow, warning)
  std::uint64_t other_errors = 0;  // protocol, ACK, transceiver, tx timeout, bad frames, errno
};

class Transport {
 public:
  virtual ~Transport() = default;

  // Queues one frame without blocking. False when it was not queued: tx queue full (counted in
  // tx_queue_full) or an invalid frame / interface error (counted in other_errors).
  virtual bool send(const can_frame& frame) = 0;

  // Takes up to `max` received data frames without blocking; returns how many were written to
  // `out`. `timestamp_ns` (may be null) receives each frame's receive time: the kernel's
  // CLOCK_REALTIME timestamp on SocketCAN, the simulated clock on the loopback bus.
  virtual int receive(can_frame* out, std::int64_t* timestamp_ns, int max) = 0;

  virtual TransportStats stats() const = 0;

  // For logs and reports, e.g. the interface name "can0".
  virtual const char* name() const = 0;
};

// Adds one error frame (CAN_ERR_FLAG set) to the error counters of `stats`; shared by every
// transport so that a simulated bus error is counted exactly as a real one.
void count_error_frame(const can_frame& frame, TransportStats* stats);

}  // namespace stride::can
