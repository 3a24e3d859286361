#include "stride/app/robot_hardware.hpp"

#include <stdexcept>

namespace stride::app {

RobotHardware::RobotHardware(const config::Board& board)
    : timer_(static_cast<std::int64_t>(1e9 / board.control_rate_hz)) {
  for (const config::CanBusConfig& bus : board.buses) {
    // Drives answer on the host's ID with their own ID in data[0], so the bus accepts every
    // standard data frame and the schedule sorts them out.
    can::SocketCanOpenResult opened = can::SocketCanTransport::open(bus.interface, {});
    if (!opened) {
      throw std::runtime_error("robot target: " + opened.error + " (board " + board.file.string() +
                               "; bring it up with: ip link set " + bus.interface +
                               " up type can bitrate " + std::to_string(bus.bitrate) + ")");
    }
    buses_.push_back(std::move(opened.transport));
  }
}

}  // namespace stride::app
