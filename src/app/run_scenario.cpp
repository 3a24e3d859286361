#include "stride/app/run_scenario.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include <Eigen/Geometry>

#include "stride/app/cli.hpp"
#include "stride/app/iface_option.hpp"
#include "stride/app/perception.hpp"
#include "stride/app/run_progress.hpp"
#include "stride/app/run_plots.hpp"
#include "stride/app/run_recorder.hpp"
#include "stride/app/walk_faults.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/control/control_loop.hpp"
#include "stride/control/state_estimation.hpp"
#include "stride/hal/imu_io.hpp"
#include "stride/control/supervisor.hpp"
#include "stride/control/watchdog.hpp"
#include "stride/core/clock.hpp"
#include "stride/core/rt_thread.hpp"
#include "stride/core/rusage.hpp"
#include "stride/hal/joint_io.hpp"
#include "stride/hal/robot_hardware.hpp"
#include "stride/model/algorithms.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/planner/plan_mailbox.hpp"
#include "stride/planner/planner.hpp"
#include "stride/sim/sim_hardware.hpp"
#include "stride/sim/sim_truth_base_state.hpp"
#include "stride/terrain/height_map.hpp"
#include "stride/wbc/behaviour.hpp"
#include "stride/wbc/plan_table.hpp"

namespace stride::app {
namespace {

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

// The reference the controller tracked, in the world, at 100 Hz.
void write_plan_csv(const std::string& path, const wbc::PlanTable& plan) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  std::fprintf(f, "t,base_x,base_y,base_z");
  for (auto leg : core::kLegNames) {
    const std::string l(leg);
    std::fprintf(f, ",%s_x,%s_y,%s_z,%s_fz,%s_contact", l.c_str(), l.c_str(), l.c_str(),
                 l.c_str(), l.c_str());
  }
  std::fprintf(f, "\n");
  for (double tp = 0.0; tp <= plan.duration() + 1e-9; tp += 0.01) {
    const wbc::PlanSample& p = plan.at(tp);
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

// The last resort: a run that ends without the controlled stop (an error thrown on the way out)
// still tells every drive to leave motor mode rather than hold its last command.
class MotorModeGuard {
 public:
  MotorModeGuard(hal::JointIo& io, const control::Supervisor& supervisor) : io_(io), supervisor_(supervisor) {}
  ~MotorModeGuard() {
    if (supervisor_.state() != control::ControlState::kOff) io_.send_special(can::CommandKind::kExitMotorMode);
  }

 private:
  hal::JointIo& io_;
  const control::Supervisor& supervisor_;
};

// SIGINT and SIGTERM begin the controlled stop: the handler only stores the signal's number,
// which the control loop reads at its next tick.
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void on_stop_signal(int signal) { g_stop_signal.store(signal, std::memory_order_release); }

void catch_stop_signals() {
  struct sigaction sa{};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

// The board's CPU for a thread, checked against this machine's before any thread is pinned.
void check_cpu(const config::Board& board, const config::ThreadConfig& thread, const char* name) {
  const long online = ::sysconf(_SC_NPROCESSORS_ONLN);
  if (thread.cpu >= online) {
    throw std::runtime_error(std::string("threads.") + name + ".cpu is " + std::to_string(thread.cpu) + " in " +
                             board.file.string() + ", but this computer has " + std::to_string(online) +
                             " CPUs (0.." + std::to_string(online - 1) + ")");
  }
}

// Drains the CAN log to a file on its own thread; the control loop only appends to its ring.
class CanLogWriter {
 public:
  CanLogWriter(can::CandumpWriter& log, const std::string& path) : log_(log) {
    file_ = std::fopen(path.c_str(), "w");
    if (!file_) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
    thread_ = std::thread([this] {
      while (running_.load(std::memory_order_acquire)) {
        log_.flush(file_);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    });
  }
  ~CanLogWriter() { stop(); }
  // Stops the thread, writes what is left and closes the file.
  void stop() {
    if (!file_) return;
    running_.store(false, std::memory_order_release);
    thread_.join();
    log_.flush(file_);
    std::fclose(file_);
    file_ = nullptr;
  }

 private:
  can::CandumpWriter& log_;
  std::FILE* file_ = nullptr;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

// The simulation target as the spec asks, the robot placed at `start` (x, y, yaw of its base).
std::unique_ptr<sim::SimHardware> make_sim(const RunSpec& spec, const config::Board& board,
                                           const config::Calibration& calib, const Eigen::Vector3d& start) {
  sim::SimParams params;
  params.initial = spec.start_lying ? sim::InitialState::kLying : sim::InitialState::kStanding;
  params.terrain = spec.terrain;
  params.start_x = start.x();
  params.start_y = start.y();
  params.start_yaw = start.z();
  params.friction = spec.friction;
  params.contact_stiffness = spec.contact_stiffness;
  params.contact_damping = spec.contact_damping;
  sim::DriveFaults faults;
  // Faults timed from the walk's start are scheduled during the run (WalkFaults).
  for (const FaultPlan::Silent& silent : spec.faults.silent) {
    if (!silent.at.from_walk) faults.death_time_s[silent.joint] = silent.at.s;
  }
  faults.garbage_frames = spec.faults.garbage_frames;
  faults.reply_drop_rate = spec.drop_rate;
  faults.reply_delay_ticks = spec.reply_delay_ticks;
  auto hw = std::make_unique<sim::SimHardware>(board, calib, params, faults, spec.seed);
  for (const FaultPlan::Push& push : spec.faults.pushes) {
    if (!push.at.from_walk) hw->schedule_push(push.at.s, Eigen::Vector3d(0.0, push.force_n, 0.0), 0.2);
  }
  if (spec.faults.stall_s > 0.0 && !spec.faults.stall_at.from_walk) hw->schedule_stall(spec.faults.stall_at.s, spec.faults.stall_s);
  if (spec.faults.imu_silent && !spec.faults.imu_silent_at.from_walk) hw->schedule_imu_silence(spec.faults.imu_silent_at.s);
  return hw;
}

// The planner of a planned walk: the task, the initializer, the costs on (a feasibility-only
// plan is any point of the feasible set, which may raise the base to the edge of the legs'
// reach; the costs make it one a robot can follow), the cap on its iterations.
planner::PlannerConfig planner_config_for(const RunSpec& spec, bool realtime) {
  planner::PlannerConfig c;
  // A replan must answer before its hand-over, 0.2 s or more ahead; in lockstep the loop waits
  // for it, and a wall-time cap would make runs depend on the machine (docs/replanning.md).
  if (realtime) c.replan_time_limit_s = 0.15;
  c.env = spec.plan_env;
  // Flat ground's plan is placed where the robot stands; a pallet's is planned in the world, with
  // the pallet as given, or (apriltag) where the perception thread sees it, which it tells with
  // its request (until then the planner holds the default pose).
  c.pallet = spec.pallets() ? (spec.obstacle_source == "given" ? spec.terrain.pallet : terrain::PalletPose{})
                            : terrain::PalletPose{0.0, 0.0, 0.0};
  c.init = spec.init;
  c.variant = spec.variant;
  c.box_half = spec.box;
  if (spec.iterations) c.max_iter = *spec.iterations;
  if (spec.replan_iterations) c.replan_max_iter = *spec.replan_iterations;
  return c;
}

// The planner, the mailbox its plans travel in and the thread that fills it; empty without a plan.
struct PlannedWalk {
  std::unique_ptr<planner::Planner> planner;
  std::unique_ptr<planner::PlanMailbox> mailbox;
  std::unique_ptr<planner::PlannerThread> thread;
};

// Builds the planner, checks the task, and asks the thread for the plan; with `realtime` the
// thread takes the board's planner priority and CPU.
PlannedWalk start_planning(const RunSpec& spec, const config::Board& board, const model::Model& model,
                           const planner::Placement& placement, bool realtime) {
  PlannedWalk walk;
  const std::string init = planner::init_name(spec.init);
  try {
    walk.planner = std::make_unique<planner::Planner>(planner_config_for(spec, realtime), nlp::robot_params_from_board(board));
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--init ") + init + (spec.box ? " --box: " : ": ") + e.what());
  }
  try {
    if (spec.obstacle_source == "given") walk.planner->set_task(spec.task);  // checked before anything moves
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--task: ") + e.what());
  }
  walk.mailbox = std::make_unique<planner::PlanMailbox>(1.0 / board.control_rate_hz);
  core::RtConfig rt;
  if (realtime) {
    rt.priority = board.planner_thread.priority;
    rt.cpu = board.planner_thread.cpu;
  }
  planner::ThreadOptions options;
  options.rt = rt;
  // With --iterations the capped plan is walked whatever it is: that is what the cap asks for.
  options.publish_unconverged = spec.iterations.has_value();
  walk.thread = std::make_unique<planner::PlannerThread>(*walk.planner, *walk.mailbox, placement, options);
  // Seen with the camera: the perception thread asks once it has seen the pallet.
  if (spec.obstacle_source == "given") walk.thread->request(spec.task);
  return walk;
}

// The robot target's start refuses to go on without the IMU: a sample within 0.5 s.
void wait_for_imu(hal::Hardware& hw, const config::Board& board) {
  hal::ImuIo probe(board, hw, nullptr);
  const std::int64_t until = core::now_ns() + 500'000'000;
  while (core::now_ns() < until) {
    probe.receive();
    if (probe.has_sample()) return;
    core::sleep_until_ns(core::now_ns() + 2'500'000);
  }
  throw std::runtime_error("robot target: the IMU on " + board.imu.can.interface +
                           " sent no sample in 0.5 s; the whole-body controller needs it (check its wiring and "
                           "board.yaml's imu.can), or run --controller pd");
}

// The control thread's scheduling, as the board asks: always on the robot, on request in
// simulation (a simulated run is faster than real time and would hog a CPU at high priority).
// On the robot what is not granted is a start-up error unless --allow-non-realtime.
core::RtResult setup_control_thread(const RunSpec& spec, const config::Board& board, bool robot, bool planner) {
  check_cpu(board, board.control_thread, "control");
  if (planner) check_cpu(board, board.planner_thread, "planner");
  core::RtConfig rc;
  rc.priority = board.control_thread.priority;
  rc.cpu = board.control_thread.cpu;
  rc.lock_memory = true;
  rc.print_warnings = !(robot && !spec.allow_non_realtime) && !spec.quiet;
  const core::RtResult rt = core::setup_realtime(rc);
  if (robot && !rt.all_granted && !spec.allow_non_realtime) {
    throw std::runtime_error("robot target: the control thread's real-time set-up was not granted:\n" + rt.message +
                             "run it as the stride service (LimitRTPRIO, LimitMEMLOCK) or as root; "
                             "--allow-non-realtime runs it anyway, and the report says so");
  }
  return rt;
}

control::LoopConfig loop_config_for(const RunSpec& spec, const config::Board& board, bool lockstep, bool robot) {
  control::LoopConfig c;
  c.rate_hz = board.control_rate_hz;
  c.use_wbc = spec.use_wbc();
  c.needs_plan = spec.planned;
  // In lockstep simulation the loop waits for the plan at the hand-over, so a run does not depend
  // on how fast this machine plans (docs/architecture.md); with --realtime, as on the robot, not.
  c.wait_for_plan = lockstep;
  c.replan_hz = spec.planned ? spec.replan_hz : 0.0;
  c.tick_budget_ns = static_cast<std::int64_t>(board.safety.tick_budget_us * 1e3);
  // On the robot a run of missed deadlines is a fault; in simulation they are counted only.
  c.deadline_misses_fault = robot ? board.safety.deadline_misses_fault : 0;
  if (spec.catch_signals) c.stop_signal = &g_stop_signal;
  const control::SupervisorParams sp = control::Supervisor::params_for(board);
  c.max_stop_s = sp.stop_lowering_s + sp.settle_max_s + 1.0;
  return c;
}

// Seeing the pallet (--obstacle-source apriltag): the target's camera (the simulator's renderer,
// or the robot's through V4L2), the history of base poses the loop's observer fills, and the
// perception thread, which asks for the plan.
struct Seeing {
  std::unique_ptr<vision::CameraModel> camera;
  std::unique_ptr<Perception> perception;
};

Seeing start_seeing(const RunSpec& spec, const config::Board& board, const config::Calibration& calib,
                    const model::Model& model, hal::Hardware& hw, const BasePoseHistory& history,
                    planner::PlannerThread* planner, bool realtime) {
  Seeing s;
  PerceptionConfig pc;
  if (auto* sim_hw = dynamic_cast<sim::SimHardware*>(&hw)) {
    // The camera sees the pallet where it is; the planner learns it only from the camera's frames.
    sim_hw->attach_camera(calib, spec.terrain, sim::camera_params(board, spec.seed), !realtime);
    pc.on_exit = [sim_hw] { sim_hw->camera()->stop(); };
  } else if (auto* robot_hw = dynamic_cast<hal::RobotHardware*>(&hw)) {
    hal::V4l2Settings v;
    v.device = board.camera.device;
    v.pixel_format = board.camera.pixel_format;
    v.buffers = board.camera.buffers;
    v.width = calib.camera.image_width;
    v.height = calib.camera.image_height;
    v.rate_hz = board.camera.rate_hz;
    v.exposure_ms = board.camera.exposure_ms;
    robot_hw->open_camera(v);
  }
  s.camera = std::make_unique<vision::CameraModel>(calib.camera);
  pc.env = spec.plan_env;
  pc.tags = spec.terrain.tag_set();
  pc.pose_max_age_s = board.camera.pose_max_age_s;
  pc.com_in_base = nlp::robot_params_from_board(board).com_in_base;
  pc.foot_radius = model.foot_radius[0];
  pc.save_raw_frames = spec.save_frames;
  pc.first_sighting_error_m = spec.sighting_error_m;
  pc.first_sighting_error_rad = spec.sighting_error_deg * M_PI / 180.0;
  if (realtime) {
    check_cpu(board, board.perception_thread, "perception");
    pc.rt.priority = board.perception_thread.priority;
    pc.rt.cpu = board.perception_thread.cpu;
  }
  s.perception = std::make_unique<Perception>(pc, hw, *s.camera, vision::camera_in_base(calib), history, planner);
  return s;
}


// The whole-body controller's base state: the estimator (its smoother on the board's smoother
// thread where real-time), or the simulator's truth for diagnosis.
std::unique_ptr<control::StateEstimation> start_estimation(const RunSpec& spec, const config::Board& board,
                                                           const config::Calibration& calib, const model::Model& model,
                                                           hal::Hardware& hw, can::CandumpWriter& can_log,
                                                           const Eigen::Vector3d& start, bool realtime, bool robot,
                                                           bool lockstep) {
  if (!spec.use_wbc() || spec.state_source != "estimator") return nullptr;
  core::RtConfig smoother_rt;
  if (realtime) {
    smoother_rt.priority = board.smoother_thread.priority;
    smoother_rt.cpu = board.smoother_thread.cpu;
  }
  auto estimation = std::make_unique<control::StateEstimation>(board, calib, model, hw, &can_log, start, spec.smoother,
                                                               &smoother_rt, lockstep);
  if (robot) wait_for_imu(hw, board);
  return estimation;
}

RecorderConfig recorder_config_for(const RunSpec& spec, const config::Board& board, std::int64_t ticks,
                                   double nominal_height_m) {
  RecorderConfig rc;
  rc.ticks = ticks;
  rc.collapsed_height_m = board.safety.collapsed_height_m;
  rc.judge_foot_slip = spec.motion != wbc::Motion::kTrotInPlace;
  rc.track_height = spec.motion == wbc::Motion::kTrotInPlace;
  rc.nominal_height_m = nominal_height_m;
  for (const FaultPlan::Silent& silent : spec.faults.silent) {
    if (!silent.at.from_walk) rc.passive_from_s[silent.joint] = silent.at.s;
  }
  return rc;
}

// The run directory's files but the report: run.csv, the sensor log, plan.csv, the kept camera
// frames (their names into `frames`) and plot.png; whether the plot was drawn.
bool write_run_files(const RunSpec& spec, const std::string& log_dir, const RunRecorder& recorder,
                     const wbc::PlanTable* walked, const std::optional<terrain::PalletPose>& planned_pallet,
                     const Seeing& seeing, std::vector<std::string>* frames) {
  recorder.write_csv(log_dir + "/run.csv");
  recorder.write_sensor_log(log_dir);
  if (walked) write_plan_csv(log_dir + "/plan.csv", *walked);
  if (seeing.perception) {
    *frames = write_kept_frames(*seeing.perception, *seeing.camera, spec.terrain.tag_set(), log_dir + "/frames");
  }
  const std::optional<terrain::Terrain> drawn = spec.terrain.kind != terrain::TerrainKind::kFlat
                                                    ? std::optional<terrain::Terrain>(spec.terrain)
                                                    : std::nullopt;
  // Where the robot saw the pallet: the pose its walked plan was made for.
  std::optional<terrain::Terrain> seen;
  if (seeing.perception && walked && planned_pallet) {
    seen = spec.terrain;
    seen->pallet = *planned_pallet;
  }
  return write_run_plot(log_dir, walked != nullptr, drawn, seen);
}

void write_text_file(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  std::fprintf(f, "%s\n", text.c_str());
  std::fclose(f);
}


}  // namespace

RunResult run_scenario(const RunSpec& spec) {
  // From the start: a signal during the start-up (loading, planning) stops the run at its first
  // tick, through the same controlled stop.
  if (spec.catch_signals) catch_stop_signals();
  config::Board board = config::load_board(resolve_data_path(spec.board_dir));
  if (!spec.iface.empty()) set_interfaces(spec.iface, &board);
  const config::Calibration calib = config::load_calibration(resolve_data_path(spec.calib_dir));
  const model::Model model = model::build_model(board.urdf);
  const bool robot = spec.target == "robot";
  const double rate = board.control_rate_hz;

  // Where the robot starts and where its plan is put: flat ground's plan starts where the robot
  // stands (the origin); a pallet's task says where the robot starts in front of the pallet, so
  // the robot starts there and its plan is the world's.
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  planner::Placement placement{Eigen::Vector3d::Zero(), 0.0, model.foot_radius[0]};
  if (spec.pallets()) {
    const nlp::Task task = nlp::scenario_task(spec.plan_env, spec.task, spec.terrain.pallet);
    // The task starts the CoM; the base origin sits -R c from it.
    const nlp::RobotParams rp = nlp::robot_params_from_board(board);
    const Eigen::Vector2d c = Eigen::Rotation2Dd(task.start.z()) * rp.com_in_base.head<2>();
    start = Eigen::Vector3d(task.start.x() - c.x(), task.start.y() - c.y(), task.start.z());
    placement.robot_position = Eigen::Vector3d(task.start.x(), task.start.y(), 0.0);
    placement.robot_yaw = task.start.z();
  }

  // The target, chosen once; everything below talks to the hardware interface only.
  std::unique_ptr<hal::Hardware> hw;
  sim::SimHardware* sim_hw = nullptr;
  std::unique_ptr<sim::SimTruthBaseState> sim_truth;
  if (!robot) {
    auto s = make_sim(spec, board, calib, start);
    sim_hw = s.get();
    if (spec.use_wbc() && spec.state_source == "sim_truth") sim_truth = std::make_unique<sim::SimTruthBaseState>(*sim_hw);
    hw = std::move(s);
  } else {
    hw = std::make_unique<hal::RobotHardware>(board);
  }

  // A planned walk: the planner and its thread, which plans while the robot stands up.
  const bool realtime = robot || spec.realtime;
  PlannedWalk walk;
  if (spec.planned) walk = start_planning(spec, board, model, placement, realtime);
  core::RtResult rt;
  if (realtime) rt = setup_control_thread(spec, board, robot, walk.thread != nullptr);
  if (sim_hw && spec.realtime) sim_hw->pace_to_wall_clock();

  // No log root (stride eval's many runs): no run directory, the report is returned only.
  const bool files = !spec.log_root.empty();
  const std::string log_dir = files ? make_log_dir(spec.log_root, spec.scenario) : std::string();
  can::CandumpWriter can_log(4 << 20);
  hal::JointIo io(board, calib, *hw, &can_log);
  control::Supervisor supervisor(board, model, control::Supervisor::params_for(board));
  wbc::Behaviour behaviour(model, wbc::wbc_params_for(board), spec.motion);
  // The feet walk on the terrain (touchdowns on a box, swings over its edges): the scenario's
  // until a plan comes, then the one the plan was made for (the pallet where it was seen).
  const terrain::HeightMap ground(spec.terrain.kind, spec.terrain.pallet);
  behaviour.set_terrain(&ground);
  const bool lockstep = sim_hw && !realtime;
  const control::LoopConfig loop_config = loop_config_for(spec, board, lockstep, robot);
  std::unique_ptr<control::StateEstimation> estimation =
      start_estimation(spec, board, calib, model, *hw, can_log, start, realtime, robot, lockstep);
  estimator::BaseStateSource* base_source =
      estimation ? static_cast<estimator::BaseStateSource*>(estimation.get()) : sim_truth.get();
  auto loop = std::make_unique<control::ControlLoop>(loop_config, *hw, io, supervisor, base_source, &behaviour,
                                                     walk.mailbox.get(), estimation.get());
  // The base's pose after each tick, for the perception thread and the terminal's progress lines.
  BasePoseHistory history(*hw);
  Seeing seeing;
  if (spec.obstacle_source == "apriltag") {
    seeing = start_seeing(spec, board, calib, model, *hw, history, walk.thread.get(), realtime);
  }

  const std::int64_t ticks = std::lround(spec.duration_s * rate);
  const double nominal_height = model::nominal_standing_configuration(model, board)[2];
  RunRecorder recorder(recorder_config_for(spec, board, ticks + std::lround(loop_config.max_stop_s * rate) + 1,
                                           nominal_height),
                       board, model, sim_hw ? &sim_hw->truth() : nullptr);
  // The history is written after each tick only where something reads it.
  std::unique_ptr<WalkFaults> walk_faults;
  if (sim_hw && spec.faults.any_from_walk()) walk_faults = std::make_unique<WalkFaults>(spec.faults, *sim_hw, recorder);
  TickObservers observers{&recorder, seeing.perception || !spec.quiet ? &history : nullptr, walk_faults.get()};

  if (!spec.quiet) {
    std::fprintf(stderr, "stride run: scenario %s on target %s (%s), %.1f s at %.0f Hz, log %s\n",
                 spec.scenario.c_str(), hw->target_name(), spec.controller.c_str(), spec.duration_s, rate,
                 log_dir.c_str());
  }
  const std::int64_t wall_start = core::now_ns();
  core::PageFaults loop_faults;
  {
    std::unique_ptr<CanLogWriter> can_writer;
    if (files) can_writer = std::make_unique<CanLogWriter>(can_log, log_dir + "/can.log");
    MotorModeGuard guard(io, supervisor);
    // The watchdog where ticks keep the wall clock's periods: the robot, and --realtime.
    std::unique_ptr<control::Watchdog> watchdog;
    if (realtime) {
      watchdog = std::make_unique<control::Watchdog>(*loop, static_cast<std::int64_t>(board.safety.watchdog_ms * 1e6));
    }
    std::unique_ptr<RunProgress> progress;
    if (!spec.quiet) progress = std::make_unique<RunProgress>(history, seeing.perception.get(), walk.thread.get());
    const core::PageFaults faults_before = core::thread_page_faults();
    loop->run(ticks, &observers);
    loop_faults = core::thread_page_faults() - faults_before;
  }
  const double wall_s = (core::now_ns() - wall_start) / 1e9;
  const double end_s = static_cast<double>(hw->now_ns()) * 1e-9;
  PerceptionSummary seen;
  if (seeing.perception) {
    seeing.perception->stop();  // its on_exit stops the simulator's camera
    seen = seeing.perception->summary();
  }
  RunResult result;
  result.log_dir = log_dir;
  if (walk.thread) result.plan = walk.thread->last_outcome();
  planner::ReplanStats replans;
  if (walk.thread) replans = walk.thread->replan_stats();

  const bool walked_plan = loop->has_plan();
  std::vector<std::string> frame_files;
  const std::optional<terrain::PalletPose> planned_pallet =
      result.plan.request != 0 ? std::optional<terrain::PalletPose>(result.plan.pallet) : std::nullopt;
  const bool plotted = files && write_run_files(spec, log_dir, recorder, walked_plan ? &walk.mailbox->plan() : nullptr,
                                                planned_pallet, seeing, &frame_files);

  RunFacts facts;
  facts.spec = &spec;
  facts.scenario = spec.scenario;
  facts.controller = spec.controller;
  facts.init = planner::init_name(spec.init);
  facts.log_dir = log_dir;
  facts.motion = spec.motion;
  facts.use_wbc = spec.use_wbc();
  facts.seed = spec.seed;
  facts.duration_s = spec.duration_s;
  facts.rate_hz = rate;
  facts.wall_s = wall_s;
  facts.nominal_height_m = nominal_height;
  facts.faults = spec.faults;
  facts.walk_start_s = behaviour.walk_start_s();
  facts.board = &board;
  facts.hw = hw.get();
  facts.loop = loop.get();
  facts.recorder = &recorder;
  facts.can_log = &can_log;
  facts.base_source = base_source;
  facts.truth = sim_hw ? &sim_hw->truth() : nullptr;
  facts.plan = walk.thread ? &result.plan : nullptr;
  facts.walked_plan = walked_plan ? &walk.mailbox->plan() : nullptr;
  facts.replans = walk.thread ? &replans : nullptr;
  facts.realtime = rt;
  facts.operation_end_state = supervisor.stopping() ? supervisor.stop().from : supervisor.state();
  if (walk.thread) facts.planner_realtime = walk.thread->realtime();
  facts.loop_page_faults = loop_faults;
  facts.peak_rss_kb = core::peak_rss_kb();
  facts.plotted = plotted;
  if (seeing.perception) {
    facts.perception = &seen;
    facts.camera = hw->camera_counters();
    facts.end_s = end_s;
    facts.frame_files = frame_files;
  }
  result.verdict = judge(facts);
  result.report_json = report_json(facts, result.verdict);
  if (files) write_text_file(log_dir + "/report.json", result.report_json);
  if (!spec.quiet) print_summary(facts, result.verdict);
  // Stopped by a signal: the shell's convention, 128 + the signal's number (130 SIGINT, 143
  // SIGTERM), after the whole run directory is written.
  if (supervisor.stop().reason == control::StopReason::kSignal) {
    result.exit_code = 128 + supervisor.stop().signal;
  } else {
    result.exit_code = result.verdict.success ? 0 : 1;
  }
  return result;
}

}  // namespace stride::app
