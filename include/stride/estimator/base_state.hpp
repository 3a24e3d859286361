// The base state the controllers consume, and the interface that provides it. The state estimator
// (filter + fixed-lag smoother) implements it; until it exists, the simulation target offers a
// clearly named stand-in that passes the simulator's truth through (`sim_truth`), and every
// report names its source. On the robot target there is no stand-in: a controller that needs the
// base state refuses to start without a real estimator.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace stride::estimator {

struct BaseState {
  std::int64_t stamp_ns = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();            // world
  Eigen::Vector4d quaternion_xyzw{0.0, 0.0, 0.0, 1.0};           // world from base
  Eigen::Vector3d linear_velocity_base = Eigen::Vector3d::Zero();   // base frame (model's v)
  Eigen::Vector3d angular_velocity_base = Eigen::Vector3d::Zero();  // base frame
};

class BaseStateSource {
 public:
  virtual ~BaseStateSource() = default;
  // The latest estimate; false if there is none (yet). Real-time safe.
  virtual bool read(BaseState* out) = 0;
  // "sim_truth", "estimator", ...: what the reports print as state_source.
  virtual const char* name() const = 0;
};

}  // namespace stride::estimator
