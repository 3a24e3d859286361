// Faults timed from the planned walk's start (`--fault push:100N@walk+2.5`): the walk starts when
// the plan's clock does, after the stand-up, the plan's arrival and the re-stance, so its time is
// known only during the run. After each tick this observer looks for it (wbc::Behaviour::
// walk_start_s) and, once it is known, schedules every walk-relative fault on the simulator at its
// time in the run, on the control thread between periods (no allocation, deterministic in lockstep).
#pragma once

#include "stride/app/run_spec.hpp"
#include "stride/control/control_loop.hpp"

namespace stride::sim {
class SimHardware;
}

namespace stride::app {

class RunRecorder;

class WalkFaults final : public control::TickObserver {
 public:
  // `plan`, `sim` and `recorder` must outlive the observer.
  WalkFaults(const FaultPlan& plan, sim::SimHardware& sim, RunRecorder& recorder)
      : plan_(plan), sim_(sim), recorder_(recorder) {}
  void after_tick(const control::ControlLoop& loop) override;
  // The walk's start in the run's time once known (negative before).
  double walk_start_s() const { return walk_start_s_; }

 private:
  const FaultPlan& plan_;
  sim::SimHardware& sim_;
  RunRecorder& recorder_;
  double walk_start_s_ = -1.0;
};

}  // namespace stride::app
