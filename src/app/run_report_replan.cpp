// The run report's replan section: a planned walk's replans while walking, the planner's side
// (requests, published, refused by reason, solve times and iterations) and the controller's
// (taken over, late, the largest jump of its reference at a hand-over). docs/replanning.md.
#include <algorithm>
#include <vector>

#include "stride/app/json.hpp"
#include "stride/app/run_report.hpp"

namespace stride::app {
namespace {

// The q-quantile (nearest rank) of v; 0 when empty.
template <class T>
double quantile(std::vector<T> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::clamp(q * static_cast<double>(v.size()) - 1e-9, 0.0,
                                                     static_cast<double>(v.size() - 1)));
  return static_cast<double>(v[i]);
}

}  // namespace

void write_replan(JsonWriter& w, const RunFacts& f) {
  if (!f.replans || !f.spec) return;
  const planner::ReplanStats& s = *f.replans;
  const control::ControlLoop::ReplanCounts& c = f.loop->replans();
  const wbc::Behaviour::PlanSwitchJump& j = f.loop->behaviour()->max_switch_jump();
  w.key("replan").begin_object()
      .field("hz", f.spec->replan_hz)
      .field("requests", static_cast<long>(c.requested))
      .field("answered_by_planner", static_cast<long>(s.requests))
      .field("published", static_cast<long>(s.published))
      .field("taking_over", static_cast<long>(c.taken))
      .field("late", static_cast<long>(c.late))
      .field("switch_max_us", static_cast<double>(c.switch_max_ns) * 1e-3);
  long refused = 0;
  for (const auto& [why, n] : s.refused) refused += n;
  w.field("refused_total", refused);
  w.key("refused").begin_object();
  for (const auto& [why, n] : s.refused) w.field(why, n);
  w.end_object();
  w.key("solve_ms").begin_object()
      .field("p50", quantile(s.solve_ms, 0.5))
      .field("p99", quantile(s.solve_ms, 0.99))
      .field("max", quantile(s.solve_ms, 1.0))
      .end_object();
  w.key("iterations").begin_object()
      .field("p50", quantile(s.iterations, 0.5))
      .field("max", quantile(s.iterations, 1.0))
      .end_object();
  // The controller's reference: the largest change at a hand-over tick (old plan against new).
  w.field("max_reference_jump_m", j.position_m)
      .field("max_reference_jump_rad", j.rotation_rad)
      .field("max_reference_velocity_jump_m_s", j.velocity_m_s)
      .field("max_reference_angular_jump_rad_s", j.angular_rad_s)
      .field("max_swing_foot_jump_m", j.foot_m);
  // The plans at the hand-over instant itself (the NLP's states; zero by construction).
  w.key("plan_jump_at_handover").begin_object()
      .field("position_m", s.max_jump.position)
      .field("velocity_m_s", s.max_jump.velocity)
      .field("angle_rad", s.max_jump.angle)
      .field("angular_rate_rad_s", s.max_jump.angular_rate)
      .field("foot_m", s.max_jump.foot)
      .end_object();
  w.end_object();
}

}  // namespace stride::app
