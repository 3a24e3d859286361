#include "stride/app/walk_faults.hpp"

#include <Eigen/Core>

#include "stride/app/run_recorder.hpp"
#include "stride/sim/sim_hardware.hpp"
#include "stride/wbc/behaviour.hpp"

namespace stride::app {

void WalkFaults::after_tick(const control::ControlLoop& loop) {
  if (walk_start_s_ >= 0.0 || !loop.behaviour()) return;
  const double w = loop.behaviour()->walk_start_s();
  if (w < 0.0) return;
  walk_start_s_ = w;
  for (const FaultPlan::Push& push : plan_.pushes) {
    if (push.at.from_walk) sim_.schedule_push(push.at.in_run(w), Eigen::Vector3d(0.0, push.force_n, 0.0), 0.2);
  }
  for (const FaultPlan::Silent& silent : plan_.silent) {
    if (!silent.at.from_walk) continue;
    sim_.schedule_drive_silence(silent.joint, silent.at.in_run(w));
    recorder_.set_passive_from(silent.joint, silent.at.in_run(w));
  }
  if (plan_.stall_s > 0.0 && plan_.stall_at.from_walk) sim_.schedule_stall(plan_.stall_at.in_run(w), plan_.stall_s);
  if (plan_.imu_silent && plan_.imu_silent_at.from_walk) sim_.schedule_imu_silence(plan_.imu_silent_at.in_run(w));
}

}  // namespace stride::app
