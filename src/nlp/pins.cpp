// Replanning on the executed plan's time axis (Formulation::pin_prefix): which variables shape a
// plan before an instant, found from the trajectory queries' own terms, pinned by their bounds.
// docs/replanning.md has the design.
#include <algorithm>

#include "formulation_impl.hpp"

namespace stride::nlp {
namespace {

// Every variable with a non-zero term in q into `mark`.
void mark_terms(const Lin3& q, std::vector<std::uint8_t>& mark) {
  for (int i = 0; i < q.n; ++i) {
    if (!q.d[i].isZero(0.0)) mark[q.col[i]] = 1;
  }
}

}  // namespace

int Formulation::pin_prefix(const double* x, double t_h) {
  Impl& s = *impl_;
  if (!s.pinned) {
    s.xl_free = s.xl;
    s.xu_free = s.xu;
    s.gl_free = s.gl;
    s.gu_free = s.gu;
    s.pinned = true;
  } else {
    s.xl = s.xl_free;
    s.xu = s.xu_free;
    s.gl = s.gl_free;
    s.gu = s.gu_free;
  }
  s.load(x);
  std::vector<std::uint8_t> mark(s.n, 0);
  Lin3 q;
  // The base's and the feet's values and rates every 5 ms up to t_h and at t_h itself (a node
  // time: the base segment after it contributes nothing there).
  constexpr double kStep = 0.005;
  const int steps = static_cast<int>(std::ceil(t_h / kStep));
  for (int i = 0; i <= steps; ++i) {
    const double t = std::min(i * kStep, t_h);
    for (bool angular : {false, true}) {
      for (int order = 0; order < 2; ++order) {
        s.base(t, angular, order, q);
        mark_terms(q, mark);
      }
    }
    for (int f = 0; f < kNumFeet; ++f) {
      s.foot(f, t, q);
      mark_terms(q, mark);
    }
  }
  // A swing under way at t_h keeps its landing foothold: its path after t_h stays the one the
  // controller is following.
  for (int f = 0; f < kNumFeet; ++f) {
    const Impl::Phase& ph = s.phases[f][s.phase_of(f, t_h)];
    if (ph.stance || ph.next < 0) continue;
    for (int k = 0; k < 3; ++k) {
      const int v = s.slot(ph.next, k);
      if (v >= 0) mark[v] = 1;
    }
  }
  // The force nodes up to t_h; the one after t_h in the stance under way stays free, so that a
  // foot measured elsewhere than planned still has forces that balance the base after t_h (the
  // force reference before t_h is the past's).
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Impl::Phase& ph : s.phases[f]) {
      if (!ph.stance) continue;
      const double t0 = s.time_val[ph.t0], t1 = s.time_val[ph.t1];
      for (int i = 0; i < 4; ++i) {
        if (t0 + i / 3.0 * (t1 - t0) > t_h + 1e-9) continue;
        for (int k = 0; k < 6; ++k) {
          const int v = s.slot(ph.force[i], k);
          if (v >= 0) mark[v] = 1;
        }
      }
    }
  }
  int pinned = 0;
  for (int v = 0; v < s.n; ++v) {
    if (!mark[v]) continue;
    const double value = std::clamp(x[v], s.xl[v], s.xu[v]);
    s.xl[v] = s.xu[v] = value;
    ++pinned;
  }
  // A free switch time stays after t_h (a phase may not begin or end earlier than the hand-over).
  constexpr double kMargin = 0.02;
  for (size_t i = 0; i < s.time_var.size(); ++i) {
    const int v = s.time_var[i];
    if (v < 0 || mark[v]) continue;
    s.xl[v] = std::min(std::max(s.xl[v], t_h + kMargin), x[v]);
  }
  // A row of pinned variables only is a constant, and one whose base and feet are all pinned
  // concerns the past (its forces are the past's too): free, so that the past's rounding or a
  // foot measured off its plan cannot make the problem infeasible.
  // Which terms a row has at x: its Jacobian's non-zero values (the pattern also holds the
  // footholds of phases a switch time could move to that instant).
  std::vector<double> jac(s.cols.size());
  jacobian_values(x, jac.data());
  for (int r = 0; r < s.m; ++r) {
    bool all = true, motion = false, motion_pinned = true;
    for (int j = s.row_ptr[r]; j < s.row_ptr[r + 1]; ++j) {
      const int v = s.cols[j];
      all = all && mark[v] != 0;
      const VariableCategory c = s.category[v];
      if (jac[j] == 0.0 || c == VariableCategory::kForce || c == VariableCategory::kTiming) continue;
      motion = true;
      motion_pinned = motion_pinned && mark[v] != 0;
    }
    if (all || (motion && motion_pinned)) {
      s.gl[r] = -kInf;
      s.gu[r] = kInf;
    }
  }
  return pinned;
}

bool Formulation::pin_stance_foothold(int foot, double t, double t_h, const Eigen::Vector3d& p,
                                      double* x) {
  Impl& s = *impl_;
  if (!s.pinned) return false;
  s.load(x);
  const int phase = s.phase_of(foot, t);
  const Impl::Phase& ph = s.phases[foot][phase];
  if (!ph.stance || s.phase_of(foot, t_h) != phase) return false;
  for (int d = 0; d < 3; ++d) {
    const int v = s.slot(ph.foot_node, d);
    if (v < 0) continue;
    x[v] = p[d];
    s.xl[v] = s.xu[v] = p[d];
  }
  return true;
}

void Formulation::unpin() {
  Impl& s = *impl_;
  if (!s.pinned) return;
  s.xl = s.xl_free;
  s.xu = s.xu_free;
  s.gl = s.gl_free;
  s.gu = s.gu_free;
  s.pinned = false;
}

bool Formulation::pinned() const { return impl_->pinned; }

}  // namespace stride::nlp
