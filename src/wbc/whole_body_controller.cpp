#include "stride/wbc/whole_body_controller.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "stride/model/algorithms.hpp"
#include "stride/model/geometry.hpp"
#include "stride/wbc/qp_solver.hpp"

namespace stride::wbc {

const char* to_string(QpOutcome o) {
  switch (o) {
    case QpOutcome::kOptimal: return "optimal";
    case QpOutcome::kCapped: return "capped";
    case QpOutcome::kInfeasible: return "infeasible";
    case QpOutcome::kError: return "error";
  }
  return "?";
}

bool WbcOutput::ok() const {
  for (QpOutcome o : level) {
    if (o == QpOutcome::kInfeasible || o == QpOutcome::kError) return false;
  }
  return true;
}

namespace {

template <int R, int C>
using MatMax = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, R, C>;
template <int R>
using VecMax = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, R, 1>;

constexpr int kMaxTask2 = 6 + 3 * model::kNumFeet;  // base + every foot in swing

// Rotation vector of r (the log map), for the orientation error.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

}  // namespace

using Level1 = QpSolver<kMaxVars, kMaxEq1, kMaxIneq>;
using Level23 = QpSolver<kNullDim, 0, kMaxIneq>;

// A solver, its problem and the last active set (the next tick's warm start).
template <class Solver>
struct QpLevel {
  explicit QpLevel(const QpSettings& settings) : solver(settings) { problem.set_zero(); }
  Solver solver;
  typename Solver::Problem problem;
  std::array<int, kMaxIneq> warm{};
  int num_warm = 0;

  const typename Solver::Result& solve() {
    const auto& r = solver.solve(problem, std::span<const int>(warm.data(), num_warm));
    num_warm = 0;
    for (int i : r.active_inequalities()) warm[num_warm++] = i;
    return r;
  }
};

struct WbcWorkspace {
  explicit WbcWorkspace(const QpSettings& s1, const QpSettings& s23)
      : level1(s1), level2(s23), level3(s23), a1(kMaxEq1, kMaxVars), b1(kMaxEq1),
        ci(kMaxIneq, kMaxVars), ci0(kMaxIneq), a1t(kMaxVars, kMaxEq1), qr1(kMaxVars, kMaxEq1),
        q1(kMaxVars, kMaxVars), z1(kMaxVars, kNullDim), x(kMaxVars), a2(kMaxTask2, kMaxVars),
        b2(kMaxTask2), rhs(kMaxTask2), a2z(kMaxTask2, kNullDim), a2zt(kNullDim, kMaxTask2),
        qr2(kNullDim, kMaxTask2), q2(kNullDim, kNullDim), n2(kNullDim, kNullDim),
        z2(kMaxVars, kNullDim), ciz(kMaxIneq, kNullDim), cix(kMaxIneq) {}

  QpLevel<Level1> level1;
  QpLevel<Level23> level2, level3;

  MatMax<kMaxEq1, kMaxVars> a1;
  VecMax<kMaxEq1> b1;
  MatMax<kMaxIneq, kMaxVars> ci;
  VecMax<kMaxIneq> ci0;
  MatMax<kMaxVars, kMaxEq1> a1t;
  Eigen::HouseholderQR<MatMax<kMaxVars, kMaxEq1>> qr1;
  MatMax<kMaxVars, kMaxVars> q1;
  MatMax<kMaxVars, kNullDim> z1;
  VecMax<kMaxVars> x;

  MatMax<kMaxTask2, kMaxVars> a2;
  VecMax<kMaxTask2> b2, rhs;
  MatMax<kMaxTask2, kNullDim> a2z;
  MatMax<kNullDim, kMaxTask2> a2zt;
  Eigen::ColPivHouseholderQR<MatMax<kNullDim, kMaxTask2>> qr2;
  MatMax<kNullDim, kNullDim> q2;
  MatMax<kNullDim, kNullDim> n2;
  MatMax<kMaxVars, kNullDim> z2;
  MatMax<kMaxIneq, kNullDim> ciz;
  VecMax<kMaxIneq> cix;
};

QpOutcome outcome_of(QpStatus s) {
  switch (s) {
    case QpStatus::kOptimal: return QpOutcome::kOptimal;
    case QpStatus::kMaxIterationsFeasible: return QpOutcome::kCapped;
    case QpStatus::kInfeasible:
    case QpStatus::kMaxIterationsInfeasible: return QpOutcome::kInfeasible;
    default: return QpOutcome::kError;
  }
}

QpSettings level_settings(const WbcParams& p) {
  QpSettings s;
  s.max_iterations = p.max_qp_iterations;
  return s;
}

WholeBodyController::WholeBodyController(const model::Model& model, const WbcParams& params)
    : model_(model),
      params_(params),
      data_(model),
      ws_(std::make_unique<WbcWorkspace>(level_settings(params), level_settings(params))) {
  for (int j = 0; j < model::kNj; ++j) {
    const double limit = params.swing_velocity_limit[j];
    if (std::isnan(limit) || limit <= 0.0 || !(params.velocity_horizon_s > 0.0)) {
      throw std::invalid_argument("wbc: swing_velocity_limit[" + std::to_string(j) + "] is " + std::to_string(limit) +
                                  " rad/s with velocity_horizon_s " + std::to_string(params.velocity_horizon_s) +
                                  " s; allowed: a limit > 0 (infinite: none) and a horizon > 0");
    }
  }
}

WholeBodyController::~WholeBodyController() = default;

namespace {

// One level below the first: min |a (x + z y) - rhs|^2 + reg |y|^2 subject to every level-1
// inequality ci (x + z y) + ci0 >= 0, in the null space z of the levels above; x moves by z y.
template <class A, class Z>
void solve_in_null_space(WbcWorkspace& w, QpLevel<Level23>& lv, const A& a, const Z& z, int dim,
                         int mi, double regularization, QpOutcome* outcome, int* iterations) {
  const int rows = static_cast<int>(a.rows());
  w.a2z.resize(rows, dim);
  w.a2z.noalias() = a * z;
  w.rhs.head(rows) -= a * w.x;
  auto& p = lv.problem;
  p.set_zero();
  p.n = dim;
  p.me = 0;
  p.H.topLeftCorner(dim, dim).noalias() = w.a2z.transpose() * w.a2z;
  // Regularization relative to the task's own scale: enough for a strictly convex QP where the
  // task leaves directions free, too small to bias the task (it pulls toward the level above).
  const double scale = std::max(1.0, p.H.topLeftCorner(dim, dim).trace() / dim);
  p.H.topLeftCorner(dim, dim).diagonal().array() += regularization * scale;
  p.g.head(dim).noalias() = -w.a2z.transpose() * w.rhs.head(rows);
  // Every level-1 inequality, as seen from this level's space. A row that this space cannot
  // move (its projection vanishes) is a constant here, satisfied by the level above up to
  // round-off: it is left out rather than handed to the solver as 0 >= -1e-12.
  w.ciz.resize(mi, dim);
  w.ciz.noalias() = w.ci * z;
  w.cix.resize(mi);
  w.cix.noalias() = w.ci * w.x;
  int rows_in = 0;
  for (int i = 0; i < mi; ++i) {
    if (w.ciz.row(i).norm() <= 1e-9 * (1.0 + w.ci.row(i).norm())) continue;
    p.CI.row(rows_in).head(dim) = w.ciz.row(i);
    // y = 0 (the level above's solution) is feasible by construction; its round-off on an
    // active row is forgiven, or a nearly parallel row would call the level infeasible.
    const double slack = w.cix[i] + w.ci0[i];
    p.ci0[rows_in] = slack > -1e-6 ? std::max(slack, 0.0) : slack;
    ++rows_in;
  }
  p.mi = rows_in;
  const auto& r = lv.solve();
  *outcome = outcome_of(r.status);
  *iterations = r.iterations;
  if (r.has_solution()) w.x.noalias() += z * r.x.head(dim);
}

}  // namespace

WholeBodyController::Sizes WholeBodyController::sizes_of(const WbcReference& ref) const {
  Sizes s;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    s.stance_index[leg] = ref.stance[leg] ? s.nc++ : -1;
  }
  s.n = model::kNv + 3 * s.nc;
  s.m1 = 6 + 3 * s.nc;
  // The swing legs' joint-speed rows (finite limits only) follow the stance feet's.
  int speed_rows = 0;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    if (ref.stance[leg]) continue;
    for (int joint : model_.leg_joints[leg]) speed_rows += std::isfinite(params_.swing_velocity_limit[joint]) ? 2 : 0;
  }
  s.mi = 2 * model::kNj + 6 * s.nc + speed_rows;
  return s;
}

// Level 1: equations of motion (base rows) and stance feet at rest; torque and force bounds and
// the swing joints' speed bound (with swing_position_limits, also towards their position limits).
void WholeBodyController::level1_rows(const model::ConfigVector& q, const model::TangentVector& v,
                                      const WbcReference& ref, const Sizes& s) {
  WbcWorkspace& w = *ws_;
  const model::MassMatrix& m = data_.mass_matrix;
  const model::TangentVector& h = data_.nle;
  w.a1.setZero(s.m1, s.n);
  w.b1.setZero(s.m1);
  w.a1.block(0, 0, 6, model::kNv) = m.topRows<6>();
  w.b1.head<6>() = -h.head<6>();
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const int k = s.stance_index[leg];
    if (k < 0) continue;
    const model::FootJacobian& j = data_.foot_jacobian[leg];
    w.a1.block(0, model::kNv + 3 * k, 6, 3) = -j.leftCols<6>().transpose();
    w.a1.block(6 + 3 * k, 0, 3, model::kNv) = j;
    w.b1.segment<3>(6 + 3 * k) = -data_.foot_jdot_v[leg];
  }
  w.ci.setZero(s.mi, s.n);
  w.ci0.setZero(s.mi);
  // tau = M_j qdd + h_j - J_cj' f within +-limit.
  for (int j = 0; j < model::kNj; ++j) {
    const int row = 6 + j;
    w.ci.block(2 * j, 0, 1, model::kNv) = -m.row(row);
    w.ci.block(2 * j + 1, 0, 1, model::kNv) = m.row(row);
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      const int k = s.stance_index[leg];
      if (k < 0) continue;
      const Eigen::RowVector3d jt = data_.foot_jacobian[leg].col(row).transpose();
      w.ci.block(2 * j, model::kNv + 3 * k, 1, 3) = jt;
      w.ci.block(2 * j + 1, model::kNv + 3 * k, 1, 3) = -jt;
    }
    w.ci0[2 * j] = params_.torque_limit[j] - h[row];
    w.ci0[2 * j + 1] = params_.torque_limit[j] + h[row];
  }
  const double mu = params_.friction;
  const double weight_share = model_.total_mass * 9.81 / std::max(s.nc, 1);
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const int k = s.stance_index[leg];
    if (k < 0) continue;
    const int r = 2 * model::kNj + 6 * k;
    const int c = model::kNv + 3 * k;
    // A slipping foot may push less: its normal force is capped near half its share.
    const bool slipping = data_.foot_velocity[leg].head<2>().norm() > params_.slip_velocity &&
                          s.nc >= params_.slip_cap_min_stance;
    const double fz_max = slipping ? 0.5 * weight_share : params_.max_normal_force;
    w.ci(r, c + 2) = 1.0;
    w.ci0[r] = -params_.min_normal_force;
    w.ci(r + 1, c + 2) = -1.0;
    w.ci0[r + 1] = fz_max;
    for (int axis = 0; axis < 2; ++axis) {
      w.ci(r + 2 + 2 * axis, c + 2) = mu;
      w.ci(r + 2 + 2 * axis, c + axis) = -1.0;
      w.ci(r + 3 + 2 * axis, c + 2) = mu;
      w.ci(r + 3 + 2 * axis, c + axis) = 1.0;
    }
  }
  // qd + horizon qdd within +-limit, for a swing leg's joints: -horizon qdd + limit - qd >= 0
  // and horizon qdd + limit + qd >= 0, with qd taken within +-limit: a joint already past the
  // limit (a stance leg's just lifted off, or an overshoot) must not speed up further, but is not
  // made to brake within the horizon, which the torque limits might not allow (level 1 would be
  // infeasible and the controller fail, where the drive tolerates up to 1.5 times the limit).
  const double horizon = params_.velocity_horizon_s;
  for (int leg = 0, row = 2 * model::kNj + 6 * s.nc; leg < model::kNumFeet; ++leg) {
    if (ref.stance[leg]) continue;
    for (int joint : model_.leg_joints[leg]) {
      const double limit = params_.swing_velocity_limit[joint];
      if (!std::isfinite(limit)) continue;
      const double qd = std::clamp(v[6 + joint], -limit, limit);
      double up = limit - qd, down = limit + qd;  // qdd <= up / horizon, qdd >= -down / horizon
      if (params_.swing_position_limits) {
        // Towards a position limit no faster than its distance (less the margin) over
        // position_time_s, within +-limit, so that the rows never contradict each other.
        const double brake = -horizon * params_.position_brake_rad_s2;
        const double qj = q[7 + joint], m = params_.position_margin_rad, tp = params_.position_time_s;
        const double u = std::clamp((params_.joint_upper[joint] - m - qj) / tp, -limit, limit);
        const double l = std::clamp((params_.joint_lower[joint] + m - qj) / tp, -limit, limit);
        if (u < limit) up = std::min(up, std::max(u - qd, brake));
        if (l > -limit) down = std::min(down, std::max(qd - l, brake));
      }
      w.ci(row, 6 + joint) = -horizon;
      w.ci0[row++] = up;
      w.ci(row, 6 + joint) = horizon;
      w.ci0[row++] = down;
    }
  }
}

void WholeBodyController::solve_level1(const Sizes& s) {
  WbcWorkspace& w = *ws_;
  // Null space of the level-1 equalities: the last n - m1 columns of Q in A1' = QR.
  w.a1t = w.a1.transpose();
  w.qr1.compute(w.a1t);
  w.q1.setIdentity(s.n, s.n);
  w.q1.applyOnTheLeft(w.qr1.householderQ());
  w.z1 = w.q1.rightCols(s.n - s.m1);
  // Level 1's objective only picks a feasible point (the smallest accelerations and forces);
  // the levels below refine it.
  auto& p1 = w.level1.problem;
  p1.set_zero();
  p1.n = s.n;
  p1.me = s.m1;
  p1.mi = s.mi;
  // Forces weigh little here, so level 1 carries the weight with the feet rather than letting
  // the robot fall: a starting point close to what the levels below want.
  p1.H.topLeftCorner(s.n, s.n).setIdentity();
  p1.H.diagonal().segment(model::kNv, 3 * s.nc).setConstant(1e-4);
  p1.CE.topLeftCorner(s.m1, s.n) = w.a1;
  p1.ce0.head(s.m1) = -w.b1;
  p1.CI.topLeftCorner(s.mi, s.n) = w.ci;
  p1.ci0.head(s.mi) = w.ci0;
  const auto& r1 = w.level1.solve();
  out_.level[0] = outcome_of(r1.status);
  out_.iterations[0] = r1.iterations;
  w.x = r1.x.head(s.n);
}

// Level 2: base motion and swing feet, within Z1, keeping every level-1 inequality.
void WholeBodyController::solve_level2(const model::ConfigVector& q, const model::TangentVector& v,
                                       const WbcReference& ref, const Sizes& s) {
  WbcWorkspace& w = *ws_;
  const Eigen::Matrix3d r = model::base_rotation(q);
  const Eigen::Vector3d v_b = v.head<3>(), w_b = v.segment<3>(3);
  const Eigen::Vector3d a_world = ref.base_acceleration +
                                  params_.kp_base_linear * (ref.base_position - q.head<3>()) +
                                  params_.kd_base_linear * (ref.base_velocity - r * v_b);
  const Eigen::Vector3d alpha_world =
      ref.base_angular_acceleration +
      params_.kp_base_angular * rotation_log(ref.base_rotation * r.transpose()) +
      params_.kd_base_angular * (ref.base_angular_velocity - r * w_b);
  int m2 = 6;
  for (bool st : ref.stance) m2 += st ? 0 : 3;
  w.a2.setZero(m2, s.n);
  w.b2.setZero(m2);
  w.a2.block<3, 3>(0, 0).setIdentity();
  w.b2.head<3>() = r.transpose() * a_world - w_b.cross(v_b);
  w.a2.block<3, 3>(3, 3).setIdentity();
  w.b2.segment<3>(3) = r.transpose() * alpha_world;
  for (int leg = 0, row = 6; leg < model::kNumFeet; ++leg) {
    if (ref.stance[leg]) continue;
    Eigen::Vector3d a_foot =
        ref.foot_acceleration[leg] +
        params_.kp_swing * (ref.foot_position[leg] - data_.foot_position[leg]) +
        params_.kd_swing * (ref.foot_velocity[leg] - data_.foot_velocity[leg]);
    // A swing foot asked to accelerate harder than the leg can without pushing the body (a short
    // swing of a plan) lags instead: the base task shares this level (docs/wbc.md).
    const double a_norm = a_foot.norm();
    if (a_norm > params_.max_swing_acceleration) a_foot *= params_.max_swing_acceleration / a_norm;
    const double sw = params_.swing_task_weight;
    w.a2.block(row, 0, 3, model::kNv) = sw * data_.foot_jacobian[leg];
    w.b2.segment<3>(row) = sw * (a_foot - data_.foot_jdot_v[leg]);
    row += 3;
  }
  w.rhs.head(m2) = w.b2;
  solve_in_null_space(w, w.level2, w.a2, w.z1, kNullDim, s.mi, params_.regularization,
                      &out_.level[1], &out_.iterations[1]);
}

// Level 3: contact forces toward the reference (or toward zero: the smallest forces), in the
// null space of level 2 within Z1.
void WholeBodyController::solve_level3(const WbcReference& ref, const Sizes& s) {
  WbcWorkspace& w = *ws_;
  w.a2zt = w.a2z.transpose();
  w.qr2.compute(w.a2zt);
  const int rank2 = static_cast<int>(w.qr2.rank());
  const int dim3 = kNullDim - rank2;
  if (dim3 <= 0) {
    out_.level[2] = QpOutcome::kOptimal;
    out_.iterations[2] = 0;
    return;
  }
  w.q2.setIdentity(kNullDim, kNullDim);
  w.q2.applyOnTheLeft(w.qr2.householderQ());
  w.n2 = w.q2.rightCols(dim3);
  w.z2.noalias() = w.z1 * w.n2;
  w.a2.setZero(3 * s.nc, s.n);
  w.b2.setZero(3 * s.nc);
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const int k = s.stance_index[leg];
    if (k < 0) continue;
    w.a2.block<3, 3>(3 * k, model::kNv + 3 * k).setIdentity();
    if (ref.has_forces) w.b2.segment<3>(3 * k) = ref.force[leg];
  }
  w.rhs.head(3 * s.nc) = w.b2;
  solve_in_null_space(w, w.level3, w.a2, w.z2, dim3, s.mi, params_.regularization,
                      &out_.level[2], &out_.iterations[2]);
}

const WbcOutput& WholeBodyController::update(const model::ConfigVector& q,
                                             const model::TangentVector& v,
                                             const WbcReference& ref) {
  model::crba(model_, data_, q);
  model::nonlinear_effects(model_, data_, q, v);
  model::foot_kinematics(model_, data_, q, v);
  const Sizes s = sizes_of(ref);
  out_.stance_feet = s.nc;
  level1_rows(q, v, ref, s);
  solve_level1(s);
  solve_level2(q, v, ref, s);
  solve_level3(ref, s);

  // Torques from the joint rows of the equations of motion.
  const WbcWorkspace& w = *ws_;
  out_.qdd = w.x.head<model::kNv>();
  model::TangentVector gen = data_.mass_matrix * out_.qdd + data_.nle;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const int k = s.stance_index[leg];
    if (k < 0) {
      out_.force[leg].setZero();
      continue;
    }
    out_.force[leg] = w.x.segment<3>(model::kNv + 3 * k);
    gen.noalias() -= data_.foot_jacobian[leg].transpose() * out_.force[leg];
  }
  out_.tau = gen.tail<model::kNj>();
  return out_;
}

}  // namespace stride::wbc
