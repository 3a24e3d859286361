#pragma once
// The base posture that keeps a plan's stance legs within reach on steps: how far the base
// reference comes down below a plan's and how far it pitches with the ground under its feet, over
// the plan's clock (docs/wbc.md, "The pallets").

#include <array>
#include <vector>

#include <Eigen/Core>

#include "stride/model/model.hpp"

namespace stride::wbc {

class PlanTable;

class ReachProfile {
 public:
  // Sized for PlanTable::kMaxDurationS on a grid of kGridS (allocates: start-up only).
  ReachProfile();

  // From the plan: first the pitch (nose up positive, about the heading's lateral axis) of
  // pitch_gain times the slope between the front and the hind feet (each a stance foot or a
  // swing's blend of its two ends), at most max_pitch either way, smoothed with a raised cosine of
  // half width ramp_s; then at every grid point the lowering that brings each planned stance foot
  // within reach[leg] - margin_m of its HFE joint (hip[leg] in base axes, the plan's base pose
  // pitched so), at most max_m, each point's largest need within ramp_s either side, smoothed with
  // a raised cosine of that half width (so never below the need, and starting ramp_s before it).
  // Never allocates.
  void compute(const PlanTable& plan, const std::array<Eigen::Vector3d, model::kNumFeet>& hip,
               const std::array<double, model::kNumFeet>& reach, double margin_m, double max_m,
               double ramp_s, double pitch_gain = 0.0, double max_pitch = 0.0);
  void clear() { n_ = 0; }

  // The lowering (m, >= 0) and the pitch (rad, nose up) at t on the plan's clock with their first
  // two time derivatives.
  struct Value {
    double z = 0.0, dz = 0.0, ddz = 0.0;
    double pitch = 0.0, dpitch = 0.0, ddpitch = 0.0;
  };
  Value at(double t) const;
  double peak() const { return peak_; }
  double peak_pitch() const { return peak_pitch_; }  // the largest |pitch|

  // The lateral axis (world, horizontal) of a base's heading: pitching it nose up by p is the
  // rotation by -p about this axis.
  static Eigen::Vector3d lateral_axis(const Eigen::Matrix3d& base);

  static constexpr double kGridS = 0.01;

 private:
  std::vector<double> need_, envelope_, smooth_, slope_, pitch_;
  int n_ = 0;
  double peak_ = 0.0, peak_pitch_ = 0.0;
};

}  // namespace stride::wbc
