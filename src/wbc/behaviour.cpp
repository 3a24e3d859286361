#include "stride/wbc/behaviour.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "stride/wbc/plan_table.hpp"
#include "stride/model/algorithms.hpp"

namespace stride::wbc {
namespace {

// 3x^2 - 2x^3 and its first two derivatives in x.
struct Smooth {
  double s, ds, dds;
};
Smooth smoothstep(double x) {
  if (x <= 0.0) return {0.0, 0.0, 0.0};
  if (x >= 1.0) return {1.0, 0.0, 0.0};
  return {x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x), 6.0 - 12.0 * x};
}

// 10x^3 - 15x^4 + 6x^5 and its first two derivatives in x: zero velocity and acceleration at the
// ends.
Smooth quintic(double x) {
  if (x <= 0.0) return {0.0, 0.0, 0.0};
  if (x >= 1.0) return {1.0, 0.0, 0.0};
  const double x2 = x * x;
  return {x2 * x * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) * (1.0 - x),
          60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)};
}

// Diagonal pair `pair` (0: LF and RH, 1: RF and LH).
constexpr std::array<std::array<int, 2>, 2> kDiagonal{{{0, 3}, {1, 2}}};

Eigen::Matrix3d yaw_rotation(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// A base rotation pitched nose up by `pitch` about its heading's lateral axis.
Eigen::Matrix3d pitched(const Eigen::Matrix3d& base, double pitch) {
  if (pitch == 0.0) return base;
  return Eigen::AngleAxisd(-pitch, ReachProfile::lateral_axis(base)).toRotationMatrix() * base;
}

// The position of a leg's HFE joint in data (the joint's child body: joint index + 1).
Eigen::Vector3d hfe_position(const model::Model& model, const model::Data& data, int leg) {
  return data.o_p[model.leg_joints[leg][1] + 1];
}

}  // namespace

WbcParams wbc_params_for(const config::Board& board) {
  WbcParams params;
  for (int j = 0; j < core::kNumJoints; ++j) {
    params.torque_limit[j] = board.joints[j].torque_limit_nm;
    params.swing_velocity_limit[j] = board.joints[j].velocity_limit_rad_s;
    params.joint_lower[j] = board.joints[j].position_limit_rad.min;
    params.joint_upper[j] = board.joints[j].position_limit_rad.max;
  }
  return params;
}

Behaviour::Behaviour(const model::Model& model, const WbcParams& wbc_params, Motion motion,
                     const BehaviourParams& params)
    : model_(model),
      controller_(model, wbc_params),
      motion_(motion),
      p_(params),
      controller_params_slip_(wbc_params.slip_velocity) {
  phase_.fill(ContactPhase::kStance);
  // Each leg's reach: the HFE-to-foot distance with HAA and HFE at zero and the knee bent by
  // reach_knee_rad either way (the smaller of the two, should the leg's offsets make them differ).
  model::Data data(model_);
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    reach_[leg] = std::numeric_limits<double>::infinity();
    for (double sign : {-1.0, 1.0}) {
      model::ConfigVector q = model::ConfigVector::Zero();
      q[6] = 1.0;  // identity quaternion (x, y, z, w)
      q[7 + model_.leg_joints[leg][2]] = sign * p_.reach_knee_rad;
      model::foot_jacobians(model_, data, q);
      const double d = (data.foot_position[leg] - hfe_position(model_, data, leg)).norm();
      reach_[leg] = std::min(reach_[leg], d);
      hip_[leg] = hfe_position(model_, data, leg);  // the base at the origin, unrotated
    }
  }
}

bool Behaviour::on_steps() const {
  return motion_ == Motion::kPlan && terrain_ && terrain_->kind() != terrain::TerrainKind::kFlat;
}

bool Behaviour::own_swings() const { return p_.own_swings_on_steps && on_steps(); }

void Behaviour::set_plan(const PlanTable* plan) {
  plan_ = plan;
  if (!plan || !terrain_ || terrain_->kind() == terrain::TerrainKind::kFlat || plan->terrain_kind() != terrain_->kind()) {
    return;
  }
  planned_terrain_ = terrain::HeightMap(plan->terrain_kind(), plan->pallet(), terrain_->smoothing());
  terrain_ = &planned_terrain_;
}

void Behaviour::set_terrain(const terrain::HeightMap* terrain) {
  terrain_ = terrain;
  if (!own_swings()) return;
  WbcParams& w = controller_.params();
  w.swing_task_weight = p_.step_swing_task_weight;
  w.max_swing_acceleration = p_.step_max_swing_acceleration;
  w.swing_position_limits = p_.step_swing_position_limits;
  w.slip_cap_min_stance = p_.step_slip_cap_min_stance;
}

double Behaviour::ground_at(const Eigen::Vector3d& p) const {
  return terrain_ ? terrain_->height(p.x(), p.y()) : 0.0;
}

void Behaviour::clear_step_edges(int leg) {
  if (!terrain_) return;
  const Eigen::Vector3d act = controller_.data().foot_position[leg];
  Eigen::Vector3d& ref = ref_.foot_position[leg];
  const double radius = model_.foot_radius[leg];
  const double here = ground_at(act);
  // The ground between the foot and its reference, sampled every 2 cm or so.
  const Eigen::Vector2d from = act.head<2>(), to = ref.head<2>();
  const int samples = std::clamp(static_cast<int>((to - from).norm() / 0.02), 1, 32);
  double top = here;
  for (int i = 1; i <= samples; ++i) {
    const Eigen::Vector2d p = from + (to - from) * (static_cast<double>(i) / samples);
    top = std::max(top, terrain_->height(p.x(), p.y()));
  }
  if (top <= here + p_.edge_rise_m) return;  // no step up on the way
  // Over the step: the reference stays above its edge, and the foot moves towards it no further
  // than where the ground below it is still clear of the foot.
  const double need = top + radius + p_.edge_clearance_m;
  // The reference a little above the height the foot must reach, so that it gets there.
  if (ref.z() < need + p_.edge_overshoot_m) {
    ref.z() = need + p_.edge_overshoot_m;
    ref_.foot_velocity[leg].z() = std::max(ref_.foot_velocity[leg].z(), 0.0);
    ref_.foot_acceleration[leg].z() = std::max(ref_.foot_acceleration[leg].z(), 0.0);
  }
  const double clear_below = act.z() - radius - p_.edge_clearance_m;
  double allowed = 1.0;
  for (int i = 1; i <= samples; ++i) {
    const double s = static_cast<double>(i) / samples;
    const Eigen::Vector2d p = from + (to - from) * s;
    if (terrain_->height(p.x(), p.y()) > clear_below) {
      allowed = static_cast<double>(i - 1) / samples;
      break;
    }
  }
  if (allowed < 1.0) {
    ref.head<2>() = from + (to - from) * allowed;
    ref_.foot_velocity[leg].head<2>().setZero();
    ref_.foot_acceleration[leg].head<2>().setZero();
  }
  ++edge_ticks_;
}

void Behaviour::own_swing(int leg, const PlanSample& p, double rate) {
  const double T = p.swing_duration[leg] / rate;  // on the controller's clock
  if (!(T > 0.0)) return;
  const double s = std::clamp(p.swing_progress[leg], 0.0, 1.0);
  const Eigen::Vector3d from = swing_start_[leg], to = p.swing_to[leg];
  const double radius = model_.foot_radius[leg];
  // The highest ground under the way across, every 2 cm or so.
  const Eigen::Vector2d a = from.head<2>(), b = to.head<2>();
  const int samples = std::clamp(static_cast<int>((b - a).norm() / 0.02), 1, 48);
  double top = -std::numeric_limits<double>::infinity();
  for (int i = 0; i <= samples; ++i) {
    const Eigen::Vector2d q = a + (b - a) * (static_cast<double>(i) / samples);
    top = std::max(top, ground_at(Eigen::Vector3d(q.x(), q.y(), 0.0)));
  }
  const double peak_z = std::max({from.z(), to.z(), top + radius}) + p_.swing_height_m;
  const bool step_up = to.z() > from.z() + p_.step_up_m;
  // Height: a quintic up to peak_z, then one down onto the foothold.
  const double sp = step_up ? p_.step_up_peak : 0.5;
  double z, dz, ddz;
  if (s < sp) {
    const Smooth u = quintic(s / sp);
    const double h = peak_z - from.z();
    z = from.z() + h * u.s;
    dz = h * u.ds / (sp * T);
    ddz = h * u.dds / (sp * sp * T * T);
  } else {
    const Smooth u = quintic((s - sp) / (1.0 - sp));
    const double h = to.z() - peak_z;
    z = peak_z + h * u.s;
    dz = h * u.ds / ((1.0 - sp) * T);
    ddz = h * u.dds / ((1.0 - sp) * (1.0 - sp) * T * T);
  }
  // Across: a quintic, after the lift on a step up, done just before touchdown.
  const double lift = step_up ? p_.step_up_lift : 0.0, span = 1.0 - lift - p_.swing_land;
  const Smooth c = quintic((s - lift) / span);
  const Eigen::Vector2d d = b - a;
  ref_.foot_position[leg] << a + c.s * d, z;
  ref_.foot_velocity[leg] << c.ds / (span * T) * d, dz;
  ref_.foot_acceleration[leg] << c.dds / (span * span * T * T) * d, ddz;
}

void Behaviour::limit_reach(int leg) {
  const Eigen::Vector3d hfe = hfe_position(model_, controller_.data(), leg);
  const Eigen::Vector3d r = ref_.foot_position[leg] - hfe;
  const double d = r.norm();
  if (!(d > reach_[leg])) return;
  const Eigen::Vector3d u = r / d;
  ref_.foot_position[leg] = hfe + reach_[leg] * u;
  // No velocity or acceleration further out along the leg.
  const double v = ref_.foot_velocity[leg].dot(u), a = ref_.foot_acceleration[leg].dot(u);
  if (v > 0.0) ref_.foot_velocity[leg] -= v * u;
  if (a > 0.0) ref_.foot_acceleration[leg] -= a * u;
  ++reach_ticks_;
}

void Behaviour::limit_base_height(double base_z) {
  const model::Data& d = controller_.data();
  double excess = 0.0;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    if (phase_[leg] != ContactPhase::kStance || !ref_.stance[leg]) continue;
    excess = std::max(excess, (d.foot_position[leg] - hfe_position(model_, d, leg)).norm() - reach_[leg]);
  }
  if (!(excess > 0.0)) return;
  const double cap = std::max(base_z - excess, ref_.base_position.z() - p_.max_base_lowering_m);
  if (ref_.base_position.z() <= cap) return;
  ref_.base_position.z() = cap;
  ref_.base_velocity.z() = std::min(ref_.base_velocity.z(), 0.0);
  ref_.base_acceleration.z() = std::min(ref_.base_acceleration.z(), 0.0);
  ++base_lowered_ticks_;
}

model::ConfigVector Behaviour::q_of(const estimator::BaseState& base,
                                       const core::JointState& joints) const {
  model::ConfigVector q;
  q.head<3>() = base.position;
  q.segment<4>(3) = base.quaternion_xyzw;
  for (int j = 0; j < core::kNumJoints; ++j) q[7 + j] = joints.q[j];
  return q;
}

void Behaviour::start(double t, const estimator::BaseState& base, const core::JointState& joints) {
  t0_ = t;
  started_ = true;
  origin_ = base.position;
  height_ = base.position.z();
  const Eigen::Matrix3d r = model::base_rotation(q_of(base, joints));
  yaw0_ = std::atan2(r(1, 0), r(0, 0));
  model::Data data(model_);  // start-up, not the tick: a Data here is fine
  model::foot_jacobians(model_, data, q_of(base, joints));
  feet0_ = data.foot_position;
  phase_.fill(ContactPhase::kStance);
  // The plan's first stances assume its own start footholds: a stance foot left elsewhere by the
  // stand-up (it rises above wherever the feet lay) runs out of reach once the base moves off.
  num_step_pairs_ = 0;
  plan_delay_ = 0.0;
  if (motion_ == Motion::kPlan && plan_) {
    const PlanSample& p0 = plan_->at(0.0);
    for (int pair = 0; pair < 2; ++pair) {
      bool off = false;
      for (int leg : kDiagonal[pair]) {
        off |= (p0.foot[leg] - feet0_[leg]).head<2>().norm() > p_.plan_step_tolerance_m;
      }
      if (off) step_pairs_[num_step_pairs_++] = pair;
    }
    plan_delay_ = num_step_pairs_ * (p_.trot_swing_s + p_.trot_stance_s);
  }
  lowering_.clear();
  if (plan_ && on_steps() && p_.plan_reach_lowering) {
    lowering_.compute(*plan_, hip_, reach_, p_.plan_reach_margin_m, p_.plan_max_lowering_m,
                      p_.plan_lowering_ramp_s, p_.plan_pitch_gain, p_.plan_max_pitch_rad);
  }
  clock_.clear();
  clock_offset_ = 0.0;
  blend_from_ = -1e9;
  blend_z_ = blend_dz_ = blend_pitch_ = blend_dpitch_ = 0.0;
  if (plan_ && on_steps()) {
    clock_.compute(*plan_, p_.plan_max_swing_acceleration, p_.plan_rate_ramp_s);
  }
}

ReachProfile::Value Behaviour::lowering_at(double tp) const {
  ReachProfile::Value v = lowering_.at(tp);
  // (From the hand-over on: the new clock gives its plan time to rounding, hence the 1 ms.)
  const double T = p_.plan_lowering_ramp_s;
  if (!(T > 0.0) || tp < blend_from_ - 1e-3 || tp >= blend_from_ + T) return v;
  const double u = std::max(0.0, (tp - blend_from_) / T);
  // d0 (1 - s(u)) + d1 T h(u), h = u (1 - u)^2: the offset and its rate at u = 0, none at u = 1.
  const Smooth s = smoothstep(u);
  const double h = u * (1.0 - u) * (1.0 - u), dh = 1.0 - 4.0 * u + 3.0 * u * u, ddh = -4.0 + 6.0 * u;
  v.z += blend_z_ * (1.0 - s.s) + blend_dz_ * T * h;
  v.dz += -blend_z_ * s.ds / T + blend_dz_ * dh;
  v.ddz += -blend_z_ * s.dds / (T * T) + blend_dz_ * ddh / T;
  v.pitch += blend_pitch_ * (1.0 - s.s) + blend_dpitch_ * T * h;
  v.dpitch += -blend_pitch_ * s.ds / T + blend_dpitch_ * dh;
  v.ddpitch += -blend_pitch_ * s.dds / (T * T) + blend_dpitch_ * ddh / T;
  return v;
}

double Behaviour::plan_time(double t) const {
  const double e = t - t0_ - plan_delay_;
  if (motion_ != Motion::kPlan || !plan_ || e < 0.0) return -1.0;
  return clock_.at(e - clock_offset_).t;
}

void Behaviour::switch_plan(double t, const PlanTable* plan) {
  if (!plan_ || !plan) return;
  const double tp = plan_time(t);
  reference_at(t);
  const WbcReference before = ref_;
  const PlanSample& old_sample = plan_->at(std::max(tp, 0.0));
  std::array<bool, model::kNumFeet> swinging{};
  for (int leg = 0; leg < model::kNumFeet; ++leg) swinging[leg] = !old_sample.contact[leg];
  plan_ = plan;
  if (on_steps() && p_.plan_reach_lowering) {
    // The new plan's lowering differs where its stance feet do (measured ones): the difference
    // at the hand-over fades out over the lowering's ramp instead of jumping.
    const ReachProfile::Value old_low = lowering_at(tp);
    lowering_.compute(*plan_, hip_, reach_, p_.plan_reach_margin_m, p_.plan_max_lowering_m,
                      p_.plan_lowering_ramp_s, p_.plan_pitch_gain, p_.plan_max_pitch_rad);
    const ReachProfile::Value new_low = lowering_.at(tp);
    blend_from_ = tp;
    blend_z_ = old_low.z - new_low.z;
    blend_dz_ = old_low.dz - new_low.dz;
    blend_pitch_ = old_low.pitch - new_low.pitch;
    blend_dpitch_ = old_low.dpitch - new_low.dpitch;
  }
  if (on_steps()) {
    clock_.compute(*plan_, p_.plan_max_swing_acceleration, p_.plan_rate_ramp_s);
    if (tp >= 0.0) clock_offset_ = t - t0_ - plan_delay_ - clock_.elapsed_at(tp);
  }
  reference_at(t);
  PlanSwitchJump& j = max_jump_;
  j.position_m = std::max(j.position_m, (ref_.base_position - before.base_position).norm());
  j.velocity_m_s = std::max(j.velocity_m_s, (ref_.base_velocity - before.base_velocity).norm());
  j.rotation_rad = std::max(
      j.rotation_rad, Eigen::AngleAxisd(ref_.base_rotation * before.base_rotation.transpose()).angle());
  j.angular_rad_s =
      std::max(j.angular_rad_s, (ref_.base_angular_velocity - before.base_angular_velocity).norm());
  // Swings under way in both plans (a foot lifting off between the hand-over instant and this
  // tick starts from where it was measured standing: that is no jump of a swing).
  const PlanSample& p = plan_->at(std::max(tp, 0.0));
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    if (p.contact[leg] || !swinging[leg]) continue;
    j.foot_m = std::max(j.foot_m, (ref_.foot_position[leg] - before.foot_position[leg]).norm());
  }
  ++switches_;
}

void Behaviour::plan_steps_schedule(double tau, std::array<bool, model::kNumFeet>& stance,
                                       std::array<double, model::kNumFeet>& swing_s) const {
  stance.fill(true);
  swing_s.fill(0.0);
  const double period = p_.trot_swing_s + p_.trot_stance_s;
  if (tau < 0.0) return;
  const int i = static_cast<int>(tau / period);
  if (i >= num_step_pairs_) return;
  const double in_step = tau - i * period;
  if (in_step >= p_.trot_swing_s) return;
  for (int leg : kDiagonal[step_pairs_[i]]) {
    stance[leg] = false;
    swing_s[leg] = in_step / p_.trot_swing_s;
  }
}

void Behaviour::plan_steps_reference(double tau) {
  const PlanSample& p0 = plan_->at(0.0);
  // Base: from where the WBC took over onto the plan's start pose, over all the steps.
  const Smooth b = smoothstep(tau / plan_delay_);
  const double db = b.ds / plan_delay_, ddb = b.dds / (plan_delay_ * plan_delay_);
  const Eigen::Vector3d dp =
      p0.base_position - Eigen::Vector3d(0.0, 0.0, lowering_.at(0.0).z) - origin_;
  ref_.base_position = origin_ + b.s * dp;
  ref_.base_velocity = db * dp;
  ref_.base_acceleration = ddb * dp;
  const Eigen::Matrix3d r0 = yaw_rotation(yaw0_);
  const Eigen::Matrix3d start = pitched(p0.base_rotation, lowering_.at(0.0).pitch);
  const Eigen::AngleAxisd rot(start * r0.transpose());
  const Eigen::Vector3d phi = rot.angle() * rot.axis();  // world frame
  ref_.base_rotation = Eigen::AngleAxisd(b.s * rot.angle(), rot.axis()).toRotationMatrix() * r0;
  ref_.base_angular_velocity = db * phi;
  ref_.base_angular_acceleration = ddb * phi;
  // Feet: a stepping pair swings from where it stood onto the plan's start footholds.
  const double period = p_.trot_swing_s + p_.trot_stance_s, T = p_.trot_swing_s;
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    ref_.foot_position[leg] = feet0_[leg];
    ref_.foot_velocity[leg].setZero();
    ref_.foot_acceleration[leg].setZero();
  }
  for (int i = 0; i < num_step_pairs_; ++i) {
    const double s = std::clamp((tau - i * period) / T, 0.0, 1.0);
    for (int leg : kDiagonal[step_pairs_[i]]) {
      const Eigen::Vector3d d = p0.foot[leg] - feet0_[leg];
      const Smooth x = quintic(s);
      // z bump h 64 s^3 (1 - s)^3 on top of the blend.
      const double h = p_.trot_height_m, u = s * (1.0 - s);
      const double z = 64.0 * h * u * u * u;
      const double dz = 192.0 * h * u * u * (1.0 - 2.0 * s);
      const double ddz = 192.0 * h * (2.0 * u * (1.0 - 2.0 * s) * (1.0 - 2.0 * s) - 2.0 * u * u);
      ref_.foot_position[leg] = feet0_[leg] + x.s * d + Eigen::Vector3d(0.0, 0.0, z);
      ref_.foot_velocity[leg] = (x.ds * d + Eigen::Vector3d(0.0, 0.0, dz)) / T;
      ref_.foot_acceleration[leg] = (x.dds * d + Eigen::Vector3d(0.0, 0.0, ddz)) / (T * T);
    }
  }
}

void Behaviour::reference_at(double t) {
  const double tau = t - t0_;
  ref_.base_position = origin_;
  ref_.base_velocity.setZero();
  ref_.base_acceleration.setZero();
  ref_.base_rotation = yaw_rotation(yaw0_);
  ref_.base_angular_velocity.setZero();
  ref_.base_angular_acceleration.setZero();
  if (motion_ == Motion::kSway) {
    // Amplitude ramped in over sway_ramp_s so the reference starts at rest.
    const double w = 2.0 * M_PI * p_.sway_hz;
    const Smooth a = smoothstep(tau / p_.sway_ramp_s);
    const double da = a.ds / p_.sway_ramp_s, dda = a.dds / (p_.sway_ramp_s * p_.sway_ramp_s);
    const double sn = std::sin(w * tau), cs = std::cos(w * tau);
    const double f = a.s * sn, df = da * sn + a.s * w * cs,
                 ddf = dda * sn + 2.0 * da * w * cs - a.s * w * w * sn;
    const Eigen::Vector3d lateral = yaw_rotation(yaw0_) * Eigen::Vector3d::UnitY();
    ref_.base_position += p_.sway_amplitude_m * f * lateral;
    ref_.base_velocity = p_.sway_amplitude_m * df * lateral;
    ref_.base_acceleration = p_.sway_amplitude_m * ddf * lateral;
    const double yaw = p_.sway_yaw_deg * M_PI / 180.0;
    ref_.base_rotation = yaw_rotation(yaw0_ + yaw * f);
    ref_.base_angular_velocity = Eigen::Vector3d(0.0, 0.0, yaw * df);
    ref_.base_angular_acceleration = Eigen::Vector3d(0.0, 0.0, yaw * ddf);
  }
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    ref_.foot_position[leg] = feet0_[leg];
    ref_.foot_velocity[leg].setZero();
    ref_.foot_acceleration[leg].setZero();
  }
  ref_.has_forces = false;
  if (motion_ == Motion::kPlan && plan_ && tau < plan_delay_) {
    plan_steps_reference(tau);
  } else if (motion_ == Motion::kPlan && plan_) {
    // The plan's clock, slowed where its swings are too fast (plan_max_swing_acceleration): its
    // rates scale by the clock's rate r, its accelerations by r^2 plus the rate's change.
    const PlanClock::Value c = clock_.at(tau - plan_delay_ - clock_offset_);
    const double tp = c.t, r = c.rate, dr = c.drate * c.rate;
    const PlanSample& p = plan_->at(tp);
    const ReachProfile::Value low = lowering_at(tp);
    const Eigen::Vector3d v = p.base_velocity - Eigen::Vector3d(0.0, 0.0, low.dz);
    ref_.base_position = p.base_position - Eigen::Vector3d(0.0, 0.0, low.z);
    ref_.base_velocity = r * v;
    ref_.base_acceleration =
        r * r * (p.base_acceleration - Eigen::Vector3d(0.0, 0.0, low.ddz)) + dr * v;
    // Pitched nose up by the posture's pitch about the heading's lateral axis (ReachProfile).
    const Eigen::Vector3d lateral = ReachProfile::lateral_axis(p.base_rotation);
    const Eigen::Vector3d w = p.angular_velocity - low.dpitch * lateral;
    ref_.base_rotation = pitched(p.base_rotation, low.pitch);
    ref_.base_angular_velocity = r * w;
    ref_.base_angular_acceleration =
        r * r * (p.angular_acceleration - low.ddpitch * lateral) + dr * w;
    ref_.force = p.force;
    // A slowed plan's forces are not those of its own accelerations: then none are followed.
    ref_.has_forces = tp < plan_->duration() && r > 0.999;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      ref_.foot_position[leg] = p.foot[leg];
      ref_.foot_velocity[leg] = r * p.foot_velocity[leg];
      ref_.foot_acceleration[leg] = r * r * p.foot_acceleration[leg] + dr * p.foot_velocity[leg];
    }
  }
}

void Behaviour::contacts(double t, const core::JointState& joints) {
  const double tau = t - t0_;
  std::array<bool, model::kNumFeet> planned_stance{true, true, true, true};
  std::array<double, model::kNumFeet> swing_s{};
  const PlanSample* sample = nullptr;  // the plan's, once its clock runs
  double rate = 1.0;                   // and its clock's rate
  if (motion_ == Motion::kPlan && plan_ && tau < plan_delay_) {
    plan_steps_schedule(tau, planned_stance, swing_s);
  } else if (motion_ == Motion::kPlan && plan_) {
    const PlanClock::Value c = clock_.at(tau - plan_delay_ - clock_offset_);
    sample = &plan_->at(c.t);
    rate = c.rate;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      planned_stance[leg] = sample->contact[leg];
      swing_s[leg] = sample->swing_progress[leg];
    }
  } else if (motion_ == Motion::kTrotInPlace && tau >= p_.trot_start_s) {
    // Diagonal pairs (LF, RH) then (RF, LH), each swing followed by a short four-foot stance.
    const double half = p_.trot_swing_s + p_.trot_stance_s;
    const double c = std::fmod(tau - p_.trot_start_s, 2.0 * half);
    const int pair = c < half ? 0 : 1;
    const double in_half = c - pair * half;
    if (in_half < p_.trot_swing_s) {
      const int a = pair == 0 ? 0 : 1, b = pair == 0 ? 3 : 2;
      planned_stance[a] = planned_stance[b] = false;
      swing_s[a] = swing_s[b] = in_half / p_.trot_swing_s;
    }
  }
  const model::Data& d = controller_.data();
  const bool own_swings = sample && this->own_swings();
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    const double bottom = d.foot_position[leg].z() - model_.foot_radius[leg];
    const bool low = bottom < ground_at(d.foot_position[leg]) + p_.touchdown_height_m;
    const int kfe = 3 * leg + 2;
    const bool loaded = std::abs(joints.tau[kfe] - tau_cmd_[kfe]) > p_.torque_residual_nm;
    const bool touching = low && (d.foot_velocity[leg].z() > -0.05 || loaded);
    ContactPhase& ph = phase_[leg];
    if (!planned_stance[leg]) {
      if (ph == ContactPhase::kStance && swing_s[leg] < 0.5) {
        ph = ContactPhase::kSwing;
        swing_start_[leg] = d.foot_position[leg];
      }
      // On its own path a foot that lags still skims the ground late in the swing: it counts as
      // down early only near its foothold, or loaded.
      const bool near =
          !own_swings ||
          (d.foot_position[leg] - sample->swing_to[leg]).head<2>().norm() < p_.early_reach_m;
      const bool down = low && ((near && d.foot_velocity[leg].z() > -0.05) || loaded);
      if (ph == ContactPhase::kSwing && swing_s[leg] > 0.6 && down) {
        ph = ContactPhase::kStance;  // early touchdown: the ground came first
        ++early_;
      }
    } else if (ph == ContactPhase::kSwing) {
      if (touching) {
        ph = ContactPhase::kStance;
      } else {
        ph = ContactPhase::kLate;  // planned touchdown without ground: reach down for it
        late_since_[leg] = t;
        ++late_;
      }
    } else if (ph == ContactPhase::kLate &&
               (touching || (t - late_since_[leg] > 0.15 &&
                             (d.foot_position[leg] - ref_.foot_position[leg]).head<2>().norm() < p_.late_reach_m))) {
      // Late and not touching: taken for standing after 0.15 s once above its foothold (a foot
      // still held back at a step's edge keeps reaching for it).
      ph = ContactPhase::kStance;
    }
    ref_.stance[leg] = ph == ContactPhase::kStance;
    // The plan's forces assume its own contacts: a foot standing where the plan has it in the air
    // (or the other way round) would be asked for no force while it carries the robot, so the
    // forces then follow no reference (the smallest that do the job).
    if (ref_.stance[leg] != planned_stance[leg]) ref_.has_forces = false;
    if (ph == ContactPhase::kSwing && motion_ == Motion::kTrotInPlace) {
      // z = h 64 s^3 (1 - s)^3: zero velocity and acceleration at lift-off and touchdown.
      const double s = std::clamp(swing_s[leg], 0.0, 1.0), T = p_.trot_swing_s;
      const double h = p_.trot_height_m;
      const double z = 64.0 * h * std::pow(s * (1.0 - s), 3.0);
      const double f = s * s * (1.0 - s) * (1.0 - s) * (1.0 - 2.0 * s);
      const double df = 2.0 * s * (1.0 - s) * (1.0 - s) * (1.0 - 2.0 * s) -
                        2.0 * s * s * (1.0 - s) * (1.0 - 2.0 * s) - 2.0 * s * s * (1.0 - s) * (1.0 - s);
      ref_.foot_position[leg].z() = feet0_[leg].z() + z;
      ref_.foot_velocity[leg].z() = 192.0 * h * f / T;
      ref_.foot_acceleration[leg].z() = 192.0 * h * df / (T * T);
    } else if (ph == ContactPhase::kSwing && own_swings) {
      own_swing(leg, *sample, rate);
    } else if (ph == ContactPhase::kLate) {
      const double x = std::min(1.0, (t - late_since_[leg]) / 0.1);
      ref_.foot_position[leg].z() -= p_.late_extension_m * x;
      ref_.foot_velocity[leg].z() = x < 1.0 ? -p_.late_extension_m / 0.1 : 0.0;
    }
    if (ph != ContactPhase::kStance) {
      clear_step_edges(leg);
      limit_reach(leg);
    }
  }
}

void Behaviour::update(double t, double dt, const estimator::BaseState& base,
                          const core::JointState& joints,
                          core::JointCommands& commands) {
  const model::ConfigVector q = q_of(base, joints);
  model::TangentVector v;
  v.head<3>() = base.linear_velocity_base;
  v.segment<3>(3) = base.angular_velocity_base;
  for (int j = 0; j < core::kNumJoints; ++j) v[6 + j] = joints.qd[j];
  reference_at(t);
  contacts(t, joints);
  limit_base_height(base.position.z());
  last_ = controller_.update(q, v, ref_);
  if (!last_.ok()) ++qp_failures_;
  for (int j = 0; j < core::kNumJoints; ++j) {
    const double qdd = last_.qdd[6 + j];
    commands[j].tau = last_.tau[j];
    commands[j].q = joints.q[j] + joints.qd[j] * dt + 0.5 * qdd * dt * dt;
    commands[j].qd = joints.qd[j] + qdd * dt;
    commands[j].kp = p_.joint_kp;
    commands[j].kd = p_.joint_kd;
    tau_cmd_[j] = last_.tau[j];
  }
  // A slipping stance foot: the WBC has already capped its normal force; here its leg gets more
  // joint damping, so the foot is held rather than driven while it slides.
  const model::Data& d = controller_.data();
  for (int leg = 0; leg < model::kNumFeet; ++leg) {
    if (!ref_.stance[leg]) continue;
    if (d.foot_velocity[leg].head<2>().norm() <= controller_params_slip_) continue;
    ++slip_ticks_;
    for (int k = 0; k < 3; ++k) commands[3 * leg + k].kd = p_.slip_joint_kd;
  }
  const Eigen::Matrix3d r = model::base_rotation(q);
  pos_err_ = (ref_.base_position - base.position).norm();
  rot_err_deg_ = Eigen::AngleAxisd(ref_.base_rotation * r.transpose()).angle() * 180.0 / M_PI;
}

}  // namespace stride::wbc
