// stride run: the main job. Builds the target (sim by default, or the robot), runs the control
// loop at the board's rate in lockstep with the target, and writes a run report: JSON summary,
// a candump-format CAN log, a CSV of base pose, joint states and torques, and a PNG plot, all in a
// new log directory per run.
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "stride/app/cli.hpp"
#include "stride/app/json.hpp"
#include "stride/app/joint_io.hpp"
#include "stride/app/robot_hardware.hpp"
#include "stride/app/stand_controller.hpp"
#include "stride/app/verbs.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/core/clock.hpp"
#include "stride/core/latency_histogram.hpp"
#include "stride/model/algorithms.hpp"
#include "stride/sim/sim_hardware.hpp"

namespace stride::app {
namespace {

// What --fault asks for.
struct FaultPlan {
  int silent_joint = -1;   // drive-silent:JOINT@T
  double silent_at_s = 0.0;
  bool garbage_frames = false;
};

FaultPlan parse_faults(const std::vector<std::string>& specs, double duration) {
  FaultPlan plan;
  for (const std::string& spec : specs) {
    if (spec == "garbage-frames") {
      plan.garbage_frames = true;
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
      plan.silent_joint = core::joint_index(joint);
      if (plan.silent_joint < 0) {
        throw UsageError("--fault '" + spec + "': unknown joint '" + joint +
                         "' (expected one of LF_HAA ... RH_KFE)");
      }
      char* end = nullptr;
      const std::string t = rest.substr(at + 1);
      plan.silent_at_s = std::strtod(t.c_str(), &end);
      if (t.empty() || *end != '\0' || !(plan.silent_at_s >= 0.0) || plan.silent_at_s > duration) {
        throw UsageError("--fault '" + spec + "': time '" + t + "' must be a number in [0, " +
                         std::to_string(duration) + "] s");
      }
      continue;
    }
    throw UsageError("--fault '" + spec +
                     "': unknown fault (expected drive-silent:JOINT@SECONDS or garbage-frames)");
  }
  return plan;
}

// A new directory under root, never an existing one: root/<scenario>-<time>[-N].
std::string make_log_dir(const std::string& root, const std::string& scenario) {
  std::filesystem::create_directories(root);
  char stamp[32];
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &tm);
  for (int n = 0; n < 10000; ++n) {
    std::string dir = root + "/" + scenario + "-" + stamp + (n ? "-" + std::to_string(n) : "");
    if (::mkdir(dir.c_str(), 0755) == 0) return dir;
    if (errno != EEXIST) {
      throw std::runtime_error("cannot create log directory " + dir + ": " + std::strerror(errno));
    }
  }
  throw std::runtime_error("no free log directory name under " + root);
}

struct Sample {
  double t;
  double base[7];  // position, quaternion xyzw (simulator truth; NaN on the robot)
  double q[core::kNumJoints], qd[core::kNumJoints], tau[core::kNumJoints];
  std::uint8_t state;
};

struct Stage {
  const char* name;
  core::LatencyHistogram hist;
};

void write_latency(JsonWriter& w, const Stage& s) {
  w.key(s.name).begin_object()
      .field("p50", s.hist.p50_ns() / 1e3)
      .field("p99", s.hist.p99_ns() / 1e3)
      .field("max", s.hist.max_ns() / 1e3)
      .end_object();
}

bool write_plot(const std::string& dir) {
  const std::string script = dir + "/plot.gp";
  std::FILE* f = std::fopen(script.c_str(), "w");
  if (!f) return false;
  std::fprintf(f,
               "set terminal pngcairo size 1200,900 font ',10' noenhanced\n"
               "set output '%s/plot.png'\n"
               "set datafile separator ','\n"
               "set multiplot layout 2,1 title 'stride run: base height and joint torques'\n"
               "set xlabel 't [s]'\nset ylabel 'base height [m]'\nset grid\n"
               "plot '%s/run.csv' using 1:4 with lines lw 2 title 'base z (sim truth)'\n"
               "set ylabel 'torque [N m]'\nset key outside right\n"
               "plot for [j=0:11] '%s/run.csv' using 1:(column(33+j)) with lines "
               "title columnhead(33+j)\n"
               "unset multiplot\n",
               dir.c_str(), dir.c_str(), dir.c_str());
  std::fclose(f);
  const std::string cmd = "gnuplot '" + script + "' 2>'" + dir + "/plot.err'";
  return std::system(cmd.c_str()) == 0;
}

int run(const Args& args) {
  const std::string scenario = args.get("scenario");
  if (scenario != "stand") throw UsageError("--scenario '" + scenario + "': expected one of: stand");
  const std::string target = args.get("target");
  if (target != "sim" && target != "robot") {
    throw UsageError("--target '" + target + "': expected sim or robot");
  }
  const double duration = args.get_double("duration", 0.1, 3600.0);
  const auto seed = static_cast<std::uint64_t>(args.get_int("seed", 0, 1L << 40));
  const FaultPlan plan = parse_faults(args.get_all("fault"), duration);
  const bool json = args.flag_set("json");

  const config::Board board = config::load_board(resolve_data_path(args.get("board")));
  const config::Calibration calib = config::load_calibration(resolve_data_path(args.get("calib")));
  const model::Model model = model::build_model(board.urdf);

  // The target, chosen once; everything below talks to the Hardware interface only.
  std::unique_ptr<Hardware> hw;
  sim::SimHardware* sim_hw = nullptr;
  if (target == "sim") {
    sim::SimParams params;
    const std::string start = args.get("start");
    if (start != "lying" && start != "standing") {
      throw UsageError("--start '" + start + "': expected lying or standing");
    }
    params.initial = start == "lying" ? sim::InitialState::kLying : sim::InitialState::kStanding;
    sim::DriveFaults faults;
    if (plan.silent_joint >= 0) {
      faults.death_time_s[plan.silent_joint] = plan.silent_at_s;
    }
    faults.garbage_frames = plan.garbage_frames;
    auto s = std::make_unique<sim::SimHardware>(board, calib, params, faults, seed);
    sim_hw = s.get();
    hw = std::move(s);
  } else {
    if (plan.silent_joint >= 0 || plan.garbage_frames) {
      throw UsageError("--fault: fault injection exists on the sim target only");
    }
    hw = std::make_unique<RobotHardware>(board);
  }

  const std::string log_dir = make_log_dir(args.get("log-root"), scenario);
  can::CandumpWriter can_log(1 << 20);
  JointIo io(board, calib, *hw, &can_log);
  StandController controller(board, model);

  const double rate = board.control_rate_hz;
  const long ticks = std::lround(duration * rate);
  std::vector<Sample> samples;
  samples.reserve(static_cast<std::size_t>(ticks));
  std::array<JointCommand, core::kNumJoints> commands{};
  Stage rx{"can_rx", {}}, control{"control", {}}, tx{"can_tx", {}}, tick_total{"tick", {}},
      sim_step{"sim_step", {}};
  std::FILE* can_file = std::fopen((log_dir + "/can.log").c_str(), "w");
  if (!can_file) throw std::runtime_error("cannot write " + log_dir + "/can.log");
  std::uint64_t allocs_in_loop = 0;
  // Largest excursion beyond the board's (operating) and the URDF's (mechanical) joint limits.
  // The joint of a drive made silent is left out once it is dead.
  double soft_excess = 0.0, hard_excess = 0.0;
  int worst_joint = -1;
  if (!json) {
    std::fprintf(stderr, "stride run: scenario %s on target %s, %.1f s at %.0f Hz, log %s\n",
                 scenario.c_str(), hw->target_name(), duration, rate, log_dir.c_str());
  }

  const std::int64_t wall_start = core::now_ns();
  for (long k = 0; k < ticks; ++k) {
    const double t = static_cast<double>(k) / rate;
    std::uint64_t allocs;
    {
      core::AllocationScope scope;
      const std::int64_t t0 = core::now_ns();
      io.receive();
      const std::int64_t t1 = core::now_ns();
      bool motor_mode = false;
      controller.update(t, io.state(), io.first_faulted_joint(), io.tick(), commands, &motor_mode);
      const std::int64_t t2 = core::now_ns();
      if (motor_mode) {
        io.send_special(can::CommandKind::kEnterMotorMode);
      } else {
        io.send(commands);
      }
      const std::int64_t t3 = core::now_ns();
      rx.hist.record(t1 - t0);
      control.hist.record(t2 - t1);
      tx.hist.record(t3 - t2);
      tick_total.hist.record(t3 - t0);
      allocs = scope.count();
    }
    allocs_in_loop += allocs;

    Sample& s = samples.emplace_back();
    s.t = t;
    if (sim_hw) {
      const sim::World& w = sim_hw->truth();
      const model::JointVector qt = w.joint_positions();
      for (int j = 0; j < core::kNumJoints; ++j) {
        // A dead drive's joint is passive: where gravity takes it says nothing of the controller.
        if (j == plan.silent_joint && t >= plan.silent_at_s) continue;
        const double soft = std::max(board.joints[j].position_limit_rad.min - qt[j],
                                     qt[j] - board.joints[j].position_limit_rad.max);
        const double hard = std::max(model.q_lower[j] - qt[j], qt[j] - model.q_upper[j]);
        if (soft > soft_excess) {
          soft_excess = soft;
          worst_joint = j;
        }
        hard_excess = std::max(hard_excess, hard);
      }
      const Eigen::Vector3d p = w.base_position();
      const Eigen::Vector4d quat = w.base_quaternion_xyzw();
      for (int i = 0; i < 3; ++i) s.base[i] = p[i];
      for (int i = 0; i < 4; ++i) s.base[3 + i] = quat[i];
    } else {
      for (double& b : s.base) b = std::nan("");
    }
    const JointState& js = io.state();
    for (int j = 0; j < core::kNumJoints; ++j) {
      s.q[j] = js.q[j];
      s.qd[j] = js.qd[j];
      s.tau[j] = js.tau[j];
    }
    s.state = static_cast<std::uint8_t>(controller.state());
    // The logger's share of the tick, outside the control section (a logger thread on the robot).
    if (k % 40 == 0) can_log.flush(can_file);
    const std::int64_t t4 = core::now_ns();
    hw->wait_next_tick();
    sim_step.hist.record(core::now_ns() - t4);
  }
  const double wall_s = (core::now_ns() - wall_start) / 1e9;
  can_log.flush(can_file);
  std::fclose(can_file);

  // CSV: one row per tick.
  {
    std::FILE* csv = std::fopen((log_dir + "/run.csv").c_str(), "w");
    if (!csv) throw std::runtime_error("cannot write " + log_dir + "/run.csv");
    std::fprintf(csv, "t,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw");
    for (const char* kind : {"q_", "qd_", "tau_"}) {
      for (auto name : core::kJointNames) std::fprintf(csv, ",%s%.*s", kind, (int)name.size(), name.data());
    }
    std::fprintf(csv, ",state\n");
    for (const Sample& s : samples) {
      std::fprintf(csv, "%.4f", s.t);
      for (double b : s.base) std::fprintf(csv, ",%.6f", b);
      for (double v : s.q) std::fprintf(csv, ",%.6f", v);
      for (double v : s.qd) std::fprintf(csv, ",%.6f", v);
      for (double v : s.tau) std::fprintf(csv, ",%.4f", v);
      std::fprintf(csv, ",%s\n", to_string(static_cast<ControlState>(s.state)));
    }
    std::fclose(csv);
  }
  const bool plotted = write_plot(log_dir);

  // Outcome, judged on simulator truth where there is one.
  model::JointVector stance;
  for (int j = 0; j < core::kNumJoints; ++j) stance[j] = board.joints[j].nominal_stance_rad;
  const double nominal_height = model::standing_configuration(model, stance)[2];
  double height = std::nan(""), drift = std::nan(""), tilt_deg = std::nan("");
  bool fell = false;
  if (sim_hw) {
    const sim::World& w = sim_hw->truth();
    height = w.base_position().z();
    // Drift: horizontal motion of the base since the end of the stand-up.
    const Sample* ref = nullptr;
    for (const Sample& s : samples) {
      if (s.state == static_cast<std::uint8_t>(ControlState::kStand)) {
        ref = &s;
        break;
      }
    }
    if (ref) drift = std::hypot(w.base_position().x() - ref->base[0], w.base_position().y() - ref->base[1]);
    const Eigen::Matrix3d r = w.base_rotation();
    tilt_deg = std::acos(std::clamp(r(2, 2), -1.0, 1.0)) * 180.0 / M_PI;
    fell = tilt_deg > 45.0;
  }
  const CanCounters can = io.counters();
  const ControlState final_state = controller.state();
  const bool expect_damp = plan.silent_joint >= 0;
  bool success = !fell && allocs_in_loop == 0;
  if (expect_damp) {
    bool detected = false;
    for (const Fault& f : controller.faults()) {
      detected |= f.kind == FaultKind::kDriveTimeout && f.joint == plan.silent_joint;
    }
    // Collapsing in DAMP may fold a knee a little past the board's operating limit onto the
    // mechanical stop; past the stop itself (beyond the simulator's stop softness) is a failure.
    success = success && detected && final_state == ControlState::kDamp && hard_excess <= 0.01;
  } else {
    success = success && final_state == ControlState::kStand &&
              std::abs(height - nominal_height) <= 0.02 && controller.faults().empty();
  }

  JsonWriter w;
  w.begin_object()
      .field("scenario", scenario)
      .field("target", hw->target_name())
      .field("seed", static_cast<long>(seed))
      .field("success", success)
      .field("fell", fell)
      .field("duration_s", duration)
      .field("base_height_m", height)
      .field("nominal_height_m", nominal_height)
      .field("base_height_error_m", height - nominal_height)
      .field("base_drift_m", drift)
      .field("base_tilt_deg", tilt_deg)
      .field("joint_limit_excess_rad", soft_excess)
      .field("joint_limit_worst", worst_joint >= 0 ? std::string(core::kJointNames[worst_joint]) : std::string())
      .field("joint_stop_excess_rad", hard_excess)
      .field("real_time_factor", duration / wall_s)
      .field("wall_s", wall_s);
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
      .field("missed_replies", static_cast<long>(can.missed_replies))
      .field("tx_queue_full", static_cast<long>(can.tx_queue_full))
      .field("clamped_fields", static_cast<long>(can.clamped_fields))
      .field("log_lines", static_cast<long>(can_log.lines_appended()))
      .field("log_lines_dropped", static_cast<long>(can_log.lines_dropped()))
      .end_object();
  w.key("latency_us").begin_object();
  for (const Stage* s : {&rx, &control, &tx, &tick_total, &sim_step}) write_latency(w, *s);
  w.end_object();
  w.field("heap_allocs_in_loop", static_cast<long>(allocs_in_loop))
      .field("alloc_hooks_linked", core::allocation_hooks_linked())
      .field("final_state", to_string(final_state));
  w.key("faults").begin_array();
  for (const Fault& f : controller.faults()) {
    w.begin_object().field("kind", to_string(f.kind));
    if (f.joint >= 0) {
      w.field("joint", std::string(core::kJointNames[f.joint]))
          .field("bus", board.buses[f.bus].interface);
    }
    w.field("detected_at_s", f.detected_at_s).field("tick", static_cast<long>(f.tick));
    if (plan.silent_joint >= 0) {
      w.field("injected_at_s", plan.silent_at_s)
          .field("detection_delay_ticks", static_cast<long>(std::lround((f.detected_at_s - plan.silent_at_s) * rate)));
    }
    w.end_object();
  }
  w.end_array();
  w.field("log_dir", log_dir).field("plot", plotted ? log_dir + "/plot.png" : std::string());
  w.end_object();
  {
    std::FILE* f = std::fopen((log_dir + "/report.json").c_str(), "w");
    if (f) {
      std::fprintf(f, "%s\n", w.str().c_str());
      std::fclose(f);
    }
  }
  if (json) {
    std::printf("%s\n", w.str().c_str());
  } else {
    std::printf("%s: %s, final state %s, base height %.3f m (nominal %.3f), drift %.4f m\n",
                scenario.c_str(), success ? "success" : "FAILED", to_string(final_state), height,
                nominal_height, drift);
    std::printf("real-time factor %.1f, heap allocations in loop %lu, CAN tx %lu rx %lu errors %lu\n",
                duration / wall_s, static_cast<unsigned long>(allocs_in_loop),
                static_cast<unsigned long>(can.frames_tx), static_cast<unsigned long>(can.frames_rx),
                static_cast<unsigned long>(can.errors()));
    std::printf("tick latency p50 %.1f us, p99 %.1f us, max %.1f us\n", tick_total.hist.p50_ns() / 1e3,
                tick_total.hist.p99_ns() / 1e3, tick_total.hist.max_ns() / 1e3);
    for (const Fault& f : controller.faults()) {
      std::printf("fault: %s %s at %.4f s\n", to_string(f.kind),
                  f.joint >= 0 ? std::string(core::kJointNames[f.joint]).c_str() : "", f.detected_at_s);
    }
    std::printf("log: %s%s\n", log_dir.c_str(), plotted ? "" : " (no plot: gnuplot missing or failed)");
  }
  return success ? 0 : 1;
}

}  // namespace

int verb_run(int argc, char** argv) {
  Args args("stride run",
            "The main job: the control loop on a target, with a run report (JSON, CAN log in\n"
            "candump format, CSV, plot) in a new log directory. Exit 0 when the scenario succeeds.");
  args.option("scenario", "NAME", "what to do: stand", "stand")
      .option("target", "sim|robot", "the hardware to run on", "sim")
      .option("duration", "SECONDS", "how long to run", "12")
      .option("seed", "N", "simulation seed (noise, drops)", "1")
      .option("start", "lying|standing", "sim: the robot's initial pose", "lying")
      .option("board", "DIR", "board directory", "boards/anymal_c")
      .option("calib", "DIR", "calibration directory", "calib/anymal_c_sim")
      .option("fault", "SPEC", "inject a fault (repeatable): drive-silent:JOINT@SECONDS, garbage-frames")
      .option("log-root", "DIR", "where the run's log directory is made", "logs")
      .flag("json", "print the report as JSON on stdout");
  int code = 0;
  if (!args.parse(argc, argv, 2, code)) return code;
  return run(args);
}

}  // namespace stride::app
