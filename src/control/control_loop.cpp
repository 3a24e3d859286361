#include "stride/control/control_loop.hpp"

#include <algorithm>
#include <cmath>

#include "stride/core/alloc_counter.hpp"
#include "stride/core/clock.hpp"

namespace stride::control {

ControlLoop::ControlLoop(const LoopConfig& config, hal::Hardware& hw, hal::JointIo& io,
                         Supervisor& supervisor, estimator::BaseStateSource* base,
                         wbc::Behaviour* behaviour, planner::PlanMailbox* mailbox,
                         StateEstimation* estimation)
    : config_(config),
      hw_(hw),
      io_(io),
      supervisor_(supervisor),
      base_source_(base),
      behaviour_(behaviour),
      mailbox_(mailbox),
      estimation_(estimation),
      dt_(1.0 / config.rate_hz) {}

void ControlLoop::estimate(double t, std::uint64_t tick) {
  estimator::ContactInput contacts;
  const ControlState state = supervisor_.state();
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    // In WBC the contact state machine's phases; standing up, standing and stopping, all four.
    contacts.stance[leg] = state == ControlState::kWbc && behaviour_
                               ? behaviour_->contact_phase(leg) == wbc::ContactPhase::kStance
                               : true;
  }
  const bool still = state == ControlState::kStand;
  estimation_->tick(static_cast<std::int64_t>(std::llround(t * 1e9)), io_.state(), contacts, still);
  switch (estimation_->status()) {
    case EstimationStatus::kImuSilent:
      supervisor_.fault(FaultKind::kImuSilent, t, tick);
      break;
    case EstimationStatus::kFilterNan:
    case EstimationStatus::kFilterDiverged:
      supervisor_.fault(FaultKind::kEstimatorFailed, t, tick);
      break;
    default:
      break;
  }
}

bool ControlLoop::ready_for_plan() {
  if (!config_.needs_plan || has_plan_) return true;
  if (!mailbox_) return true;  // nothing will come: hold the stance
  // Nothing asked for yet (the perception thread asks once it has seen the pallet): keep standing.
  if (mailbox_->requested() == 0) return false;
  if (config_.wait_for_plan && mailbox_->pending()) wait_for_planner();
  if (mailbox_->take()) {
    behaviour_->set_plan(&mailbox_->plan());
    has_plan_ = true;
    return true;
  }
  return !mailbox_->pending();  // answered without a plan: the whole-body controller holds
}

void ControlLoop::wait_for_planner() {
  waiting_.store(true, std::memory_order_release);
  const std::int64_t w0 = core::now_ns();
  mailbox_->wait_answered();
  waited_ns_ += core::now_ns() - w0;  // simulated time stood still: not the tick's work
  last_tick_end_ns_.store(core::now_ns(), std::memory_order_release);  // the wait is no stall
  waiting_.store(false, std::memory_order_release);
}

void ControlLoop::replan(double t) {
  const double tp = behaviour_->plan_time(t);
  if (tp < 0.0) return;
  if (replan_pending_) {
    if (tp + 1e-9 < replan_handover_s_) return;
    // The hand-over's tick: the answer, if it is the plan asked for, takes over now (and the next
    // request may go out in the same tick).
    if (config_.wait_for_plan && mailbox_->pending()) wait_for_planner();
    if (mailbox_->pending()) {
      ++replans_.late;
    } else if (mailbox_->published_id() == replan_id_ && mailbox_->take()) {
      const std::int64_t s0 = core::now_ns();
      behaviour_->switch_plan(t, &mailbox_->plan());
      replans_.switch_max_ns = std::max(replans_.switch_max_ns, core::now_ns() - s0);
      ++replans_.taken;
    } else {
      ++replans_.refused;
    }
    replan_pending_ = false;
  }
  if (tp < next_replan_s_ || mailbox_->pending()) return;
  const double period = 1.0 / config_.replan_hz;
  while (next_replan_s_ <= tp) next_replan_s_ += period;
  const wbc::PlanTable& plan = mailbox_->plan();
  // The first base node replan_lead_s ahead, less the tick by which this one came late.
  const double g = config_.replan_grid_s;
  const double handover = std::ceil((tp + config_.replan_lead_s - dt_) / g - 1e-6) * g;
  if (handover > plan.duration() - config_.replan_tail_s) return;
  planner::ReplanRequest& r = mailbox_->replan_slot();
  r.executing = plan.id();
  r.now_s = tp;
  r.handover_s = handover;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    r.stance[leg] = behaviour_->contact_phase(leg) == wbc::ContactPhase::kStance;
    r.foot[leg] = behaviour_->foot_position(leg);
  }
  replan_id_ = mailbox_->request_replan();
  replan_pending_ = true;
  replan_handover_s_ = handover;
  ++replans_.requested;
}

void ControlLoop::check_deadline(std::int64_t start_ns, std::int64_t end_ns, double t,
                                 std::uint64_t tick) {
  const std::int64_t deadline = hw_.tick_deadline_ns();
  record_.late = deadline > 0 ? end_ns > deadline : end_ns - start_ns > config_.tick_budget_ns;
  if (!record_.late) {
    miss_run_ = 0;
    return;
  }
  ++missed_deadlines_;
  ++miss_run_;
  if (miss_run_ > longest_miss_run_) longest_miss_run_ = miss_run_;
  if (config_.deadline_misses_fault > 0 && miss_run_ >= config_.deadline_misses_fault) {
    supervisor_.fault(FaultKind::kDeadlineMissed, t, tick);
  }
}

void ControlLoop::tick() {
  const std::int64_t k = next_++;
  const double t = static_cast<double>(k) / config_.rate_hz;
  const auto tick = static_cast<std::uint64_t>(k);
  record_ = TickRecord{};
  waited_ns_ = 0;
  record_.index = k;
  record_.t = t;

  const std::int64_t t0 = core::now_ns();
  io_.receive();
  if (estimation_) estimate(t, tick);
  const bool base_ok = base_source_ && base_source_->read(&base_);
  const std::int64_t t1 = core::now_ns();

  // The stop: at the end of the operation, on a signal, or after the watchdog caught a stall.
  if (!supervisor_.stopping()) {
    if (watchdog_.load(std::memory_order_acquire) && !watchdog_handled_) {
      watchdog_handled_ = true;
      supervisor_.fault(FaultKind::kWatchdog, t, tick);
      supervisor_.request_stop(t, StopReason::kWatchdog);
    } else if (config_.stop_signal && config_.stop_signal->load(std::memory_order_acquire) != 0) {
      supervisor_.request_stop(t, StopReason::kSignal, config_.stop_signal->load(std::memory_order_acquire));
    } else if (operation_ticks_ >= 0 && k >= operation_ticks_) {
      supervisor_.request_stop(t, StopReason::kEndOfRun);
    }
  }
  supervisor_.exit_replies(t, io_.replied());

  Supervisor::Actions actions;
  supervisor_.update(t, io_.state(), io_.faulted(), tick, commands_, &actions);
  if (config_.use_wbc && behaviour_ && base_ok && supervisor_.may_hand_over(t) && ready_for_plan()) {
    behaviour_->start(t, base_, io_.state());
    supervisor_.hand_over(commands_);  // the stand's hold: what a first failed solve falls back to
    wbc_start_s_ = t;
    record_.handed_over = true;
  }
  if (config_.replan_hz > 0.0 && has_plan_ && mailbox_ && supervisor_.state() == ControlState::kWbc &&
      !supervisor_.stopping()) {
    replan(t);
  }
  std::int64_t wbc_ns = -1;
  if (supervisor_.state() == ControlState::kWbc) {
    bool ok = false;
    if (base_ok) {
      const std::int64_t w0 = core::now_ns();
      behaviour_->update(t, dt_, base_, io_.state(), commands_);
      wbc_ns = core::now_ns() - w0;
      ok = behaviour_->output().ok();
    }
    supervisor_.review_controller(t, tick, base_ok, ok, commands_);
    if (supervisor_.stopping() && behaviour_->all_feet_in_stance()) supervisor_.grounded();
  }
  supervisor_.check_commands(t, tick, io_.state(), commands_);
  const std::int64_t t2 = core::now_ns();

  if (actions.enter_motor_mode) {
    io_.send_special(can::CommandKind::kEnterMotorMode);
  } else if (actions.exit_motor_mode) {
    io_.send_special(can::CommandKind::kExitMotorMode, actions.exit_to);
  } else if (supervisor_.state() != ControlState::kOff) {
    io_.send(commands_);
  }
  const std::int64_t t3 = core::now_ns();

  // A lockstep wait for the plan (simulation only) is left out of the tick's time and deadline.
  const std::int64_t work_end = t3 - waited_ns_;
  latency_.rx.record(t1 - t0);
  latency_.control.record(t2 - t1 - waited_ns_);
  latency_.tx.record(t3 - t2);
  latency_.tick.record(work_end - t0);
  if (wbc_ns >= 0) {
    const int nc = behaviour_->stance_feet();
    latency_.wbc_by_stance[nc].record(wbc_ns);
    latency_.tick_by_stance[nc].record(work_end - t0);
  }
  record_.base_ok = base_ok;
  record_.wbc_ran = wbc_ns >= 0;
  record_.stopping = supervisor_.stopping();
  record_.tick_ns = work_end - t0;
  if (!record_.stopping) operating_ticks_ = k + 1;
  check_deadline(t0, work_end, t, tick);
  last_tick_end_ns_.store(t3, std::memory_order_release);
}

void ControlLoop::run(std::int64_t ticks, TickObserver* observer) {
  operation_ticks_ = next_ + ticks;
  const std::int64_t last = operation_ticks_ + static_cast<std::int64_t>(std::ceil(config_.max_stop_s * config_.rate_hz));
  last_tick_end_ns_.store(core::now_ns(), std::memory_order_release);
  while (next_ < last && supervisor_.state() != ControlState::kOff) {
    {
      core::AllocationScope scope;
      tick();
      allocations_ += scope.count();
      deallocations_ += scope.deallocation_count();
    }
    if (observer) observer->after_tick(*this);
    if (estimation_) estimation_->sync();  // lockstep only: the smoother has this tick's inputs
    if (supervisor_.state() == ControlState::kOff) break;
    const std::int64_t t4 = core::now_ns();
    skipped_periods_ += hw_.wait_next_tick();
    latency_.wait.record(core::now_ns() - t4);
  }
}

}  // namespace stride::control
