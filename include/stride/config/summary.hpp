// Human-readable summary of a loaded board and calibration, printed by `stride check`.
#pragma once

#include <string>

#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"

namespace stride::config {

// Board name, total mass, joints, CAN buses with their drives, control rate, camera resolution.
std::string summary(const Board& board, const Calibration& calibration);

}  // namespace stride::config
