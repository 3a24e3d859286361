#include "stride/wbc/plan_clock.hpp"

#include <algorithm>
#include <cmath>

#include "smooth_envelope.hpp"
#include "stride/wbc/plan_table.hpp"

namespace stride::wbc {

PlanClock::PlanClock() {
  const auto size = static_cast<std::size_t>(PlanTable::kMaxDurationS / kGridS) + 2;
  raw_.assign(size, 1.0);
  envelope_.assign(size, 1.0);
  rate_.assign(size, 1.0);
  elapsed_.assign(size, 0.0);
}

void PlanClock::compute(const PlanTable& plan, double max_acceleration, double ramp_s) {
  n_ = 0;
  slowest_ = 1.0;
  duration_ = plan.duration();
  if (plan.empty() || !(max_acceleration > 0.0)) return;
  n_ = std::min(static_cast<int>(raw_.size()), static_cast<int>(duration_ / kGridS) + 1);
  for (int i = 0; i < n_; ++i) raw_[i] = 1.0;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    for (int k = 0; k < n_;) {
      if (plan.at(k * kGridS).contact[leg]) {
        ++k;
        continue;
      }
      int e = k;
      while (e < n_ && !plan.at(e * kGridS).contact[leg]) ++e;
      const Eigen::Vector3d& from = plan.at((k - 1) * kGridS).foot[leg];  // held at the start
      const double d = (plan.at(e * kGridS).foot[leg] - from).norm();
      const double need = std::sqrt(kQuinticPeak * d / max_acceleration);
      const double r = std::clamp((e - k) * kGridS / need, 0.1, 1.0);
      for (int i = k; i < e; ++i) raw_[i] = std::min(raw_[i], r);
      k = e;
    }
  }
  const int w = std::max(1, static_cast<int>(std::lround(ramp_s / kGridS)));
  smooth_envelope(raw_.data(), envelope_.data(), rate_.data(), n_, w, false,
                  1.0);  // rate 1 before and after the plan
  for (int i = 0; i < n_; ++i) slowest_ = std::min(slowest_, rate_[i]);
  // The controller's time at each grid point: the integral of 1 / rate.
  elapsed_[0] = 0.0;
  for (int i = 1; i < n_; ++i) {
    elapsed_[i] = elapsed_[i - 1] + kGridS * 0.5 * (1.0 / rate_[i - 1] + 1.0 / rate_[i]);
  }
}

double PlanClock::span() const {
  if (n_ == 0) return duration_;
  return elapsed_[n_ - 1] + std::max(0.0, duration_ - (n_ - 1) * kGridS);
}

double PlanClock::elapsed_at(double t) const {
  if (n_ < 2 || t <= 0.0) return t;
  const double g = t / kGridS;
  const int i = static_cast<int>(g);
  if (i >= n_ - 1) return elapsed_[n_ - 1] + (t - (n_ - 1) * kGridS);
  const double f = g - i;
  return elapsed_[i] + f * (elapsed_[i + 1] - elapsed_[i]);
}

PlanClock::Value PlanClock::at(double elapsed) const {
  Value v;
  if (n_ < 2) {
    v.t = elapsed;
    return v;
  }
  if (elapsed <= 0.0) {
    v.t = elapsed;
    v.rate = rate(0);
    return v;
  }
  if (elapsed >= elapsed_[n_ - 1]) {
    v.t = (n_ - 1) * kGridS + (elapsed - elapsed_[n_ - 1]);
    return v;
  }
  const auto it = std::upper_bound(elapsed_.begin(), elapsed_.begin() + n_, elapsed);
  const int i = static_cast<int>(it - elapsed_.begin()) - 1;
  const double f = (elapsed - elapsed_[i]) / (elapsed_[i + 1] - elapsed_[i]);
  v.t = (i + f) * kGridS;
  v.rate = rate(i) + f * (rate(i + 1) - rate(i));
  v.drate = (rate(i + 1) - rate(i)) / kGridS;
  return v;
}

}  // namespace stride::wbc
