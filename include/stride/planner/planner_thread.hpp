// The planner thread: takes a task, plans it with a Planner, and publishes the plan, sampled for
// the controller, through a PlanMailbox. A request made while a plan is being solved is taken
// next (the newest wins); a plan that is not walkable (planner::Planner::walkable) is never
// published, and its outcome says why.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "stride/core/rt_thread.hpp"
#include "stride/nlp/solver.hpp"
#include "stride/planner/plan_mailbox.hpp"
#include "stride/planner/plan_sampler.hpp"
#include "stride/planner/planner.hpp"

namespace stride::planner {

// A plan to make: the task (X, Y, YAW as the command line gives it) and, where the robot has seen
// the pallet, its pose and where the plan's start is put (the robot's estimated pose); unset, the
// planner's pallet and the thread's placement stay.
struct PlanRequest {
  Eigen::Vector3d task = Eigen::Vector3d::Zero();
  std::optional<terrain::PalletPose> pallet;
  std::optional<Placement> placement;
};

// What became of a request, for reports (read from the app's thread, not the control thread).
struct PlanOutcome {
  std::uint32_t request = 0;  // 0: none answered yet
  bool published = false;
  std::string refused;  // why it was not published (empty when it was)
  Eigen::Vector3d task = Eigen::Vector3d::Zero();
  terrain::PalletPose pallet;  // the pallet's pose the plan was made for (flat ground: zeros)
  nlp::SolveStatus status = nlp::SolveStatus::kError;
  int iterations = 0;
  double cost = 0.0, solve_ms = 0.0, guess_ms = 0.0, max_violation = 0.0;
  bool refined = false;
  double horizon_s = 0.0;
  bool unconverged = false;  // published although not walkable (ThreadOptions::publish_unconverged)
};

// The replans' record (docs/replanning.md), for reports: the planner thread's side.
struct ReplanStats {
  std::uint32_t requests = 0, published = 0;
  std::map<std::string, int> refused;  // why, and how often
  std::vector<double> solve_ms;
  std::vector<int> iterations;
  // The largest differences at the hand-over between a published replan and the plan in force
  // (nlp::State: CoM position and velocity, Euler angles and rates, feet not measured in stance).
  PlanJump max_jump;
};

struct ThreadOptions {
  core::RtConfig rt;  // the thread's scheduling (default: normal)
  // Publish whatever the solve ends with, converged or not, as long as it samples to finite
  // numbers: stride run --iterations N walks the capped plan (and N = 0 the guess as it is) on
  // purpose, to measure what the cap does (stride eval, the paper's Fig. 7).
  bool publish_unconverged = false;
};

class PlannerThread {
 public:
  // Starts the thread, which first takes the scheduling `rt` asks for (the board's planner
  // thread; a default RtConfig: normal scheduling). The planner and the mailbox must outlive it;
  // the planner is used by this thread only from here on.
  PlannerThread(Planner& planner, PlanMailbox& mailbox, const Placement& placement,
                const ThreadOptions& options = {});
  // Stops the thread after the plan in progress, if any.
  ~PlannerThread();
  PlannerThread(const PlannerThread&) = delete;
  PlannerThread& operator=(const PlannerThread&) = delete;

  // Asks for a plan of `task` (X, Y, YAW as the command line gives it). Not real-time safe.
  void request(const Eigen::Vector3d& task);
  void request(const PlanRequest& request);
  // The outcome of the newest answered request.
  PlanOutcome last_outcome() const;
  // The replans so far (a copy; not the control thread's).
  ReplanStats replan_stats() const;
  // What the thread's real-time set-up was granted (valid once a request has been answered).
  core::RtResult realtime() const;

 private:
  void loop();
  void plan(std::uint32_t id, const PlanRequest& request);
  void replan(std::uint32_t id);

  Planner& planner_;
  PlanMailbox& mailbox_;
  Placement placement_;
  mutable std::mutex mutex_;  // guards task_ and outcome_ (never taken by the control thread)
  PlanRequest request_;
  std::uint32_t task_id_ = 0;
  PlanOutcome outcome_;
  ReplanStats replan_stats_;
  // The thread's own: the last published plan's solution and id, and the one the control thread
  // walks (the replans' starting point).
  Eigen::VectorXd candidate_x_, executed_x_;
  std::uint32_t candidate_id_ = 0, executed_id_ = 0;
  ThreadOptions options_;
  core::RtResult rt_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace stride::planner
