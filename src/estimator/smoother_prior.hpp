// The fixed-lag smoother's marginalization prior (private to the estimator module): what the
// keyframes and stance-foot landmarks that left the window knew about the ones still in it, as a
// linear Gaussian factor r = r0 + J (x - x0) on the window's oldest keyframe and the landmarks it
// shares with them (the Schur complement of the dropped variables, linearized at their last
// solution). Rotations are perturbed on the left (q = exp(d) q0, d in the world frame), so the
// first prior's tilt and yaw are the world's. See docs/estimator.md for why it replaced a fixed
// anchor.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <vector>

namespace stride::estimator::detail {

// A parameter block of the smoother and how the gauge (a translation of the world and a turn
// about its vertical) moves it: a point (keyframe position, landmark: 3), a rotation (quaternion x,
// y, z, w: 4, 3 in the tangent), a vector (velocity: 3) or neither (biases: 6).
struct PriorBlock {
  enum Kind { kPoint, kRotation, kVector, kBias };
  double* data = nullptr;
  int size = 0;
  Kind kind = kBias;
  bool quaternion() const { return kind == kRotation; }
  int tangent() const { return quaternion() ? 3 : size; }
};

// A factor touching the variables to marginalize, with its loss (may be null); not owned.
struct LinearizedFactor {
  const ceres::CostFunction* cost = nullptr;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> blocks;
};

class MarginalPrior {
 public:
  // A diagonal prior on `blocks` at their current values, one standard deviation per tangent
  // dimension (the gauge's directions left out, as marginalize() does).
  void reset(const std::vector<PriorBlock>& blocks, const Eigen::VectorXd& sigma);
  bool valid() const { return !blocks_.empty(); }
  bool constrains(const double* block) const;
  const std::vector<PriorBlock>& blocks() const { return blocks_; }
  // The prior as a Ceres cost over blocks() (the caller's problem owns it).
  ceres::CostFunction* cost_function() const;
  // Folds the factors (and this prior) into a prior on `keep` alone, `drop` marginalized, and takes
  // out what it says about the gauge (position and yaw: no measurement of the smoother's sees them;
  // the information a linearization gives them is spurious and would hold the yaw against the gyro
  // bias). Every block of the factors and of this prior must be in `drop` or `keep`. False (the
  // prior left as it was) when the factors cannot be evaluated.
  bool marginalize(const std::vector<LinearizedFactor>& factors, const std::vector<PriorBlock>& drop,
                   const std::vector<PriorBlock>& keep);

 private:
  // J <- J P, P the projection off the gauge's four directions at the blocks' values.
  void remove_gauge();

  std::vector<PriorBlock> blocks_;
  Eigen::VectorXd x0_;  // the blocks' values at the linearization, concatenated
  Eigen::MatrixXd sqrt_info_;
  Eigen::VectorXd r0_;
};

}  // namespace stride::estimator::detail
