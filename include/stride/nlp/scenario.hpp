// The paper's scenarios as tasks: the command line's (X, Y, YAW) turned into a start and a goal
// in the world, with the supported task space checked.
//   flat: the start relative to the goal (the goal at the origin, heading 0); |(X, Y)| <= 1.5 m,
//     |Y| <= 0.75 m, |YAW| <= 30 deg.
//   single_pallet / double_pallet: X is the distance back from the first step's edge (-1.5 to
//     -0.5 m), Y the lateral offset from the goal (+-0.75 m), YAW the heading relative to the
//     pallet's (+-30 deg), as in the paper's experiments. The goal is on top of the (last) box,
//     heading along the pallet: the single pallet's centre; on the double pallet 0.45 m beyond the
//     second box's step edge (pallet x = 0.25 m), so that the hind feet stand 0.13 m past it.
#pragma once

#include <Eigen/Core>

#include "stride/nlp/formulation.hpp"
#include "stride/terrain/height_map.hpp"

namespace stride::nlp {

inline constexpr double kMaxYaw = 0.5235987755982988;  // 30 deg

// Throws std::invalid_argument naming the component, its value and the allowed range.
Task scenario_task(terrain::TerrainKind env, const Eigen::Vector3d& xyyaw,
                   const terrain::PalletPose& pallet);

// The problem `stride plan` solves for env: the flat trot or the pallet walk, full variant, with
// the default costs (no edge cost on flat ground, which has no edges) or none.
ProblemSpec scenario_spec(terrain::TerrainKind env, bool costs);

// The weight of the costs beside the distance when a learned guess for env is projected
// (SolverOptions::projection_cost_weight; stride plan, run and train eval take it): 0.03 on flat
// ground and the double pallet, 0.1 on the single pallet. Less weight, fewer iterations and
// slightly higher costs. Measured on 200 held-out tasks each (shipped nets, seed 1001), converged
// within 5 iterations / median cost / outliers at 0.1 and 0.03: flat 77 / 12.15 / 0 % and 83 /
// 12.21 / 0 %; double pallet 46 / 8.59 / 0 % and 62 / 9.01 / 0 %; single pallet 75 / 6.88 /
// 4.5 % and 79 % with 6.5 % outliers, so the single pallet keeps 0.1 (its plans' costs sit
// close to its filter threshold).
double projection_cost_weight(terrain::TerrainKind env);

// The goal's position along the pallet's x, in the pallet frame.
double pallet_goal_u(terrain::TerrainKind env);

}  // namespace stride::nlp
