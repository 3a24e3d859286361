// The run's recorder: called by the control loop after every tick, outside the tick's counted
// allocations, it keeps what the report and the CSV need: the joint states, the controller's state
// and contact phases, the tracking errors and, on the simulation target, the simulator's truth
// (base pose, joints against their limits, foot slip). The control code never sees the truth;
// this is the only place a run reads it.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <memory>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "stride/config/board.hpp"
#include "stride/control/control_loop.hpp"
#include "stride/estimator/evaluation.hpp"
#include "stride/estimator/sensor_log.hpp"
#include "stride/estimator/smoother.hpp"
#include "stride/model/model.hpp"

namespace stride::sim {
class World;
}

namespace stride::app {

// One row of run.csv.
struct RunSample {
  double t;
  double base[7];  // position, quaternion xyzw (simulator truth; NaN on the robot)
  double q[core::kNumJoints], qd[core::kNumJoints], tau[core::kNumJoints];
  std::uint8_t state;
  // Each leg's contact phase in the whole-body controller (wbc::ContactPhase; 255: not in WBC)
  // and the contact force it planned for the foot (world, N; zero in swing and outside WBC).
  std::uint8_t phase[model::kNumFeet];
  float force[model::kNumFeet][3];
  float est[3];  // the base position the controllers had (the estimator's; NaN without one)
};

struct RecorderConfig {
  std::int64_t ticks = 0;  // of operation and the stop after it, at most
  double collapsed_height_m = 0.3;  // the base below this while operating has collapsed
  bool judge_foot_slip = true;  // false where the feet leave the ground by design
  bool track_height = false;    // the largest deviation from the nominal height (trot in place)
  double nominal_height_m = 0.0;
  // A joint made passive by an injected fault is left out of the limit checks from this time on
  // (infinity: never).
  std::array<double, core::kNumJoints> passive_from_s = [] {
    std::array<double, core::kNumJoints> a{};
    a.fill(std::numeric_limits<double>::infinity());
    return a;
  }();
};

class RunRecorder final : public control::TickObserver {
 public:
  // truth: the simulator's world, or null on the robot. Allocates the samples (start-up).
  RunRecorder(const RecorderConfig& config, const config::Board& board, const model::Model& model,
              const sim::World* truth);

  void after_tick(const control::ControlLoop& loop) override;

  const std::vector<RunSample>& samples() const { return samples_; }
  // Largest excursion beyond the board's (operating) and the URDF's (mechanical) joint limits.
  double soft_excess() const { return soft_excess_; }
  double hard_excess() const { return hard_excess_; }
  int worst_joint() const { return worst_joint_; }
  // RMS of the whole-body controller's tracking errors over its ticks (NaN: none).
  double position_rms_m() const;
  double rotation_rms_deg() const;
  long tracked_ticks() const { return tracked_; }
  double trot_height_deviation_m() const { return trot_height_dev_; }
  double foot_slip_m() const { return foot_slip_; }
  // The simulator's truth when the operation ended (the controlled stop began), which the
  // scenario is judged by, and at the very end (after the stop).
  struct Pose {
    bool valid = false;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    std::array<Eigen::Vector3d, model::kNumFeet> feet{};  // foot centres, world
  };
  const Pose& at_operation_end() const { return at_end_of_operation_; }
  const Pose& at_end() const { return at_end_; }
  // The lowest base height while operating once the robot had stood (STAND, WBC, or DAMP after
  // standing), and whether it went below the collapsed height.
  double lowest_operating_height_m() const { return lowest_height_; }
  bool collapsed() const { return lowest_height_ < c_.collapsed_height_m; }
  // The largest base angular velocity (world, rad/s) while the whole-body controller operated.
  double peak_angular_velocity_rad_s() const { return peak_angular_velocity_; }

  // A joint whose drive goes silent from t_s on (a fault timed from the walk's start): not judged
  // against its limits from then on.
  void set_passive_from(int joint, double t_s) { c_.passive_from_s[joint] = t_s; }

  // run.csv: one row per kept sample. Throws std::runtime_error naming the file.
  void write_csv(const std::string& path) const;

  // The estimator against the simulator's truth while it ran and the robot operated, as
  // `stride replay` figures them (estimator/evaluation.hpp: aligned at the first sample, drift at
  // the last): the filter every tick (the controllers' estimate, the smoother's corrections in
  // it), and the smoother's newest keyframe after each solve, matched to the truth at its tick.
  // And the truth's largest horizontal slide of a foot on the ground within one stance (m; from
  // the tick the estimator's contact input says stance and the foot touches, while both hold).
  struct EstimatorErrors {
    estimator::ErrorFigures filter, smoother;
    double stance_slide_max_m = 0.0;
  };
  EstimatorErrors estimator_errors() const;
  // The raw sensor stream (imu.csv, joints.csv) for stride replay, when the estimator ran.
  void write_sensor_log(const std::string& dir) const;

 private:
  RecorderConfig c_;
  const config::Board& board_;
  const model::Model& model_;
  const sim::World* truth_;
  std::int64_t decimation_ = 1;
  std::vector<RunSample> samples_;
  double soft_excess_ = 0.0, hard_excess_ = 0.0;
  int worst_joint_ = -1;
  double pos_sq_ = 0.0, rot_sq_ = 0.0, trot_height_dev_ = 0.0, foot_slip_ = 0.0;
  long tracked_ = 0;
  bool wbc_started_ = false;
  bool stood_ = false;
  double lowest_height_ = std::numeric_limits<double>::infinity();
  double peak_angular_velocity_ = 0.0;
  // The estimator's errors, and the truth of the last ticks for the smoother's keyframes (which
  // come one solve late: a ring of kTruthTicks, the smoother's input ring's length).
  void judge_estimator(const control::StateEstimation& est, const estimator::BaseState& b, std::int64_t t_ns);
  struct TruthAt {
    std::int64_t t_ns = -1;
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  };
  static constexpr std::size_t kTruthTicks = estimator::FixedLagSmoother::kInputCapacity;
  estimator::ErrorAccumulator filter_errors_, smoother_errors_;
  std::vector<TruthAt> truth_ring_;
  std::size_t truth_next_ = 0;
  std::int64_t last_keyframe_ns_ = -1;
  std::array<bool, model::kNumFeet> was_stance_{};
  std::array<Eigen::Vector3d, model::kNumFeet> touchdown_{};
  double stance_slide_ = 0.0;
  std::unique_ptr<estimator::SensorLogWriter> sensor_log_;
  Pose at_end_of_operation_, at_end_;
  std::array<Eigen::Vector3d, model::kNumFeet> feet_at_wbc_{};
};

}  // namespace stride::app
