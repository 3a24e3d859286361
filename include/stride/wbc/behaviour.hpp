// The whole-body-controlled behaviours after the stand-up: hold the stance (and ride out pushes),
// sway the base (0.5 Hz, 5 cm lateral, 10 degrees yaw) and trot in place with analytic swing
// trajectories. Each tick it builds the WBC reference from the motion, runs the contact state
// machine (planned schedule, early and late touchdown from foot height, foot velocity and the
// knee torque residual), calls the WBC, and turns its accelerations and torques into MIT-mode
// commands: feed-forward torque plus low joint PD gains around the integrated accelerations.
#pragma once

#include <array>
#include <cstdint>

#include "stride/config/board.hpp"
#include "stride/core/joints.hpp"
#include "stride/estimator/base_state.hpp"
#include "stride/model/model.hpp"
#include "stride/terrain/height_map.hpp"
#include "stride/wbc/plan_clock.hpp"
#include "stride/wbc/reach_profile.hpp"
#include "stride/wbc/whole_body_controller.hpp"

namespace stride::wbc {

// kPlan: an optimized trajectory (a PlanTable given with set_plan), then hold its last pose. The
// plan starts from its own footholds (the NLP's nominal stance), not from wherever the stand-up
// left the feet: first each diagonal pair whose feet are off the plan's start footholds steps onto
// them (base held, then eased onto the plan's start pose), and only then does the plan's clock run.
enum class Motion : std::uint8_t { kStand, kSway, kTrotInPlace, kPlan };

class PlanTable;
struct PlanSample;

// The WBC's settings for a board: its joints' torque limits and, for the swing legs, velocity
// limits (what stride run flashes and stride bench wbc measures).
WbcParams wbc_params_for(const config::Board& board);

struct BehaviourParams {
  double joint_kp = 15.0, joint_kd = 1.0;  // the low PD around the integrated accelerations
  double sway_hz = 0.5, sway_amplitude_m = 0.05, sway_yaw_deg = 10.0, sway_ramp_s = 2.0;
  double trot_swing_s = 0.3, trot_stance_s = 0.1, trot_height_m = 0.08, trot_start_s = 1.0;
  double touchdown_height_m = 0.01;  // foot sphere bottom above the ground under it counting as contact
  // A swinging foot whose way to its reference rises by more than edge_rise_m (a step up) is kept
  // edge_clearance_m above the step's edge and held back until it is that high (docs/wbc.md).
  double edge_rise_m = 0.02, edge_clearance_m = 0.03, edge_overshoot_m = 0.02;
  // A late foot (its planned touchdown passed without ground) counts as standing after 0.15 s
  // only within this of its foothold horizontally.
  double late_reach_m = 0.03;
  double late_extension_m = 0.04;    // how far below the plan a late foot reaches for the ground
  // A swinging or late foot's reference is kept within the distance from its leg's HFE joint that
  // the foot has with the knee this far (rad) from straight: a reference beyond the leg's reach
  // would drive the knee straight into its limit, at speed (a plan's foothold at a corner of the
  // kinematic box can lie 0.58 m from the hip, full reach being 0.57 m).
  double reach_knee_rad = 0.5;
  // A stance leg past that reach holds the base reference down (limit_base_height), by at most
  // this much below the motion's own reference.
  double max_base_lowering_m = 0.05;
  double torque_residual_nm = 6.0;   // KFE torque beyond the WBC's that signals a touchdown
  double slip_joint_kd = 3.0;        // joint damping of a leg whose stance foot slips
  // kPlan: a foot further than this (horizontally) from the plan's start foothold steps onto it
  // before the plan starts (swing, stance and apex height as trot_swing_s, trot_stance_s and
  // trot_height_m).
  double plan_step_tolerance_m = 0.01;
  // kPlan on a terrain with steps (not flat ground): a planned swing follows the controller's own
  // path between the plan's lift-off and touchdown, from where the foot lifted off to the plan's
  // foothold, instead of the plan's apex spline (docs/wbc.md): up to swing_height_m above the
  // highest of its two ends and the ground between (quintic rise and fall, the top at progress
  // 0.5, or step_up_peak when it lands more than step_up_m higher), across in a quintic that
  // starts at step_up_lift of the progress on a step up and ends swing_land before touchdown.
  bool own_swings_on_steps = true;
  double swing_height_m = 0.06, step_up_m = 0.05, step_up_peak = 0.6, step_up_lift = 0.15;
  double swing_land = 0.05;
  // On its own path a swinging foot low over the ground counts as an early touchdown only within
  // this of its foothold (horizontally), unless its knee torque says it is loaded.
  double early_reach_m = 0.05;
  // With own swings (a terrain with steps): the swing rows' weight in level 2 against the base's,
  // and the cap on their commanded acceleration (WbcParams::swing_task_weight,
  // max_swing_acceleration): a step up 0.6 m long in 0.26 s needs more than flat ground's 40 m/s^2,
  // and the base keeps the upper hand over it (docs/wbc.md).
  double step_swing_task_weight = 0.3, step_max_swing_acceleration = 60.0;
  // With own swings: the swing joints' speed bound also keeps them off their position limits
  // (WbcParams::swing_position_limits).
  bool step_swing_position_limits = true;
  // With own swings: a slipping stance foot's normal force is capped only while this many feet
  // stand (WbcParams::slip_cap_min_stance).
  int step_slip_cap_min_stance = 4;
  // kPlan on a terrain with steps: the base reference comes down below the plan's where a planned
  // stance foot would be further than its reach less plan_reach_margin_m from its HFE joint, by at
  // most plan_max_lowering_m, ramped in and out over plan_lowering_ramp_s (ReachProfile,
  // docs/wbc.md).
  bool plan_reach_lowering = true;
  double plan_reach_margin_m = 0.02, plan_max_lowering_m = 0.2, plan_lowering_ramp_s = 0.3;
  // With plan_reach_lowering the base reference also pitches with the ground under the plan's feet
  // (nose up where the front feet stand higher than the hind): plan_pitch_gain times the slope
  // between them, at most plan_max_pitch_rad, ramped over plan_lowering_ramp_s (docs/wbc.md).
  double plan_pitch_gain = 1.0, plan_max_pitch_rad = 0.3;
  // kPlan on a terrain with steps: the plan's clock slows where a swing would need more than this
  // acceleration (a quintic between its ends, m/s^2; 0: never), ramped over plan_rate_ramp_s
  // (PlanClock, docs/wbc.md).
  double plan_max_swing_acceleration = 40.0, plan_rate_ramp_s = 0.05;
};

enum class ContactPhase : std::uint8_t { kStance, kSwing, kLate };
inline const char* to_string(ContactPhase p) {
  return p == ContactPhase::kStance ? "stance" : p == ContactPhase::kSwing ? "swing" : "late";
}

class Behaviour {
 public:
  Behaviour(const model::Model& model, const WbcParams& wbc_params, Motion motion,
            const BehaviourParams& params = {});

  // The plan that Motion::kPlan tracks; it must outlive the behaviour. Before start(); no
  // allocation. On a terrain of the plan's kind the feet walk from here on on the terrain the plan
  // was made for (PlanTable::pallet(): where the camera saw the pallet), not the one given.
  void set_plan(const PlanTable* plan);
  // Replanning (docs/replanning.md): the plan's time at controller time t (negative while the
  // re-stance steps or without a plan), and the hand-over to `plan`, which equals the plan in
  // force up to now: from this tick on the reference follows it, the plan's time running on
  // continuously (the clock's and the lowering's profiles recomputed for it). Real-time safe.
  double plan_time(double t) const;
  void switch_plan(double t, const PlanTable* plan);
  // The largest jumps of the reference at a hand-over so far: base position and swing feet (m),
  // base velocity (m/s), base orientation (rad), angular velocity (rad/s); and the hand-overs.
  struct PlanSwitchJump {
    double position_m = 0.0, velocity_m_s = 0.0, rotation_rad = 0.0, angular_rad_s = 0.0, foot_m = 0.0;
  };
  const PlanSwitchJump& max_switch_jump() const { return max_jump_; }
  std::uint64_t plan_switches() const { return switches_; }
  // Where the controller has foot `leg` after the last tick (world, foot centre).
  const Eigen::Vector3d& foot_position(int leg) const { return controller_.data().foot_position[leg]; }
  // The terrain the feet walk on (null: flat ground at z = 0), for touchdowns on top of a box and
  // swings over its edge; it must outlive the behaviour. Start-up only. On a terrain with steps
  // the plan's swings follow the controller's own paths (own_swings_on_steps), with the WBC's swing
  // settings for them (step_swing_task_weight, step_max_swing_acceleration).
  void set_terrain(const terrain::HeightMap* terrain);

  // Takes the reference origin (position, yaw, feet) from the current state.
  void start(double t, const estimator::BaseState& base, const core::JointState& joints);
  // One tick: fills the joint commands. dt is the control period.
  void update(double t, double dt, const estimator::BaseState& base, const core::JointState& joints,
              core::JointCommands& commands);

  // Motion::kPlan: when the plan's clock starts (after the re-stance steps; the controller's t
  // given to start()), once start() had a plan; negative otherwise.
  double walk_start_s() const { return motion_ == Motion::kPlan && plan_ && started_ ? t0_ + plan_delay_ : -1.0; }

  const WbcOutput& output() const { return last_; }
  const WbcReference& reference() const { return ref_; }
  // Tracking errors of the last tick: base position (m) and orientation (deg) against the
  // reference.
  double position_error_m() const { return pos_err_; }
  double rotation_error_deg() const { return rot_err_deg_; }
  int stance_feet() const { return last_.stance_feet; }
  std::uint64_t early_touchdowns() const { return early_; }
  std::uint64_t late_touchdowns() const { return late_; }
  std::uint64_t qp_failures() const { return qp_failures_; }
  std::uint64_t slip_ticks() const { return slip_ticks_; }  // stance-foot ticks above slip speed
  std::uint64_t reach_limited_ticks() const { return reach_ticks_; }  // foot-ticks pulled into reach
  // Ticks on which a stance leg stretched past its reach held the base reference down.
  std::uint64_t base_lowered_ticks() const { return base_lowered_ticks_; }
  // Foot-ticks on which a swing was held above a step's edge (clear_step_edges).
  std::uint64_t edge_held_ticks() const { return edge_ticks_; }
  // Each leg's contact phase after the last tick (the state machine of contacts()).
  ContactPhase contact_phase(int leg) const { return phase_[leg]; }
  // After the last tick every foot stands and is planned to.
  bool all_feet_in_stance() const {
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      if (phase_[leg] != ContactPhase::kStance || !ref_.stance[leg]) return false;
    }
    return true;
  }

 private:
  void reference_at(double t);
  // The base reference's lowering at plan time tp, with a hand-over's difference fading out.
  ReachProfile::Value lowering_at(double tp) const;
  // kPlan: the re-stance steps onto the plan's start footholds before its clock runs.
  void plan_steps_reference(double tau);
  // The step schedule at tau since start: planned stance and swing progress per foot.
  void plan_steps_schedule(double tau, std::array<bool, model::kNumFeet>& stance,
                           std::array<double, model::kNumFeet>& swing_s) const;
  void contacts(double t, const core::JointState& joints);
  // kPlan on a terrain with steps (not flat ground).
  bool on_steps() const;
  // kPlan on a terrain with steps, own_swings_on_steps: the plan's swings follow own paths.
  bool own_swings() const;
  // kPlan on steps: the swing reference of `leg` along the controller's own path
  // (own_swings_on_steps).
  void own_swing(int leg, const PlanSample& p, double rate);
  // Pulls a swinging or late foot's reference back into reach_[leg] of its HFE joint.
  void limit_reach(int leg);
  // The terrain's height under p (0 without a terrain).
  double ground_at(const Eigen::Vector3d& p) const;
  // A swinging or late foot on its way up a step: its reference kept above the step's edge, and
  // held back horizontally until the foot is high enough to pass it.
  void clear_step_edges(int leg);
  // A stance leg whose foot is further than reach_[leg] from its HFE joint: the base reference
  // may not stay above the measured base height less that excess (nor rise), so the base comes
  // down until the leg is back in reach rather than the knee straightening into its limit; never
  // more than max_base_lowering_m below the motion's reference (a foot wrongly taken for standing
  // cannot lower the base without end).
  void limit_base_height(double base_z);
  model::ConfigVector q_of(const estimator::BaseState& base, const core::JointState& joints) const;

  const model::Model& model_;
  const PlanTable* plan_ = nullptr;
  const terrain::HeightMap* terrain_ = nullptr;
  terrain::HeightMap planned_terrain_;  // the plan's terrain, once set_plan() gave one
  WholeBodyController controller_;
  Motion motion_;
  BehaviourParams p_;
  WbcReference ref_;
  WbcOutput last_;
  double t0_ = 0.0, yaw0_ = 0.0, height_ = 0.0;
  bool started_ = false;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::array<Eigen::Vector3d, model::kNumFeet> feet0_{};
  // kPlan: the diagonal pairs (LF+RH, RF+LH) that step, in order, and the time until the plan's
  // clock starts (all steps done).
  std::array<int, 2> step_pairs_{};
  int num_step_pairs_ = 0;
  double plan_delay_ = 0.0;
  std::array<ContactPhase, model::kNumFeet> phase_{};
  std::array<double, model::kNumFeet> late_since_{};
  std::array<double, model::kNumFeet> reach_{};  // HFE-to-foot distance at reach_knee_rad
  std::array<Eigen::Vector3d, model::kNumFeet> hip_{};  // HFE joints in base axes
  ReachProfile lowering_;  // kPlan: the base reference's lowering (plan_reach_lowering)
  PlanClock clock_;        // kPlan: the plan's time against the controller's
  double clock_offset_ = 0.0;  // the controller's time the clock starts later (switch_plan)
  // switch_plan: the old plan's lowering and pitch against the new one's at the hand-over (plan time
  // blend_from_), faded out over plan_lowering_ramp_s (lowering_at).
  double blend_from_ = -1e9, blend_z_ = 0.0, blend_dz_ = 0.0, blend_pitch_ = 0.0, blend_dpitch_ = 0.0;
  PlanSwitchJump max_jump_;
  std::uint64_t switches_ = 0;
  std::array<Eigen::Vector3d, model::kNumFeet> swing_start_{};  // where each swing lifted off
  model::JointVector tau_cmd_ = model::JointVector::Zero();
  double pos_err_ = 0.0, rot_err_deg_ = 0.0;
  std::uint64_t early_ = 0, late_ = 0, qp_failures_ = 0, slip_ticks_ = 0, reach_ticks_ = 0, base_lowered_ticks_ = 0, edge_ticks_ = 0;
  double controller_params_slip_ = 0.15;
};

}  // namespace stride::wbc
