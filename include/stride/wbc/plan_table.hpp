// A plan as the whole-body controller reads it: the trajectory sampled at the control rate into
// storage of a fixed capacity, allocated once at start-up, so that the 400 Hz tick reads its
// reference without touching the NLP and without allocating, and a planner thread can fill one
// table while the controller reads another (core::TripleBuffer). The samples are in the world:
// base references for the base frame's origin, feet as foot centres, forces acting on the robot.
// The planner fills the samples (planner/plan_sampler.hpp); finish() derives the rest.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "stride/model/model.hpp"
#include "stride/terrain/terrain.hpp"

namespace stride::wbc {

struct PlanSample {
  Eigen::Vector3d base_position, base_velocity, base_acceleration;
  Eigen::Matrix3d base_rotation;
  Eigen::Vector3d angular_velocity, angular_acceleration;  // world
  std::array<Eigen::Vector3d, model::kNumFeet> foot, foot_velocity, foot_acceleration, force;
  std::array<bool, model::kNumFeet> contact{};
  std::array<double, model::kNumFeet> swing_progress{};  // 0..1 through the current swing
  // In a swing: where the foot lifted off and where it lands (the stances around it), and the
  // swing's duration (s); at rest otherwise.
  std::array<Eigen::Vector3d, model::kNumFeet> swing_from, swing_to;
  std::array<double, model::kNumFeet> swing_duration{};
};

class PlanTable {
 public:
  // The longest plan a table holds: the pallet walks are 5.5 s.
  static constexpr double kMaxDurationS = 8.0;

  // Storage for a plan of up to kMaxDurationS sampled every dt (s); allocates (start-up only).
  explicit PlanTable(double dt = 0.0025);

  // Filling, in this order: begin() with the plan's duration (false, and the table left empty,
  // when it does not fit), then every sample(k) for k < size() with its base pose and velocity,
  // angular velocity, feet, forces and contacts, then finish(). Never allocates.
  bool begin(double duration_s);
  PlanSample& sample(int k) { return samples_[k]; }
  // Accelerations and swing-foot velocities by central differences of the samples, each foot's
  // progress through its swings with their ends and durations, the goal; then the table is
  // ready to read.
  void finish();

  bool empty() const { return size_ == 0; }
  int size() const { return size_; }
  int capacity() const { return static_cast<int>(samples_.size()); }
  double dt() const { return dt_; }
  // The sample at time t since the plan's start (held at the ends). The table must not be empty.
  const PlanSample& at(double t) const;
  double duration() const { return duration_; }
  // Where the plan ends its base, in the world.
  const Eigen::Vector3d& goal() const { return goal_; }

  // The terrain the plan was made for: its kind and the pallet's pose as the planner had it (given,
  // or seen by the camera); the controller's feet walk on it. Set by the planner thread.
  void set_terrain(terrain::TerrainKind kind, const terrain::PalletPose& pallet) {
    kind_ = kind;
    pallet_ = pallet;
  }
  terrain::TerrainKind terrain_kind() const { return kind_; }
  const terrain::PalletPose& pallet() const { return pallet_; }

  // Which plan this is (the planner's request that made it) and, for a replan, the instant of
  // the plan in force from which it takes over (equal to it before; 0: a first plan).
  void set_origin(std::uint32_t id, double handover_s) {
    id_ = id;
    handover_s_ = handover_s;
  }
  std::uint32_t id() const { return id_; }
  double handover_s() const { return handover_s_; }

 private:
  std::uint32_t id_ = 0;
  double handover_s_ = 0.0;
  terrain::TerrainKind kind_ = terrain::TerrainKind::kFlat;
  terrain::PalletPose pallet_;
  std::vector<PlanSample> samples_;  // sized once, to the capacity
  int size_ = 0;
  double dt_ = 0.0, duration_ = 0.0;
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
};

}  // namespace stride::wbc
