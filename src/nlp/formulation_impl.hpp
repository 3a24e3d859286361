// The private side of Formulation, shared by the files that implement it: the variable layout
// (nodes of 6 slots, time slots, phases), the trajectory queries that turn it into 3-vector
// quantities with their derivatives (Lin3), the Jacobian's dense accumulator, and the parts each
// file defines: layout.cpp (variables, bounds, rows, pattern), constraints.cpp (row values and
// Jacobian), hessian.cpp (both Hessians), costs.cpp, guesses.cpp (the heuristic and the repairs
// of learned guesses). Internal to the nlp module.
//
// Jacobian values go through a dense accumulator (one row block at a time) and are gathered
// along the pattern fixed at construction: no search, no sparse insertion, nothing allocated per
// call.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "hermite.hpp"
#include "stride/nlp/formulation.hpp"

namespace stride::nlp {

inline constexpr double kInf = 2e19;  // Ipopt's default nlp_upper_bound_inf is 1e19
inline constexpr double kGravity = 9.81;
inline constexpr int kMaxTerms = 96;
// Second-order terms of one quantity (two timed segments' worth).
inline constexpr int kMaxSecond = 64;

// A 3-vector quantity of the trajectory at one time and its derivative: sum over terms of
// d[i] * dx[col[i]]. For the pattern pass, keep[i] marks (1) the components of d[i] that may be
// zero at this point only (they move with a phase's switch times) and belong in the pattern
// anyway; unmarked components are exact for every x, and a zero there is left out.
struct Lin3 {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  int n = 0;
  // Only v is wanted (constraint values without the Jacobian): the trajectory queries skip the
  // terms. Kept by clear().
  bool values_only = false;
  std::array<int, kMaxTerms> col{};
  std::array<Eigen::Vector3d, kMaxTerms> d{};
  std::array<Eigen::Vector3d, kMaxTerms> keep{};
  // The exact Hessian's switch-time pass only: d^2 q / dx_i dx_j = c for the pairs (i, j), each
  // unordered pair once (Formulation::Impl::second_sink; left uninitialized otherwise).
  struct Second {
    int i, j;
    Eigen::Vector3d c;
  };
  int n2 = 0;
  std::array<Second, kMaxSecond> second;
  void clear() {
    v.setZero();
    n = 0;
    n2 = 0;
  }
  void add_second(int i, int j, const Eigen::Vector3d& c) {
    if (i < 0 || j < 0) return;
    if (n2 >= kMaxSecond) throw std::logic_error("nlp: Lin3 second-order capacity exceeded");
    second[n2].i = i;
    second[n2].j = j;
    second[n2].c = c;
    ++n2;
  }
  void add(int c, const Eigen::Vector3d& coef,
           const Eigen::Vector3d& keep_zero = Eigen::Vector3d::Zero()) {
    if (c < 0) return;
    if (n >= kMaxTerms) throw std::logic_error("nlp: Lin3 term capacity exceeded");
    col[n] = c;
    d[n] = coef;
    keep[n] = keep_zero;
    ++n;
  }
};

struct Formulation::Impl {
  ProblemSpec spec;
  RobotParams robot;
  terrain::HeightMap map;
  Task task;
  int num_seg = 0;  // base segments
  int n = 0, m = 0;
  std::array<int, 4> counts{};
  std::vector<VariableCategory> category;  // per variable
  std::vector<int> var_node, var_slot;     // per variable: node and slot, or -1 (a time)

  // Nodes: 6 slots (value xyz, rate xyz); a slot is a variable (var >= 0) or a constant.
  std::vector<int> node_var;
  std::vector<double> node_val;
  // Time slots: the ends of phases (variables or constants).
  std::vector<int> time_var;
  std::vector<double> time_val, time_lo, time_hi;
  int zero_node = -1, zero_time = -1, end_time = -1;
  std::vector<int> base_lin, base_ang;  // node ids, num_seg + 1 each

  struct Phase {
    bool stance = true;
    int t0 = -1, t1 = -1;        // time slots
    int foot_node = -1;          // stance: foothold; swing: apex
    int prev = -1, next = -1;    // swing: neighbouring stance footholds
    std::array<int, 4> force{};  // stance: force nodes at 0, 1/3, 2/3, 1 of the phase
    double nominal_t0 = 0, nominal_t1 = 0;
  };
  std::array<std::vector<Phase>, kNumFeet> phases;
  std::vector<int> stance_nodes, apex_nodes, force_nodes;  // variable ones, for rows and costs
  std::vector<int> apex_phase_foot, apex_phase_index;
  int num_hull = 0;  // inner Bezier control points of the force segments with rows

  Eigen::VectorXd xl, xu, gl, gu;
  // pin_prefix: the bounds without the pins (pins.cpp).
  Eigen::VectorXd xl_free, xu_free, gl_free, gu_free;
  bool pinned = false;
  std::vector<Block> blocks;

  // Jacobian pattern (CSR by row) and the accumulator.
  std::vector<int> row_ptr, cols, rows_of_entry;
  std::vector<std::vector<int>> building;
  bool structure = false, want_jac = false;
  // jacobian_rows: evaluate only the row units whose first row is marked (nullptr: all).
  const std::uint8_t* row_mask = nullptr;
  bool skip(int row) const { return row_mask != nullptr && row_mask[row] == 0; }
  std::vector<double> acc;
  double* jac_out = nullptr;
  double* g_out = nullptr;
  int row0 = 0;
  std::vector<double> g_scratch, grad_scratch;
  Eigen::VectorXd x_scratch;
  // The switch times' second-order pass of constraint_hessian: eval_rows then adds, at each
  // add_lin(r, j, q), (lambda_rows^T j) . d^2 q into this sink instead of building a Jacobian.
  struct HessianSink;
  HessianSink* second_sink = nullptr;
  const double* second_lambda = nullptr;

  Impl(const ProblemSpec& s, const RobotParams& r, const terrain::HeightMap& hm)
      : spec(s), robot(r), map(hm) {}

  // ---- layout ----
  int new_var() { return n++; }
  int new_node(bool value_vars, bool rate_vars) {
    const int id = static_cast<int>(node_var.size() / 6);
    for (int k = 0; k < 6; ++k) {
      const bool v = k < 3 ? value_vars : rate_vars;
      node_var.push_back(v ? new_var() : -1);
      node_val.push_back(0.0);
    }
    return id;
  }
  int new_time(double nominal, bool var) {
    time_var.push_back(var ? new_var() : -1);
    time_val.push_back(nominal);
    time_lo.push_back(var ? nominal - spec.timing_window : nominal);
    time_hi.push_back(var ? nominal + spec.timing_window : nominal);
    return static_cast<int>(time_var.size()) - 1;
  }
  int slot(int node, int k) const { return node_var[node * 6 + k]; }
  Eigen::Vector3d value(int node) const {
    return Eigen::Map<const Eigen::Vector3d>(&node_val[node * 6]);
  }
  Eigen::Vector3d rate(int node) const {
    return Eigen::Map<const Eigen::Vector3d>(&node_val[node * 6 + 3]);
  }

  // layout.cpp: the variables, their bounds, the rows and the Jacobian's pattern.
  using Swings = std::array<std::vector<std::pair<double, double>>, kNumFeet>;
  void build();
  void nominal_swings(Swings& swings) const;
  void check_timing_window(const Swings& swings) const;
  void add_feet(const Swings& swings);
  void add_forces();
  void add_switch_times();
  void assign_categories();
  void set_variable_bounds();
  void add_rows();
  void find_pattern();
  void load(const double* x) {
    for (size_t i = 0; i < node_var.size(); ++i) {
      if (node_var[i] >= 0) node_val[i] = x[node_var[i]];
    }
    for (size_t i = 0; i < time_var.size(); ++i) {
      if (time_var[i] >= 0) time_val[i] = x[time_var[i]];
    }
  }

  // ---- trajectory queries ----
  // Segment from node a to node b over [T0 + fa (T1 - T0), T0 + fb (T1 - T0)] at time t.
  void segment(int a, int b, int t0, int t1, double fa, double fb, double t, int order,
               Lin3& out) const {
    const double T0 = time_val[t0], T1 = time_val[t1];
    const double h = (fb - fa) * (T1 - T0);
    const double tau = std::clamp(t - (T0 + fa * (T1 - T0)), 0.0, h);
    const hermite::Basis bs = hermite::basis(tau, h, order);
    Eigen::Matrix<double, 3, 4> nodes;
    nodes << value(a), rate(a), value(b), rate(b);
    out.v += nodes * bs.value;
    if (out.values_only) return;
    const int ids[4] = {a, a, b, b};
    const int offs[4] = {0, 3, 0, 3};
    // With constant end times tau and h are the same for every x, so the basis (and its zeros,
    // e.g. the rates' at a node) is exact; with variable ones they move with the times.
    const bool timed = time_var[t0] >= 0 || time_var[t1] >= 0;
    for (int i = 0; i < 4; ++i) {
      for (int d = 0; d < 3; ++d) {
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        c[d] = bs.value[i];
        out.add(slot(ids[i], offs[i] + d), c,
                timed ? Eigen::Vector3d(Eigen::Vector3d::Unit(d))
                      : Eigen::Vector3d(Eigen::Vector3d::Zero()));
      }
    }
    if (timed) {
      const Eigen::Vector3d dtau = nodes * bs.dtau, dh = nodes * bs.dh;
      // d tau / d T0 = -(1 - fa), d tau / d T1 = -fa; d h / d T0 = -(fb - fa) = -d h / d T1.
      out.add(time_var[t0], -(1 - fa) * dtau - (fb - fa) * dh, Eigen::Vector3d::Ones());
      out.add(time_var[t1], -fa * dtau + (fb - fa) * dh, Eigen::Vector3d::Ones());
      if (second_sink != nullptr)
        second_order(nodes, bs, tau, h, t0, t1, fa, fb, order, ids, offs, out);
    }
  }
  // d^2 p / dT dT' and d^2 p / dT dn of the segment above (tau and h linear in both end times).
  void second_order(const Eigen::Matrix<double, 3, 4>& nodes, const hermite::Basis& bs, double tau,
                    double h, int t0, int t1, double fa, double fb, int order, const int* ids,
                    const int* offs, Lin3& out) const {
    const hermite::Basis2 b2 = hermite::basis_second(tau, h, order);
    const Eigen::Vector3d ptt = nodes * b2.tt, pth = nodes * b2.th, phh = nodes * b2.hh;
    const double dtau[2] = {-(1 - fa), -fa}, dh[2] = {-(fb - fa), fb - fa};
    const int tv[2] = {time_var[t0], time_var[t1]};
    for (int a = 0; a < 2; ++a) {
      for (int b = a; b < 2; ++b) {
        out.add_second(tv[a], tv[b],
                       ptt * (dtau[a] * dtau[b]) + pth * (dtau[a] * dh[b] + dtau[b] * dh[a]) +
                           phh * (dh[a] * dh[b]));
      }
      for (int i = 0; i < 4; ++i) {
        const double c = bs.dtau[i] * dtau[a] + bs.dh[i] * dh[a];
        for (int d = 0; d < 3; ++d) {
          Eigen::Vector3d e = Eigen::Vector3d::Zero();
          e[d] = c;
          out.add_second(tv[a], slot(ids[i], offs[i] + d), e);
        }
      }
    }
  }

  int base_segment(double t) const {
    return std::clamp(static_cast<int>(std::floor(t / spec.dt + 1e-9)), 0, num_seg - 1);
  }
  void base(double t, bool angular, int order, Lin3& out) const {
    base_in(base_segment(t), t, angular, order, out);
  }
  // The same on base segment k (t at a node: from the left or the right segment).
  void base_in(int k, double t, bool angular, int order, Lin3& out) const {
    out.clear();
    const std::vector<int>& nodes = angular ? base_ang : base_lin;
    segment(nodes[k], nodes[k + 1], zero_time, end_time, k * spec.dt / spec.horizon,
            (k + 1) * spec.dt / spec.horizon, t, order, out);
  }

  int phase_of(int f, double t) const {
    const std::vector<Phase>& ph = phases[f];
    int p = 0;
    while (p + 1 < static_cast<int>(ph.size()) && t >= time_val[ph[p].t1]) ++p;
    return p;
  }
  // Phases whose switch-time windows can put time t into them (for the pattern).
  void candidates(int f, double t, std::array<int, 8>& out, int& count) const {
    count = 0;
    const std::vector<Phase>& ph = phases[f];
    for (int p = 0; p < static_cast<int>(ph.size()); ++p) {
      if (t >= time_lo[ph[p].t0] - 1e-9 && t <= time_hi[ph[p].t1] + 1e-9 && count < 8)
        out[count++] = p;
    }
  }
  void foot_in_phase(int f, int p, double t, Lin3& out, bool all_segments) const {
    const Phase& ph = phases[f][p];
    if (ph.stance) {
      out.v += value(ph.foot_node);
      if (out.values_only) return;
      for (int d = 0; d < 3; ++d) out.add(slot(ph.foot_node, d), Eigen::Vector3d::Unit(d));
      return;
    }
    const double mid = 0.5 * (time_val[ph.t0] + time_val[ph.t1]);
    if (all_segments || t < mid) segment(ph.prev, ph.foot_node, ph.t0, ph.t1, 0.0, 0.5, t, 0, out);
    if (all_segments || t >= mid) segment(ph.foot_node, ph.next, ph.t0, ph.t1, 0.5, 1.0, t, 0, out);
  }
  void force_in_phase(int f, int p, double t, Lin3& out, bool all_segments) const {
    const Phase& ph = phases[f][p];
    if (!ph.stance) return;
    const double T0 = time_val[ph.t0], T1 = time_val[ph.t1];
    const int seg = std::clamp(static_cast<int>(std::floor(3.0 * (t - T0) / (T1 - T0))), 0, 2);
    for (int i = 0; i < 3; ++i) {
      if (!all_segments && i != seg) continue;
      segment(ph.force[i], ph.force[i + 1], ph.t0, ph.t1, i / 3.0, (i + 1) / 3.0, t, 0, out);
    }
  }
  void foot(int f, double t, Lin3& out) const {
    out.clear();
    if (structure) {
      std::array<int, 8> c;
      int count;
      candidates(f, t, c, count);
      for (int i = 0; i < count; ++i) foot_in_phase(f, c[i], t, out, true);
      return;
    }
    foot_in_phase(f, phase_of(f, t), t, out, false);
  }
  void force(int f, double t, Lin3& out) const {
    out.clear();
    if (structure) {
      std::array<int, 8> c;
      int count;
      candidates(f, t, c, count);
      for (int i = 0; i < count; ++i) force_in_phase(f, c[i], t, out, true);
      return;
    }
    force_in_phase(f, phase_of(f, t), t, out, false);
  }

  // ---- rows ----
  void begin(int row) { row0 = row; }
  void add(int r, int col, double v) {
    if (!want_jac || col < 0 || second_sink != nullptr) return;
    if (structure) {
      building[row0 + r].push_back(col);
    } else {
      acc[static_cast<size_t>(r) * n + col] += v;
    }
  }
  // Rows r.. += j * dq. In the pattern pass the values are those of a generic point (see build),
  // so a zero product is a structural zero unless the term says otherwise.
  template <class M>
  void add_lin(int r, const M& j, const Lin3& q) {
    if (!want_jac) return;
    if (second_sink != nullptr) {
      add_second_order(r, j, q);
      return;
    }
    for (int i = 0; i < q.n; ++i) {
      const Eigen::Matrix<double, M::RowsAtCompileTime, 1> c = j * q.d[i];
      if (structure) {
        const Eigen::Matrix<double, M::RowsAtCompileTime, 1> moving = j.cwiseAbs() * q.keep[i];
        for (int k = 0; k < M::RowsAtCompileTime; ++k) {
          if (c[k] != 0.0 || moving[k] != 0.0) building[row0 + r + k].push_back(q.col[i]);
        }
        continue;
      }
      for (int k = 0; k < M::RowsAtCompileTime; ++k) add(r + k, q.col[i], c[k]);
    }
  }
  template <class M>
  void add_second_order(int r, const M& j, const Lin3& q);
  void flush(int rows) {
    if (!want_jac || structure || second_sink != nullptr) return;
    for (int r = 0; r < rows; ++r) {
      const int row = row0 + r;
      double* a = &acc[static_cast<size_t>(r) * n];
      for (int j = row_ptr[row]; j < row_ptr[row + 1]; ++j) {
        jac_out[j] = a[cols[j]];
        a[cols[j]] = 0.0;
      }
    }
  }
  void set_g(int r, double v) {
    if (g_out) g_out[row0 + r] = v;
  }

  // constraints.cpp: every row's value and (jac) Jacobian, or with second_sink its second-order
  // terms; one function per block.
  void eval_rows(const double* x, double* g, double* jac);
  void dynamics_rows();
  void box_rows();
  void terrain_rows();
  void apex_rows();
  void friction_rows();
  void hull_rows();

  // ---- the constraints' Hessian (Formulation::constraint_hessian) ----
  struct HessianSink {
    int n = 0;
    const int* index = nullptr;  // n * n: entry of (i, j), i >= j, or -1
    double* values = nullptr;
    std::vector<std::pair<int, int>>* pairs = nullptr;  // the pattern pass: pairs found
    void add(int i, int j, double v, bool structural = false) {
      if (i < 0 || j < 0) return;
      if (i < j) std::swap(i, j);
      if (pairs != nullptr) {
        // At the pattern's sample points (multipliers of order one) the entries are above 1e-7
        // and the rest is rounding residue below 1e-9: a knot's basis evaluated 1e-17 s off it,
        // the central differences' noise (measured on flat ground and the single pallet).
        if (std::abs(v) > 1e-8 || structural) pairs->emplace_back(i, j);
        return;
      }
      const int e = index[static_cast<size_t>(i) * n + j];
      if (e >= 0) values[e] += v;
    }
  };
  // The terms of q in variables other than switch times, with a non-zero coefficient.
  // (hessian_timing: the switch times' terms too.)
  bool hessian_timing = false;
  void plain_terms(const Lin3& q, Lin3& out) const {
    out.clear();
    out.v = q.v;
    for (int i = 0; i < q.n; ++i) {
      if ((!hessian_timing && category[q.col[i]] == VariableCategory::kTiming) ||
          q.d[i].isZero(0.0))
        continue;
      out.add(q.col[i], q.d[i]);
    }
  }
  // sum over the terms a of p and b of q of (d_a^T m d_b) into (col_a, col_b): the block of the
  // Hessian of a function of two 3-vector quantities p, q whose second derivative is m (rows: p).
  // same: p and q are one quantity (m symmetric), each unordered pair once. A pair of terms in
  // one variable lands on its diagonal from both blocks (m and m^T), hence twice.
  static void hessian_block(const Lin3& p, const Lin3& q, const Eigen::Matrix3d& m, bool same,
                            HessianSink& sink) {
    for (int a = 0; a < p.n; ++a) {
      const Eigen::Vector3d md = m.transpose() * p.d[a];
      for (int b = same ? a : 0; b < q.n; ++b) {
        double v = md.dot(q.d[b]);
        if (p.col[a] == q.col[b] && !(same && a == b)) v *= 2.0;
        sink.add(p.col[a], q.col[b], v);
      }
    }
  }
  // hessian.cpp.
  void constraint_hessian(const double* x, const double* lambda, HessianSink& sink,
                          bool switch_times);
  void constraint_hessian_first(const double* x, const double* lambda, HessianSink& sink);
  void dynamics_hessian(const double* lambda, HessianSink& sink);
  void box_hessian(const double* lambda, HessianSink& sink);
  void terrain_hessian(const double* lambda, HessianSink& sink);

  // ---- costs ----
  // f(a, b, t0, t1, fa, fb) for both halves of every swing: the segment from node a to node b
  // over the fractions fa..fb of the phase between time slots t0 and t1.
  template <class F>
  void each_swing_half(F&& f) const {
    for (int foot = 0; foot < kNumFeet; ++foot) {
      for (const Phase& ph : phases[foot]) {
        if (ph.stance) continue;
        f(ph.prev, ph.foot_node, ph.t0, ph.t1, 0.0, 0.5);
        f(ph.foot_node, ph.next, ph.t0, ph.t1, 0.5, 1.0);
      }
    }
  }
  // A foothold the task fixes (the first stance of each foot: the feet start where they stand).
  // The edge cost leaves it out: no plan can move it, and near a step it made a start close to the
  // edge look like a poor plan (docs/nlp.md).
  bool fixed_xy(int id) const {
    const int vx = slot(id, 0), vy = slot(id, 1);
    return vx >= 0 && vy >= 0 && xl[vx] == xu[vx] && xl[vy] == xu[vy];
  }
  double cost_term(int term, double* grad);
  // The costs' Hessian as lower-triangle triplets (row >= col) in a fixed order; a pair may repeat
  // (the entries add up); rows/cols/values may be null (count only, or values only).
  int cost_hessian(int* rows, int* cols, double* values) const;
};

// The second-order pass of constraint_hessian with switch times (hessian.cpp says what it adds).
template <class M>
void Formulation::Impl::add_second_order(int r, const M& j, const Lin3& q) {
  if (q.n2 == 0) return;
  Eigen::Vector3d w = Eigen::Vector3d::Zero();  // lambda_rows^T dG/dq
  for (int k = 0; k < M::RowsAtCompileTime; ++k)
    w += j.row(k).transpose() * second_lambda[row0 + r + k];
  for (int s = 0; s < q.n2; ++s)
    second_sink->add(q.second[s].i, q.second[s].j, w.dot(q.second[s].c));
}

}  // namespace stride::nlp
