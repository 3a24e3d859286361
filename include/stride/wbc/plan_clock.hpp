#pragma once
// A plan's clock slowed where its swings are too fast to follow: the plan's time against the
// controller's, so that no swing needs more than a set acceleration (docs/wbc.md, "The pallets").

#include <vector>

namespace stride::wbc {

class PlanTable;

class PlanClock {
 public:
  // Sized for PlanTable::kMaxDurationS on a grid of kGridS (allocates: start-up only).
  PlanClock();

  // From the plan: each swing of duration T whose ends lie d apart (3-D) gets the rate
  // min(1, T / sqrt(kQuinticPeak d / max_acceleration)), the rate a quintic across d needs to stay
  // under max_acceleration; the rate at a time is the smallest of the swings then and within
  // ramp_s, smoothed with a raised cosine of that half width. max_acceleration <= 0: rate 1.
  // Never allocates.
  void compute(const PlanTable& plan, double max_acceleration, double ramp_s);
  void clear() { n_ = 0; }

  // The plan's time at `elapsed` s of the controller's since the plan's start, and the rate
  // d(plan time)/d(elapsed) there with its derivative in plan time.
  struct Value {
    double t = 0.0, rate = 1.0, drate = 0.0;
  };
  Value at(double elapsed) const;
  // The inverse of at(): the controller's time since the plan's start at plan time t.
  double elapsed_at(double t) const;
  // The controller's time the whole plan takes (the plan's duration when never slowed).
  double span() const;
  double slowest() const { return slowest_; }

  static constexpr double kGridS = 0.01;
  static constexpr double kQuinticPeak = 5.7735;  // a quintic's peak acceleration: 10/sqrt(3) d/T^2

 private:
  double rate(int i) const { return rate_[i < 0 ? 0 : (i >= n_ ? n_ - 1 : i)]; }
  std::vector<double> raw_, envelope_, rate_, elapsed_;
  int n_ = 0;
  double duration_ = 0.0, slowest_ = 1.0;
};

}  // namespace stride::wbc
