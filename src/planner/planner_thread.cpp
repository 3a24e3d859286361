#include "stride/planner/planner_thread.hpp"

#include <algorithm>
#include <exception>

namespace stride::planner {

PlannerThread::PlannerThread(Planner& planner, PlanMailbox& mailbox, const Placement& placement,
                             const ThreadOptions& options)
    : planner_(planner), mailbox_(mailbox), placement_(placement), options_(options),
      thread_([this] { loop(); }) {}

PlannerThread::~PlannerThread() {
  stop_.store(true, std::memory_order_release);
  mailbox_.next_request();  // wakes the thread
  thread_.join();
}

void PlannerThread::request(const Eigen::Vector3d& task) {
  PlanRequest r;
  r.task = task;
  request(r);
}

void PlannerThread::request(const PlanRequest& request) {
  std::lock_guard<std::mutex> lock(mutex_);
  request_ = request;
  task_id_ = mailbox_.next_request();
}

PlanOutcome PlannerThread::last_outcome() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return outcome_;
}

core::RtResult PlannerThread::realtime() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return rt_;
}

ReplanStats PlannerThread::replan_stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return replan_stats_;
}

void PlannerThread::loop() {
  {
    const core::RtResult rt = core::setup_realtime(options_.rt);
    std::lock_guard<std::mutex> lock(mutex_);
    rt_ = rt;
  }
  std::uint32_t seen = 0;
  while (true) {
    mailbox_.wait_request(seen);
    if (stop_.load(std::memory_order_acquire)) return;
    if (mailbox_.take_replan_flag()) {
      const std::uint32_t id = mailbox_.requested();
      seen = id;
      replan(id);
      mailbox_.answer(id);
      continue;
    }
    PlanRequest request;
    std::uint32_t id = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      request = request_;
      id = task_id_;
    }
    seen = id;
    plan(id, request);
    mailbox_.answer(id);
    if (stop_.load(std::memory_order_acquire)) return;
  }
}

void PlannerThread::plan(std::uint32_t id, const PlanRequest& request) {
  PlanOutcome out;
  out.request = id;
  out.task = request.task;
  try {
    if (request.pallet) planner_.set_pallet(*request.pallet);
    if (request.placement) placement_ = *request.placement;
    out.pallet = planner_.config().pallet;
    planner_.set_task(request.task);
    Eigen::VectorXd x0(planner_.problem().num_variables());
    out.guess_ms = planner_.guess(x0);
    const nlp::SolveResult& r = planner_.solve_or_guess(x0);
    out.status = r.status;
    out.iterations = r.iterations;
    out.cost = r.cost;
    out.solve_ms = r.solve_ms;
    out.max_violation = r.max_violation;
    out.refined = r.refined;
    out.horizon_s = planner_.problem().spec().horizon;
    const bool walkable = planner_.walkable(r);
    if (!walkable && !(options_.publish_unconverged && r.x.allFinite())) {
      out.refused = std::string("not walkable: ") + nlp::status_name(r.status) + ", violation " +
                    std::to_string(r.max_violation);
    } else if (!sample_plan(planner_.problem(), r.x, placement_, mailbox_.write_slot())) {
      out.refused = "the plan's horizon does not fit the controller's plan table";
    } else {
      mailbox_.write_slot().set_terrain(planner_.config().env, planner_.config().pallet);
      mailbox_.write_slot().set_origin(id, 0.0);
      mailbox_.publish();
      out.published = true;
      out.unconverged = !walkable;
      // Only a walkable plan is replanned from (an unconverged one is walked as it is).
      if (walkable) {
        candidate_x_ = r.x;
        candidate_id_ = id;
      }
    }
  } catch (const std::exception& e) {
    out.refused = e.what();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  outcome_ = out;
}

void PlannerThread::replan(std::uint32_t id) {
  const ReplanRequest rq = mailbox_.replan_request();
  std::string refused;
  double solve_ms = -1.0;
  int iterations = 0;
  PlanJump jump;
  bool published = false;
  try {
    if (rq.executing != 0 && rq.executing == candidate_id_) {
      executed_x_ = candidate_x_;
      executed_id_ = candidate_id_;
    }
    if (rq.executing == 0 || rq.executing != executed_id_) {
      refused = "the plan in force is not one the planner made";
    } else {
      nlp::Formulation& nlp = planner_.problem();
      ReplanInput in;
      in.now_s = rq.now_s;
      in.handover_s = rq.handover_s;
      for (int f = 0; f < nlp::kNumFeet; ++f) {
        in.stance[f] = rq.stance[f];
        in.foot[f] = foot_to_plan_frame(nlp, placement_, rq.foot[f]);
      }
      const nlp::SolveResult& r = planner_.replan(executed_x_, in);
      solve_ms = r.solve_ms;
      iterations = r.iterations;
      if (!planner_.walkable(r)) {
        refused = std::string("not walkable: ") + nlp::status_name(r.status);
      } else {
        jump = plan_jump(nlp, executed_x_, r.x, rq.handover_s, in.stance);
        constexpr double kContinuity = 1e-6;  // by construction the plans meet (pin_prefix)
        if (jump.position > kContinuity || jump.velocity > kContinuity || jump.angle > kContinuity ||
            jump.angular_rate > kContinuity || jump.foot > kContinuity) {
          refused = "not continuous at the hand-over";
        } else if (!sample_plan(nlp, r.x, placement_, mailbox_.write_slot())) {
          refused = "the plan's horizon does not fit the controller's plan table";
        } else {
          mailbox_.write_slot().set_terrain(planner_.config().env, planner_.config().pallet);
          mailbox_.write_slot().set_origin(id, rq.handover_s);
          mailbox_.publish();
          published = true;
          candidate_x_ = r.x;
          candidate_id_ = id;
        }
      }
    }
  } catch (const std::exception& e) {
    refused = e.what();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  ReplanStats& s = replan_stats_;
  ++s.requests;
  if (published) ++s.published;
  if (!refused.empty()) ++s.refused[refused];
  if (solve_ms >= 0.0) {
    s.solve_ms.push_back(solve_ms);
    s.iterations.push_back(iterations);
  }
  if (published) {
    s.max_jump.position = std::max(s.max_jump.position, jump.position);
    s.max_jump.velocity = std::max(s.max_jump.velocity, jump.velocity);
    s.max_jump.angle = std::max(s.max_jump.angle, jump.angle);
    s.max_jump.angular_rate = std::max(s.max_jump.angular_rate, jump.angular_rate);
    s.max_jump.foot = std::max(s.max_jump.foot, jump.foot);
  }
}

}  // namespace stride::planner
