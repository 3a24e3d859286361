// stride bench: timing figures measured on this machine, never assumed. Each figure is a latency
// distribution (median, p99, max) of single calls timed with the monotonic clock; the benchmark
// asserts nothing, it reports.
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "stride/app/cli.hpp"
#include "stride/app/json.hpp"
#include "stride/app/verbs.hpp"
#include "stride/config/board.hpp"
#include "stride/core/clock.hpp"
#include "stride/core/latency_histogram.hpp"
#include "stride/core/rt_thread.hpp"
#include "stride/model/algorithms.hpp"

namespace stride::app {
namespace {

struct Row {
  std::string name;
  core::LatencyHistogram hist;
};

// Times fn(k) for `samples` calls over a ring of precomputed inputs, after a warm-up.
template <class Fn>
void time_calls(Row& row, int samples, int inputs, Fn&& fn) {
  for (int k = 0; k < 1000; ++k) fn(k % inputs);
  for (int k = 0; k < samples; ++k) {
    const std::int64_t t0 = core::now_ns();
    fn(k % inputs);
    row.hist.record(core::now_ns() - t0);
  }
}

int bench_model(const Args& args) {
  const config::Board board = config::load_board(resolve_data_path(args.get("board")));
  const model::Model model = model::build_model(board.urdf);
  model::Data data(model);
  const int samples = static_cast<int>(args.get_int("samples", 100, 10'000'000));

  // Run as the control thread would: its priority and CPU from the board, where permitted.
  core::RtConfig rt;
  rt.priority = board.control_thread.priority;
  rt.cpu = board.control_thread.cpu;
  rt.lock_memory = true;
  rt.print_warnings = !args.flag_set("json");
  const core::RtResult rt_result = core::setup_realtime(rt);

  constexpr int kInputs = 64;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<model::ConfigVector> qs(kInputs);
  std::vector<model::TangentVector> vs(kInputs), as(kInputs);
  for (int k = 0; k < kInputs; ++k) {
    model::JointVector joints;
    for (int j = 0; j < model::kNj; ++j) joints[j] = board.joints[j].nominal_stance_rad + 0.3 * u(rng);
    qs[k] = model::standing_configuration(model, joints);
    Eigen::Vector4d quat(0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng), 1.0);
    qs[k].segment<4>(3) = quat.normalized();
    for (int i = 0; i < model::kNv; ++i) {
      vs[k][i] = u(rng);
      as[k][i] = 5.0 * u(rng);
    }
  }
  std::vector<Row> rows(4);
  rows[0].name = "feet_fk_jacobians";
  rows[1].name = "feet_fk_jacobians_jdotv";
  rows[2].name = "crba";
  rows[3].name = "rnea";
  double sink = 0.0;
  time_calls(rows[0], samples, kInputs, [&](int k) {
    model::foot_jacobians(model, data, qs[k]);
    sink += data.foot_jacobian[0](0, 6);
  });
  time_calls(rows[1], samples, kInputs, [&](int k) {
    model::foot_kinematics(model, data, qs[k], vs[k]);
    sink += data.foot_jdot_v[0].x();
  });
  time_calls(rows[2], samples, kInputs, [&](int k) {
    sink += model::crba(model, data, qs[k])(6, 6);
  });
  time_calls(rows[3], samples, kInputs, [&](int k) {
    sink += model::rnea(model, data, qs[k], vs[k], as[k])[6];
  });
  // Cost of the clock read itself, included in every sample above.
  Row clock_row;
  time_calls(clock_row, samples, 1, [](int) {});

  if (args.flag_set("json")) {
    JsonWriter w;
    w.begin_object().field("bench", "model").field("samples", samples);
    w.field("sched_fifo", rt_result.fifo).field("pinned", rt_result.pinned);
    w.field("clock_overhead_ns", static_cast<long>(clock_row.hist.p50_ns()));
    w.key("rows").begin_array();
    for (const Row& r : rows) {
      w.begin_object()
          .field("name", r.name)
          .field("median_us", r.hist.p50_ns() / 1e3)
          .field("p99_us", r.hist.p99_ns() / 1e3)
          .field("max_us", r.hist.max_ns() / 1e3)
          .field("mean_us", r.hist.mean_ns() / 1e3)
          .end_object();
    }
    w.end_array().field("goal_us", 5.0).end_object();
    std::printf("%s\n", w.str().c_str());
  } else {
    std::printf("stride bench model: %d calls each, %s, %s; clock read %ld ns (included)\n",
                samples, rt_result.fifo ? "SCHED_FIFO" : "normal scheduling",
                rt_result.pinned ? "pinned" : "not pinned",
                static_cast<long>(clock_row.hist.p50_ns()));
    std::printf("%-26s %10s %10s %10s\n", "", "median us", "p99 us", "max us");
    for (const Row& r : rows) {
      std::printf("%-26s %10.3f %10.3f %10.3f\n", r.name.c_str(), r.hist.p50_ns() / 1e3,
                  r.hist.p99_ns() / 1e3, r.hist.max_ns() / 1e3);
    }
    std::printf("goal: each at most 5 us\n");
  }
  return sink == 12345.678 ? 3 : 0;  // keeps the timed work from being optimized away
}

}  // namespace

int verb_bench(int argc, char** argv) {
  Args args("stride bench",
            "Timing and latency figures on this machine (nothing is asserted; figures are printed).\n"
            "Suites: model (feet FK + Jacobians, J-dot v, CRBA, RNEA).");
  args.positional("suite", "what to measure: model")
      .option("board", "DIR", "board directory", "boards/anymal_c")
      .option("samples", "N", "timed calls per figure", "200000")
      .flag("json", "print the figures as JSON");
  int code = 0;
  if (!args.parse(argc, argv, 2, code)) return code;
  const std::string suite = args.get("suite");
  if (suite == "model") return bench_model(args);
  throw UsageError("unknown suite '" + suite + "': expected one of: model");
}

}  // namespace stride::app
