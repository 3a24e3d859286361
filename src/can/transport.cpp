#include "stride/can/transport.hpp"

#include <linux/can/error.h>

namespace stride::can {

void count_error_frame(const can_frame& frame, TransportStats* stats) {
  const canid_t cls = frame.can_id & CAN_ERR_MASK;
  // data[1] carries the controller state only when the class says so; a short error frame
  // (which the kernel never sends, but a fuzzer or a bad log might) reads as zero.
  const std::uint8_t ctrl = frame.can_dlc >= 2 ? frame.data[1] : 0;
  bool counted = false;
  if (cls & CAN_ERR_BUSOFF) {
    ++stats->bus_off;
    counted = true;
  }
  if (cls & CAN_ERR_CRTL) {
    if (ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
      ++stats->error_passive;
    }
    if (ctrl & ~(CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_ACTIVE) ||
        ctrl == CAN_ERR_CRTL_UNSPEC) {
      ++stats->controller_problems;
    }
    counted = true;
  }
  if (cls & (CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK |
             CAN_ERR_BUSERROR)) {
    ++stats->other_errors;
    counted = true;
  }
  // CAN_ERR_RESTARTED or a counter-only report (CAN_ERR_CNT) is news, not a fault; an error
  // frame with no known class is still an error.
  if (!counted && !(cls & (CAN_ERR_RESTARTED | CAN_ERR_CNT))) ++stats->other_errors;
}

}  // namespace stride::can
