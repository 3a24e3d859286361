// The robot the planning tests plan for: ANYmal C's board (boards/anymal_c), loaded once.
#pragma once

#include <string>

#include "stride/config/board.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::nlp::test_support {

inline const RobotParams& anymal_robot() {
  static const RobotParams p =
      robot_params_from_board(config::load_board(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c"));
  return p;
}

}  // namespace stride::nlp::test_support
