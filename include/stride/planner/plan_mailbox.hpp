// Between the planner thread and the control thread: requests go one way, plans the other, with
// no lock and no allocation on either side. Plans travel in a triple buffer of fixed-capacity
// tables (allocated here, at start-up): the planner fills its slot and publishes; the control
// thread takes the newest when it wants one and never waits for the planner. Only plans the
// planner judged walkable (converged and feasible) are ever published.
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cstdint>

#include "stride/core/triple_buffer.hpp"
#include "stride/wbc/plan_table.hpp"

namespace stride::planner {

// A replan's request from the control thread (docs/replanning.md): the plan's time now and the
// hand-over instant on the plan being executed, and the feet as the controller has them (world,
// foot centres; stance: in its contact state machine's stance).
struct ReplanRequest {
  std::uint32_t executing = 0;  // PlanTable::id() of the plan in force
  double now_s = 0.0, handover_s = 0.0;
  std::array<bool, 4> stance{};
  std::array<Eigen::Vector3d, 4> foot{};
};

class PlanMailbox {
 public:
  // Tables sampled every dt (s): the control period.
  explicit PlanMailbox(double dt) : plans_(wbc::PlanTable(dt)) {}

  // --- the control thread (real-time safe) ---
  // Takes the newest published plan, if one came since the last take; then plan() is it.
  bool take() noexcept {
    if (!plans_.update()) return false;
    ++taken_;
    return true;
  }
  // The plan taken last (empty before the first).
  const wbc::PlanTable& plan() const noexcept { return plans_.read_buffer(); }
  std::uint64_t plans_taken() const noexcept { return taken_; }
  // Replanning: the request's slot is the control thread's to fill while no request is pending;
  // request_replan() hands it to the planner thread (no lock, no allocation) and returns its id.
  ReplanRequest& replan_slot() noexcept { return replan_; }
  std::uint32_t request_replan() noexcept {
    replan_flag_.store(true, std::memory_order_release);
    return next_request();
  }
  // The id (PlanTable::id) of the newest plan published: the control thread takes a replan only
  // when it is the one it asked for, so a late answer is never walked.
  std::uint32_t published_id() const noexcept { return published_id_.load(std::memory_order_acquire); }

  // --- any thread ---
  // Requests made and requests the planner has answered (with a plan or without one).
  std::uint32_t requested() const noexcept { return requested_.load(std::memory_order_acquire); }
  std::uint32_t answered() const noexcept { return answered_.load(std::memory_order_acquire); }
  bool pending() const noexcept { return answered() != requested(); }
  // Blocks until every request made so far is answered. Never on the robot's control thread: the
  // simulation's lockstep loop uses it so that simulated time stands still while the planner works.
  void wait_answered() const noexcept {
    for (std::uint32_t a = answered(); a != requested(); a = answered()) {
      answered_.wait(a, std::memory_order_acquire);
    }
  }
  std::uint64_t plans_published() const noexcept { return published_.load(std::memory_order_acquire); }

  // --- the planner thread ---
  wbc::PlanTable& write_slot() noexcept { return plans_.write_buffer(); }
  void publish() noexcept {
    published_id_.store(plans_.write_buffer().id(), std::memory_order_release);
    plans_.publish();
    published_.fetch_add(1, std::memory_order_acq_rel);
  }
  // Marks requests up to `id` answered (after publishing, if there is a plan).
  void answer(std::uint32_t id) noexcept {
    answered_.store(id, std::memory_order_release);
    answered_.notify_all();
  }
  // A new request's number (1, 2, ...); the planner thread waits on it.
  std::uint32_t next_request() noexcept {
    const std::uint32_t id = requested_.fetch_add(1, std::memory_order_acq_rel) + 1;
    requested_.notify_all();
    return id;
  }
  void wait_request(std::uint32_t seen) const noexcept {
    requested_.wait(seen, std::memory_order_acquire);
  }
  // Whether the newest request is a replan (then replan_slot() holds it); clears the mark.
  bool take_replan_flag() noexcept { return replan_flag_.exchange(false, std::memory_order_acq_rel); }
  const ReplanRequest& replan_request() const noexcept { return replan_; }

 private:
  core::TripleBuffer<wbc::PlanTable> plans_;
  std::uint64_t taken_ = 0;  // the control thread's
  std::atomic<std::uint32_t> requested_{0}, answered_{0};
  std::atomic<std::uint64_t> published_{0};
  ReplanRequest replan_;
  std::atomic<bool> replan_flag_{false};
  std::atomic<std::uint32_t> published_id_{0};
};

}  // namespace stride::planner
