// The 400 Hz control loop. One tick() is the whole of a control period's work, in order: receive
// the drives' replies, read the base state, run the supervisor (safety monitor and state
// machine), let the controller fill the commands (the joint-PD stand-up, or the whole-body
// controller once the supervisor hands over), check them, and send them (or the supervisor's
// motor-mode frames). run() schedules the ticks against the target's clock, counts each tick's
// heap allocations (none are allowed after start-up), judges each tick against its deadline, ends
// every run with the supervisor's controlled stop, and calls an observer after each tick, outside
// the allocation count: the run's recorder, which is where a report learns anything from the
// simulator's truth. The loop never learns which target it runs on.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "stride/control/state_estimation.hpp"
#include "stride/control/supervisor.hpp"
#include "stride/core/joints.hpp"
#include "stride/core/latency_histogram.hpp"
#include "stride/estimator/base_state.hpp"
#include "stride/hal/hardware.hpp"
#include "stride/hal/joint_io.hpp"
#include "stride/planner/plan_mailbox.hpp"
#include "stride/wbc/behaviour.hpp"

namespace stride::control {

struct LoopConfig {
  double rate_hz = 400.0;
  // The whole-body controller takes over from the stand once the supervisor lets it (null
  // behaviour: the joint-PD stand holds).
  bool use_wbc = true;
  // The behaviour tracks a plan: it starts once a plan is in (or the planner has answered
  // without one, and then holds the stance); until a plan is asked for, the stand holds.
  bool needs_plan = false;
  // Waits for the planner's answers at the hand-over. Only for a target in lockstep, whose
  // simulated time stands still meanwhile (so a run is the same whatever the machine's speed);
  // on the robot the robot keeps standing until the plan arrives.
  bool wait_for_plan = false;
  // Replanning while walking (docs/replanning.md): a replan asked for every 1 / replan_hz s of
  // the plan's time (0: never), to take over at the first base node (every replan_grid_s) at
  // least replan_lead_s ahead and no later than replan_tail_s before the plan's end. In lockstep
  // (wait_for_plan) the hand-over's tick waits for the answer; otherwise a late one is not used.
  double replan_hz = 0.0, replan_lead_s = 0.2, replan_grid_s = 0.1, replan_tail_s = 0.5;
  // A tick's work longer than this misses its deadline where the target has no wall-clock
  // deadline (hal::Hardware::tick_deadline_ns() == 0).
  std::int64_t tick_budget_ns = 1'000'000;
  // This many missed deadlines in a row are a fault (0: never, as in simulation).
  int deadline_misses_fault = 0;
  // Set (to the signal's number) from outside, by a signal handler: the controlled stop begins.
  const std::atomic<int>* stop_signal = nullptr;
  // The stop may take this long before the run ends anyway (s).
  double max_stop_s = 6.0;
};

// Latency per stage of a tick, from the monotonic clock, and per number of stance feet.
struct LoopLatency {
  core::LatencyHistogram rx, control, tx, tick, wait;
  std::array<core::LatencyHistogram, wbc::kMaxStance + 1> wbc_by_stance, tick_by_stance;
};

// What the last tick did, for the observer.
struct TickRecord {
  std::int64_t index = 0;
  double t = 0.0;  // s since the loop started
  bool base_ok = false;
  bool wbc_ran = false;      // the whole-body controller ran this tick
  bool handed_over = false;  // the whole-body controller took over this tick
  bool stopping = false;     // the controlled stop is under way
  bool late = false;         // the tick's work ended past its deadline
  std::int64_t tick_ns = 0;
};

class ControlLoop;

class TickObserver {
 public:
  virtual ~TickObserver() = default;
  virtual void after_tick(const ControlLoop& loop) = 0;
};

class ControlLoop {
 public:
  // base and behaviour may be null (no whole-body controller), mailbox null (no plan),
  // estimation null (no estimator: base is another source, or none). All must outlive the loop.
  ControlLoop(const LoopConfig& config, hal::Hardware& hw, hal::JointIo& io, Supervisor& supervisor,
              estimator::BaseStateSource* base, wbc::Behaviour* behaviour,
              planner::PlanMailbox* mailbox, StateEstimation* estimation = nullptr);

  // One control period's work. Real-time safe: no allocation, no lock, no I/O but the buses.
  void tick();
  // `ticks` periods of operation, then the controlled stop until the drives are off (or
  // max_stop_s): each period tick(), the observer, then the wait for the next period. A stop
  // signal or the watchdog ends the operation early.
  void run(std::int64_t ticks, TickObserver* observer);

  // The watchdog's side (any thread): when the last tick ended (core::now_ns; 0 before the
  // first), whether the loop is deliberately waiting (for the planner), and the trip.
  std::int64_t last_tick_end_ns() const { return last_tick_end_ns_.load(std::memory_order_acquire); }
  bool waiting() const { return waiting_.load(std::memory_order_acquire); }
  void watchdog_tripped() { watchdog_.store(true, std::memory_order_release); }

  const TickRecord& record() const { return record_; }
  const core::JointCommands& commands() const { return commands_; }
  const estimator::BaseState& base_state() const { return base_; }
  const Supervisor& supervisor() const { return supervisor_; }
  const wbc::Behaviour* behaviour() const { return behaviour_; }
  const StateEstimation* estimation() const { return estimation_; }
  const hal::JointIo& io() const { return io_; }
  const LoopLatency& latency() const { return latency_; }
  // Heap allocations and frees inside ticks, over the whole run.
  std::uint64_t allocations() const { return allocations_; }
  std::uint64_t deallocations() const { return deallocations_; }
  // Ticks whose work ended past their deadline; the longest run of them; periods the target's
  // clock skipped (a wait that woke a period or more late).
  std::int64_t missed_deadlines() const { return missed_deadlines_; }
  std::int64_t longest_miss_run() const { return longest_miss_run_; }
  std::int64_t skipped_periods() const { return skipped_periods_; }
  // When the whole-body controller took over (s since start; negative: never).
  double wbc_start_s() const { return wbc_start_s_; }
  bool has_plan() const { return has_plan_; }
  // Replans asked for, taken over, answered too late (not used) and answered without a plan.
  struct ReplanCounts {
    std::uint64_t requested = 0, taken = 0, late = 0, refused = 0;
    // The controller's own hand-over work (wbc::Behaviour::switch_plan: the new plan's lowering,
    // pitch and clock), the longest, on the control thread (ns).
    std::int64_t switch_max_ns = 0;
  };
  const ReplanCounts& replans() const { return replans_; }
  // Ticks of operation (before the stop began) and in all.
  std::int64_t operating_ticks() const { return operating_ticks_; }
  std::int64_t ticks() const { return next_; }

 private:
  bool ready_for_plan();
  // Lockstep: waits for the planner's answers, the wait left out of the tick's time.
  void wait_for_planner();
  // Replanning: asks for a replan at its times and hands over to it at its instant.
  void replan(double t);
  // The estimator's tick: the contacts as the controllers have them, its faults to the supervisor.
  void estimate(double t, std::uint64_t tick);
  void check_deadline(std::int64_t start_ns, std::int64_t end_ns, double t, std::uint64_t tick);

  LoopConfig config_;
  hal::Hardware& hw_;
  hal::JointIo& io_;
  Supervisor& supervisor_;
  estimator::BaseStateSource* base_source_;
  wbc::Behaviour* behaviour_;
  planner::PlanMailbox* mailbox_;
  StateEstimation* estimation_;
  double dt_;
  std::int64_t next_ = 0;
  std::int64_t operation_ticks_ = -1;  // run(): when the operation ends (-1: never)
  std::int64_t operating_ticks_ = 0;
  core::JointCommands commands_{};
  estimator::BaseState base_;
  TickRecord record_;
  LoopLatency latency_;
  std::uint64_t allocations_ = 0, deallocations_ = 0;
  std::int64_t missed_deadlines_ = 0, miss_run_ = 0, longest_miss_run_ = 0, skipped_periods_ = 0;
  double wbc_start_s_ = -1.0;
  bool has_plan_ = false;
  ReplanCounts replans_;
  bool replan_pending_ = false;
  std::uint32_t replan_id_ = 0;
  double replan_handover_s_ = 0.0, next_replan_s_ = 0.0;
  std::int64_t waited_ns_ = 0;  // this tick's lockstep wait for the plan
  std::atomic<std::int64_t> last_tick_end_ns_{0};
  std::atomic<bool> waiting_{false}, watchdog_{false};
  bool watchdog_handled_ = false;
};

}  // namespace stride::control
