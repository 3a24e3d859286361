// Scenario tasks: command-line task to start and goal, with the task space checked.
#include "stride/nlp/scenario.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace stride::nlp {

double projection_cost_weight(terrain::TerrainKind env) {
  return env == terrain::TerrainKind::kSinglePallet ? 0.1 : 0.03;
}

std::array<double, kNumCategories> projection_scale(terrain::TerrainKind env) {
  if (env == terrain::TerrainKind::kFlat) return {1.0, 1.0, 2.0, 3.0, 10.0};
  return {1.0, 0.3, 3.0, 2.0, 10.0};
}

double projection_mu(terrain::TerrainKind env) {
  return env == terrain::TerrainKind::kDoublePallet ? 3e-3 : 1e-3;
}

namespace {

void check(const char* what, double v, double lo, double hi) {
  if (!std::isfinite(v) || v < lo || v > hi) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "task %s = %g is outside the supported range [%g, %g]", what, v,
                  lo, hi);
    throw std::invalid_argument(buf);
  }
}

}  // namespace

ProblemSpec scenario_spec(terrain::TerrainKind env, bool costs) {
  ProblemSpec spec = env == terrain::TerrainKind::kFlat ? flat_spec() : pallet_spec(env);
  if (costs) {
    spec.costs = default_costs();
    if (env == terrain::TerrainKind::kFlat) {
      spec.costs.edge = 0.0;
      spec.costs.swing_velocity = kFlatSwingVelocityWeight;
    }
  }
  return spec;
}

bool costed_solve_uses_exact_hessian(terrain::TerrainKind env) { return env == terrain::TerrainKind::kFlat; }

bool learned_refines_costly_projections(terrain::TerrainKind) { return true; }  // (scenario.hpp: why)

double pallet_goal_u(terrain::TerrainKind env) {
  return env == terrain::TerrainKind::kDoublePallet ? 0.25 : 0.0;
}

Task scenario_task(terrain::TerrainKind env, const Eigen::Vector3d& t,
                   const terrain::PalletPose& pallet) {
  check("YAW", t.z(), -kMaxYaw, kMaxYaw);
  check("Y", t.y(), -0.75, 0.75);
  Task task;
  if (env == terrain::TerrainKind::kFlat) {
    check("X", t.x(), -1.5, 1.5);
    check("|(X, Y)|", std::hypot(t.x(), t.y()), 0.0, 1.5);
    task.start = t;
    task.goal.setZero();
    return task;
  }
  check("X", t.x(), -1.5, -0.5);
  check("pallet x", pallet.x, -100, 100);
  check("pallet y", pallet.y, -100, 100);
  check("pallet yaw", pallet.yaw, -M_PI, M_PI);
  const terrain::HeightMap map(env, pallet);
  const Eigen::Vector2d start = map.to_world(-terrain::kPalletLength / 2 + t.x(), t.y());
  const Eigen::Vector2d goal = map.to_world(pallet_goal_u(env), 0.0);
  task.start = Eigen::Vector3d(start.x(), start.y(), pallet.yaw + t.z());
  task.goal = Eigen::Vector3d(goal.x(), goal.y(), pallet.yaw);
  return task;
}

}  // namespace stride::nlp
