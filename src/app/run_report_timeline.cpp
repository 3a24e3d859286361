// The run report's timeline (each phase of the supervisor with its start and length, and the
// walk's events) and its table of the threads (what each took: p50/p99/max), for the main job's
// reader: where the time went and on which thread. docs/architecture.md.
#include <cmath>

#include "stride/app/json.hpp"
#include "stride/app/run_recorder.hpp"
#include "stride/app/run_report.hpp"
#include "stride/control/state_estimation.hpp"

namespace stride::app {
namespace {

void write_hist(JsonWriter& w, const char* name, const core::LatencyHistogram& h, double scale, long count) {
  w.key(name).begin_object()
      .field("count", count)
      .field("p50", h.p50_ns() * scale)
      .field("p99", h.p99_ns() * scale)
      .field("max", h.max_ns() * scale)
      .end_object();
}

}  // namespace

void write_timeline(JsonWriter& w, const RunFacts& f) {
  const std::vector<RunSample>& samples = f.recorder->samples();
  w.key("timeline").begin_array();
  std::size_t from = 0;
  for (std::size_t k = 1; k <= samples.size(); ++k) {
    if (k < samples.size() && samples[k].state == samples[from].state) continue;
    const double start = samples[from].t;
    const double end = k < samples.size() ? samples[k].t : samples.back().t + 1.0 / f.rate_hz;
    w.begin_object()
        .field("phase", control::to_string(static_cast<control::ControlState>(samples[from].state)))
        .field("start_s", start)
        .field("length_s", end - start)
        .end_object();
    from = k;
  }
  w.end_array();
  const control::StopRecord& stop = f.loop->supervisor().stop();
  w.key("events").begin_object();
  if (f.perception) {
    w.field("first_tags_seen_s", f.perception->first_tags_s >= 0.0 ? f.perception->first_tags_s : std::nan(""));
    w.field("plan_requested_s", f.perception->requested ? f.perception->request_s : std::nan(""));
  }
  w.field("wbc_start_s", f.loop->wbc_start_s() >= 0.0 ? f.loop->wbc_start_s() : std::nan(""));
  if (f.walked_plan) w.field("walk_start_s", f.walk_start_s >= 0.0 ? f.walk_start_s : std::nan(""));
  w
      .field("stop_requested_s", stop.requested_at_s >= 0.0 ? stop.requested_at_s : std::nan(""))
      .field("off_s", stop.off_at_s >= 0.0 ? stop.off_at_s : std::nan(""))
      .end_object();
}

void write_threads(JsonWriter& w, const RunFacts& f) {
  const control::ControlLoop& loop = *f.loop;
  w.key("threads").begin_object();
  w.key("control").begin_object();
  write_hist(w, "tick_us", loop.latency().tick, 1e-3, static_cast<long>(loop.latency().tick.count()));
  w.field("missed_deadlines", static_cast<long>(loop.missed_deadlines()))
      .field("longest_deadline_miss_run", static_cast<long>(loop.longest_miss_run()))
      .field("sched_fifo", f.realtime.fifo)
      .end_object();
  const control::StateEstimation* est = loop.estimation();
  if (est && est->smoother()) {
    const estimator::SmootherStats st = est->smoother()->stats();
    w.key("smoother").begin_object();
    write_hist(w, "solve_ms", st.solve_ns, 1e-6, static_cast<long>(st.solves));
    w.field("time_limited", static_cast<long>(st.time_limited)).end_object();
  }
  if (f.perception) {
    const PerceptionSummary& s = *f.perception;
    w.key("perception").begin_object();
    write_hist(w, "read_ms", s.read_ns, 1e-6, static_cast<long>(s.read_ns.count()));
    write_hist(w, "detect_ms", s.detect_ns, 1e-6, static_cast<long>(s.detect_ns.count()));
    w.field("dropped_frames", static_cast<long>(f.camera.dropped)).field("sched_fifo", s.realtime.fifo).end_object();
  }
  if (f.plan && f.plan->request != 0) {
    w.key("planner").begin_object()
        .field("requests", static_cast<long>(f.plan->request))
        .field("guess_ms", f.plan->guess_ms)
        .field("solve_ms", f.plan->solve_ms)
        .field("iterations", f.plan->iterations)
        .field("sched_fifo", f.planner_realtime.fifo)
        .end_object();
  }
  w.end_object();
}

}  // namespace stride::app
