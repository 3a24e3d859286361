#include "stride/app/run_spec.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "stride/app/cli.hpp"
#include "stride/core/robot.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/sim/sim_hardware.hpp"

namespace stride::app {
namespace {

// The options that only the simulation target has: given with --target robot, they are refused
// rather than silently ignored.
void refuse_sim_options_on_robot(const Args& args) {
  for (const char* name : {"start", "fault", "drop-rate", "terrain", "pallet", "friction", "slip-patch", "box-friction", "sighting-error",
                           "contact-stiffness", "contact-damping", "reply-delay", "seed", "no-tags"}) {
    if (args.given(name)) {
      throw UsageError(std::string("--") + name + ": a simulation option; the robot target has no use for it");
    }
  }
  if (args.given("realtime")) {
    throw UsageError("--realtime: the robot target always asks for the board's real-time scheduling");
  }
}

// The options of a planned walk: given for another scenario, refused.
void refuse_plan_options(const Args& args, const std::string& scenario) {
  for (const char* name : {"task", "init", "box", "iterations", "phases", "obstacle-source", "save-frames", "sighting-error", "replan", "replan-iterations"}) {
    if (args.given(name)) {
      throw UsageError(std::string("--") + name + ": only the flat and pallet scenarios plan a walk (scenario " +
                       scenario + ")");
    }
  }
}

terrain::FrictionPatch parse_slip_patch(const std::string& spec) {
  terrain::FrictionPatch p;
  char tail = 0;
  if (std::sscanf(spec.c_str(), "%lf,%lf,%lf,%lf%c", &p.x, &p.y, &p.radius, &p.mu, &tail) != 4 ||
      !std::isfinite(p.x) || !std::isfinite(p.y) || !(p.radius > 0.0 && p.radius <= 10.0) ||
      !(p.mu >= 0.0 && p.mu <= 3.0)) {
    throw UsageError("--slip-patch '" + spec + "': expected X,Y,R,MU with 0 < R <= 10 m and 0 <= MU <= 3");
  }
  return p;
}

// A fault's time: SECONDS into the run, or walk+SECONDS after the planned walk's start.
FaultPlan::When parse_when(const std::string& spec, const std::string& text, double duration) {
  FaultPlan::When when;
  std::string t = text;
  if (t.rfind("walk+", 0) == 0) {
    when.from_walk = true;
    t = t.substr(5);
  }
  char* end = nullptr;
  when.s = std::strtod(t.c_str(), &end);
  if (t.empty() || *end != '\0' || !(when.s >= 0.0) || when.s > duration) {
    throw UsageError("--fault '" + spec + "': time '" + text + "' must be SECONDS or walk+SECONDS with SECONDS in [0, " +
                     std::to_string(duration) + "]");
  }
  return when;
}

// SPEC's time: what follows its last '@'.
FaultPlan::When when_after_at(const std::string& spec, const char* expected, double duration) {
  const auto at = spec.rfind('@');
  if (at == std::string::npos) throw UsageError("--fault '" + spec + "': expected " + expected);
  return parse_when(spec, spec.substr(at + 1), duration);
}

// The number before `suffix` and the '@' in "KIND:NUMBER<suffix>@...", as a whole.
double number_before_at(const std::string& spec, std::size_t from, const char* suffix, const char* expected) {
  const auto at = spec.rfind('@');
  const std::string body = at == std::string::npos ? "" : spec.substr(from, at - from);
  const std::size_t n = std::strlen(suffix);
  if (body.size() <= n || body.compare(body.size() - n, n, suffix) != 0) {
    throw UsageError("--fault '" + spec + "': expected " + expected);
  }
  const std::string number = body.substr(0, body.size() - n);
  char* end = nullptr;
  const double x = std::strtod(number.c_str(), &end);
  if (number.empty() || *end != '\0' || !std::isfinite(x)) throw UsageError("--fault '" + spec + "': expected " + expected);
  return x;
}

}  // namespace

FaultPlan parse_faults(const std::vector<std::string>& specs, double duration) {
  FaultPlan plan;
  for (const std::string& spec : specs) {
    if (spec == "garbage-frames") {
      if (plan.garbage_frames) throw UsageError("--fault '" + spec + "': given twice");
      plan.garbage_frames = true;
      continue;
    }
    if (spec.rfind("push:", 0) == 0) {
      const char* expected = "push:FORCEN@SECONDS (or @walk+SECONDS) with |FORCE| <= 1000 N";
      const double force = number_before_at(spec, 5, "N", expected);
      if (std::abs(force) > 1000.0) throw UsageError("--fault '" + spec + "': expected " + expected);
      const FaultPlan::When at = when_after_at(spec, expected, duration);
      if (plan.pushes.size() >= static_cast<std::size_t>(sim::SimHardware::kMaxPushes)) {
        throw UsageError("--fault '" + spec + "': at most " + std::to_string(sim::SimHardware::kMaxPushes) +
                         " pushes in a run");
      }
      plan.pushes.push_back({force, at});
      continue;
    }
    if (spec.rfind("imu-silent@", 0) == 0) {
      const FaultPlan::When at = when_after_at(spec, "imu-silent@SECONDS", duration);
      if (plan.imu_silent) throw UsageError("--fault '" + spec + "': given twice");
      plan.imu_silent = true;
      plan.imu_silent_at = at;
      continue;
    }
    if (spec.rfind("stall:", 0) == 0) {
      const char* expected = "stall:SECONDS@SECONDS (or @walk+SECONDS) with the stall in (0, 10] s";
      const double seconds = number_before_at(spec, 6, "", expected);
      if (!(seconds > 0.0) || seconds > 10.0) throw UsageError("--fault '" + spec + "': expected " + expected);
      const FaultPlan::When at = when_after_at(spec, expected, duration);
      if (plan.stall_s > 0.0) throw UsageError("--fault '" + spec + "': one stall a run");
      plan.stall_s = seconds;
      plan.stall_at = at;
      continue;
    }
    const std::string prefix = "drive-silent:";
    if (spec.rfind(prefix, 0) == 0) {
      const std::string rest = spec.substr(prefix.size());
      const auto at = rest.find('@');
      if (at == std::string::npos) {
        throw UsageError("--fault '" + spec + "': expected drive-silent:JOINT@SECONDS");
      }
      const std::string joint = rest.substr(0, at);
      const int j = core::joint_index(joint);
      if (j < 0) {
        throw UsageError("--fault '" + spec + "': unknown joint '" + joint +
                         "' (expected one of LF_HAA ... RH_KFE)");
      }
      const FaultPlan::When when = parse_when(spec, rest.substr(at + 1), duration);
      if (plan.silences(j)) {
        throw UsageError("--fault '" + spec + "': " + joint + "'s drive is made silent twice");
      }
      plan.silent.push_back({j, when});
      continue;
    }
    throw UsageError("--fault '" + spec +
                     "': unknown fault (expected drive-silent:JOINT@T, garbage-frames, push:FORCEN@T, stall:SECONDS@T "
                     "or imu-silent@T; T is SECONDS into the run or walk+SECONDS after the walk's start)");
  }
  return plan;
}

void add_run_options(Args& args) {
  args.option("scenario", "NAME", "what to do: stand, sway, trot_in_place, flat, single_pallet, double_pallet", "stand")
      .option("task", "X,Y,YAW",
              "a planned walk's start: flat, relative to the goal (default -1.5,0,0); the pallets, X back from "
              "the first step's edge, Y aside from the goal, YAW to the pallet's heading (default -1.0,0,0)")
      .option("init", "INIT", "a planned walk's initial guess: heuristic or learned (built-in MLP) (default: learned on the pallets, heuristic on flat ground and with --phases fixed)")
      .option("replan", "off|HZ", "a planned walk: replan while walking at HZ of the plan's time, from the feet where they stand, each replan taking over 0.2 s or more ahead (docs/replanning.md)", "5")
      .option("replan-iterations", "N", "a planned walk: cap each replan at N iterations (default 30; a replan not converged by then leaves the plan in force)")
      .option("iterations", "N", "a planned walk: cap the online optimization at N iterations (0: the guess as it is) and walk the capped plan")
      .option("phases", "optimized|fixed", "a planned walk: optimize the phase durations or keep the gait's (heuristic only)", "optimized")
      .option("box", "X,Y,Z", "flat: half extents of the planner's kinematic box (experiment)")
      .option("obstacle-source", "apriltag|given",
              "the pallets: the planner takes the pallet's pose from the camera and its AprilTags (default; the "
              "robot's camera through V4L2, board.yaml camera), or as --pallet gives it")
      .option("save-frames", "N", "the pallets with apriltag: keep the first N camera frames as raw PGM (0..300; 0.3 MB each, allocated at start-up)", "0")
      .option("controller", "wbc|pd", "after the stand-up: the whole-body controller or joint PD", "wbc")
      .option("state-source", "estimator|sim_truth", "the whole-body controller's base state: the estimator (IMU over CAN, leg kinematics), or the simulator's truth (diagnosis)", "estimator")
      .flag("no-smoother", "run the estimator's filter without its fixed-lag smoother")
      .option("target", "sim|robot", "the hardware to run on", "sim")
      .option("duration", "SECONDS", "how long to operate (the controlled stop follows)", "12")
      .option("seed", "N", "sim: the seed of the drives' reply drops and garbage frames, the IMU's noise (read by the estimator; the joint-PD stand reads no IMU) and the camera's noise", "1")
      .option("start", "lying|standing", "sim: the robot's initial pose", "lying")
      .option("board", "DIR", "board directory", "boards/anymal_c")
      .option("calib", "DIR", "calibration directory", "calib/anymal_c_sim")
      .option("iface", "LIST", "robot: the CAN interfaces of the board's buses, in its order, then optionally the IMU's (e.g. vcan0,vcan1,vcan2,vcan3 against stride sim-serve)")
      .option("fault", "SPEC",
              "sim: inject a fault (repeatable, each applied): drive-silent:JOINT@SECONDS, garbage-frames, "
              "push:FORCEN@SECONDS, stall:SECONDS@SECONDS (the control thread held up, for the watchdog: with --realtime), "
              "imu-silent@SECONDS; any time may be walk+SECONDS, from the planned walk's start")
      .option("drop-rate", "P", "sim: probability that a drive's reply is lost", "0")
      .option("sighting-error", "M,DEG", "sim, the pallets with apriltag: the pallet's pose of the first plan request is off by M metres along its heading and DEG degrees (|M| <= 0.2, |DEG| <= 10; later sightings as seen)")
      .option("box-friction", "MU", "sim, the pallets: the first box's own friction coefficient, on every face (a wet step; default: --friction)")
      .option("terrain", "NAME", "sim: flat, single_pallet, double_pallet (a pallet scenario brings its own)", "flat")
      .option("pallet", "X,Y,YAW", "the (first) pallet's pose in the world (default 1.2,0,0)")
      .flag("no-tags", "sim, the pallets: the pallet carries no AprilTags (the robot cannot see it)")
      .option("friction", "MU", "sim: friction coefficient between feet and terrain", "0.8")
      .option("slip-patch", "X,Y,R,MU", "sim: a low-friction patch, a disc of radius R about (X, Y) where the friction is MU (a slip under a foot)")
      .option("contact-stiffness", "N/M", "sim: contact spring per contact point", "100000")
      .option("contact-damping", "NS/M", "sim: contact damper per contact point", "2000")
      .option("reply-delay", "TICKS", "sim: drive replies leave this many periods late", "0")
      .flag("realtime", "sim: also ask for the board's real-time scheduling and keep the wall clock's periods (always on the robot)")
      .flag("allow-non-realtime", "robot: run even where SCHED_FIFO, locked memory or the board's CPU are not granted (the report says so)")
      .option("log-root", "DIR", "where the run's log directory is made", "logs")
      .flag("json", "print the report as JSON on stdout");
}

RunSpec run_spec_from(const Args& args) {
  RunSpec s;
  s.scenario = args.get("scenario");
  if (s.scenario == "stand") {
    s.motion = wbc::Motion::kStand;
  } else if (s.scenario == "sway") {
    s.motion = wbc::Motion::kSway;
  } else if (s.scenario == "trot_in_place") {
    s.motion = wbc::Motion::kTrotInPlace;
  } else if (s.scenario == "flat" || s.scenario == "single_pallet" || s.scenario == "double_pallet") {
    s.motion = wbc::Motion::kPlan;
    s.planned = true;
    terrain::parse_terrain(s.scenario, s.plan_env);
  } else {
    throw UsageError("--scenario '" + s.scenario +
                     "': expected one of: stand, sway, trot_in_place, flat, single_pallet, double_pallet");
  }
  if (!s.planned) refuse_plan_options(args, s.scenario);
  s.target = args.get_choice("target", {"sim", "robot"});
  s.controller = args.get_choice("controller", {"wbc", "pd"});
  if (!s.use_wbc() && s.motion != wbc::Motion::kStand) {
    throw UsageError("--controller pd: only the stand scenario runs without the whole-body controller");
  }
  s.state_source = args.get_choice("state-source", {"estimator", "sim_truth"});
  s.smoother = !args.flag_set("no-smoother");
  if (!s.use_wbc() && (args.given("state-source") || args.given("no-smoother"))) {
    throw UsageError("--state-source, --no-smoother: the joint-PD stand reads no base state");
  }
  s.duration_s = args.get_double("duration", 0.1, 3600.0);
  s.seed = static_cast<std::uint64_t>(args.get_int("seed", 0, 1L << 40));
  s.faults = parse_faults(args.get_all("fault"), s.duration_s);
  if (s.faults.any_from_walk() && !s.planned) {
    throw UsageError("--fault ...@walk+SECONDS: only a planned walk (flat, single_pallet, double_pallet) has a walk to "
                     "time it from (scenario " + s.scenario + ")");
  }
  s.board_dir = args.get("board");
  s.calib_dir = args.get("calib");
  s.log_root = args.get("log-root");
  s.realtime = args.flag_set("realtime");
  s.allow_non_realtime = args.flag_set("allow-non-realtime");
  s.quiet = args.flag_set("json");
  if (args.given("iface")) {
    if (s.target != "robot") throw UsageError("--iface: a robot option; the simulation's buses are in-process");
    s.iface = args.get("iface");
  }
  if (s.planned) {
    if (!s.pallets() && (args.given("obstacle-source") || args.given("save-frames") || args.given("sighting-error"))) {
      throw UsageError("--obstacle-source, --save-frames, --sighting-error: flat ground has no obstacle to see");
    }
    if (!s.pallets()) {
      s.obstacle_source = "given";
    } else if (args.given("obstacle-source")) {
      s.obstacle_source = args.get_choice("obstacle-source", {"apriltag", "given"});
    } else {
      s.obstacle_source = "apriltag";
    }
    s.save_frames = static_cast<int>(args.get_int("save-frames", 0, 300));
    if (args.has("sighting-error")) {
      const std::string text = args.get("sighting-error");
      char tail = 0;
      if (std::sscanf(text.c_str(), "%lf,%lf%c", &s.sighting_error_m, &s.sighting_error_deg, &tail) != 2 ||
          !(std::abs(s.sighting_error_m) <= 0.2) || !(std::abs(s.sighting_error_deg) <= 10.0)) {
        throw UsageError("--sighting-error '" + text + "': expected M,DEG with |M| <= 0.2 m and |DEG| <= 10");
      }
      if (s.obstacle_source != "apriltag") throw UsageError("--sighting-error: a sighting needs --obstacle-source apriltag");
    }
    if (s.save_frames > 0 && s.obstacle_source != "apriltag") {
      throw UsageError("--save-frames: frames are kept with --obstacle-source apriltag only");
    }
  }
  if (s.target == "robot") {
    refuse_sim_options_on_robot(args);
    if (s.state_source != "estimator") throw UsageError("--state-source sim_truth: the robot has no simulator");
    return s;
  }
  if (s.allow_non_realtime) {
    throw UsageError("--allow-non-realtime: the simulation target never requires real-time scheduling");
  }
  if (s.faults.stall_s > 0.0 && !s.realtime) {
    throw UsageError("--fault stall: the watchdog watches wall-clock periods; give --realtime with it");
  }
  s.start_lying = args.get_choice("start", {"lying", "standing"}) == "lying";
  s.friction = args.get_double("friction", 0.05, 3.0);
  s.contact_stiffness = args.get_double("contact-stiffness", 1e3, 1e8);
  s.contact_damping = args.get_double("contact-damping", 0.0, 1e6);
  s.drop_rate = args.get_double("drop-rate", 0.0, 0.5);
  s.reply_delay_ticks = static_cast<int>(args.get_int("reply-delay", 0, 8));
  if (args.has("pallet")) s.terrain.pallet = args.get_pallet("pallet");
  if (args.has("slip-patch")) s.terrain.slip_patch = parse_slip_patch(args.get("slip-patch"));
  if (s.pallets()) {
    if (args.given("terrain")) {
      throw UsageError("--terrain: the " + s.scenario + " scenario brings its own terrain");
    }
    s.terrain.kind = s.plan_env;
    if (args.flag_set("no-tags")) {
      if (s.obstacle_source != "apriltag") throw UsageError("--no-tags: tags are seen with --obstacle-source apriltag only");
      s.terrain.tags = terrain::TagSet{};
    }
  } else if (args.given("no-tags")) {
    throw UsageError("--no-tags: only the pallet scenarios have tags");
  } else if (!terrain::parse_terrain(args.get("terrain"), s.terrain.kind)) {
    throw UsageError("--terrain '" + args.get("terrain") + "': expected flat, single_pallet or double_pallet");
  }
  if (args.has("box-friction")) {
    if (s.terrain.kind == terrain::TerrainKind::kFlat) throw UsageError("--box-friction: flat ground has no box");
    s.terrain.first_box_mu = args.get_double("box-friction", 0.05, 3.0);
  }
  if (s.planned) {
    s.task = args.given("task") ? args.get_triple("task")
                                : (s.pallets() ? Eigen::Vector3d(-1.0, 0.0, 0.0) : Eigen::Vector3d(-1.5, 0.0, 0.0));
    try {
      (void)nlp::scenario_task(s.plan_env, s.task, s.terrain.pallet);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--task: ") + e.what() + " (scenario " + s.scenario + ")");
    }
    const bool fixed_phases = args.get_choice("phases", {"optimized", "fixed"}) == "fixed";
    // The main job (the pallets) plans from the learned guess; the learned nets are for optimized
    // phase durations only.
    const bool learned = args.has("init") ? args.get_choice("init", {"heuristic", "learned"}) == "learned"
                                          : s.pallets() && !fixed_phases;
    s.init = learned ? planner::Init::kLearned : planner::Init::kHeuristic;
    if (args.has("iterations")) s.iterations = static_cast<int>(args.get_int("iterations", 0, 10000));
    if (args.has("replan-iterations")) s.replan_iterations = static_cast<int>(args.get_int("replan-iterations", 1, 1000));
    if (args.has("replan")) {
      const std::string r = args.get("replan");
      if (r == "off") {
        s.replan_hz = 0.0;
      } else {
        s.replan_hz = args.get_double("replan", 0.5, 20.0);
      }
    }
    if (fixed_phases) s.variant = nlp::Variant::kFixPhases;
    if (args.has("box")) {
      if (s.pallets()) throw UsageError("--box: an experiment of the flat scenario");
      s.box = args.get_triple("box");
    }
  }
  return s;
}

}  // namespace stride::app
