// stride eval: the paper's Fig. 7 as a regression suite. For each initializer, phase variant and
// cap on the online optimization, each sampled task (learn::sample_task of --seed) is planned with
// that cap and walked in simulation (run_scenario, no run directory); the suite gives per point
// the success rate, the failures by kind and the tracking RMS over the successes, and fig7.png
// plots success against iterations. Runs go to worker processes (--jobs), one result line each
// (results-<shard>-w<worker>.jsonl in --out), so a suite resumes where it stopped and shards
// (--shard K/N) split it over machines.
#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "stride/app/cli.hpp"
#include "stride/app/json.hpp"
#include "stride/app/plot.hpp"
#include "stride/app/run_scenario.hpp"
#include "stride/app/verbs.hpp"
#include "stride/core/clock.hpp"
#include "stride/learn/dataset.hpp"
#include "stride/learn/initializer.hpp"
#include "stride/learn/worker_pool.hpp"
#include "stride/nlp/formulation.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::app {
namespace {

// What a walk of the suite is put through beside its task (issue "The main job": the pallet
// suite's disturbances): none; a lateral push of 100 N for 0.2 s 2.5 s into the walk; the first
// sighting of the pallet 5 cm and 5 degrees off; the first box's friction 0.4; 2 % of the drives'
// replies lost. The IMU's noise is the board's in every walk.
enum class Disturbance : std::uint8_t { kNone, kPush, kSighting, kWetBox, kDrops };
constexpr const char* kDisturbanceNames[] = {"none", "push", "sighting", "wet_box", "drops"};
const char* disturbance_name(Disturbance d) { return kDisturbanceNames[static_cast<int>(d)]; }
std::optional<Disturbance> parse_disturbance(const std::string& name) {
  for (int k = 0; k < 5; ++k) {
    if (name == kDisturbanceNames[k]) return static_cast<Disturbance>(k);
  }
  return std::nullopt;
}

// One point of the figure: an initializer, a phase variant, a cap, a disturbance, and whether the
// walk replans (the rate, 0: open loop, the paper's Fig. 7).
struct Point {
  planner::Init init = planner::Init::kLearned;
  bool fixed_phases = false;
  int iterations = 5;
  Disturbance disturbance = Disturbance::kNone;
  int replan_hz = 0;
  bool operator<(const Point& o) const {
    return std::tie(init, fixed_phases, iterations, disturbance, replan_hz) <
           std::tie(o.init, o.fixed_phases, o.iterations, o.disturbance, o.replan_hz);
  }
};
std::string replan_name(int hz) { return hz == 0 ? "off" : std::to_string(hz); }

struct Item {
  Point point;
  std::int64_t index = 0;
};

// What one walk came to: a line of a results file.
struct Outcome {
  Point point;
  std::int64_t index = 0;
  bool success = false;
  std::string kind;  // the failure's kind ("" on success)
  double pos_rms = 0.0, rot_rms = 0.0;
};

// The kind of a failure, from the report: the first fault's kind when one was raised, else the
// first unmet criterion in a few words.
std::string failure_kind(const RunResult& r) {
  if (r.verdict.success) return "";
  const std::string& json = r.report_json;
  const std::size_t at = json.find("\"faults\": [{\"kind\": \"");
  if (at != std::string::npos) {
    const std::size_t from = at + 21, to = json.find('"', from);
    return "fault:" + json.substr(from, to - from);
  }
  const std::string& f = r.verdict.failure;
  if (f.find("never asked for") != std::string::npos) return "pallet_not_seen";
  if (f.find("not walkable") != std::string::npos || f.find("did not converge") != std::string::npos) return "plan_not_walked";
  if (f.find("feet") != std::string::npos) return "feet_not_on_top";
  if (f.find("goal") != std::string::npos) return "goal_missed";
  if (f.find("fell") != std::string::npos) return "fell";
  if (f.find("collapsed") != std::string::npos) return "collapsed";
  if (f.find("limit") != std::string::npos || f.find("stop") != std::string::npos) return "joint_limit";
  if (f.find("QP") != std::string::npos) return "qp_failed";
  return "other";
}

std::string outcome_line(const Outcome& o) {
  char b[256];
  std::snprintf(b, sizeof b, "%s %d %d %lld %d %s %.6g %.6g %s %d\n", planner::init_name(o.point.init),
                o.point.fixed_phases ? 1 : 0, o.point.iterations, static_cast<long long>(o.index),
                o.success ? 1 : 0, o.kind.empty() ? "-" : o.kind.c_str(), o.pos_rms, o.rot_rms,
                disturbance_name(o.point.disturbance), o.point.replan_hz);
  return b;
}

std::optional<Outcome> parse_outcome(const std::string& line) {
  std::istringstream in(line);
  std::string init, kind;
  int fixed = 0, success = 0;
  long long index = 0;
  Outcome o;
  if (!(in >> init >> fixed >> o.point.iterations >> index >> success >> kind >> o.pos_rms >> o.rot_rms)) return std::nullopt;
  std::string disturbance;
  if (in >> disturbance) {  // lines without one are undisturbed walks, open loop
    const std::optional<Disturbance> d = parse_disturbance(disturbance);
    if (!d) return std::nullopt;
    o.point.disturbance = *d;
    int hz = 0;
    if (in >> hz) o.point.replan_hz = hz;
  }
  o.point.init = init == "learned" ? planner::Init::kLearned : planner::Init::kHeuristic;
  o.point.fixed_phases = fixed != 0;
  o.index = index;
  o.success = success != 0;
  o.kind = kind == "-" ? "" : kind;
  return o;
}

// Every result line in the directory's results-*.jsonl files (complete lines only).
std::vector<Outcome> read_outcomes(const std::string& dir) {
  std::vector<Outcome> out;
  if (!std::filesystem::is_directory(dir)) return out;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("results-", 0) != 0) continue;
    std::ifstream in(entry.path());
    std::string line;
    while (std::getline(in, line)) {
      if (auto o = parse_outcome(line)) out.push_back(*o);
    }
  }
  return out;
}

std::vector<int> parse_list(const std::string& option, const std::string& text, int lo, int hi) {
  std::vector<int> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long x = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || x < lo || x > hi) {
      throw UsageError("--" + option + " '" + text + "': expected comma-separated integers in [" + std::to_string(lo) +
                       ", " + std::to_string(hi) + "]");
    }
    v.push_back(static_cast<int>(x));
  }
  if (v.empty()) throw UsageError("--" + option + ": empty");
  return v;
}

struct Suite {
  terrain::TerrainKind env{};
  std::string env_name;
  std::uint64_t seed = 0;
  std::int64_t tasks = 0;
  std::vector<Point> points;
  int jobs = 2, shard = 0, shards = 1;
  std::string out, board = "boards/anymal_c", calib = "calib/anymal_c_sim";
  double duration_s = 13.0;
  std::string obstacle_source = "given";  // the pallets: the pose as given, or seen (apriltag)
};

// The walk of one task at one point, as stride run would make it, without files.
Outcome walk(const Suite& s, const Item& item) {
  RunSpec spec;
  spec.scenario = s.env_name;
  spec.motion = wbc::Motion::kPlan;
  spec.planned = true;
  spec.plan_env = s.env;
  spec.terrain.kind = s.env;
  spec.task = learn::sample_task(s.env, s.seed, item.index);
  if (spec.pallets()) spec.obstacle_source = s.obstacle_source;
  spec.init = item.point.init;
  spec.iterations = item.point.iterations;
  spec.replan_hz = item.point.replan_hz;  // 0 (the default): open loop, as the paper's Fig. 7 walks its plans
  spec.variant = item.point.fixed_phases ? nlp::Variant::kFixPhases : nlp::Variant::kFull;
  spec.duration_s = s.duration_s;
  spec.seed = s.seed + static_cast<std::uint64_t>(item.index);
  spec.board_dir = s.board;
  spec.calib_dir = s.calib;
  switch (item.point.disturbance) {
    case Disturbance::kNone:
      break;
    case Disturbance::kPush:
      spec.faults = parse_faults({"push:100N@walk+2.5"}, spec.duration_s);
      break;
    case Disturbance::kSighting:
      spec.sighting_error_m = 0.05;
      spec.sighting_error_deg = 5.0;
      break;
    case Disturbance::kWetBox:
      spec.terrain.first_box_mu = 0.4;
      break;
    case Disturbance::kDrops:
      spec.drop_rate = 0.02;
      break;
  }
  spec.log_root.clear();
  spec.quiet = true;
  spec.catch_signals = false;
  Outcome o;
  o.point = item.point;
  o.index = item.index;
  try {
    const RunResult r = run_scenario(spec);
    o.success = r.verdict.success;
    o.kind = failure_kind(r);
    const std::string& j = r.report_json;
    auto number = [&j](const char* key) {
      const std::size_t at = j.find(std::string("\"") + key + "\": ");
      return at == std::string::npos ? std::nan("") : std::strtod(j.c_str() + at + std::strlen(key) + 4, nullptr);
    };
    o.pos_rms = number("base_pos_rms_m");
    o.rot_rms = number("base_rot_rms_deg");
  } catch (const std::exception& e) {
    o.kind = "error";
  }
  return o;
}

void progress(const std::string& label, std::size_t done, std::size_t todo, std::size_t ok, std::int64_t t0) {
  const double elapsed = (core::now_ns() - t0) / 1e9;
  const double rate = done / std::max(elapsed, 1e-9);
  std::fprintf(stderr, "%s%s %zu/%zu walks, %zu succeeded, %.2f walks/s, %s %.0f s%s", ::isatty(2) ? "\r" : "",
               label.c_str(), done, todo, ok, rate, done == todo ? "took" : "ETA",
               done == todo ? elapsed : (todo - done) / std::max(rate, 1e-9), ::isatty(2) && done != todo ? "" : "\n");
}

// The runs of this shard that no results file holds yet, spread over the workers.
void run_suite(const Suite& s) {
  std::filesystem::create_directories(s.out);
  std::set<std::tuple<Point, std::int64_t>> done;
  for (const Outcome& o : read_outcomes(s.out)) done.insert({o.point, o.index});
  std::vector<Item> todo;
  for (const Point& p : s.points) {
    for (std::int64_t i = 0; i < s.tasks; ++i) {
      if (i % s.shards != s.shard || done.count({p, i})) continue;
      todo.push_back({p, i});
    }
  }
  if (todo.empty()) {
    std::fprintf(stderr, "stride eval: all walks of shard %d/%d already in %s\n", s.shard, s.shards, s.out.c_str());
    return;
  }
  const int workers = std::min<int>(s.jobs, static_cast<int>(todo.size()));
  const std::int64_t t0 = core::now_ns();
  std::size_t finished = 0, succeeded = 0;
  const std::string label = "stride eval " + s.env_name;
  const bool ok = learn::run_worker_pool(
      workers,
      [&](int worker, int fd) {
        const std::string path = s.out + "/results-" + std::to_string(s.shard) + "-w" + std::to_string(worker) + ".jsonl";
        std::ofstream file(path, std::ios::app);
        for (std::size_t k = worker; k < todo.size(); k += workers) {
          const Outcome o = walk(s, todo[k]);
          file << outcome_line(o) << std::flush;
          const char status = o.success ? 's' : 'f';
          if (::write(fd, &status, 1) != 1) return 1;
        }
        return 0;
      },
      [&](const char* status, std::size_t count) {
        for (std::size_t i = 0; i < count; ++i) succeeded += status[i] == 's';
        finished += count;
        progress(label, finished, todo.size(), succeeded, t0);
      });
  if (!ok) throw std::runtime_error("stride eval: a worker failed (the walks it finished are kept in " + s.out + ")");
}

struct Stats {
  int runs = 0, successes = 0;
  double pos_rms_sum = 0.0, rot_rms_sum = 0.0;
  std::map<std::string, int> failures;
  double rate() const { return runs ? static_cast<double>(successes) / runs : std::nan(""); }
};

std::map<Point, Stats> aggregate(const Suite& s) {
  std::map<Point, Stats> stats;
  std::set<std::tuple<Point, std::int64_t>> seen;
  for (const Outcome& o : read_outcomes(s.out)) {
    if (o.index >= s.tasks || !seen.insert({o.point, o.index}).second) continue;
    if (std::find_if(s.points.begin(), s.points.end(), [&](const Point& p) {
          return !(p < o.point) && !(o.point < p);
        }) == s.points.end()) {
      continue;
    }
    Stats& st = stats[o.point];
    ++st.runs;
    if (o.success) {
      ++st.successes;
      st.pos_rms_sum += o.pos_rms;
      st.rot_rms_sum += o.rot_rms;
    } else {
      ++st.failures[o.kind];
    }
  }
  return stats;
}

bool write_fig7(const Suite& s, const std::map<Point, Stats>& stats) {
  // One data file per line of the figure: iterations, success %.
  std::map<std::tuple<planner::Init, bool, Disturbance, int>, std::vector<std::pair<int, double>>> lines;
  for (const auto& [p, st] : stats) {
    lines[{p.init, p.fixed_phases, p.disturbance, p.replan_hz}].push_back({p.iterations, 100.0 * st.rate()});
  }
  std::vector<std::string> plots;
  for (const auto& [key, pts] : lines) {
    const auto& [init, fixed, disturbance, replan_hz] = key;
    const bool disturbed = disturbance != Disturbance::kNone;
    const std::string replan = replan_hz ? ", replanning " + std::to_string(replan_hz) + " Hz" : "";
    const std::string name = std::string(planner::init_name(init)) + (fixed ? "_fixed" : "_optimized") +
                             (disturbed ? std::string("_") + disturbance_name(disturbance) : "") +
                             (replan_hz ? "_replan" + std::to_string(replan_hz) : "");
    std::ofstream f(s.out + "/fig7_" + name + ".dat");
    for (const auto& [it, rate] : pts) f << it << " " << rate << "\n";
    char b[384];
    std::snprintf(b, sizeof b, "'fig7_%s.dat' using ($1 == 0 ? 0.5 : $1):2 with linespoints lw 2 pt %d dt %d lc %d title '%s%s%s%s%s'",
                  name.c_str(), 7 + static_cast<int>(disturbance), fixed ? 2 : (replan_hz ? 3 : 1),
                  init == planner::Init::kLearned ? 7 : 6, planner::init_name(init),
                  fixed ? ", fixed phase durations" : "", disturbed ? ", " : "", disturbed ? disturbance_name(disturbance) : "",
                  replan.c_str());
    plots.push_back(b);
  }
  return run_gnuplot(s.out, [&](std::FILE* f) {
    std::fprintf(f, "set terminal pngcairo size 900,600 font ',11' noenhanced\nset output 'fig7.png'\n"
                    "set title 'stride eval %s: success of executed plans (%lld tasks, seed %llu)'\n"
                    "set xlabel 'online iterations (0: the guess as it is, drawn at 0.5)'\nset ylabel 'success [%%]'\n"
                    "set logscale x\nset xrange [0.4:150]\nset yrange [0:102]\nset grid\nset key bottom right\n",
                 s.env_name.c_str(), static_cast<long long>(s.tasks), static_cast<unsigned long long>(s.seed));
    std::fprintf(f, "plot ");
    for (std::size_t i = 0; i < plots.size(); ++i) std::fprintf(f, "%s%s", i ? ", " : "", plots[i].c_str());
    std::fprintf(f, "\n");
  });
}

void report(const Suite& s, bool json) {
  const std::map<Point, Stats> stats = aggregate(s);
  const bool plotted = write_fig7(s, stats);
  JsonWriter w;
  w.begin_object().field("env", s.env_name).field("seed", static_cast<long>(s.seed)).field("tasks", static_cast<long>(s.tasks));
  if (s.env != terrain::TerrainKind::kFlat) w.field("obstacle_source", s.obstacle_source);
  w.key("points").begin_array();
  for (const auto& [p, st] : stats) {
    w.begin_object()
        .field("init", planner::init_name(p.init))
        .field("phases", p.fixed_phases ? "fixed" : "optimized")
        .field("iterations", p.iterations)
        .field("disturbance", disturbance_name(p.disturbance))
        .field("replan", replan_name(p.replan_hz))
        .field("runs", st.runs)
        .field("successes", st.successes)
        .field("success_rate", st.rate())
        .field("tracking_pos_rms_m", st.successes ? st.pos_rms_sum / st.successes : std::nan(""))
        .field("tracking_rot_rms_deg", st.successes ? st.rot_rms_sum / st.successes : std::nan(""));
    w.key("failures").begin_object();
    for (const auto& [kind, n] : st.failures) w.field(kind, n);
    w.end_object().end_object();
  }
  w.end_array().field("plot", plotted ? s.out + "/fig7.png" : std::string()).end_object();
  {
    std::ofstream f(s.out + "/eval.json");
    f << w.str() << "\n";
  }
  if (json) {
    std::printf("%s\n", w.str().c_str());
    return;
  }
  std::printf("stride eval %s, seed %llu, %lld tasks: success of the executed plans\n", s.env_name.c_str(),
              static_cast<unsigned long long>(s.seed), static_cast<long long>(s.tasks));
  std::printf("%-10s %-9s %5s %-11s %6s %6s %8s  %s\n", "init", "phases", "iters", "disturbance", "replan", "runs", "success",
              "failures");
  for (const auto& [p, st] : stats) {
    std::string fails;
    for (const auto& [kind, n] : st.failures) fails += kind + " " + std::to_string(n) + "  ";
    std::printf("%-10s %-9s %5d %-11s %6s %6d %7.1f%%  %s\n", planner::init_name(p.init), p.fixed_phases ? "fixed" : "optimized",
                p.iterations, disturbance_name(p.disturbance), replan_name(p.replan_hz).c_str(), st.runs, 100.0 * st.rate(),
                fails.c_str());
  }
  std::printf("%s\n", plotted ? ("plot: " + s.out + "/fig7.png").c_str() : "plot: gnuplot failed");
}

}  // namespace

// A suite's results are of one obstacle source: DIR/obstacle_source says which, and a resume with
// the other is refused.
void check_obstacle_source(const std::string& dir, const std::string& source) {
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/obstacle_source";
  std::ifstream in(file);
  std::string had;
  if (in >> had) {
    if (had != source) {
      throw UsageError("--obstacle-source " + source + ": " + dir + " holds results with the obstacle source " + had +
                       "; give another --out");
    }
    return;
  }
  std::ofstream(file) << source << "\n";
}

int verb_eval(int argc, char** argv) {
  Args args("stride eval",
            "The paper's Fig. 7 as a regression suite: each sampled task (held out: another seed than\n"
            "the nets were trained on) planned with each initializer and cap on the online iterations,\n"
            "and walked in simulation (the capped plan, converged or not; 0 iterations: the guess as it\n"
            "is). Success as stride run judges it. Resumable; fig7.png and eval.json in --out.");
  args.option("env", "ENV", "flat, single_pallet or double_pallet", "single_pallet")
      .option("tasks", "N", "tasks (indices 0..N-1 of --seed)", "100")
      .option("seed", "S", "the tasks' seed", "1001")
      .option("iterations", "LIST", "caps on the online optimization", "0,1,2,5,10,25,100")
      .option("init", "LIST", "heuristic, learned or both", "heuristic,learned")
      .option("phases", "optimized|fixed|both", "phase durations optimized, or the gait's (heuristic only)", "optimized")
      .option("jobs", "J", "worker processes", "2")
      .option("shard", "K/N", "this machine's share of the tasks", "0/1")
      .option("duration", "SECONDS", "how long each walk operates (the stand-up and the plan fit)", "13")
      .option("disturbances", "LIST",
              "what each walk is put through besides: none, push (100 N sideways for 0.2 s at walk+2.5 s), sighting "
              "(the pallet first seen 5 cm and 5 degrees off: with --obstacle-source apriltag), wet_box (the first "
              "box's friction 0.4), drops (2 % of the drives' replies lost)", "none")
      .option("replan", "LIST", "off, or the rates (Hz, whole numbers 1..20) to replan each walk at while walking, e.g. off,5: "
              "both side by side (off: open loop, as the paper's Fig. 7)", "off")
      .option("obstacle-source", "given|apriltag",
              "the pallets: the planner takes the pallet's pose as given (the planner and controller alone), or "
              "from the camera's AprilTags (perception too)", "given")
      .option("board", "DIR", "board directory", "boards/anymal_c")
      .option("calib", "DIR", "calibration directory", "calib/anymal_c_sim")
      .option("out", "DIR", "where results, eval.json and fig7.png go", "eval")
      .flag("json", "print the table as JSON");
  int code = 0;
  if (!args.parse(argc, argv, 2, code)) return code;
  Suite s;
  s.env_name = args.get("env");
  if (!terrain::parse_terrain(s.env_name, s.env)) {
    throw UsageError("--env '" + s.env_name + "': expected one of: flat, single_pallet, double_pallet");
  }
  s.tasks = args.get_int("tasks", 1, 100000);
  s.seed = static_cast<std::uint64_t>(args.get_int("seed", 0, 1L << 40));
  s.jobs = static_cast<int>(args.get_int("jobs", 1, 64));
  s.duration_s = args.get_double("duration", 5.0, 120.0);
  s.board = args.get("board");
  s.calib = args.get("calib");
  s.out = args.get("out");
  s.obstacle_source = args.get_choice("obstacle-source", {"given", "apriltag"});
  if (s.env == terrain::TerrainKind::kFlat && args.given("obstacle-source")) {
    throw UsageError("--obstacle-source: flat ground has no obstacle to see");
  }
  const std::string shard = args.get("shard");
  char tail = 0;
  if (std::sscanf(shard.c_str(), "%d/%d%c", &s.shard, &s.shards, &tail) != 2 || s.shards < 1 || s.shard < 0 ||
      s.shard >= s.shards) {
    throw UsageError("--shard '" + shard + "': expected K/N with 0 <= K < N");
  }
  const std::vector<int> caps = parse_list("iterations", args.get("iterations"), 0, 10000);
  std::vector<planner::Init> inits;
  std::stringstream ss(args.get("init"));
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item == "heuristic") {
      inits.push_back(planner::Init::kHeuristic);
    } else if (item == "learned") {
      inits.push_back(planner::Init::kLearned);
    } else {
      throw UsageError("--init '" + args.get("init") + "': expected heuristic, learned or heuristic,learned");
    }
  }
  const std::string phases = args.get_choice("phases", {"optimized", "fixed", "both"});
  std::vector<Disturbance> disturbances;
  std::stringstream ds(args.get("disturbances"));
  while (std::getline(ds, item, ',')) {
    const std::optional<Disturbance> d = parse_disturbance(item);
    if (!d || std::find(disturbances.begin(), disturbances.end(), *d) != disturbances.end()) {
      throw UsageError("--disturbances '" + args.get("disturbances") +
                       "': expected distinct items of none, push, sighting, wet_box, drops");
    }
    if (s.env == terrain::TerrainKind::kFlat && (*d == Disturbance::kSighting || *d == Disturbance::kWetBox)) {
      throw UsageError("--disturbances " + item + ": flat ground has no pallet");
    }
    if (*d == Disturbance::kSighting && s.obstacle_source != "apriltag") {
      throw UsageError("--disturbances sighting: the pallet is seen with --obstacle-source apriltag only");
    }
    disturbances.push_back(*d);
  }
  if (disturbances.empty()) throw UsageError("--disturbances: empty");
  std::vector<int> replans;
  std::stringstream rs(args.get("replan"));
  while (std::getline(rs, item, ',')) {
    char* end = nullptr;
    const long hz = item == "off" ? 0 : std::strtol(item.c_str(), &end, 10);
    if ((item != "off" && (item.empty() || *end != '\0' || hz < 1 || hz > 20)) ||
        std::find(replans.begin(), replans.end(), static_cast<int>(hz)) != replans.end()) {
      throw UsageError("--replan '" + args.get("replan") + "': expected distinct items of off and whole rates 1..20 (Hz)");
    }
    replans.push_back(static_cast<int>(hz));
  }
  if (replans.empty()) throw UsageError("--replan: empty");
  for (planner::Init init : inits) {
    for (bool fixed : {false, true}) {
      if ((fixed && phases == "optimized") || (!fixed && phases == "fixed")) continue;
      if (fixed && init == planner::Init::kLearned) {
        if (phases == "fixed") throw UsageError("--phases fixed: the learned initializers are for optimized phase durations");
        continue;  // the learned nets are for the full problem only
      }
      for (int cap : caps) {
        for (Disturbance d : disturbances) {
          for (int hz : replans) s.points.push_back({init, fixed, cap, d, hz});
        }
      }
    }
  }
  // Held out: not the seed the shipped net of this terrain was trained on.
  if (std::find(inits.begin(), inits.end(), planner::Init::kLearned) != inits.end()) {
    nlp::ProblemSpec spec = nlp::scenario_spec(s.env, true);
    const std::string weights = resolve_data_path("weights/" + learn::weights_name(spec) + ".bin");
    const std::optional<double> trained = learn::read_fit_report(weights, "data_seed");
    if (trained && static_cast<std::uint64_t>(*trained) == s.seed) {
      throw UsageError("--seed " + std::to_string(s.seed) + " is the seed " + weights +
                       " was trained on: held-out tasks need another seed");
    }
  }
  check_obstacle_source(s.out, s.obstacle_source);
  // One suite at a time per directory: two would walk the same tasks and append them twice.
  const int lock = ::open((s.out + "/.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX | LOCK_NB) != 0) {
    throw std::runtime_error("stride eval: " + s.out + " is being written by another stride eval (" + s.out +
                             "/.lock is held); wait for it, or give another --out");
  }
  run_suite(s);
  report(s, args.flag_set("json"));
  ::close(lock);
  return 0;
}

}  // namespace stride::app
