// The phase-based trajectory optimization problem: variable layout, bounds, the heuristic guess,
// constraints with their analytic Jacobian in a pattern fixed at construction, and the costs.
//
// Choices (why):
// - Orientation as Euler ZYX angles (roll, pitch, yaw), as TOWR: three unconstrained spline
//   dimensions, no unit-norm constraint, yaw interpolates linearly between start and goal headings,
//   and the singularity (pitch +-90 deg) is far outside any walking motion. The angular-velocity
//   cost is on the Euler rates, which are polynomials, so its integral has a closed form.
// - Phase timing as switch times (the time each phase of a foot ends), not durations: a point at
//   time t of a foot's trajectory depends on the start and end of the one phase it lies in, not on
//   every duration before it. With durations, every row touching a foot depends on all of that
//   foot's earlier durations (TOWR's 3.5 times denser Jacobian). The durations' sum equals the
//   horizon by construction. Each switch time stays within a window about its nominal value that
//   is less than half the shortest phase, so phases keep their order without ordering
//   constraints, and a row at time t can only fall into the few phases whose windows cover t: the
//   pattern is the union over those, computed once.
// - Jacobian values go through a dense accumulator (one row block at a time) and are gathered
//   along the precomputed pattern: no search, no sparse insertion, nothing allocated per call.
#include "stride/nlp/formulation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Geometry>

#include "hermite.hpp"
#include "stride/config/board.hpp"
#include "stride/model/algorithms.hpp"

namespace stride::nlp {
namespace {

constexpr double kInf = 2e19;  // Ipopt's default nlp_upper_bound_inf is 1e19
constexpr double kGravity = 9.81;
constexpr int kMaxTerms = 96;
constexpr int kMaxSecond = 64;  // second-order terms of one quantity (two timed segments' worth)

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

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
  void add(int c, const Eigen::Vector3d& coef, const Eigen::Vector3d& keep_zero = Eigen::Vector3d::Zero()) {
    if (c < 0) return;
    if (n >= kMaxTerms) throw std::logic_error("nlp: Lin3 term capacity exceeded");
    col[n] = c;
    d[n] = coef;
    keep[n] = keep_zero;
    ++n;
  }
};

// The elementary rotations about x (roll), y (pitch), z (yaw) and their first and second
// derivatives in their angle.
struct AxisRotations {
  double cr, sr, cp, sp, cy, sy;
  Eigen::Matrix3d rx, drx, ddrx, ry, dry, ddry, rz, drz, ddrz;
  explicit AxisRotations(const Eigen::Vector3d& a)
      : cr(std::cos(a.x())), sr(std::sin(a.x())), cp(std::cos(a.y())), sp(std::sin(a.y())),
        cy(std::cos(a.z())), sy(std::sin(a.z())) {
    rx << 1, 0, 0, 0, cr, -sr, 0, sr, cr;
    drx << 0, 0, 0, 0, -sr, -cr, 0, cr, -sr;
    ddrx << 0, 0, 0, 0, -cr, sr, 0, -sr, -cr;
    ry << cp, 0, sp, 0, 1, 0, -sp, 0, cp;
    dry << -sp, 0, cp, 0, 0, 0, -cp, 0, -sp;
    ddry << -cp, 0, -sp, 0, 0, 0, sp, 0, -cp;
    rz << cy, -sy, 0, sy, cy, 0, 0, 0, 1;
    drz << -sy, -cy, 0, cy, -sy, 0, 0, 0, 0;
    ddrz << -cy, sy, 0, -sy, -cy, 0, 0, 0, 0;
  }
};

// Rotation R = Rz(yaw) Ry(pitch) Rx(roll) and the map E from Euler rates to the world angular
// velocity, with their partial derivatives.
struct Euler {
  Eigen::Matrix3d r;
  std::array<Eigen::Matrix3d, 3> dr;
  Eigen::Matrix3d e;
  std::array<Eigen::Matrix3d, 3> de;
  std::array<std::array<Eigen::Matrix3d, 3>, 3> dde;

  explicit Euler(const Eigen::Vector3d& a) {
    const AxisRotations q(a);
    const double cp = q.cp, sp = q.sp, cy = q.cy, sy = q.sy;
    const Eigen::Matrix3d &rx = q.rx, &drx = q.drx, &ry = q.ry, &dry = q.dry, &rz = q.rz, &drz = q.drz;
    r = rz * ry * rx;
    dr[0] = rz * ry * drx;
    dr[1] = rz * dry * rx;
    dr[2] = drz * ry * rx;
    e << cy * cp, -sy, 0, sy * cp, cy, 0, -sp, 0, 1;
    for (auto& m : de) m.setZero();
    for (auto& row : dde)
      for (auto& m : row) m.setZero();
    de[1].col(0) << -cy * sp, -sy * sp, -cp;
    de[2].col(0) << -sy * cp, cy * cp, 0;
    de[2].col(1) << -cy, -sy, 0;
    dde[1][1].col(0) << -cy * cp, -sy * cp, sp;
    dde[1][2].col(0) << sy * sp, -cy * sp, 0;
    dde[2][1] = dde[1][2];
    dde[2][2].col(0) << -cy * cp, -sy * cp, 0;
    dde[2][2].col(1) << sy, -cy, 0;
  }
};

// The second derivatives of R: ddr[j][k] = d^2 R / (d a_j d a_k), symmetric in j, k.
std::array<std::array<Eigen::Matrix3d, 3>, 3> rotation_second_derivatives(const Eigen::Vector3d& a) {
  const AxisRotations q(a);
  const Eigen::Matrix3d &rx = q.rx, &drx = q.drx, &ddrx = q.ddrx, &ry = q.ry, &dry = q.dry, &ddry = q.ddry,
                        &rz = q.rz, &drz = q.drz, &ddrz = q.ddrz;
  std::array<std::array<Eigen::Matrix3d, 3>, 3> dd;
  dd[0][0] = rz * ry * ddrx;
  dd[1][1] = rz * ddry * rx;
  dd[2][2] = ddrz * ry * rx;
  dd[0][1] = dd[1][0] = rz * dry * drx;
  dd[0][2] = dd[2][0] = drz * ry * drx;
  dd[1][2] = dd[2][1] = drz * dry * rx;
  return dd;
}

// The angular rows of the dynamics without the forces' moments, I_w w' + w x I_w w (I_w = R I R^T,
// w = E e', w' = E e'' + E' e'), as a function of the Euler angles e, rates ed and accelerations
// edd; with jac, its 3 x 9 Jacobian (columns: e, ed, edd).
Eigen::Vector3d angular_dynamics(const Eigen::Vector3d& e_v, const Eigen::Vector3d& ed, const Eigen::Vector3d& edd,
                                 const Eigen::Matrix3d& inertia, Eigen::Matrix<double, 3, 9>* jac) {
  const Euler eu(e_v);
  const Eigen::Matrix3d iw = eu.r * inertia * eu.r.transpose();
  const Eigen::Vector3d w = eu.e * ed;
  Eigen::Matrix3d edot = Eigen::Matrix3d::Zero();
  for (int j = 0; j < 3; ++j) edot += eu.de[j] * ed[j];
  const Eigen::Vector3d wd = eu.e * edd + edot * ed;
  const Eigen::Vector3d iww = iw * w;
  if (jac != nullptr) {
    // d/d(edd) = Iw E; d/d(ed_j) and d/d(e_j) column by column.
    const Eigen::Matrix3d wx = skew(w);
    jac->block<3, 3>(0, 6) = iw * eu.e;
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector3d dw = eu.e.col(j);
      const Eigen::Vector3d dwd = edot.col(j) + eu.de[j] * ed;
      jac->col(3 + j) = iw * dwd + dw.cross(iww) + wx * (iw * dw);
      const Eigen::Matrix3d diw = eu.dr[j] * inertia * eu.r.transpose() + eu.r * inertia * eu.dr[j].transpose();
      Eigen::Matrix3d edot_j = Eigen::Matrix3d::Zero();
      for (int l = 0; l < 3; ++l) edot_j += eu.dde[j][l] * ed[l];
      const Eigen::Vector3d dw_e = eu.de[j] * ed;
      const Eigen::Vector3d dwd_e = eu.de[j] * edd + edot_j * ed;
      jac->col(j) = diw * wd + iw * dwd_e + dw_e.cross(iww) + wx * (diw * w + iw * dw_e);
    }
  }
  return iw * wd + w.cross(iww);
}

Eigen::Matrix3d yaw_rotation(double yaw) {
  Eigen::Matrix3d r;
  r << std::cos(yaw), -std::sin(yaw), 0, std::sin(yaw), std::cos(yaw), 0, 0, 0, 1;
  return r;
}

}  // namespace

const char* gait_name(Gait gait) { return gait == Gait::kTrot ? "trot" : "walk"; }

const char* variant_name(Variant variant) {
  switch (variant) {
    case Variant::kFull:
      return "full";
    case Variant::kFixPhases:
      return "no_phase";
    case Variant::kFixFeet:
      return "no_phase_feet";
  }
  return "unknown";
}

RobotParams robot_params_from_board(const config::Board& board) {
  const model::Model model = model::build_model(board.urdf);
  model::Data data(model);
  const model::ConfigVector q = model::nominal_standing_configuration(model, board);
  const model::SingleRigidBody body = model::composite_inertia(model, data, q);
  model::foot_jacobians(model, data, q);
  RobotParams p;
  p.mass = body.mass;
  p.inertia = body.inertia_about_com;
  p.com_in_base = body.com_in_base;
  // Standing configuration: level base, so world offsets are base-frame offsets.
  const Eigen::Vector3d com_world = q.head<3>() + body.com_in_base;
  for (int f = 0; f < kNumFeet; ++f) {
    p.nominal_foot[f] = data.foot_position[f] - Eigen::Vector3d(0, 0, model.foot_radius[f]) - com_world;
  }
  return p;
}

CostWeights default_costs() {
  CostWeights w;
  w.base_z_velocity = 10.0;
  w.base_angular_velocity = 10.0;
  w.force = 1e-4;
  w.normal_force = 2e-5;
  w.edge = 100.0;
  w.swing_height = 50.0;
  return w;
}

ProblemSpec flat_spec() {
  ProblemSpec s;
  // The trot's swings are a whole slot (2.9 s / 7 = 0.41 s) long nominally; with +-0.1 s the
  // solver shortens them to 0.21 s (more stance time for the forces) and the 0.5 m steps the
  // 1.5 m task needs come out at 4-5 m/s foot speed, past the joints' velocity limits.
  s.timing_window = 0.05;
  s.box_half_max = Eigen::Vector3d(0.13, 0.08, 0.04);
  return s;
}

ProblemSpec pallet_spec(terrain::TerrainKind env) {
  ProblemSpec s;
  s.gait = Gait::kWalk;
  s.env = env;
  s.horizon = 5.5;
  s.steps = 16;
  if (env == terrain::TerrainKind::kDoublePallet) {
    s.walk_start = 1;
    s.final_foothold_min_z = terrain::kDoubleSecondHeight - 0.002;
  }
  return s;
}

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
    int t0 = -1, t1 = -1;     // time slots
    int foot_node = -1;       // stance: foothold; swing: apex
    int prev = -1, next = -1; // swing: neighbouring stance footholds
    std::array<int, 4> force{};  // stance: force nodes at 0, 1/3, 2/3, 1 of the phase
    double nominal_t0 = 0, nominal_t1 = 0;
  };
  std::array<std::vector<Phase>, kNumFeet> phases;
  std::vector<int> stance_nodes, apex_nodes, force_nodes;  // variable ones, for rows and costs
  std::vector<int> apex_phase_foot, apex_phase_index;
  int num_hull = 0;  // inner Bezier control points of the force segments with rows

  Eigen::VectorXd xl, xu, gl, gu;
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
  Eigen::Vector3d value(int node) const { return Eigen::Map<const Eigen::Vector3d>(&node_val[node * 6]); }
  Eigen::Vector3d rate(int node) const { return Eigen::Map<const Eigen::Vector3d>(&node_val[node * 6 + 3]); }

  void build();
  void nominal_swings(std::array<std::vector<std::pair<double, double>>, kNumFeet>& swings) const;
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
        out.add(slot(ids[i], offs[i] + d), c, timed ? Eigen::Vector3d(Eigen::Vector3d::Unit(d)) : Eigen::Vector3d(Eigen::Vector3d::Zero()));
      }
    }
    if (timed) {
      const Eigen::Vector3d dtau = nodes * bs.dtau, dh = nodes * bs.dh;
      // d tau / d T0 = -(1 - fa), d tau / d T1 = -fa; d h / d T0 = -(fb - fa) = -d h / d T1.
      out.add(time_var[t0], -(1 - fa) * dtau - (fb - fa) * dh, Eigen::Vector3d::Ones());
      out.add(time_var[t1], -fa * dtau + (fb - fa) * dh, Eigen::Vector3d::Ones());
      if (second_sink != nullptr) second_order(nodes, bs, tau, h, t0, t1, fa, fb, order, ids, offs, out);
    }
  }
  // d^2 p / dT dT' and d^2 p / dT dn of the segment above (tau and h linear in both end times).
  void second_order(const Eigen::Matrix<double, 3, 4>& nodes, const hermite::Basis& bs, double tau, double h, int t0,
                    int t1, double fa, double fb, int order, const int* ids, const int* offs, Lin3& out) const {
    const hermite::Basis2 b2 = hermite::basis_second(tau, h, order);
    const Eigen::Vector3d ptt = nodes * b2.tt, pth = nodes * b2.th, phh = nodes * b2.hh;
    const double dtau[2] = {-(1 - fa), -fa}, dh[2] = {-(fb - fa), fb - fa};
    const int tv[2] = {time_var[t0], time_var[t1]};
    for (int a = 0; a < 2; ++a) {
      for (int b = a; b < 2; ++b) {
        out.add_second(tv[a], tv[b], ptt * (dtau[a] * dtau[b]) + pth * (dtau[a] * dh[b] + dtau[b] * dh[a]) +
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
      if (t >= time_lo[ph[p].t0] - 1e-9 && t <= time_hi[ph[p].t1] + 1e-9 && count < 8) out[count++] = p;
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

  void eval_rows(const double* x, double* g, double* jac);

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
      if ((!hessian_timing && category[q.col[i]] == VariableCategory::kTiming) || q.d[i].isZero(0.0)) continue;
      out.add(q.col[i], q.d[i]);
    }
  }
  // sum over the terms a of p and b of q of (d_a^T m d_b) into (col_a, col_b): the block of the
  // Hessian of a function of two 3-vector quantities p, q whose second derivative is m (rows: p).
  // same: p and q are one quantity (m symmetric), each unordered pair once. A pair of terms in
  // one variable lands on its diagonal from both blocks (m and m^T), hence twice.
  static void hessian_block(const Lin3& p, const Lin3& q, const Eigen::Matrix3d& m, bool same, HessianSink& sink) {
    for (int a = 0; a < p.n; ++a) {
      const Eigen::Vector3d md = m.transpose() * p.d[a];
      for (int b = same ? a : 0; b < q.n; ++b) {
        double v = md.dot(q.d[b]);
        if (p.col[a] == q.col[b] && !(same && a == b)) v *= 2.0;
        sink.add(p.col[a], q.col[b], v);
      }
    }
  }
  void constraint_hessian(const double* x, const double* lambda, HessianSink& sink, bool switch_times);
  void constraint_hessian_first(const double* x, const double* lambda, HessianSink& sink);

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
  // edge look like a poor plan (single pallet: 6-8 cm off the edge, edge cost 5-11, cost above
  // the filter threshold whatever the initializer).
  bool fixed_xy(int id) const {
    const int vx = slot(id, 0), vy = slot(id, 1);
    return vx >= 0 && vy >= 0 && xl[vx] == xu[vx] && xl[vy] == xu[vy];
  }
  double cost_term(int term, double* grad);
  // The costs' Hessian as lower-triangle triplets (row >= col) in a fixed order; a pair may repeat
  // (the entries add up); rows/cols/values may be null (count only, or values only).
  int cost_hessian(int* rows, int* cols, double* values) const;
};

void Formulation::Impl::nominal_swings(
    std::array<std::vector<std::pair<double, double>>, kNumFeet>& swings) const {
  const double move = spec.horizon - 2 * spec.stand_time;
  if (spec.gait == Gait::kTrot) {
    if (spec.steps % 2 != 0) throw std::invalid_argument("nlp: a trot needs an even step count");
    const int slots = spec.steps / 2;
    const double ts = move / slots;
    for (int k = 0; k < slots; ++k) {
      const double a = spec.stand_time + k * ts, b = a + ts;
      const int f0 = k % 2 == 0 ? 0 : 1, f1 = k % 2 == 0 ? 3 : 2;  // LF+RH, then RF+LH
      swings[f0].push_back({a, b});
      swings[f1].push_back({a, b});
    }
  } else {
    const double ts = move / spec.steps;
    const int order[4] = {2, 0, 3, 1};  // LH, LF, RH, RF
    if (spec.walk_start < 0 || spec.walk_start > 3) {
      throw std::invalid_argument("nlp: walk_start " + std::to_string(spec.walk_start) +
                                  " is not a foot of the cycle LH, LF, RH, RF (0..3)");
    }
    for (int k = 0; k < spec.steps; ++k) {
      const double a = spec.stand_time + k * ts;
      swings[order[(k + spec.walk_start) % 4]].push_back({a, a + ts});
    }
  }
}

void Formulation::Impl::build() {
  if (spec.steps < 4 || spec.horizon <= 2 * spec.stand_time) {
    throw std::invalid_argument("nlp: need at least 4 steps and a horizon longer than the stands");
  }
  num_seg = static_cast<int>(std::lround(spec.horizon / spec.dt));
  if (std::abs(num_seg * spec.dt - spec.horizon) > 1e-9) {
    throw std::invalid_argument("nlp: the horizon must be a multiple of dt");
  }
  const bool opt_times = spec.variant == Variant::kFull;
  const bool fix_feet = spec.variant == Variant::kFixFeet;

  zero_node = new_node(false, false);
  zero_time = new_time(0.0, false);
  end_time = new_time(spec.horizon, false);
  for (int k = 0; k <= num_seg; ++k) {
    base_lin.push_back(new_node(true, true));
    base_ang.push_back(new_node(true, true));
  }
  counts[0] = n;

  std::array<std::vector<std::pair<double, double>>, kNumFeet> swings;
  nominal_swings(swings);
  double min_phase = spec.horizon;
  for (int f = 0; f < kNumFeet; ++f) {
    double t = 0.0;
    for (const auto& [a, b] : swings[f]) {
      min_phase = std::min({min_phase, a - t, b - a});
      t = b;
    }
    min_phase = std::min(min_phase, spec.horizon - t);
  }
  if (opt_times && spec.timing_window > 0.5 * min_phase - 0.02) {
    throw std::invalid_argument("nlp: timing window too wide for the shortest phase");
  }

  // Feet: stance footholds and swing apexes.
  for (int f = 0; f < kNumFeet; ++f) {
    double t = 0.0;
    for (const auto& [a, b] : swings[f]) {
      Phase st;
      st.stance = true;
      st.nominal_t0 = t;
      st.nominal_t1 = a;
      phases[f].push_back(st);
      Phase sw;
      sw.stance = false;
      sw.nominal_t0 = a;
      sw.nominal_t1 = b;
      phases[f].push_back(sw);
      t = b;
    }
    Phase last;
    last.nominal_t0 = t;
    last.nominal_t1 = spec.horizon;
    phases[f].push_back(last);
    for (Phase& ph : phases[f]) {
      if (ph.stance) {
        ph.foot_node = new_node(!fix_feet, false);
        if (!fix_feet) stance_nodes.push_back(ph.foot_node);
      }
    }
    for (int p = 0; p < static_cast<int>(phases[f].size()); ++p) {
      Phase& ph = phases[f][p];
      if (ph.stance) continue;
      ph.foot_node = new_node(false, false);
      const int id = ph.foot_node;
      // Apex: z always free; x, y and their rates free unless the footholds are fixed; z rate 0.
      if (!fix_feet) {
        node_var[id * 6 + 0] = new_var();
        node_var[id * 6 + 1] = new_var();
        node_var[id * 6 + 3] = new_var();
        node_var[id * 6 + 4] = new_var();
      }
      node_var[id * 6 + 2] = new_var();
      ph.prev = phases[f][p - 1].foot_node;
      ph.next = phases[f][p + 1].foot_node;
      apex_nodes.push_back(id);
    }
  }
  counts[1] = n - counts[0];
  // Forces: 3 polynomials per stance, zero at lift-off and touch-down.
  for (int f = 0; f < kNumFeet; ++f) {
    const int np = static_cast<int>(phases[f].size());
    for (int p = 0; p < np; ++p) {
      Phase& ph = phases[f][p];
      if (!ph.stance) continue;
      for (int i = 0; i < 4; ++i) {
        const bool boundary = (i == 0 && p > 0) || (i == 3 && p < np - 1);
        ph.force[i] = boundary ? zero_node : new_node(true, true);
        if (!boundary) force_nodes.push_back(ph.force[i]);
      }
    }
  }
  counts[2] = n - counts[0] - counts[1];
  // Timing: the switch times between phases.
  for (int f = 0; f < kNumFeet; ++f) {
    std::vector<Phase>& ph = phases[f];
    ph.front().t0 = zero_time;
    for (size_t p = 0; p + 1 < ph.size(); ++p) {
      ph[p].t1 = new_time(ph[p].nominal_t1, opt_times);
      ph[p + 1].t0 = ph[p].t1;
    }
    ph.back().t1 = end_time;
  }
  counts[3] = n - counts[0] - counts[1] - counts[2];
  category.assign(n, VariableCategory::kTiming);
  var_node.assign(n, -1);
  var_slot.assign(n, -1);
  for (size_t i = 0; i < node_var.size(); ++i) {
    const int v = node_var[i];
    if (v < 0) continue;
    var_node[v] = static_cast<int>(i / 6);
    var_slot[v] = static_cast<int>(i % 6);
    category[v] = v < counts[0] ? VariableCategory::kBaseLinear
                  : v < counts[0] + counts[1] ? VariableCategory::kFoot
                                              : VariableCategory::kForce;
  }
  for (int id : base_ang) {
    for (int k = 0; k < 6; ++k) category[slot(id, k)] = VariableCategory::kBaseAngular;
  }

  // Variable bounds (the task's are set in set_task).
  xl = Eigen::VectorXd::Constant(n, -kInf);
  xu = Eigen::VectorXd::Constant(n, kInf);
  for (int id : force_nodes) {
    for (int d = 0; d < 3; ++d) {
      xl[slot(id, d)] = d == 2 ? 0.0 : -robot.max_force;
      xu[slot(id, d)] = robot.max_force;
    }
  }
  for (int f = 0; f < kNumFeet; ++f) {
    const int z = slot(phases[f].back().foot_node, 2);
    if (z >= 0) xl[z] = spec.final_foothold_min_z;
  }
  for (size_t i = 0; i < time_var.size(); ++i) {
    if (time_var[i] < 0) continue;
    xl[time_var[i]] = time_lo[i];
    xu[time_var[i]] = time_hi[i];
  }

  // Rows.
  const int npts = num_seg + 1;
  auto block = [&](const std::string& name, int count) {
    blocks.push_back({name, m, count});
    m += count;
  };
  block("dynamics", 12 * num_seg);
  block("kinematic_box", 3 * kNumFeet * npts);
  block("base_clearance", kNumFeet * npts);
  block("terrain", static_cast<int>(stance_nodes.size()));
  block("swing_clearance", 2 * static_cast<int>(apex_nodes.size()));
  block("friction", 4 * static_cast<int>(force_nodes.size()));
  // Inner Bezier control points of every force segment whose end node is not the zero node.
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Phase& ph : phases[f]) {
      if (!ph.stance) continue;
      for (int i = 0; i < 3; ++i) {
        if (ph.force[i] != zero_node) ++num_hull;
        if (ph.force[i + 1] != zero_node) ++num_hull;
      }
    }
  }
  block("force_hull", 5 * num_hull);
  gl = Eigen::VectorXd::Zero(m);
  gu = Eigen::VectorXd::Zero(m);
  {
    int r = blocks[1].first;
    for (int k = 0; k < npts * kNumFeet; ++k) {
      for (int d = 0; d < 3; ++d, ++r) {
        // The horizontal caps shape where the plan puts its feet; with the footholds fixed (the
        // heuristic's even spacing) the robot's x, y apply (capped, a 1.5 m task's fixed steps
        // do not fit); the height's cap holds for every variant.
        const bool fixed_steps = d < 2 && spec.variant == Variant::kFixFeet;
        const bool capped = spec.box_half_max[d] > 0.0 && !fixed_steps;
        const double half = capped ? std::min(robot.box_half[d], spec.box_half_max[d]) : robot.box_half[d];
        gl[r] = -half;
        gu[r] = half;
      }
    }
    for (int i = 0; i < blocks[2].count; ++i) {
      gl[blocks[2].first + i] = spec.base_clearance;
      gu[blocks[2].first + i] = kInf;
    }
    for (int i = 0; i < blocks[4].count; ++i) {
      gl[blocks[4].first + i] = spec.swing_clearance;
      gu[blocks[4].first + i] = kInf;
    }
    for (int i = 0; i < blocks[5].count; ++i) {
      gl[blocks[5].first + i] = -kInf;
      gu[blocks[5].first + i] = 0.0;
    }
    for (int i = 0; i < blocks[6].count; ++i) {
      gl[blocks[6].first + i] = -kInf;
      gu[blocks[6].first + i] = i % 5 == 4 ? robot.max_force : 0.0;
    }
  }

  // Pattern: one structural pass over every row with every candidate phase.
  Task t0;
  t0.goal = Eigen::Vector3d(1.0, 0.0, 0.0);
  task = t0;
  Eigen::VectorXd x(n);
  building.assign(m, {});
  structure = true;
  acc.assign(static_cast<size_t>(6) * n, 0.0);
  g_scratch.assign(m, 0.0);
  grad_scratch.assign(n, 0.0);
  x_scratch = Eigen::VectorXd::Zero(n);
  x.setZero();
  // The pattern pass runs at a generic point: every node value a distinct non-zero number (so that
  // rotations, cross products and their derivatives have no accidental zeros and a zero product
  // in add_lin is a structural one), the times at their nominal values (the terms that move with
  // them are kept whatever their value). The values are put back afterwards.
  const std::vector<double> saved = node_val;
  for (size_t i = 0; i < node_val.size(); ++i) {
    if (static_cast<int>(i / 6) == zero_node) continue;
    const double u = std::sin(12.9898 * static_cast<double>(i + 1)) * 43758.5453;
    node_val[i] = 0.2 + 0.6 * (u - std::floor(u));
  }
  eval_rows(x.data(), nullptr, reinterpret_cast<double*>(1));
  node_val = saved;
  structure = false;
  row_ptr.assign(m + 1, 0);
  for (int r = 0; r < m; ++r) {
    std::vector<int>& c = building[r];
    std::sort(c.begin(), c.end());
    c.erase(std::unique(c.begin(), c.end()), c.end());
    row_ptr[r + 1] = row_ptr[r] + static_cast<int>(c.size());
    for (int col : c) {
      cols.push_back(col);
      rows_of_entry.push_back(r);
    }
  }
  building.clear();
  building.shrink_to_fit();
}

void Formulation::Impl::eval_rows(const double* x, double* g, double* jac) {
  if (!structure) load(x);
  g_out = g;
  jac_out = jac;
  want_jac = jac != nullptr || second_sink != nullptr;
  const int npts = num_seg + 1;
  const double mass = robot.mass;
  Lin3 r, rdd, e, ed, edd, p, fq;
  std::array<Lin3, kNumFeet> feet, forces;
  for (Lin3* q : {&r, &rdd, &e, &ed, &edd, &p, &fq}) q->values_only = !want_jac;
  for (int f = 0; f < kNumFeet; ++f) feet[f].values_only = forces[f].values_only = !want_jac;

  // Single-rigid-body dynamics: m rddot = sum f + m g; I w' + w x I w = sum (p - r) x f. At both
  // ends of every base segment (every node, from the left and from the right): a cubic's
  // acceleration is linear over its segment, so holding it at both ends pins it along the whole
  // segment to the linear interpolation of the end forces; at the midpoint alone, the ends can
  // swing in opposite directions with no force behind them (+-100 rad/s between nodes).
  for (int k = 0; k < num_seg; ++k) {
   for (int side = 0; side < 2; ++side) {
    const double t = (k + side) * spec.dt;
    if (skip(blocks[0].first + 12 * k + 6 * side)) continue;
    begin(blocks[0].first + 12 * k + 6 * side);
    base_in(k, t, false, 0, r);
    base_in(k, t, false, 2, rdd);
    base_in(k, t, true, 0, e);
    base_in(k, t, true, 1, ed);
    base_in(k, t, true, 2, edd);
    Eigen::Vector3d fsum = Eigen::Vector3d::Zero(), msum = Eigen::Vector3d::Zero();
    for (int f = 0; f < kNumFeet; ++f) {
      foot(f, t, feet[f]);
      force(f, t, forces[f]);
      fsum += forces[f].v;
      msum += (feet[f].v - r.v).cross(forces[f].v);
    }
    const Eigen::Vector3d lin = rdd.v - fsum / mass - Eigen::Vector3d(0, 0, -kGravity);
    Eigen::Matrix<double, 3, 9> j_ang;
    const Eigen::Vector3d ang = angular_dynamics(e.v, ed.v, edd.v, robot.inertia, want_jac ? &j_ang : nullptr) - msum;
    for (int i = 0; i < 3; ++i) {
      set_g(i, lin[i]);
      set_g(3 + i, ang[i]);
    }
    if (want_jac) {
      add_lin(0, Eigen::Matrix3d::Identity(), rdd);
      for (int f = 0; f < kNumFeet; ++f) add_lin(0, Eigen::Matrix3d(-Eigen::Matrix3d::Identity() / mass), forces[f]);
      add_lin(3, Eigen::Matrix3d(j_ang.block<3, 3>(0, 6)), edd);
      add_lin(3, Eigen::Matrix3d(j_ang.block<3, 3>(0, 3)), ed);
      add_lin(3, Eigen::Matrix3d(j_ang.block<3, 3>(0, 0)), e);
      Eigen::Matrix3d j_r = Eigen::Matrix3d::Zero();
      for (int f = 0; f < kNumFeet; ++f) {
        const Eigen::Matrix3d fx = skew(forces[f].v);
        j_r -= fx;
        add_lin(3, fx, feet[f]);
        add_lin(3, Eigen::Matrix3d(-skew(feet[f].v - r.v)), forces[f]);
      }
      add_lin(3, j_r, r);
    }
    flush(6);
   }
  }

  // Kinematic box: R^T (p - r) - nominal within +-box_half; base clearance r_z - p_z.
  for (int k = 0; k < npts; ++k) {
    const double t = k * spec.dt;
    auto box_row = [&](int f) { return blocks[1].first + 3 * (k * kNumFeet + f); };
    auto clearance_row = [&](int f) { return blocks[2].first + k * kNumFeet + f; };
    bool any = false;
    for (int f = 0; f < kNumFeet; ++f) any = any || !skip(box_row(f)) || !skip(clearance_row(f));
    if (!any) continue;
    base(t, false, 0, r);
    base(t, true, 0, e);
    const Euler eu(e.v);
    for (int f = 0; f < kNumFeet; ++f) {
      if (skip(box_row(f)) && skip(clearance_row(f))) continue;
      foot(f, t, p);
      const Eigen::Vector3d rel = p.v - r.v;
      if (!skip(box_row(f))) {
      begin(box_row(f));
      const Eigen::Vector3d box = eu.r.transpose() * rel - robot.nominal_foot[f];
      for (int d = 0; d < 3; ++d) set_g(d, box[d]);
      if (want_jac) {
        const Eigen::Matrix3d rt = eu.r.transpose();
        add_lin(0, rt, p);
        add_lin(0, Eigen::Matrix3d(-rt), r);
        Eigen::Matrix3d j_e;
        for (int j = 0; j < 3; ++j) j_e.col(j) = eu.dr[j].transpose() * rel;
        add_lin(0, j_e, e);
      }
      flush(3);
      }
      if (skip(clearance_row(f))) continue;
      begin(clearance_row(f));
      set_g(0, r.v.z() - p.v.z());
      if (want_jac) {
        const Eigen::RowVector3d ez(0, 0, 1);
        add_lin(0, ez, r);
        add_lin(0, Eigen::RowVector3d(-ez), p);
      }
      flush(1);
    }
  }

  // Footholds on the (smoothed) terrain.
  for (size_t i = 0; i < stance_nodes.size(); ++i) {
    const int id = stance_nodes[i];
    if (skip(blocks[3].first + static_cast<int>(i))) continue;
    begin(blocks[3].first + static_cast<int>(i));
    const Eigen::Vector3d q = value(id);
    Eigen::Vector2d grad;
    set_g(0, q.z() - map.smooth_height(q.x(), q.y(), &grad));
    add(0, slot(id, 0), -grad.x());
    add(0, slot(id, 1), -grad.y());
    add(0, slot(id, 2), 1.0);
    flush(1);
  }
  // Swing apex above both neighbouring footholds.
  int apex_index = 0;
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Phase& ph : phases[f]) {
      if (ph.stance) continue;
      const int row = blocks[4].first + 2 * apex_index++;
      if (skip(row)) continue;
      begin(row);
      const double z = value(ph.foot_node).z();
      set_g(0, z - value(ph.prev).z());
      set_g(1, z - value(ph.next).z());
      add(0, slot(ph.foot_node, 2), 1.0);
      add(0, slot(ph.prev, 2), -1.0);
      add(1, slot(ph.foot_node, 2), 1.0);
      add(1, slot(ph.next, 2), -1.0);
      flush(2);
    }
  }
  // Friction pyramid at the force nodes (terrain surfaces are horizontal where feet stand).
  const double mu = robot.friction;
  for (size_t i = 0; i < force_nodes.size(); ++i) {
    const int id = force_nodes[i];
    if (skip(blocks[5].first + 4 * static_cast<int>(i))) continue;
    begin(blocks[5].first + 4 * static_cast<int>(i));
    const Eigen::Vector3d fv = value(id);
    for (int d = 0; d < 2; ++d) {
      set_g(2 * d, fv[d] - mu * fv.z());
      set_g(2 * d + 1, -fv[d] - mu * fv.z());
      add(2 * d, slot(id, d), 1.0);
      add(2 * d, slot(id, 2), -mu);
      add(2 * d + 1, slot(id, d), -1.0);
      add(2 * d + 1, slot(id, 2), -mu);
    }
    flush(4);
  }
  // Forces between the nodes: a cubic segment is the Bezier curve with control points
  // (f0, f0 + h/3 f0', f1 - h/3 f1', f1) and lies in their convex hull, so with every control
  // point inside the friction pyramid (which implies f_z >= 0) and below f_max, the whole
  // polynomial is; the nodes are b0 and b3 (bounds and the friction rows above), here b1 and b2.
  {
    Eigen::Matrix<double, 5, 3> a;
    a << 1, 0, -mu, -1, 0, -mu, 0, 1, -mu, 0, -1, -mu, 0, 0, 1;
    int hull = 0;
    for (int f = 0; f < kNumFeet; ++f) {
      for (const Phase& ph : phases[f]) {
        if (!ph.stance) continue;
        const double dur = time_val[ph.t1] - time_val[ph.t0];
        for (int i = 0; i < 3; ++i) {
          for (int end = 0; end < 2; ++end) {
            const int id = ph.force[i + end];
            if (id == zero_node) continue;
            const int row = blocks[6].first + 5 * hull++;
            if (skip(row)) continue;
            // b = value + sign h/3 rate, h = dur / 3.
            const double sign = end == 0 ? 1.0 : -1.0;
            Lin3& q = fq;
            q.clear();
            q.v = value(id) + sign * dur / 9.0 * rate(id);
            for (int d = 0; d < 3; ++d) {
              q.add(slot(id, d), Eigen::Vector3d::Unit(d));
              q.add(slot(id, 3 + d), sign * dur / 9.0 * Eigen::Vector3d::Unit(d));
            }
            const Eigen::Vector3d dt1 = sign / 9.0 * rate(id);
            q.add(time_var[ph.t1], dt1, Eigen::Vector3d::Ones());
            q.add(time_var[ph.t0], Eigen::Vector3d(-dt1), Eigen::Vector3d::Ones());
            if (second_sink != nullptr) {  // d^2 b / d T1 d rate = -d^2 b / d T0 d rate = sign / 9
              for (int d = 0; d < 3; ++d) {
                q.add_second(time_var[ph.t1], slot(id, 3 + d), sign / 9.0 * Eigen::Vector3d::Unit(d));
                q.add_second(time_var[ph.t0], slot(id, 3 + d), -sign / 9.0 * Eigen::Vector3d::Unit(d));
              }
            }
            begin(row);
            const Eigen::Matrix<double, 5, 1> gv = a * q.v;
            for (int j = 0; j < 5; ++j) set_g(j, gv[j]);
            add_lin(0, a, q);
            flush(5);
          }
        }
      }
    }
  }
  g_out = nullptr;
  jac_out = nullptr;
}

// With the switch times fixed, every quantity the rows are made of (base position, orientation and
// their derivatives at a time, a foot's position, a force) is linear in the variables: each row is
// a function G of a few such 3-vectors q = A x, and its Hessian is A^T (d^2 G / dq^2) A, here block
// by block. Non-linear in the q: the dynamics' angular rows (in the Euler angles, rates and
// accelerations, by central differences of their analytic 3 x 9 Jacobian; and bilinear in the
// feet, the base and the forces), the kinematic box (R(e)^T (p - r): second derivatives of R in
// closed form), and the footholds' terrain rows (the smoothed height's curvature, by central
// differences of its gradient). Everything else is linear. With switch_times, the same blocks
// with the quantities' switch-time terms kept (constraint_hessian_first, hessian_timing), plus the
// second-order pass: eval_rows again with second_sink set, where every add_lin(r, j, q) adds
// (lambda_rows^T j) . d^2 q / dx^2 from q's second-order terms (segment, second_order; the force
// hull's control points), the only part of d^2 q that is not zero.
template <class M>
void Formulation::Impl::add_second_order(int r, const M& j, const Lin3& q) {
  if (q.n2 == 0) return;
  Eigen::Vector3d w = Eigen::Vector3d::Zero();  // lambda_rows^T dG/dq
  for (int k = 0; k < M::RowsAtCompileTime; ++k) w += j.row(k).transpose() * second_lambda[row0 + r + k];
  for (int s = 0; s < q.n2; ++s) second_sink->add(q.second[s].i, q.second[s].j, w.dot(q.second[s].c));
}

void Formulation::Impl::constraint_hessian(const double* x, const double* lambda, HessianSink& sink, bool switch_times) {
  struct Reset {  // the modes below end with the call, also when it throws
    Impl& m;
    ~Reset() {
      m.hessian_timing = false;
      m.second_sink = nullptr;
      m.second_lambda = nullptr;
    }
  } reset{*this};
  hessian_timing = switch_times;
  constraint_hessian_first(x, lambda, sink);
  hessian_timing = false;
  if (!switch_times) return;
  // The second-order part: every row built from a timed quantity, through eval_rows.
  second_sink = &sink;
  second_lambda = lambda;
  eval_rows(x, nullptr, nullptr);
}

void Formulation::Impl::constraint_hessian_first(const double* x, const double* lambda, HessianSink& sink) {
  load(x);
  Lin3 q, e, ed, edd, r, p, fq;
  Lin3 pe, ped, pedd, pr, pp, pf;
  // Dynamics: lambda_ang . (angular(e, ed, edd) - sum_f (p_f - r) x f_f).
  for (int k = 0; k < num_seg; ++k) {
    for (int side = 0; side < 2; ++side) {
      const double t = (k + side) * spec.dt;
      const int row = blocks[0].first + 12 * k + 6 * side;
      const Eigen::Vector3d la(lambda[row + 3], lambda[row + 4], lambda[row + 5]);
      if (la.isZero(0.0) && sink.pairs == nullptr) continue;
      base_in(k, t, false, 0, q);
      plain_terms(q, pr);
      base_in(k, t, true, 0, q);
      plain_terms(q, pe);
      base_in(k, t, true, 1, q);
      plain_terms(q, ped);
      base_in(k, t, true, 2, q);
      plain_terms(q, pedd);
      // Second derivatives of la . angular in (e, ed, edd): columns of e and ed by central
      // differences of la^T J; those of edd follow by symmetry (the rows are linear in edd).
      Eigen::Matrix<double, 9, 1> y;
      y << pe.v, ped.v, pedd.v;
      Eigen::Matrix<double, 9, 9> h = Eigen::Matrix<double, 9, 9>::Zero();
      Eigen::Matrix<double, 3, 9> jp, jm;
      for (int c = 0; c < 6; ++c) {
        const double step = 1e-5 * std::max(1.0, std::abs(y[c]));
        Eigen::Matrix<double, 9, 1> yp = y, ym = y;
        yp[c] += step;
        ym[c] -= step;
        angular_dynamics(yp.head<3>(), yp.segment<3>(3), yp.tail<3>(), robot.inertia, &jp);
        angular_dynamics(ym.head<3>(), ym.segment<3>(3), ym.tail<3>(), robot.inertia, &jm);
        h.col(c) = (jp - jm).transpose() * la / (2.0 * step);
      }
      const Eigen::Matrix<double, 6, 6> h6 = 0.5 * (h.topLeftCorner<6, 6>() + h.topLeftCorner<6, 6>().transpose());
      hessian_block(pe, pe, h6.topLeftCorner<3, 3>(), true, sink);
      hessian_block(ped, ped, h6.bottomRightCorner<3, 3>(), true, sink);
      hessian_block(pe, ped, h6.topRightCorner<3, 3>(), false, sink);
      hessian_block(pe, pedd, Eigen::Matrix3d(h.block<3, 3>(6, 0).transpose()), false, sink);
      hessian_block(ped, pedd, Eigen::Matrix3d(h.block<3, 3>(6, 3).transpose()), false, sink);
      // -(p - r) x f . la = (p - r)^T [la]x f.
      const Eigen::Matrix3d s = skew(la);
      for (int f = 0; f < kNumFeet; ++f) {
        force(f, t, q);
        plain_terms(q, pf);
        if (pf.n == 0) continue;
        foot(f, t, q);
        plain_terms(q, pp);
        hessian_block(pp, pf, s, false, sink);
        hessian_block(pr, pf, Eigen::Matrix3d(-s), false, sink);
      }
    }
  }
  // Kinematic box: lb . R(e)^T (p - r).
  for (int k = 0; k < num_seg + 1; ++k) {
    const double t = k * spec.dt;
    base(t, false, 0, q);
    plain_terms(q, pr);
    base(t, true, 0, q);
    plain_terms(q, pe);
    const Euler eu(pe.v);
    const std::array<std::array<Eigen::Matrix3d, 3>, 3> ddr = rotation_second_derivatives(pe.v);
    for (int f = 0; f < kNumFeet; ++f) {
      const int row = blocks[1].first + 3 * (k * kNumFeet + f);
      const Eigen::Vector3d lb(lambda[row], lambda[row + 1], lambda[row + 2]);
      if (lb.isZero(0.0) && sink.pairs == nullptr) continue;
      foot(f, t, q);
      plain_terms(q, pp);
      const Eigen::Vector3d rel = pp.v - pr.v;
      Eigen::Matrix3d hee, hep;
      for (int j = 0; j < 3; ++j) {
        for (int l = 0; l < 3; ++l) hee(j, l) = rel.dot(ddr[j][l] * lb);
        hep.row(j) = (eu.dr[j] * lb).transpose();
      }
      hessian_block(pe, pe, hee, true, sink);
      hessian_block(pe, pp, hep, false, sink);
      hessian_block(pe, pr, Eigen::Matrix3d(-hep), false, sink);
    }
  }
  // Footholds on the terrain: -lt h(x, y).
  if (map.kind() != terrain::TerrainKind::kFlat) {
    for (size_t i = 0; i < stance_nodes.size(); ++i) {
      const int id = stance_nodes[i];
      const double lt = lambda[blocks[3].first + static_cast<int>(i)];
      const Eigen::Vector3d v = value(id);
      const double step = 1e-6;
      Eigen::Matrix2d hh;
      for (int c = 0; c < 2; ++c) {
        Eigen::Vector2d gp, gm;
        map.smooth_height(v.x() + (c == 0 ? step : 0.0), v.y() + (c == 1 ? step : 0.0), &gp);
        map.smooth_height(v.x() - (c == 0 ? step : 0.0), v.y() - (c == 1 ? step : 0.0), &gm);
        hh.col(c) = (gp - gm) / (2.0 * step);
      }
      // Structural: a foothold away from every edge has no curvature at this point only.
      sink.add(slot(id, 0), slot(id, 0), -lt * hh(0, 0), true);
      sink.add(slot(id, 1), slot(id, 0), -lt * 0.5 * (hh(0, 1) + hh(1, 0)), true);
      sink.add(slot(id, 1), slot(id, 1), -lt * hh(1, 1), true);
    }
  }
}

double Formulation::Impl::cost_term(int term, double* grad) {
  const CostWeights& w = spec.costs;
  const double wd = w.derivative_weight;
  double total = 0.0;
  Eigen::Matrix4d g0, dg0, g1, dg1, g2, dg2;
  // Integral over one segment of one dimension: (p^(k) - ref)^2 + wd (p^(k+1))^2, weight wt.
  auto integral = [&](int a, int b, int d, int t0, int t1, double fa, double fb, int k,
                      double ref, double wt) {
    const double h = (fb - fa) * (time_val[t1] - time_val[t0]);
    hermite::gram(k, h, g0, dg0);
    hermite::gram(k + 1, h, g1, dg1);
    const Eigen::Matrix4d q = g0 + wd * g1, dq = dg0 + wd * dg1;
    const Eigen::Vector4d nv(node_val[a * 6 + d], node_val[a * 6 + 3 + d], node_val[b * 6 + d],
                             node_val[b * 6 + 3 + d]);
    Eigen::Vector4d c = Eigen::Vector4d::Zero(), dc = Eigen::Vector4d::Zero();
    if (ref != 0.0 && k == 0) {
      c = hermite::integral(h);
      dc = hermite::integral_dh(h);
    }
    const double j = nv.dot(q * nv) - 2 * ref * c.dot(nv) + ref * ref * h;
    total += wt * j;
    if (!grad) return;
    const Eigen::Vector4d dn = wt * (2 * q * nv - 2 * ref * c);
    const int vars[4] = {slot(a, d), slot(a, 3 + d), slot(b, d), slot(b, 3 + d)};
    for (int i = 0; i < 4; ++i) {
      if (vars[i] >= 0) grad[vars[i]] += dn[i];
    }
    const double djdh = wt * (nv.dot(dq * nv) - 2 * ref * dc.dot(nv) + ref * ref);
    if (time_var[t0] >= 0) grad[time_var[t0]] -= (fb - fa) * djdh;
    if (time_var[t1] >= 0) grad[time_var[t1]] += (fb - fa) * djdh;
  };
  auto base_segments = [&](bool angular, int d, double wt) {
    const std::vector<int>& nodes = angular ? base_ang : base_lin;
    for (int k = 0; k < num_seg; ++k) {
      integral(nodes[k], nodes[k + 1], d, zero_time, end_time, k * spec.dt / spec.horizon,
               (k + 1) * spec.dt / spec.horizon, 1, 0.0, wt);
    }
  };
  auto force_segments = [&](int d, double ref, double wt) {
    for (int f = 0; f < kNumFeet; ++f) {
      for (const Phase& ph : phases[f]) {
        if (!ph.stance) continue;
        for (int i = 0; i < 3; ++i) {
          integral(ph.force[i], ph.force[i + 1], d, ph.t0, ph.t1, i / 3.0, (i + 1) / 3.0, 0, ref, wt);
        }
      }
    }
  };
  switch (term) {
    case 0:
      if (w.base_z_velocity > 0) base_segments(false, 2, w.base_z_velocity);
      break;
    case 1:
      if (w.base_angular_velocity > 0) {
        for (int d = 0; d < 3; ++d) base_segments(true, d, w.base_angular_velocity);
      }
      break;
    case 2:
      if (w.force > 0) {
        force_segments(0, 0.0, w.force);
        force_segments(1, 0.0, w.force);
      }
      break;
    case 3:
      if (w.normal_force > 0) {
        // Desired normal force: the weight shared by the feet a gait has down on average.
        const double share = spec.gait == Gait::kTrot ? 2.0 : 3.0;
        force_segments(2, robot.mass * kGravity / share, w.normal_force);
      }
      break;
    case 4:
      if (w.edge > 0) {
        for (int id : stance_nodes) {
          if (fixed_xy(id)) continue;
          const Eigen::Vector3d q = value(id);
          Eigen::Vector2d gr;
          total += w.edge * map.edge_penalty(q.x(), q.y(), w.edge_sigma, grad ? &gr : nullptr);
          if (grad) {
            grad[slot(id, 0)] += w.edge * gr.x();
            grad[slot(id, 1)] += w.edge * gr.y();
          }
        }
      }
      break;
    case 6:
      if (w.swing_velocity > 0) {
        each_swing_half([&](int a, int b, int t0, int t1, double fa, double fb) {
          for (int d = 0; d < 3; ++d) integral(a, b, d, t0, t1, fa, fb, 1, 0.0, w.swing_velocity);
        });
      }
      break;
    case 5:
      if (w.swing_height > 0) {
        for (int f = 0; f < kNumFeet; ++f) {
          for (const Phase& ph : phases[f]) {
            if (ph.stance) continue;
            const double dz = value(ph.foot_node).z() -
                              0.5 * (value(ph.prev).z() + value(ph.next).z()) - spec.swing_clearance;
            total += w.swing_height * dz * dz;
            if (!grad) continue;
            const double gz = 2 * w.swing_height * dz;
            if (slot(ph.foot_node, 2) >= 0) grad[slot(ph.foot_node, 2)] += gz;
            if (slot(ph.prev, 2) >= 0) grad[slot(ph.prev, 2)] -= 0.5 * gz;
            if (slot(ph.next, 2) >= 0) grad[slot(ph.next, 2)] -= 0.5 * gz;
          }
        }
      }
      break;
    default:
      break;
  }
  return total;
}

int Formulation::Impl::cost_hessian(int* rows, int* cols, double* values) const {
  const CostWeights& w = spec.costs;
  const double wd = w.derivative_weight;
  int count = 0;
  auto emit = [&](int i, int j, double v) {
    if (i < 0 || j < 0) return;
    if (rows) {
      rows[count] = std::max(i, j);
      cols[count] = std::min(i, j);
    }
    if (values) values[count] = v;
    ++count;
  };
  Eigen::Matrix4d g0, dg0, ddg0, g1, dg1, ddg1;
  // The integral of cost_term: j(n, h) = n^T Q(h) n - 2 ref c(h) . n + ref^2 h, h = s (T1 - T0).
  auto integral = [&](int a, int b, int d, int t0, int t1, double fa, double fb, int k, double ref, double wt) {
    const double s = fb - fa;
    const double h = s * (time_val[t1] - time_val[t0]);
    hermite::gram(k, h, g0, dg0, &ddg0);
    hermite::gram(k + 1, h, g1, dg1, &ddg1);
    const Eigen::Matrix4d q = g0 + wd * g1, dq = dg0 + wd * dg1, ddq = ddg0 + wd * ddg1;
    const Eigen::Vector4d nv(node_val[a * 6 + d], node_val[a * 6 + 3 + d], node_val[b * 6 + d],
                             node_val[b * 6 + 3 + d]);
    Eigen::Vector4d dc = Eigen::Vector4d::Zero(), ddc = Eigen::Vector4d::Zero();
    if (ref != 0.0 && k == 0) {
      dc = hermite::integral_dh(h);
      ddc = hermite::integral_ddh();
    }
    const int vars[4] = {slot(a, d), slot(a, 3 + d), slot(b, d), slot(b, 3 + d)};
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j <= i; ++j) emit(vars[i], vars[j], wt * 2 * q(i, j));
    }
    const int tv[2] = {time_var[t0], time_var[t1]};
    if (tv[0] < 0 && tv[1] < 0) return;
    const Eigen::Vector4d jnh = wt * (2 * dq * nv - 2 * ref * dc);
    const double jhh = wt * (nv.dot(ddq * nv) - 2 * ref * ddc.dot(nv));
    const double sign[2] = {-s, s};  // dh / dT0, dh / dT1
    for (int e = 0; e < 2; ++e) {
      if (tv[e] < 0) continue;
      for (int i = 0; i < 4; ++i) emit(vars[i], tv[e], sign[e] * jnh[i]);
      emit(tv[e], tv[e], s * s * jhh);
    }
    if (tv[0] >= 0 && tv[1] >= 0) emit(tv[0], tv[1], -s * s * jhh);
  };
  if (w.base_z_velocity > 0 || w.base_angular_velocity > 0) {
    for (int k = 0; k < num_seg; ++k) {
      const double fa = k * spec.dt / spec.horizon, fb = (k + 1) * spec.dt / spec.horizon;
      if (w.base_z_velocity > 0) integral(base_lin[k], base_lin[k + 1], 2, zero_time, end_time, fa, fb, 1, 0.0, w.base_z_velocity);
      if (w.base_angular_velocity > 0) {
        for (int d = 0; d < 3; ++d) {
          integral(base_ang[k], base_ang[k + 1], d, zero_time, end_time, fa, fb, 1, 0.0, w.base_angular_velocity);
        }
      }
    }
  }
  const double share = spec.gait == Gait::kTrot ? 2.0 : 3.0;
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Phase& ph : phases[f]) {
      if (!ph.stance) continue;
      for (int i = 0; i < 3; ++i) {
        for (int d = 0; d < 3; ++d) {
          const double wt = d < 2 ? w.force : w.normal_force;
          if (wt <= 0) continue;
          const double ref = d < 2 ? 0.0 : robot.mass * kGravity / share;
          integral(ph.force[i], ph.force[i + 1], d, ph.t0, ph.t1, i / 3.0, (i + 1) / 3.0, 0, ref, wt);
        }
      }
    }
  }
  if (w.swing_velocity > 0) {
    each_swing_half([&](int a, int b, int t0, int t1, double fa, double fb) {
      for (int d = 0; d < 3; ++d) integral(a, b, d, t0, t1, fa, fb, 1, 0.0, w.swing_velocity);
    });
  }
  if (w.edge > 0) {
    // The Gaussian edge penalty's 2 x 2 Hessian per foothold by central differences of its
    // analytic gradient (a closed form would need the penalty's blend of edges spelled out twice).
    for (int id : stance_nodes) {
      const Eigen::Vector3d q = value(id);
      Eigen::Matrix2d hxy = Eigen::Matrix2d::Zero();
      if (values && !fixed_xy(id)) {
        const double e = 1e-5;
        for (int c = 0; c < 2; ++c) {
          Eigen::Vector2d gp, gm;
          const Eigen::Vector2d step = e * Eigen::Vector2d::Unit(c);
          map.edge_penalty(q.x() + step.x(), q.y() + step.y(), w.edge_sigma, &gp);
          map.edge_penalty(q.x() - step.x(), q.y() - step.y(), w.edge_sigma, &gm);
          hxy.col(c) = w.edge * (gp - gm) / (2 * e);
        }
      }
      emit(slot(id, 0), slot(id, 0), hxy(0, 0));
      emit(slot(id, 1), slot(id, 0), 0.5 * (hxy(1, 0) + hxy(0, 1)));
      emit(slot(id, 1), slot(id, 1), hxy(1, 1));
    }
  }
  if (w.swing_height > 0) {
    // (z - (z_prev + z_next) / 2 - c)^2: 2 w a a^T, a = (1, -1/2, -1/2).
    for (int f = 0; f < kNumFeet; ++f) {
      for (const Phase& ph : phases[f]) {
        if (ph.stance) continue;
        const int v[3] = {slot(ph.foot_node, 2), slot(ph.prev, 2), slot(ph.next, 2)};
        const double a[3] = {1.0, -0.5, -0.5};
        for (int i = 0; i < 3; ++i) {
          for (int j = 0; j <= i; ++j) emit(v[i], v[j], 2 * w.swing_height * a[i] * a[j]);
        }
      }
    }
  }
  return count;
}

// ---- Formulation ----

Formulation::Formulation(const ProblemSpec& spec, const RobotParams& robot,
                         const terrain::HeightMap& map)
    : impl_(std::make_unique<Impl>(spec, robot, map)) {
  impl_->build();
  Task t;
  t.goal = Eigen::Vector3d(1.0, 0.0, 0.0);
  set_task(t);
}

Formulation::~Formulation() = default;

const ProblemSpec& Formulation::spec() const { return impl_->spec; }
const RobotParams& Formulation::robot() const { return impl_->robot; }
const terrain::HeightMap& Formulation::terrain() const { return impl_->map; }
int Formulation::num_variables() const { return impl_->n; }
int Formulation::num_constraints() const { return impl_->m; }
int Formulation::jacobian_nonzeros() const { return static_cast<int>(impl_->cols.size()); }
std::array<int, 4> Formulation::variable_counts() const { return impl_->counts; }
const std::vector<VariableCategory>& Formulation::variable_categories() const {
  return impl_->category;
}

const char* category_name(VariableCategory c) {
  switch (c) {
    case VariableCategory::kBaseLinear:
      return "base_linear";
    case VariableCategory::kBaseAngular:
      return "base_angular";
    case VariableCategory::kFoot:
      return "feet";
    case VariableCategory::kForce:
      return "forces";
    case VariableCategory::kTiming:
      return "timing";
  }
  return "?";
}

std::uint64_t Formulation::layout_hash() const {
  const Impl& s = *impl_;
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a, 64 bit
  auto mix = [&h](std::int64_t v) {
    for (int b = 0; b < 8; ++b) {
      h ^= static_cast<std::uint64_t>(v >> (8 * b)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  auto mix_real = [&mix](double v) { mix(std::llround(v * 1e6)); };
  mix(static_cast<int>(s.spec.gait));
  mix(static_cast<int>(s.spec.env));
  mix(static_cast<int>(s.spec.variant));
  mix(s.spec.steps);
  mix_real(s.spec.horizon);
  mix_real(s.spec.dt);
  mix_real(s.spec.stand_time);
  mix_real(s.spec.timing_window);
  // Mixed only when not the default, so that the hashes of weights trained before it stay valid.
  if (s.spec.walk_start != 0) mix(1000 + s.spec.walk_start);
  mix(s.n);
  mix(s.m);
  for (int v = 0; v < s.n; ++v) {
    mix(static_cast<int>(s.category[v]));
    mix(s.var_slot[v]);
  }
  return h;
}

int Formulation::snap_footholds(Eigen::Ref<Eigen::VectorXd> x, double margin) const {
  const Impl& s = *impl_;
  if (s.map.kind() == terrain::TerrainKind::kFlat) return 0;
  int moved = 0;
  for (int id : s.stance_nodes) {
    const int vx = s.slot(id, 0), vy = s.slot(id, 1), vz = s.slot(id, 2);
    const Eigen::Vector2d p(x[vx], x[vy]);
    const double d = s.map.edge_distance(p.x(), p.y());
    // Off the edges and on the terrain already; or too far from any edge to have blended levels.
    if (d > 0.2 || (d >= margin && std::abs(s.map.height(p.x(), p.y()) - x[vz]) < 0.02)) continue;
    const Eigen::Vector2d n = s.map.nearest_edge_normal(p.x(), p.y());
    double best = kInf, best_step = 0.0;
    for (int k = -40; k <= 40; ++k) {  // +-0.2 m in 5 mm steps
      const double step = 0.005 * k;
      const Eigen::Vector2d q = p + step * n;
      if (s.map.edge_distance(q.x(), q.y()) < margin) continue;
      const double score = std::abs(s.map.height(q.x(), q.y()) - x[vz]) + 1e-3 * std::abs(step);
      if (score < best) {
        best = score;
        best_step = step;
      }
    }
    if (best == kInf) continue;
    const Eigen::Vector2d q = p + best_step * n;
    x[vx] = q.x();
    x[vy] = q.y();
    x[vz] = s.map.smooth_height(q.x(), q.y());
    ++moved;
  }
  return moved;
}

void Formulation::ease_into_fixed_base_states(Eigen::Ref<Eigen::VectorXd> x, double tau) const {
  const Impl& s = *impl_;
  if (!(tau > 0.0)) throw std::invalid_argument("nlp: ease_into_fixed_base_states: tau must be > 0");
  const double decay = std::exp(-s.spec.dt / tau);
  for (const std::vector<int>* nodes : {&s.base_lin, &s.base_ang}) {
    const int count = static_cast<int>(nodes->size());
    for (int end = 0; end < 2; ++end) {
      const auto node = [&](int j) { return (*nodes)[end == 0 ? j : count - 1 - j]; };
      for (int k = 0; k < 6; ++k) {
        const int v0 = s.slot(node(0), k);
        if (v0 < 0 || s.xl[v0] != s.xu[v0]) continue;
        const double offset = s.xl[v0] - x[v0];
        double w = 1.0;
        for (int j = 1; j < count; ++j) {
          w *= decay;
          const int v = s.slot(node(j), k);
          if (v >= 0) x[v] += w * offset;
        }
      }
    }
  }
}

void Formulation::transform(Eigen::Ref<Eigen::VectorXd> x, double dx, double dy, double yaw) const {
  const Impl& s = *impl_;
  const double c = std::cos(yaw), sn = std::sin(yaw);
  for (int v = 0; v < s.n; ++v) {
    const int k = s.var_slot[v];
    // Act once per (x, y) pair: at the x slot of a position or a rate; z slots, timing and the
    // Euler angles other than yaw are unchanged by a rotation about z.
    if (k < 0) continue;
    if (s.category[v] == VariableCategory::kBaseAngular) {
      if (k == 2) x[v] += yaw;
      continue;
    }
    if (k != 0 && k != 3) continue;
    const int vy = s.slot(s.var_node[v], k + 1);
    if (vy < 0) continue;  // not a pair (does not occur: x and y are variables together)
    const double a = x[v], b = x[vy];
    x[v] = c * a - sn * b;
    x[vy] = sn * a + c * b;
    // Forces and rates rotate only; positions also move.
    if (k == 0 && s.category[v] != VariableCategory::kForce) {
      x[v] += dx;
      x[vy] += dy;
    }
  }
}
const std::vector<Block>& Formulation::constraint_blocks() const { return impl_->blocks; }
const Task& Formulation::task() const { return impl_->task; }
const Eigen::VectorXd& Formulation::x_lower() const { return impl_->xl; }
const Eigen::VectorXd& Formulation::x_upper() const { return impl_->xu; }
const Eigen::VectorXd& Formulation::g_lower() const { return impl_->gl; }
const Eigen::VectorXd& Formulation::g_upper() const { return impl_->gu; }

void Formulation::set_task(const Task& task) {
  Impl& s = *impl_;
  s.task = task;
  const double hc = s.robot.com_height();
  auto fix = [&](int node, int k, double v) {
    const int var = s.slot(node, k);
    if (var >= 0) s.xl[var] = s.xu[var] = v;
  };
  const Eigen::Vector3d ends[2] = {task.start, task.goal};
  const int nodes[2] = {0, s.num_seg};
  for (int i = 0; i < 2; ++i) {
    const double z = s.map.smooth_height(ends[i].x(), ends[i].y()) + hc;
    const int lin = s.base_lin[nodes[i]], ang = s.base_ang[nodes[i]];
    fix(lin, 0, ends[i].x());
    fix(lin, 1, ends[i].y());
    fix(lin, 2, z);
    fix(ang, 0, 0.0);
    fix(ang, 1, 0.0);
    fix(ang, 2, ends[i].z());
    for (int k = 3; k < 6; ++k) {
      fix(lin, k, 0.0);
      fix(ang, k, 0.0);
    }
  }
  // The feet start where they stand: nominal stance under the start pose.
  const Eigen::Matrix3d rz = yaw_rotation(task.start.z());
  for (int f = 0; f < kNumFeet; ++f) {
    const int id = s.phases[f].front().foot_node;
    const Eigen::Vector3d p = Eigen::Vector3d(task.start.x(), task.start.y(), 0) + rz * s.robot.nominal_foot[f];
    fix(id, 0, p.x());
    fix(id, 1, p.y());
  }
  if (s.spec.variant == Variant::kFixFeet) {
    // Fixed footholds and apex x, y: take them from the heuristic (stored in the constants).
    heuristic(s.x_scratch);
  }
}

void Formulation::heuristic(Eigen::Ref<Eigen::VectorXd> x) const {
  Impl& s = *impl_;
  const Task& task = s.task;
  const double T = s.spec.horizon, hc = s.robot.com_height();
  const double z0 = s.map.smooth_height(task.start.x(), task.start.y()) + hc;
  const double z1 = s.map.smooth_height(task.goal.x(), task.goal.y()) + hc;
  auto pose = [&](double t) {
    const double a = std::clamp(t / T, 0.0, 1.0);
    Eigen::Vector4d p;
    p.head<3>() = (1 - a) * task.start + a * task.goal;
    p[3] = (1 - a) * z0 + a * z1;
    return p;  // x, y, yaw, z
  };
  x.setZero();
  auto put = [&](int node, int k, double v) {
    const int var = s.slot(node, k);
    if (var >= 0) x[var] = v;
    s.node_val[node * 6 + k] = v;  // constants (kFixFeet footholds) follow the heuristic too
  };
  const Eigen::Vector3d vel((task.goal.x() - task.start.x()) / T, (task.goal.y() - task.start.y()) / T,
                            (z1 - z0) / T);
  const double yaw_rate = (task.goal.z() - task.start.z()) / T;
  for (int k = 0; k <= s.num_seg; ++k) {
    const Eigen::Vector4d p = pose(k * s.spec.dt);
    const bool end = k == 0 || k == s.num_seg;
    put(s.base_lin[k], 0, p.x());
    put(s.base_lin[k], 1, p.y());
    put(s.base_lin[k], 2, p[3]);
    put(s.base_ang[k], 2, p.z());
    for (int d = 0; d < 3; ++d) put(s.base_lin[k], 3 + d, end ? 0.0 : vel[d]);
    put(s.base_ang[k], 5, end ? 0.0 : yaw_rate);
  }
  auto foothold = [&](int f, double t) {
    const Eigen::Vector4d p = pose(t);
    Eigen::Vector3d q = Eigen::Vector3d(p.x(), p.y(), 0) + yaw_rotation(p.z()) * s.robot.nominal_foot[f];
    q.z() = s.map.smooth_height(q.x(), q.y());
    return q;
  };
  auto in_stance = [&](double t) {
    int c = 0;
    for (int f = 0; f < kNumFeet; ++f) {
      for (const Impl::Phase& ph : s.phases[f]) {
        if (ph.stance && t >= ph.nominal_t0 - 1e-9 && t <= ph.nominal_t1 + 1e-9) {
          ++c;
          break;
        }
      }
    }
    return std::max(c, 1);
  };
  for (int f = 0; f < kNumFeet; ++f) {
    std::vector<Impl::Phase>& ph = s.phases[f];
    const int np = static_cast<int>(ph.size());
    for (int p = 0; p < np; ++p) {
      if (!ph[p].stance) continue;
      const double t = p == 0 ? 0.0 : (p == np - 1 ? T : 0.5 * (ph[p].nominal_t0 + ph[p].nominal_t1));
      const Eigen::Vector3d q = foothold(f, t);
      for (int d = 0; d < 3; ++d) put(ph[p].foot_node, d, q[d]);
      for (int i = 0; i < 4; ++i) {
        if (ph[p].force[i] == s.zero_node) continue;
        const double tn = ph[p].nominal_t0 + i / 3.0 * (ph[p].nominal_t1 - ph[p].nominal_t0);
        put(ph[p].force[i], 2, s.robot.mass * kGravity / in_stance(tn));
      }
    }
    for (int p = 0; p < np; ++p) {
      if (ph[p].stance) continue;
      const Eigen::Vector3d a = s.value(ph[p].prev), b = s.value(ph[p].next);
      const double dur = ph[p].nominal_t1 - ph[p].nominal_t0;
      put(ph[p].foot_node, 0, 0.5 * (a.x() + b.x()));
      put(ph[p].foot_node, 1, 0.5 * (a.y() + b.y()));
      put(ph[p].foot_node, 2, std::max(a.z(), b.z()) + s.spec.swing_clearance + 0.02);
      put(ph[p].foot_node, 3, (b.x() - a.x()) / dur);
      put(ph[p].foot_node, 4, (b.y() - a.y()) / dur);
    }
  }
  for (int f = 0; f < kNumFeet; ++f) {
    for (const Impl::Phase& ph : s.phases[f]) {
      if (s.time_var[ph.t1] >= 0) x[s.time_var[ph.t1]] = ph.nominal_t1;
    }
  }
  // Inside the bounds (the task fixes some of the above).
  x = x.cwiseMax(s.xl).cwiseMin(s.xu);
}

double Formulation::cost(const double* x) {
  impl_->load(x);
  double c = 0.0;
  for (int t = 0; t < num_cost_terms(); ++t) c += impl_->cost_term(t, nullptr);
  return c;
}

void Formulation::cost_gradient(const double* x, double* grad) {
  impl_->load(x);
  std::fill(grad, grad + impl_->n, 0.0);
  for (int t = 0; t < num_cost_terms(); ++t) impl_->cost_term(t, grad);
}

int Formulation::cost_hessian_entries() const { return impl_->cost_hessian(nullptr, nullptr, nullptr); }

void Formulation::cost_hessian_structure(int* rows, int* cols) const { impl_->cost_hessian(rows, cols, nullptr); }

void Formulation::cost_hessian_values(const double* x, double* values) {
  impl_->load(x);
  impl_->cost_hessian(nullptr, nullptr, values);
}

int Formulation::num_cost_terms() const { return 7; }

std::string Formulation::cost_term_name(int term) const {
  static const char* names[] = {"base_z_velocity", "base_angular_velocity", "force",         "normal_force",
                                "edge",            "swing_height",          "swing_velocity"};
  return term >= 0 && term < 7 ? names[term] : "unknown";
}

double Formulation::cost_term(int term, const double* x, double* grad) {
  impl_->load(x);
  return impl_->cost_term(term, grad);
}

void Formulation::constraints(const double* x, double* g) { impl_->eval_rows(x, g, nullptr); }

void Formulation::jacobian_structure(int* rows, int* cols) const {
  std::copy(impl_->rows_of_entry.begin(), impl_->rows_of_entry.end(), rows);
  std::copy(impl_->cols.begin(), impl_->cols.end(), cols);
}

void Formulation::jacobian_values(const double* x, double* values) {
  impl_->eval_rows(x, nullptr, values);
}

void Formulation::jacobian_rows(const double* x, double* values, const std::uint8_t* row_mask) {
  struct Reset {
    const std::uint8_t*& mask;
    ~Reset() { mask = nullptr; }
  } reset{impl_->row_mask};
  impl_->row_mask = row_mask;
  impl_->eval_rows(x, nullptr, values);
}

void Formulation::constraint_hessian(const double* x, const double* lambda, const int* index, double* values,
                                     bool switch_times) {
  Impl::HessianSink sink;
  sink.n = impl_->n;
  sink.index = index;
  sink.values = values;
  impl_->constraint_hessian(x, lambda, sink, switch_times);
}

void Formulation::constraint_hessian_pairs(const double* x, const double* lambda, std::vector<std::pair<int, int>>& pairs,
                                           bool switch_times) {
  Impl::HessianSink sink;
  sink.n = impl_->n;
  sink.pairs = &pairs;
  impl_->constraint_hessian(x, lambda, sink, switch_times);
}

std::vector<std::pair<int, int>> Formulation::row_units() const {
  std::vector<std::pair<int, int>> units;
  const std::vector<Block>& b = impl_->blocks;
  // The row counts eval_rows gives each begin() of a block: dynamics (one side of a node),
  // kinematic box, base clearance, terrain, swing clearance, friction, force hull.
  const int sizes[7] = {6, 3, 1, 1, 2, 4, 5};
  if (b.size() != 7) throw std::logic_error("nlp: row_units knows 7 constraint blocks");
  for (int i = 0; i < 7; ++i) {
    if (b[i].count % sizes[i] != 0) throw std::logic_error("nlp: row_units: block " + b[i].name + " is not whole units");
    for (int r = b[i].first; r < b[i].first + b[i].count; r += sizes[i]) units.emplace_back(r, sizes[i]);
  }
  return units;
}

void Formulation::scaling(double* x_scale, double* g_scale) const {
  const Impl& s = *impl_;
  const double weight = s.robot.mass * kGravity;
  const double f_unit = weight / 4, rate_unit = f_unit / 0.1;
  std::fill(x_scale, x_scale + s.n, 1.0);
  for (int id : s.force_nodes) {
    for (int d = 0; d < 3; ++d) {
      x_scale[s.slot(id, d)] = 1.0 / f_unit;
      x_scale[s.slot(id, 3 + d)] = 1.0 / rate_unit;
    }
  }
  std::fill(g_scale, g_scale + s.m, 1.0);
  const Block& dyn = s.blocks[0];
  for (int i = 0; i < dyn.count; ++i) {
    g_scale[dyn.first + i] = i % 6 < 3 ? 1.0 / kGravity : 1.0 / (0.3 * weight);
  }
  for (int b : {5, 6}) {
    for (int i = 0; i < s.blocks[b].count; ++i) g_scale[s.blocks[b].first + i] = 1.0 / f_unit;
  }
}

double Formulation::max_violation(const double* x) {
  Impl& s = *impl_;
  s.eval_rows(x, s.g_scratch.data(), nullptr);
  double v = 0.0;
  for (int i = 0; i < s.m; ++i) v = std::max({v, s.gl[i] - s.g_scratch[i], s.g_scratch[i] - s.gu[i]});
  for (int i = 0; i < s.n; ++i) v = std::max({v, s.xl[i] - x[i], x[i] - s.xu[i]});
  return v;
}

State Formulation::sample(const double* x, double t) {
  Impl& s = *impl_;
  s.load(x);
  Lin3 q;
  State st;
  s.base(t, false, 0, q);
  st.com = q.v;
  s.base(t, false, 1, q);
  st.com_velocity = q.v;
  s.base(t, true, 0, q);
  st.euler = q.v;
  s.base(t, true, 1, q);
  st.euler_rate = q.v;
  st.angular_velocity = Euler(st.euler).e * st.euler_rate;
  for (int f = 0; f < kNumFeet; ++f) {
    s.foot(f, t, q);
    st.foot[f] = q.v;
    s.force(f, t, q);
    st.force[f] = q.v;
    st.contact[f] = s.phases[f][s.phase_of(f, t)].stance;
  }
  return st;
}

}  // namespace stride::nlp
