// What the simulation tests share: the shipped board, its model and the simulation calibration,
// each loaded once per test binary.
#pragma once

#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/model/model.hpp"

namespace stride::sim::test {

inline const config::Board& board() {
  static const config::Board b = config::load_board(STRIDE_SOURCE_DIR "/boards/anymal_c");
  return b;
}

inline const model::Model& robot_model() {
  static const model::Model m = model::build_model(board().urdf);
  return m;
}

inline const config::Calibration& calibration() {
  static const config::Calibration c =
      config::load_calibration(STRIDE_SOURCE_DIR "/calib/anymal_c_sim");
  return c;
}

}  // namespace stride::sim::test
