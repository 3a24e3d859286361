// stride run: the main job. Builds the target (sim by default, or the robot), runs the control
// loop at the board's rate in lockstep with the target, and writes a run report: JSON summary,
// a candump-format CAN log, a CSV of base pose, joint states and torques, and a PNG plot, all in a
// new log directory per run.
#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <thread>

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
#include "stride/app/plot.hpp"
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
#include "stride/sim/sim_truth_base_state.hpp"
#include "stride/app/wbc_behaviour.hpp"
#include "stride/app/plan_table.hpp"
#include "stride/learn/initializer.hpp"
#include "stride/nlp/formulation.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/nlp/solver.hpp"
#include "stride/terrain/height_map.hpp"
#include "stride/core/rt_thread.hpp"

namespace stride::app {
namespace {

// What --fault asks for.
struct FaultPlan {
  int silent_joint = -1;   // drive-silent:JOINT@T
  double silent_at_s = 0.0;
  bool garbage_frames = false;
  double push_n = 0.0;     // push:FORCE N@T: lateral (+y) push on the base for 0.2 s
  double push_at_s = 0.0;
};

FaultPlan parse_faults(const std::vector<std::string>& specs, double duration) {
  FaultPlan plan;
  for (const std::string& spec : specs) {
    if (spec == "garbage-frames") {
      plan.garbage_frames = true;
      continue;
    }
    if (spec.rfind("push:", 0) == 0) {
      double force = 0.0, at = 0.0;
      char tail = 0;
      if (std::sscanf(spec.c_str(), "push:%lfN@%lf%c", &force, &at, &tail) != 2 ||
          !std::isfinite(force) || std::abs(force) > 1000.0 || !(at >= 0.0) || at > duration) {
        throw UsageError("--fault '" + spec + "': expected push:FORCEN@SECONDS with |FORCE| <= "
                         "1000 N and the time in [0, " + std::to_string(duration) + "] s");
      }
      plan.push_n = force;
      plan.push_at_s = at;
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
                     "': unknown fault (expected drive-silent:JOINT@SECONDS, garbage-frames or push:FORCEN@SECONDS)");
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
    std::string dir = root + "/" + scenario + "-" + stamp;
    if (n > 0) dir += '-' + std::to_string(n);  // (not "-" + ...: GCC 12's -Wrestrict misreads it)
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
  // Each leg's contact phase in the whole-body controller (ContactPhase; 255: not in WBC) and
  // the contact force it planned for the foot (world, N; zero in swing and outside WBC).
  std::uint8_t phase[model::kNumFeet];
  float force[model::kNumFeet][3];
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
  return run_gnuplot(dir, [&](std::FILE* f) {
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
  });
}

// Per-stance-count latency rows: the WBC alone and the whole control tick.
struct StanceLatency {
  core::LatencyHistogram wbc[wbc::kMaxStance + 1];
  core::LatencyHistogram tick[wbc::kMaxStance + 1];
};

// Tells the drives to leave motor mode when the run ends, however it ends: a thrown error on the
// way out must not leave them holding their last command.
class MotorModeGuard {
 public:
  explicit MotorModeGuard(JointIo& io) : io_(io) {}
  ~MotorModeGuard() { io_.send_special(can::CommandKind::kExitMotorMode); }

 private:
  JointIo& io_;
};

Eigen::Vector3d parse_triple(const std::string& option, const std::string& text) {
  Eigen::Vector3d v;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &tail) != 3 ||
      !v.allFinite()) {
    throw UsageError("--" + option + " '" + text + "': expected X,Y,YAW (metres, metres, radians)");
  }
  return v;
}

int run(const Args& args) {
  const std::string scenario = args.get("scenario");
  const std::string init = args.get_choice("init", {"heuristic", "learned"});
  Motion motion = Motion::kStand;
  if (scenario == "sway") {
    motion = Motion::kSway;
  } else if (scenario == "trot_in_place") {
    motion = Motion::kTrotInPlace;
  } else if (scenario == "flat") {
    motion = Motion::kPlan;
  } else if (scenario != "stand") {
    throw UsageError("--scenario '" + scenario +
                     "': expected one of: stand, sway, trot_in_place, flat");
  }
  const std::string target = args.get_choice("target", {"sim", "robot"});
  const std::string controller_name = args.get_choice("controller", {"wbc", "pd"});
  const bool use_wbc = controller_name == "wbc";
  if (!use_wbc && motion != Motion::kStand) {
    throw UsageError("--controller pd: only the stand scenario runs without the whole-body "
                     "controller");
  }
  const double duration = args.get_double("duration", 0.1, 3600.0);
  const auto seed = static_cast<std::uint64_t>(args.get_int("seed", 0, 1L << 40));
  const FaultPlan plan = parse_faults(args.get_all("fault"), duration);
  const double drop_rate = args.get_double("drop-rate", 0.0, 0.5);
  const double friction = args.get_double("friction", 0.05, 3.0);
  const bool json = args.flag_set("json");

  const config::Board board = config::load_board(resolve_data_path(args.get("board")));
  const config::Calibration calib = config::load_calibration(resolve_data_path(args.get("calib")));
  const model::Model model = model::build_model(board.urdf);

  // The target, chosen once; everything below talks to the Hardware interface only.
  std::unique_ptr<Hardware> hw;
  sim::SimHardware* sim_hw = nullptr;
  std::unique_ptr<estimator::BaseStateSource> base_source;
  if (target == "sim") {
    sim::SimParams params;
    const std::string start = args.get_choice("start", {"lying", "standing"});
    params.initial = start == "lying" ? sim::InitialState::kLying : sim::InitialState::kStanding;
    const std::string terrain = args.get("terrain");
    if (terrain == "flat") {
      params.terrain = sim::TerrainKind::kFlat;
    } else if (terrain == "single_pallet") {
      params.terrain = sim::TerrainKind::kSinglePallet;
    } else if (terrain == "double_pallet") {
      params.terrain = sim::TerrainKind::kDoublePallet;
    } else {
      throw UsageError("--terrain '" + terrain + "': expected flat, single_pallet or double_pallet");
    }
    if (args.has("pallet")) {
      const Eigen::Vector3d pose = parse_triple("pallet", args.get("pallet"));
      params.pallet = sim::PalletPose{pose[0], pose[1], pose[2]};
    }
    params.friction = friction;
    params.contact_stiffness = args.get_double("contact-stiffness", 1e3, 1e8);
    params.contact_damping = args.get_double("contact-damping", 0.0, 1e6);
    sim::DriveFaults faults;
    if (plan.silent_joint >= 0) faults.death_time_s[plan.silent_joint] = plan.silent_at_s;
    faults.garbage_frames = plan.garbage_frames;
    faults.reply_drop_rate = drop_rate;
    faults.reply_delay_ticks = static_cast<int>(args.get_int("reply-delay", 0, 8));
    auto s = std::make_unique<sim::SimHardware>(board, calib, params, faults, seed);
    sim_hw = s.get();
    if (plan.push_n != 0.0) {
      sim_hw->schedule_push(plan.push_at_s, Eigen::Vector3d(0.0, plan.push_n, 0.0), 0.2);
    }
    base_source = std::make_unique<sim::SimTruthBaseState>(*sim_hw);
    hw = std::move(s);
  } else {
    if (plan.silent_joint >= 0 || plan.garbage_frames || plan.push_n != 0.0 || drop_rate > 0.0 ||
        args.get("reply-delay") != "0") {
      throw UsageError("--fault, --drop-rate: fault injection exists on the sim target only");
    }
    if (use_wbc) {
      throw UsageError("--target robot: the whole-body controller needs the base state, and the "
                       "robot target has no state estimator yet; use --controller pd for stand");
    }
    hw = std::make_unique<RobotHardware>(board);
  }

  // The control thread's scheduling, as the board asks: always on the robot, on request in
  // simulation (a simulated run is faster than real time and would hog a CPU at high priority).
  core::RtResult rt;
  if (target == "robot" || args.flag_set("realtime")) {
    core::RtConfig rc;
    rc.priority = board.control_thread.priority;
    rc.cpu = board.control_thread.cpu;
    rc.lock_memory = true;
    rc.print_warnings = true;
    rt = core::setup_realtime(rc);
  }

  const std::string log_dir = make_log_dir(args.get("log-root"), scenario);
  can::CandumpWriter can_log(4 << 20);
  JointIo io(board, calib, *hw, &can_log);
  StandController controller(board, model);
  WbcBehaviour behaviour(model, wbc_params_for(board), motion);

  // The flat scenario plans before the loop starts (the planner thread's job once it exists):
  // TOWR formulation from the heuristic, then sampled at the control rate into a table.
  std::unique_ptr<PlanTable> plan_table;
  nlp::SolveResult plan_result;
  if (motion == Motion::kPlan) {
    const Eigen::Vector3d task_xyyaw = parse_triple("task", args.get("task"));
    const terrain::PalletPose no_pallet{0.0, 0.0, 0.0};
    const terrain::HeightMap map(terrain::TerrainKind::kFlat, no_pallet);
    // With the analytic costs: a feasibility-only plan is any point of the feasible set (it may
    // raise the base to the edge of the legs' reach); the costs make it one a robot can follow.
    nlp::ProblemSpec spec = nlp::scenario_spec(terrain::TerrainKind::kFlat, true);
    nlp::RobotParams robot = nlp::robot_params_from_board(board);
    if (args.has("box")) {
      // The box as given, in place of the board's capped by flat ground's spec.
      const Eigen::Vector3d box = parse_triple("box", args.get("box"));
      robot.box_half = box;
      spec.box_half_max.setZero();
    }
    nlp::Formulation problem(spec, robot, map);
    nlp::Task task;
    try {
      task = nlp::scenario_task(terrain::TerrainKind::kFlat, task_xyyaw, no_pallet);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--task: ") + e.what());
    }
    problem.set_task(task);
    Eigen::VectorXd x0(problem.num_variables());
    nlp::SolverOptions options;
    if (init == "learned") {
      // The built-in MLP's guess projected onto the constraints (stride plan --init learned).
      if (args.has("box")) throw UsageError("--init learned: the initializer was trained with the board's box, not --box");
      const learn::LearnedInitializer initializer = learn::LearnedInitializer::embedded(problem);
      initializer.guess(task_xyyaw, no_pallet, x0);
      options.project_only = true;
      options.projection_cost_weight = nlp::projection_cost_weight(problem.spec().env);
      // A projected plan costlier than the weights' threshold continues with the costs where
      // stride plan's --refine-above auto does so.
      options.refine_above_cost = initializer.refine_above_cost();
    } else {
      problem.heuristic(x0);
    }
    options.exact_hessian = nlp::costed_solve_uses_exact_hessian(problem.spec().env) && !options.project_only;
    nlp::Solver solver(problem, options);
    plan_result = solver.solve(x0);
    if (!json) {
      std::fprintf(stderr, "stride run: plan (%s init%s) %s after %d iterations in %.0f ms (violation %.1e, cost %.4g)\n",
                   init.c_str(), plan_result.refined ? ", refined" : "", nlp::status_name(plan_result.status), plan_result.iterations,
                   plan_result.solve_ms, plan_result.max_violation, plan_result.cost);
    }
    plan_table = std::make_unique<PlanTable>(problem, plan_result.x, 1.0 / board.control_rate_hz,
                                             Eigen::Vector3d::Zero(), 0.0, model.foot_radius[0]);
    behaviour.set_plan(plan_table.get());
  }

  const double rate = board.control_rate_hz;
  const double dt = 1.0 / rate;
  const long ticks = std::lround(duration * rate);
  // The CSV keeps at most ~200k rows: long runs are decimated rather than filling memory.
  const long decimation = std::max(1L, (ticks + 199'999) / 200'000);
  std::vector<Sample> samples;
  samples.reserve(static_cast<std::size_t>(ticks / decimation + 1));
  std::array<JointCommand, core::kNumJoints> commands{};
  Stage rx{"can_rx", {}}, control{"control", {}}, tx{"can_tx", {}}, tick_total{"tick", {}},
      wait{hw->target_name() == std::string("sim") ? "sim_step" : "wait", {}};
  auto per_stance = std::make_unique<StanceLatency>();

  // The logger thread drains the CAN log to disk; the control loop only appends to its ring.
  std::FILE* can_file = std::fopen((log_dir + "/can.log").c_str(), "w");
  if (!can_file) {
    throw std::runtime_error("cannot write " + log_dir + "/can.log: " + std::strerror(errno));
  }
  std::atomic<bool> logging{true};
  std::thread logger([&] {
    while (logging.load(std::memory_order_acquire)) {
      can_log.flush(can_file);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });

  std::uint64_t allocs_in_loop = 0, frees_in_loop = 0;
  std::int64_t missed_deadlines = 0;
  // Largest excursion beyond the board's (operating) and the URDF's (mechanical) joint limits.
  // The joint of a drive made silent is left out once it is dead: it is passive.
  double soft_excess = 0.0, hard_excess = 0.0;
  int worst_joint = -1;
  double pos_sq = 0.0, rot_sq = 0.0, trot_height_dev = 0.0;
  long tracked = 0;
  double wbc_start_s = -1.0;
  std::array<Eigen::Vector3d, model::kNumFeet> feet_at_wbc{};
  double foot_slip = 0.0;
  if (!json) {
    std::fprintf(stderr, "stride run: scenario %s on target %s (%s), %.1f s at %.0f Hz, log %s\n",
                 scenario.c_str(), hw->target_name(), controller_name.c_str(), duration, rate,
                 log_dir.c_str());
  }
  const double nominal_height = model::nominal_standing_configuration(model, board)[2];

  // Ticks a stale command may stand in for a missing base state or a failed QP.
  constexpr int kStaleTicks = 4;
  int no_base = 0, qp_failing = 0;
  std::array<JointCommand, core::kNumJoints> last_good{};
  const std::int64_t wall_start = core::now_ns();
  try {
    MotorModeGuard guard(io);
    estimator::BaseState base;
    for (long k = 0; k < ticks; ++k) {
      const double t = static_cast<double>(k) / rate;
      {
        core::AllocationScope scope;
        const std::int64_t t0 = core::now_ns();
        io.receive();
        const bool base_ok = base_source && base_source->read(&base);
        const std::int64_t t1 = core::now_ns();
        bool motor_mode = false;
        controller.update(t, io.state(), io.faulted(), static_cast<std::uint64_t>(k), commands,
                          &motor_mode);
        if (use_wbc && base_ok && controller.state() == ControlState::kStand &&
            t - controller.standing_since_s() >= 0.5) {
          behaviour.start(t, base, io.state());
          controller.hand_over();
          last_good = commands;  // the stand's hold: what a first failed solve falls back to
          wbc_start_s = t;
          if (sim_hw) {
            for (int leg = 0; leg < model::kNumFeet; ++leg) {
              feet_at_wbc[leg] = sim_hw->truth().foot_position(leg);
            }
          }
        }
        std::int64_t wbc_ns = -1;
        if (controller.state() == ControlState::kWbc) {
          // Without a base state, or with QPs failing, the last commands may stand for a few
          // ticks (a lost sample is no emergency); after that, DAMP.
          if (base_ok) {
            const std::int64_t w0 = core::now_ns();
            behaviour.update(t, dt, base, io.state(), commands);
            wbc_ns = core::now_ns() - w0;
            qp_failing = behaviour.output().ok() ? 0 : qp_failing + 1;
            if (qp_failing == 0) last_good = commands;
            no_base = 0;
          } else {
            ++no_base;
          }
          if (no_base > kStaleTicks) controller.fault(FaultKind::kNoBaseState, t, k);
          if (qp_failing > kStaleTicks) controller.fault(FaultKind::kControllerFailed, t, k);
          if (qp_failing > 0) commands = last_good;  // never send a failed solve's torques
        }
        controller.check_commands(t, static_cast<std::uint64_t>(k), io.state(), commands);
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
        if (wbc_ns >= 0) {
          const int nc = behaviour.stance_feet();
          per_stance->wbc[nc].record(wbc_ns);
          per_stance->tick[nc].record(t3 - t0);
          pos_sq += behaviour.position_error_m() * behaviour.position_error_m();
          rot_sq += behaviour.rotation_error_deg() * behaviour.rotation_error_deg();
          ++tracked;
        }

        if (k % decimation == 0) {
          Sample& s = samples.emplace_back();
          s.t = t;
          if (sim_hw) {
            const sim::World& w = sim_hw->truth();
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
          const bool in_wbc = controller.state() == ControlState::kWbc;
          for (int leg = 0; leg < model::kNumFeet; ++leg) {
            s.phase[leg] = in_wbc ? static_cast<std::uint8_t>(behaviour.contact_phase(leg)) : 255;
            for (int k = 0; k < 3; ++k) {
              s.force[leg][k] = in_wbc ? static_cast<float>(behaviour.output().force[leg][k]) : 0.0f;
            }
          }
        }
        allocs_in_loop += scope.count();
        frees_in_loop += scope.deallocation_count();
      }

      // Judging from the simulator's truth (reports only; the controllers never see it).
      if (sim_hw) {
        const sim::World& w = sim_hw->truth();
        const model::JointVector qt = w.joint_positions();
        for (int j = 0; j < core::kNumJoints; ++j) {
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
        if (wbc_start_s >= 0.0) {
          if (motion == Motion::kTrotInPlace) {
            trot_height_dev = std::max(trot_height_dev, std::abs(w.base_position().z() - nominal_height));
          }
          for (int leg = 0; leg < model::kNumFeet; ++leg) {
            if (motion == Motion::kTrotInPlace) break;  // feet leave the ground by design
            foot_slip = std::max(foot_slip,
                                 (w.foot_position(leg) - feet_at_wbc[leg]).head<2>().norm());
          }
        }
      }
      const std::int64_t t4 = core::now_ns();
      missed_deadlines += hw->wait_next_tick();
      wait.hist.record(core::now_ns() - t4);
    }
  } catch (...) {
    logging.store(false, std::memory_order_release);
    logger.join();
    can_log.flush(can_file);
    std::fclose(can_file);
    throw;
  }
  const double wall_s = (core::now_ns() - wall_start) / 1e9;
  logging.store(false, std::memory_order_release);
  logger.join();
  can_log.flush(can_file);
  std::fclose(can_file);

  {
    const std::string path = log_dir + "/run.csv";
    std::FILE* csv = std::fopen(path.c_str(), "w");
    if (!csv) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
    std::fprintf(csv, "t,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw");
    for (const char* kind : {"q_", "qd_", "tau_"}) {
      for (auto name : core::kJointNames) {
        std::fprintf(csv, ",%s%.*s", kind, static_cast<int>(name.size()), name.data());
      }
    }
    // Then each leg's contact phase in the whole-body controller: stance, swing, late (a planned
    // touchdown without ground: reaching down for it), or - outside WBC.
    std::fprintf(csv, ",state");
    for (auto leg : core::kLegNames) {
      std::fprintf(csv, ",phase_%.*s", static_cast<int>(leg.size()), leg.data());
    }
    // And the contact force the controller planned for each foot (world frame, N).
    for (auto leg : core::kLegNames) {
      for (const char* axis : {"x", "y", "z"}) {
        std::fprintf(csv, ",f_%.*s_%s", static_cast<int>(leg.size()), leg.data(), axis);
      }
    }
    std::fprintf(csv, "\n");
    for (const Sample& s : samples) {
      std::fprintf(csv, "%.4f", s.t);
      for (double b : s.base) std::fprintf(csv, ",%.6f", b);
      for (double v : s.q) std::fprintf(csv, ",%.6f", v);
      for (double v : s.qd) std::fprintf(csv, ",%.6f", v);
      for (double v : s.tau) std::fprintf(csv, ",%.4f", v);
      std::fprintf(csv, ",%s", to_string(static_cast<ControlState>(s.state)));
      for (std::uint8_t ph : s.phase) {
        std::fprintf(csv, ",%s", ph == 255 ? "-" : to_string(static_cast<ContactPhase>(ph)));
      }
      for (const auto& f : s.force) std::fprintf(csv, ",%.2f,%.2f,%.2f", f[0], f[1], f[2]);
      std::fprintf(csv, "\n");
    }
    std::fclose(csv);
  }
  if (plan_table) {
    // The reference the controller tracked, in the world, at 100 Hz.
    const std::string path = log_dir + "/plan.csv";
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
    std::fprintf(f, "t,base_x,base_y,base_z");
    for (auto leg : core::kLegNames) {
      const std::string l(leg);
      std::fprintf(f, ",%s_x,%s_y,%s_z,%s_fz,%s_contact", l.c_str(), l.c_str(), l.c_str(),
                   l.c_str(), l.c_str());
    }
    std::fprintf(f, "\n");
    for (double tp = 0.0; tp <= plan_table->duration() + 1e-9; tp += 0.01) {
      const PlanSample& p = plan_table->at(tp);
      std::fprintf(f, "%.2f,%.5f,%.5f,%.5f", tp, p.base_position.x(), p.base_position.y(),
                   p.base_position.z());
      for (int leg = 0; leg < model::kNumFeet; ++leg) {
        std::fprintf(f, ",%.5f,%.5f,%.5f,%.2f,%d", p.foot[leg].x(), p.foot[leg].y(),
                     p.foot[leg].z(), p.force[leg].z(), p.contact[leg] ? 1 : 0);
      }
      std::fprintf(f, "\n");
    }
    std::fclose(f);
  }
  const bool plotted = write_plot(log_dir);

  // The outcome: on the simulator judged from its truth; on the robot from the controller's state.
  double height = std::nan(""), drift = std::nan(""), tilt_deg = std::nan("");
  bool fell = false;
  if (sim_hw) {
    const sim::World& w = sim_hw->truth();
    height = w.base_position().z();
    const Sample* ref = nullptr;
    for (const Sample& s : samples) {
      const auto st = static_cast<ControlState>(s.state);
      if (st == ControlState::kStand || st == ControlState::kWbc) {
        ref = &s;
        break;
      }
    }
    if (ref) {
      drift = std::hypot(w.base_position().x() - ref->base[0], w.base_position().y() - ref->base[1]);
    }
    const Eigen::Matrix3d r = w.base_rotation();
    tilt_deg = std::acos(std::clamp(r(2, 2), -1.0, 1.0)) * 180.0 / M_PI;
    fell = tilt_deg > 45.0;
  }
  double goal_error = std::nan("");
  if (sim_hw && plan_table) {
    goal_error = (sim_hw->truth().base_position() - plan_table->goal()).head<2>().norm();
  }
  const double pos_rms = tracked ? std::sqrt(pos_sq / tracked) : std::nan("");
  const double rot_rms = tracked ? std::sqrt(rot_sq / tracked) : std::nan("");
  const CanCounters can = io.counters();
  const ControlState final_state = controller.state();
  const bool expect_damp = plan.silent_joint >= 0;
  const ControlState expected = expect_damp ? ControlState::kDamp
                                            : (use_wbc ? ControlState::kWbc : ControlState::kStand);
  std::string why;  // the first unmet criterion, for the report
  auto require = [&](bool ok, const char* what) {
    if (!ok && why.empty()) why = what;
  };
  require(core::allocation_hooks_linked(), "allocation hooks not linked: nothing was counted");
  require(allocs_in_loop == 0 && frees_in_loop == 0, "heap use in the control loop");
  require(final_state == expected, "final state is not the expected one");
  require(behaviour.qp_failures() == 0, "a whole-body QP failed");
  if (expect_damp) {
    bool detected = false;
    for (const Fault& f : controller.faults()) {
      detected |= f.kind == FaultKind::kDriveTimeout && f.joint == plan.silent_joint;
    }
    require(detected, "the silent drive was not reported");
  } else {
    require(controller.faults().empty(), "a fault was raised");
  }
  if (sim_hw) {
    require(!fell, "fell");
    require(soft_excess <= 0.01, "a joint went past the board's limit");
    require(hard_excess <= 0.01, "a joint went past its mechanical stop");
    if (!expect_damp) {
      require(std::abs(height - nominal_height) <= (motion == Motion::kTrotInPlace ? 0.03 : 0.02),
              "base height off nominal");
    }
    if (!expect_damp && motion == Motion::kSway) {
      require(pos_rms < 0.01, "sway position RMS error not below 1 cm");
      require(rot_rms < 1.0, "sway orientation RMS error not below 1 degree");
    }
    if (!expect_damp && motion == Motion::kTrotInPlace) {
      require(trot_height_dev <= 0.03, "trot base height left the 3 cm band");
    }
    if (!expect_damp && motion == Motion::kPlan) {
      require(plan_result.status == nlp::SolveStatus::kConverged, "the plan did not converge");
      require(goal_error <= 0.10, "the base ended more than 10 cm from the goal");
    }
    if (!expect_damp && motion == Motion::kStand && use_wbc) {
      require(foot_slip <= 0.02, "a foot moved: the stance was not held without a step");
    }
  }
  const bool success = why.empty();

  JsonWriter w;
  w.begin_object()
      .field("scenario", scenario)
      .field("target", hw->target_name())
      .field("controller", controller_name)
      .field("state_source", use_wbc && base_source ? base_source->name() : "none")
      .field("seed", static_cast<long>(seed))
      .field("success", success)
      .field("failure", why)
      .field("fell", fell)
      .field("duration_s", duration)
      .field("base_height_m", height)
      .field("nominal_height_m", nominal_height)
      .field("base_height_error_m", height - nominal_height)
      .field("base_drift_m", drift)
      .field("base_tilt_deg", tilt_deg)
      .field("base_pos_rms_m", pos_rms)
      .field("base_rot_rms_deg", rot_rms)
      .field("foot_slip_max_m", foot_slip)
      .field("goal_error_m", goal_error)
      .field("trot_height_deviation_m", trot_height_dev)
      .field("joint_limit_excess_rad", soft_excess)
      .field("joint_limit_worst", worst_joint >= 0 ? std::string(core::kJointNames[worst_joint])
                                                   : std::string())
      .field("joint_stop_excess_rad", hard_excess)
      .field("real_time_factor", duration / wall_s)
      .field("wall_s", wall_s)
      .field("missed_deadlines", static_cast<long>(missed_deadlines))
      .field("sim_solver_warnings", sim_hw ? static_cast<long>(sim_hw->truth().solver_warnings()) : 0L);
  w.key("realtime").begin_object()
      .field("sched_fifo", rt.fifo)
      .field("memory_locked", rt.locked)
      .field("pinned", rt.pinned)
      .end_object();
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
      .field("log_lines", static_cast<long>(can_log.lines_appended()))
      .field("log_lines_dropped", static_cast<long>(can_log.lines_dropped()))
      .end_object();
  w.key("latency_us").begin_object();
  for (const Stage* s : {&rx, &control, &tx, &tick_total, &wait}) write_latency(w, *s);
  w.end_object();
  w.key("wbc_latency").begin_array();
  for (int nc = 0; nc <= wbc::kMaxStance; ++nc) {
    for (int which = 0; which < 2; ++which) {
      const core::LatencyHistogram& h = which == 0 ? per_stance->wbc[nc] : per_stance->tick[nc];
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
  if (plan_table) {
    w.key("plan").begin_object()
        .field("init", init)
        .field("status", nlp::status_name(plan_result.status))
        .field("iterations", plan_result.iterations)
        .field("cost", plan_result.cost)
        .field("solve_ms", plan_result.solve_ms)
        .field("max_violation", plan_result.max_violation)
        .field("horizon_s", plan_table->duration())
        .end_object();
  }
  w.field("wbc_qp_failures", static_cast<long>(behaviour.qp_failures()))
      .field("early_touchdowns", static_cast<long>(behaviour.early_touchdowns()))
      .field("late_touchdowns", static_cast<long>(behaviour.late_touchdowns()))
      .field("slip_ticks", static_cast<long>(behaviour.slip_ticks()))
      .field("reach_limited_ticks", static_cast<long>(behaviour.reach_limited_ticks()))
      .field("base_lowered_ticks", static_cast<long>(behaviour.base_lowered_ticks()));
  w.field("heap_allocs_in_loop", static_cast<long>(allocs_in_loop))
      .field("heap_frees_in_loop", static_cast<long>(frees_in_loop))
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
    if (plan.silent_joint >= 0 && f.joint == plan.silent_joint) {
      w.field("injected_at_s", plan.silent_at_s)
          .field("detection_delay_ticks",
                 static_cast<long>(std::lround((f.detected_at_s - plan.silent_at_s) * rate)));
    }
    w.end_object();
  }
  w.end_array();
  w.field("log_dir", log_dir).field("plot", plotted ? log_dir + "/plot.png" : std::string());
  w.end_object();
  {
    const std::string path = log_dir + "/report.json";
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
    std::fprintf(f, "%s\n", w.str().c_str());
    std::fclose(f);
  }
  if (json) {
    std::printf("%s\n", w.str().c_str());
  } else {
    std::printf("%s: %s%s%s, final state %s, base height %.3f m (nominal %.3f), drift %.4f m\n",
                scenario.c_str(), success ? "success" : "FAILED (", why.c_str(),
                success ? "" : ")", to_string(final_state), height, nominal_height, drift);
    if (tracked) {
      std::printf("tracking RMS: base position %.4f m, orientation %.3f deg (state source %s)\n",
                  pos_rms, rot_rms, base_source ? base_source->name() : "none");
    }
    std::printf("real-time factor %.1f, heap allocations in loop %lu, CAN tx %lu rx %lu errors %lu\n",
                duration / wall_s, static_cast<unsigned long>(allocs_in_loop),
                static_cast<unsigned long>(can.frames_tx), static_cast<unsigned long>(can.frames_rx),
                static_cast<unsigned long>(can.errors()));
    std::printf("tick latency p50 %.1f us, p99 %.1f us, max %.1f us\n",
                tick_total.hist.p50_ns() / 1e3, tick_total.hist.p99_ns() / 1e3,
                tick_total.hist.max_ns() / 1e3);
    for (const Fault& f : controller.faults()) {
      std::printf("fault: %s %s at %.4f s\n", to_string(f.kind),
                  f.joint >= 0 ? std::string(core::kJointNames[f.joint]).c_str() : "",
                  f.detected_at_s);
    }
    std::printf("log: %s%s\n", log_dir.c_str(),
                plotted ? "" : " (no plot: gnuplot missing or failed, see plot.err)");
  }
  return success ? 0 : 1;
}

}  // namespace

int verb_run(int argc, char** argv) {
  Args args("stride run",
            "The main job: the control loop on a target, with a run report (JSON, CAN log in\n"
            "candump format, CSV, plot) in a new log directory. Exit 0 when the scenario succeeds.");
  args.option("scenario", "NAME", "what to do: stand, sway, trot_in_place, flat", "stand")
      .option("task", "X,Y,YAW", "flat: where the base starts relative to the goal", "-1.5,0,0")
      .option("init", "INIT", "flat plan's initial guess: heuristic or learned (built-in MLP)", "heuristic")
      .option("box", "X,Y,Z", "flat: half extents of the planner's kinematic box (experiment)")
      .option("controller", "wbc|pd", "after the stand-up: the whole-body controller or joint PD", "wbc")
      .option("target", "sim|robot", "the hardware to run on", "sim")
      .option("duration", "SECONDS", "how long to run", "12")
      .option("seed", "N", "simulation seed (noise, drops)", "1")
      .option("start", "lying|standing", "sim: the robot's initial pose", "lying")
      .option("board", "DIR", "board directory", "boards/anymal_c")
      .option("calib", "DIR", "calibration directory", "calib/anymal_c_sim")
      .option("fault", "SPEC",
              "sim: inject a fault (repeatable): drive-silent:JOINT@SECONDS, garbage-frames, "
              "push:FORCEN@SECONDS")
      .option("drop-rate", "P", "sim: probability that a drive's reply is lost", "0")
      .option("terrain", "NAME", "sim: flat, single_pallet, double_pallet", "flat")
      .option("pallet", "X,Y,YAW", "sim: pose of the (first) pallet")
      .option("friction", "MU", "sim: friction coefficient between feet and terrain", "0.8")
      .option("contact-stiffness", "N/M", "sim: contact spring per contact point", "100000")
      .option("contact-damping", "NS/M", "sim: contact damper per contact point", "2000")
      .option("reply-delay", "TICKS", "sim: drive replies leave this many periods late", "0")
      .flag("realtime", "sim: also ask for the board's real-time scheduling (always on the robot)")
      .option("log-root", "DIR", "where the run's log directory is made", "logs")
      .flag("json", "print the report as JSON on stdout");
  int code = 0;
  if (!args.parse(argc, argv, 2, code)) return code;
  return run(args);
}

}  // namespace stride::app
