#include "stride/app/run_report.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>

#include "stride/app/estimator_json.hpp"
#include "stride/app/json.hpp"
#include "stride/app/run_recorder.hpp"
#include "stride/control/state_estimation.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/sim/world.hpp"
#include "stride/terrain/height_map.hpp"

namespace stride::app {
namespace {

using control::ControlState;
using control::Fault;
using control::FaultKind;
using control::StopReason;
using control::StopRecord;

void write_latency(JsonWriter& w, const char* name, const core::LatencyHistogram& h) {
  w.key(name).begin_object()
      .field("p50", h.p50_ns() / 1e3)
      .field("p99", h.p99_ns() / 1e3)
      .field("max", h.max_ns() / 1e3)
      .end_object();
}

// Each bus's load over the run's ticks: the frames' bits (with and without worst-case stuffing)
// per second of the target's clock, and that as a fraction of the bus's bitrate.
void write_bus_load(JsonWriter& w, const hal::JointIo& io, const config::Board& board, double seconds) {
  w.key("buses").begin_array();
  for (std::size_t b = 0; b < board.buses.size(); ++b) {
    const hal::BusTraffic& t = io.traffic(static_cast<int>(b));
    const double bits_s = seconds > 0.0 ? t.bits / seconds : 0.0;
    const double worst_s = seconds > 0.0 ? t.bits_worst_case / seconds : 0.0;
    w.begin_object()
        .field("interface", board.buses[b].interface)
        .field("frames", static_cast<long>(t.frames))
        .field("bits_per_s", bits_s)
        .field("load", bits_s / board.buses[b].bitrate)
        .field("load_worst_case", worst_s / board.buses[b].bitrate)
        .end_object();
  }
  w.end_array();
}

void write_can(JsonWriter& w, const hal::JointIo& io, const config::Board& board, double seconds,
               const can::CandumpWriter& log) {
  const hal::CanCounters can = io.counters();
  w.key("can").begin_object()
      .field("frames_tx", static_cast<long>(can.frames_tx))
      .field("frames_rx", static_cast<long>(can.frames_rx))
      .field("errors", static_cast<long>(can.errors()))
      .field("timeouts", static_cast<long>(can.timeouts))
      .field("wrong_dlc", static_cast<long>(can.wrong_dlc))
      .field("unknown_id", static_cast<long>(can.unknown_id))
      .field("duplicate", static_cast<long>(can.duplicate))
      .field("stale", static_cast<long>(can.stale))
      .field("malformed", static_cast<long>(can.malformed))
      .field("foreign_id", static_cast<long>(can.foreign_id))
      .field("bus_off", static_cast<long>(can.bus_off))
      .field("error_passive", static_cast<long>(can.error_passive))
      .field("controller_problems", static_cast<long>(can.controller_problems))
      .field("rx_dropped", static_cast<long>(can.rx_dropped))
      .field("rx_budget_exhausted", static_cast<long>(can.rx_budget_exhausted))
      .field("missed_replies", static_cast<long>(can.missed_replies))
      .field("tx_queue_full", static_cast<long>(can.tx_queue_full))
      .field("clamped_fields", static_cast<long>(can.clamped_fields))
      .field("nan_fields", static_cast<long>(can.nan_fields))
      .field("log_lines", static_cast<long>(log.lines_appended()))
      .field("log_lines_dropped", static_cast<long>(log.lines_dropped()));
  write_bus_load(w, io, board, seconds);
  write_latency(w, "reply_latency_us", io.reply_latency());
  w.end_object();
}

void write_latencies(JsonWriter& w, const control::LoopLatency& lat, bool simulated) {
  w.key("latency_us").begin_object();
  write_latency(w, "can_rx", lat.rx);
  write_latency(w, "control", lat.control);
  write_latency(w, "can_tx", lat.tx);
  write_latency(w, "tick", lat.tick);
  write_latency(w, simulated ? "sim_step" : "wait", lat.wait);
  w.end_object();
  w.key("wbc_latency").begin_array();
  for (int nc = 0; nc <= wbc::kMaxStance; ++nc) {
    for (int which = 0; which < 2; ++which) {
      const core::LatencyHistogram& h = which == 0 ? lat.wbc_by_stance[nc] : lat.tick_by_stance[nc];
      if (h.count() == 0) continue;
      w.begin_object()
          .field("stage", which == 0 ? "wbc" : "tick")
          .field("stance_feet", nc)
          .field("samples", static_cast<long>(h.count()))
          .field("p50_us", h.p50_ns() / 1e3)
          .field("p99_us", h.p99_ns() / 1e3)
          .field("max_us", h.max_ns() / 1e3)
          .end_object();
    }
  }
  w.end_array();
}

void write_faults(JsonWriter& w, const RunFacts& f) {
  w.key("faults").begin_array();
  for (const Fault& fault : f.loop->supervisor().faults()) {
    w.begin_object().field("kind", to_string(fault.kind));
    if (fault.joint >= 0) {
      w.field("joint", std::string(core::kJointNames[fault.joint]))
          .field("bus", f.board->buses[fault.bus].interface);
    }
    w.field("detected_at_s", fault.detected_at_s).field("tick", static_cast<long>(fault.tick));
    const double injected = fault.joint >= 0 ? f.faults.silent_at(fault.joint, f.walk_start_s) : std::nan("");
    if (fault.kind == FaultKind::kDriveTimeout && std::isfinite(injected)) {
      w.field("injected_at_s", injected)
          .field("detection_delay_ticks",
                 static_cast<long>(std::lround((fault.detected_at_s - injected) * f.rate_hz)));
    }
    w.end_object();
  }
  w.end_array();
  w.field("faults_dropped", static_cast<long>(f.loop->supervisor().faults_dropped()));
}

void write_stop(JsonWriter& w, const RunFacts& f, const RunVerdict& v) {
  const StopRecord& stop = f.loop->supervisor().stop();
  std::string reason = to_string(stop.reason);
  if (stop.reason == StopReason::kSignal) reason = stop.signal == SIGINT ? "SIGINT" : stop.signal == SIGTERM ? "SIGTERM" : "signal";
  w.field("stop_reason", reason);
  w.key("stop").begin_object()
      .field("reason", reason)
      .field("requested_at_s", stop.requested_at_s)
      .field("from_state", to_string(stop.from))
      .field("lowered", stop.lowered)
      .field("off_at_s", stop.off_at_s)
      .field("exit_attempts", stop.attempts)
      .field("end_state", to_string(f.loop->supervisor().state()))
      .field("rest_base_height_m", f.recorder->at_end().valid ? f.recorder->at_end().position.z() : std::nan(""));
  w.key("exit_confirmed").begin_array();
  for (int j = 0; j < core::kNumJoints; ++j) {
    if (stop.confirmed[j]) w.value(std::string(core::kJointNames[j]));
  }
  w.end_array();
  w.key("exit_unconfirmed").begin_array();
  for (int j = 0; j < core::kNumJoints; ++j) {
    if (!stop.confirmed[j]) w.value(std::string(core::kJointNames[j]));
  }
  w.end_array();
  w.end_object();
  (void)v;
}

// How many feet stand on the top box's surface (within 3 cm of it, above it) at the end.
int feet_on_top(const RunSpec& spec, const RunRecorder::Pose& end, const sim::World* truth) {
  const terrain::HeightMap map(spec.terrain.kind, spec.terrain.pallet);
  const double top = spec.terrain.kind == terrain::TerrainKind::kDoublePallet ? terrain::kDoubleSecondHeight
                                                                               : terrain::kSinglePalletHeight;
  int n = 0;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const Eigen::Vector3d& p = end.feet[leg];
    const double bottom = p.z() - truth->foot_radius(leg);
    n += std::abs(map.height(p.x(), p.y()) - top) < 1e-6 && std::abs(bottom - top) <= 0.03;
  }
  return n;
}

// The estimator's part of the report: its state, its errors against the simulator's truth (the
// filter's and the smoother's, as stride replay gives them), its counters and the smoother's.
void write_estimator(JsonWriter& w, const RunFacts& f) {
  const control::StateEstimation* est = f.loop->estimation();
  if (!est) return;
  const RunRecorder::EstimatorErrors e = f.recorder->estimator_errors();
  w.key("estimator").begin_object()
      .field("status", control::to_string(est->status()))
      .field("started_at_s", est->started_at_s())
      .field("filter_health", estimator::to_string(est->filter().health()));
  w.key("errors").begin_object();
  write_error_figures(w, "filter", e.filter);
  if (est->smoother()) write_error_figures(w, "smoother", e.smoother);
  w.field("stance_slide_max_m", e.stance_slide_max_m);
  w.end_object();
  const hal::ImuCounters imu = est->imu().counters();
  w.key("imu").begin_object()
      .field("frames_rx", static_cast<long>(imu.frames_rx))
      .field("samples", static_cast<long>(imu.samples))
      .field("lost", static_cast<long>(imu.lost))
      .field("incomplete", static_cast<long>(imu.incomplete))
      .field("late", static_cast<long>(imu.late))
      .field("malformed", static_cast<long>(imu.malformed))
      .field("faulted", est->imu().faulted())
      .end_object();
  const estimator::FilterCounters& fc = est->filter().counters();
  w.key("filter").begin_object()
      .field("foot_updates", static_cast<long>(fc.foot_updates))
      .field("gated", static_cast<long>(fc.gated))
      .field("slip_refused", static_cast<long>(fc.slip_speed))
      .field("reanchors", static_cast<long>(fc.reanchors))
      .field("corrections", static_cast<long>(fc.corrections))
      .end_object();
  if (const estimator::FixedLagSmoother* sm = est->smoother()) {
    const estimator::SmootherStats st = sm->stats();
    w.key("smoother").begin_object()
        .field("keyframes", static_cast<long>(st.keyframes))
        .field("solves", static_cast<long>(st.solves))
        .field("time_limited", static_cast<long>(st.time_limited))
        .field("failed", static_cast<long>(st.failed))
        .field("mean_solve_ms", st.mean_solve_ms)
        .field("max_solve_ms", st.max_solve_ms)
        .field("heap_allocs", static_cast<long>(st.heap_allocations))
        .field("heap_frees", static_cast<long>(st.heap_frees))
        .end_object();
  }
  w.end_object();
}

// World from world: a point placed relative to the pallet the walked plan was made for, placed
// the same relative to the true pallet (identity when they are the same, as given).
Eigen::Isometry3d true_from_planned(const RunFacts& f) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  if (!f.spec || !f.spec->pallets() || !f.plan || f.plan->request == 0) return m;
  auto pose = [](const terrain::PalletPose& p) {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = Eigen::AngleAxisd(p.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    t.translation() = Eigen::Vector3d(p.x, p.y, 0.0);
    return t;
  };
  return pose(f.spec->terrain.pallet) * pose(f.plan->pallet).inverse();
}

}  // namespace

RunVerdict judge(const RunFacts& f) {
  RunVerdict v;
  v.height_m = v.drift_m = v.tilt_deg = v.goal_error_m = std::nan("");
  const RunRecorder& rec = *f.recorder;
  const control::Supervisor& supervisor = f.loop->supervisor();
  if (f.truth && rec.at_operation_end().valid) {
    // The scenario is judged where its operation ended, before the controlled stop lowered it.
    const RunRecorder::Pose& end = rec.at_operation_end();
    v.height_m = end.position.z();
    const RunSample* ref = nullptr;  // where the base first stood
    for (const RunSample& s : rec.samples()) {
      const auto st = static_cast<ControlState>(s.state);
      if (st == ControlState::kStand || st == ControlState::kWbc) {
        ref = &s;
        break;
      }
    }
    if (ref) v.drift_m = std::hypot(end.position.x() - ref->base[0], end.position.y() - ref->base[1]);
    v.tilt_deg = std::acos(std::clamp(end.rotation(2, 2), -1.0, 1.0)) * 180.0 / M_PI;
    v.fell = v.tilt_deg > 45.0;
    v.collapsed = rec.collapsed();
    if (f.walked_plan) {
      // The goal where it is on the true pallet: the plan's, moved from the pallet it was made
      // for (seen by the camera, or as given: then the same) onto the true one.
      const Eigen::Isometry3d moved = true_from_planned(f);
      const Eigen::Vector3d goal = moved * f.walked_plan->goal();
      v.goal_error_m = (end.position - goal).head<2>().norm();
      v.goal_height_error_m = end.position.z() - goal.z();
      const Eigen::Matrix3d goal_r = moved.linear() * f.walked_plan->at(f.walked_plan->duration()).base_rotation;
      const double dyaw = std::atan2(end.rotation(1, 0), end.rotation(0, 0)) - std::atan2(goal_r(1, 0), goal_r(0, 0));
      v.goal_yaw_error_deg = std::abs(std::remainder(dyaw, 2.0 * M_PI)) * 180.0 / M_PI;
      v.peak_angular_velocity_rad_s = rec.peak_angular_velocity_rad_s();
    }
    if (f.spec && f.spec->pallets()) v.feet_on_top = feet_on_top(*f.spec, end, f.truth);
  }
  const StopRecord& stop = supervisor.stop();
  v.rest = stop.lowered && stop.all_confirmed();
  const bool expect_damp = !f.faults.silent.empty() || f.faults.imu_silent;
  const ControlState expected = expect_damp ? ControlState::kDamp
                                            : (f.use_wbc ? ControlState::kWbc : ControlState::kStand);
  auto require = [&](bool ok, const char* what) {
    if (!ok && v.failure.empty()) v.failure = what;
  };
  // Seen with the camera, the first thing a walk needs: the pallet seen, and the plan asked for
  // (with an injected fault that ends in DAMP the walk is not what is judged).
  if (f.perception && !f.perception->requested && !expect_damp) {
    v.failure = "the plan was never asked for: " + f.perception->waiting;
  }
  require(core::allocation_hooks_linked(), "allocation hooks not linked: nothing was counted");
  require(f.loop->allocations() == 0 && f.loop->deallocations() == 0, "heap use in the control loop");
  require(f.operation_end_state == expected, "final state is not the expected one");
  require(stop.off_at_s >= 0.0, "the controlled stop did not end with the drives out of motor mode");
  if (!expect_damp) {
    require(stop.all_confirmed(), "a drive did not confirm leaving motor mode");
    require(stop.reason != StopReason::kEndOfRun || stop.lowered, "the base was not lowered to rest");
  }
  require(f.loop->behaviour()->qp_failures() == 0, "a whole-body QP failed");
  if (expect_damp) {
    bool all_detected = true;
    for (const FaultPlan::Silent& silent : f.faults.silent) {
      bool detected = false;
      for (const Fault& fault : supervisor.faults()) {
        detected |= fault.kind == FaultKind::kDriveTimeout && fault.joint == silent.joint;
      }
      all_detected &= detected;
    }
    require(all_detected, "a silent drive was not reported");
    if (f.faults.imu_silent) {
      bool imu = false;
      for (const Fault& fault : supervisor.faults()) imu |= fault.kind == FaultKind::kImuSilent;
      require(imu, "the silent IMU was not reported");
    }
  } else {
    require(supervisor.faults().empty(), "a fault was raised");
  }
  if (f.truth) {
    require(!v.fell, "fell");
    if (!expect_damp) require(!v.collapsed, "collapsed: the base went below the board's collapsed height");
    require(rec.soft_excess() <= 0.01, "a joint went past the board's limit");
    require(rec.hard_excess() <= 0.01, "a joint went past its mechanical stop");
    const bool pallets = f.spec && f.spec->pallets();
    if (!expect_damp && !pallets) {
      require(std::abs(v.height_m - f.nominal_height_m) <= (f.motion == wbc::Motion::kTrotInPlace ? 0.03 : 0.02),
              "base height off nominal");
    }
    if (!expect_damp && f.motion == wbc::Motion::kSway) {
      require(rec.position_rms_m() < 0.01, "sway position RMS error not below 1 cm");
      require(rec.rotation_rms_deg() < 1.0, "sway orientation RMS error not below 1 degree");
    }
    if (!expect_damp && f.motion == wbc::Motion::kTrotInPlace) {
      require(rec.trot_height_deviation_m() <= 0.03, "trot base height left the 3 cm band");
    }
    if (!expect_damp && f.motion == wbc::Motion::kPlan) {
      // A cap on the iterations walks the capped plan, converged or not (stride eval).
      const bool capped = f.spec && f.spec->iterations.has_value();
      require(capped || (f.plan && f.plan->status == nlp::SolveStatus::kConverged), "the plan did not converge");
      require(f.walked_plan, "the plan was not walkable: it was not walked");
      require(v.goal_error_m <= 0.10, "the base ended more than 10 cm from the goal");
      if (pallets) {
        require(std::abs(v.goal_height_error_m) <= 0.10, "the base ended more than 10 cm above or below the goal");
        require(v.goal_yaw_error_deg <= 10.0, "the base ended more than 10 degrees off the goal's heading");
        require(v.feet_on_top == model::kNumFeet, "not all four feet ended on the top box");
      }
    }
    if (!expect_damp && f.motion == wbc::Motion::kStand && f.use_wbc) {
      require(rec.foot_slip_m() <= 0.02, "a foot moved: the stance was not held without a step");
    }
  }
  v.success = v.failure.empty();
  return v;
}

std::string report_json(const RunFacts& f, const RunVerdict& v) {
  const RunRecorder& rec = *f.recorder;
  const wbc::Behaviour& behaviour = *f.loop->behaviour();
  JsonWriter w;
  w.begin_object()
      .field("scenario", f.scenario)
      .field("target", f.hw->target_name())
      .field("controller", f.controller)
      .field("state_source", f.use_wbc && f.base_source ? f.base_source->name() : "none")
      .field("seed", static_cast<long>(f.seed))
      .field("success", v.success)
      .field("failure", v.failure)
      .field("fell", v.fell)
      .field("collapsed", v.collapsed)
      .field("rest", v.rest)
      .field("lowest_operating_height_m", rec.lowest_operating_height_m())
      .field("duration_s", f.duration_s)
      .field("base_height_m", v.height_m)
      .field("nominal_height_m", f.nominal_height_m)
      .field("base_height_error_m", v.height_m - f.nominal_height_m)
      .field("base_drift_m", v.drift_m)
      .field("base_tilt_deg", v.tilt_deg)
      .field("base_pos_rms_m", rec.position_rms_m())
      .field("base_rot_rms_deg", rec.rotation_rms_deg())
      .field("foot_slip_max_m", rec.foot_slip_m())
      .field("goal_error_m", v.goal_error_m)
      .field("goal_height_error_m", v.goal_height_error_m)
      .field("goal_yaw_error_deg", v.goal_yaw_error_deg)
      .field("feet_on_top", v.feet_on_top)
      .field("peak_angular_velocity_rad_s", v.peak_angular_velocity_rad_s)
      .field("trot_height_deviation_m", rec.trot_height_deviation_m())
      .field("joint_limit_excess_rad", rec.soft_excess())
      .field("joint_limit_worst", rec.worst_joint() >= 0 ? std::string(core::kJointNames[rec.worst_joint()])
                                                         : std::string())
      .field("joint_stop_excess_rad", rec.hard_excess())
      .field("real_time_factor", f.duration_s / f.wall_s)
      .field("wall_s", f.wall_s)
      .field("missed_deadlines", static_cast<long>(f.loop->missed_deadlines()))
      .field("longest_deadline_miss_run", static_cast<long>(f.loop->longest_miss_run()))
      .field("skipped_periods", static_cast<long>(f.loop->skipped_periods()))
      .field("deadlines", f.hw->tick_deadline_ns() > 0 ? "wall_clock" : "tick_budget")
      .field("sim_solver_warnings", f.truth ? static_cast<long>(f.truth->solver_warnings()) : 0L);
  w.key("realtime").begin_object()
      .field("sched_fifo", f.realtime.fifo)
      .field("memory_locked", f.realtime.locked)
      .field("pinned", f.realtime.pinned)
      .field("allow_non_realtime", f.spec && f.spec->allow_non_realtime)
      .end_object();
  write_can(w, f.loop->io(), *f.board, f.loop->ticks() / f.rate_hz, *f.can_log);
  write_latencies(w, f.loop->latency(), f.truth != nullptr);
  if (f.plan) {
    w.key("plan").begin_object()
        .field("init", f.init)
        .field("status", nlp::status_name(f.plan->status))
        .field("iterations", f.plan->iterations)
        .field("cost", f.plan->cost)
        .field("solve_ms", f.plan->solve_ms)
        .field("max_violation", f.plan->max_violation)
        .field("horizon_s", f.plan->horizon_s)
        .field("walked", f.walked_plan != nullptr)
        .field("walked_unconverged", f.plan->unconverged)
        .field("refused", f.plan->refused)
        .field("thread_sched_fifo", f.planner_realtime.fifo)
        .field("thread_pinned", f.planner_realtime.pinned)
        .end_object();
  }
  write_replan(w, f);
  write_obstacle(w, f);
  write_timeline(w, f);
  write_threads(w, f);
  w.field("wbc_qp_failures", static_cast<long>(behaviour.qp_failures()))
      .field("early_touchdowns", static_cast<long>(behaviour.early_touchdowns()))
      .field("late_touchdowns", static_cast<long>(behaviour.late_touchdowns()))
      .field("slip_ticks", static_cast<long>(behaviour.slip_ticks()))
      .field("reach_limited_ticks", static_cast<long>(behaviour.reach_limited_ticks()))
      .field("base_lowered_ticks", static_cast<long>(behaviour.base_lowered_ticks()))
      .field("edge_held_ticks", static_cast<long>(behaviour.edge_held_ticks()));
  w.key("memory").begin_object()
      .field("loop_minor_page_faults", static_cast<long>(f.loop_page_faults.minor))
      .field("loop_major_page_faults", static_cast<long>(f.loop_page_faults.major))
      .field("peak_rss_mb", f.peak_rss_kb / 1024.0)
      .end_object();
  w.field("heap_allocs_in_loop", static_cast<long>(f.loop->allocations()))
      .field("heap_frees_in_loop", static_cast<long>(f.loop->deallocations()))
      .field("alloc_hooks_linked", core::allocation_hooks_linked())
      .field("final_state", to_string(f.operation_end_state));
  write_faults(w, f);
  write_stop(w, f, v);
  write_estimator(w, f);
  w.field("log_dir", f.log_dir).field("plot", f.plotted ? f.log_dir + "/plot.png" : std::string());
  w.end_object();
  return w.str();
}

void print_summary(const RunFacts& f, const RunVerdict& v) {
  const hal::CanCounters can = f.loop->io().counters();
  const control::LoopLatency& lat = f.loop->latency();
  std::printf("%s: %s%s%s, final state %s, base height %.3f m (nominal %.3f), drift %.4f m\n",
              f.scenario.c_str(), v.success ? "success" : "FAILED (", v.failure.c_str(),
              v.success ? "" : ")", to_string(f.loop->supervisor().state()), v.height_m,
              f.nominal_height_m, v.drift_m);
  if (f.recorder->tracked_ticks()) {
    std::printf("tracking RMS: base position %.4f m, orientation %.3f deg (state source %s)\n",
                f.recorder->position_rms_m(), f.recorder->rotation_rms_deg(),
                f.base_source ? f.base_source->name() : "none");
  }
  std::printf("real-time factor %.1f, heap allocations in loop %lu, CAN tx %lu rx %lu errors %lu\n",
              f.duration_s / f.wall_s, static_cast<unsigned long>(f.loop->allocations()),
              static_cast<unsigned long>(can.frames_tx), static_cast<unsigned long>(can.frames_rx),
              static_cast<unsigned long>(can.errors()));
  std::printf("tick latency p50 %.1f us, p99 %.1f us, max %.1f us\n", lat.tick.p50_ns() / 1e3,
              lat.tick.p99_ns() / 1e3, lat.tick.max_ns() / 1e3);
  for (const Fault& fault : f.loop->supervisor().faults()) {
    std::printf("fault: %s %s at %.4f s\n", to_string(fault.kind),
                fault.joint >= 0 ? std::string(core::kJointNames[fault.joint]).c_str() : "",
                fault.detected_at_s);
  }
  std::printf("log: %s%s\n", f.log_dir.c_str(),
              f.plotted ? "" : " (no plot: gnuplot missing or failed, see plot.err)");
}

}  // namespace stride::app
