// The stand-in base-state source of the simulation target: the simulator's truth, passed through
// until the estimator exists. Its name, "sim_truth", goes into every report that used it.
#pragma once

#include "stride/estimator/base_state.hpp"
#include "stride/sim/sim_hardware.hpp"

namespace stride::sim {

class SimTruthBaseState final : public estimator::BaseStateSource {
 public:
  explicit SimTruthBaseState(const SimHardware& hw) : hw_(hw) {}
  bool read(estimator::BaseState* out) override;
  const char* name() const override { return "sim_truth"; }

 private:
  const SimHardware& hw_;
};

}  // namespace stride::sim
