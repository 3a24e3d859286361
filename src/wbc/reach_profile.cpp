#include "stride/wbc/reach_profile.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "smooth_envelope.hpp"
#include "stride/wbc/plan_table.hpp"

namespace stride::wbc {

ReachProfile::ReachProfile() {
  const auto size = static_cast<std::size_t>(PlanTable::kMaxDurationS / kGridS) + 2;
  need_.assign(size, 0.0);
  envelope_.assign(size, 0.0);
  smooth_.assign(size, 0.0);
  slope_.assign(size, 0.0);
  pitch_.assign(size, 0.0);
}

Eigen::Vector3d ReachProfile::lateral_axis(const Eigen::Matrix3d& base) {
  const double yaw = std::atan2(base(1, 0), base(0, 0));
  return {-std::sin(yaw), std::cos(yaw), 0.0};
}

namespace {

// Where a foot stands or, in a swing, the blend of the swing's two ends by its progress.
double foot_height(const PlanSample& p, int leg) {
  if (p.contact[leg]) return p.foot[leg].z();
  const double s = std::clamp(p.swing_progress[leg], 0.0, 1.0);
  const double b = s * s * (3.0 - 2.0 * s);
  return p.swing_from[leg].z() + b * (p.swing_to[leg].z() - p.swing_from[leg].z());
}

Eigen::Vector2d foot_xy(const PlanSample& p, int leg) {
  if (p.contact[leg]) return p.foot[leg].head<2>();
  const double s = std::clamp(p.swing_progress[leg], 0.0, 1.0);
  return p.swing_from[leg].head<2>() + s * (p.swing_to[leg].head<2>() - p.swing_from[leg].head<2>());
}

}  // namespace

void ReachProfile::compute(const PlanTable& plan,
                           const std::array<Eigen::Vector3d, model::kNumFeet>& hip,
                           const std::array<double, model::kNumFeet>& reach, double margin_m,
                           double max_m, double ramp_s, double pitch_gain, double max_pitch) {
  n_ = 0;
  peak_ = 0.0;
  peak_pitch_ = 0.0;
  if (plan.empty()) return;
  n_ = std::min(static_cast<int>(need_.size()), static_cast<int>(plan.duration() / kGridS) + 1);
  const int w = std::max(1, static_cast<int>(std::lround(ramp_s / kGridS)));
  // The ground's slope along the heading between the front feet (legs 0, 1) and the hind (2, 3).
  for (int i = 0; i < n_; ++i) {
    const PlanSample& p = plan.at(i * kGridS);
    const Eigen::Vector2d heading = Eigen::Vector2d(p.base_rotation(0, 0), p.base_rotation(1, 0)).normalized();
    const double dz = 0.5 * (foot_height(p, 0) + foot_height(p, 1) - foot_height(p, 2) - foot_height(p, 3));
    const double dx = 0.5 * (foot_xy(p, 0) + foot_xy(p, 1) - foot_xy(p, 2) - foot_xy(p, 3)).dot(heading);
    slope_[i] = pitch_gain > 0.0
                    ? std::clamp(pitch_gain * std::atan2(dz, std::max(dx, 0.3)), -max_pitch, max_pitch)
                    : 0.0;
  }
  smooth_raised_cosine(slope_.data(), pitch_.data(), n_, w, std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < n_; ++i) {
    const PlanSample& p = plan.at(i * kGridS);
    const Eigen::Matrix3d rot =
        Eigen::AngleAxisd(-pitch_[i], lateral_axis(p.base_rotation)).toRotationMatrix() * p.base_rotation;
    peak_pitch_ = std::max(peak_pitch_, std::abs(pitch_[i]));
    double need = 0.0;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      if (!p.contact[leg]) continue;
      const Eigen::Vector3d h = p.base_position + rot * hip[leg];
      const Eigen::Vector3d d = h - p.foot[leg];
      const double r = reach[leg] - margin_m;
      const double xy2 = d.head<2>().squaredNorm();
      need = std::max(need, d.z() - std::sqrt(std::max(r * r - xy2, 0.0)));
    }
    need_[i] = std::clamp(need, 0.0, max_m);
  }
  smooth_envelope(need_.data(), envelope_.data(), smooth_.data(), n_, w, true,
                  std::numeric_limits<double>::quiet_NaN());  // the ends hold
  for (int i = 0; i < n_; ++i) peak_ = std::max(peak_, smooth_[i]);
}

ReachProfile::Value ReachProfile::at(double t) const {
  if (n_ == 0) return {};
  const double x = std::clamp(t / kGridS, 0.0, static_cast<double>(n_ - 1));
  const int i = std::min(static_cast<int>(x), std::max(n_ - 2, 0));
  const double f = x - i;
  auto s = [&](int k) { return smooth_[std::clamp(k, 0, n_ - 1)]; };
  auto a = [&](int k) { return pitch_[std::clamp(k, 0, n_ - 1)]; };
  Value v;
  v.z = n_ == 1 ? s(0) : s(i) + f * (s(i + 1) - s(i));
  v.pitch = n_ == 1 ? a(0) : a(i) + f * (a(i + 1) - a(i));
  if (t <= 0.0 || t >= (n_ - 1) * kGridS) return v;  // held at the ends
  const double h = kGridS;
  v.dz = (s(i + 1) - s(i)) / h;
  v.ddz = (s(i + 2) - s(i + 1) - s(i) + s(i - 1)) / (2.0 * h * h);
  v.dpitch = (a(i + 1) - a(i)) / h;
  v.ddpitch = (a(i + 2) - a(i + 1) - a(i) + a(i - 1)) / (2.0 * h * h);
  return v;
}

}  // namespace stride::wbc
