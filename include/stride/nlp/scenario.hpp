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

#include <array>

#include <Eigen/Core>

#include "stride/nlp/formulation.hpp"
#include "stride/terrain/height_map.hpp"

namespace stride::nlp {

inline constexpr double kMaxYaw = 0.5235987755982988;  // 30 deg

// Throws std::invalid_argument naming the component, its value and the allowed range.
Task scenario_task(terrain::TerrainKind env, const Eigen::Vector3d& xyyaw,
                   const terrain::PalletPose& pallet);

// The problem `stride plan` solves for env: the flat trot or the pallet walk, full variant, with
// the default costs (on flat ground no edge cost, which has no edges, and the swing-velocity cost
// below) or none.
ProblemSpec scenario_spec(terrain::TerrainKind env, bool costs);

// Flat ground's weight of the swing feet's velocity cost (CostWeights::swing_velocity). Nothing
// else in the costs or the constraints depends on a swing foot's path between the kinematic-box
// nodes (every 0.1 s), and the exact Hessian's Newton steps wander along that freedom: the optimum
// of task -1.5,0,0 swung its feet at up to 8.8 m/s (L-BFGS's plan 4.7) and the walk tripped a knee's
// velocity limit. With 1e-3: 2.1-2.4 m/s, the plan's cost 11.55 -> 11.63 (the new term included),
// the same iterations (8 tasks: 27-51); 1e-4: 3.1 m/s; 1e-2: 2.1-2.5 m/s. With flat ground's
// box capped at 0.13 / 0.08 m (ProblemSpec::box_half_max) 1e-3 let -1.5,0,0 swing a foot at
// 3.84 m/s and 3e-3 at 3.75; 1e-2 keeps it below 3.5 (test). The pallets keep 0 (their plans, the
// learned initializers' data and the tests of them stay as they were).
inline constexpr double kFlatSwingVelocityWeight = 1e-2;

// Whether the costed solve for env takes the exact Hessian (SolverOptions::exact_hessian, after an
// L-BFGS feasibility phase): stride run always, stride plan and bench nlp unless told otherwise
// (--hessian), train gen and eval for their costed solves.
// Measured from the heuristic, 8 tasks each (stride plan, the full variant): flat ground 27-51
// iterations, 0.6-1.2 s, every one Ipopt-optimal at costs 11.2-12.0, against L-BFGS's 88-100
// iterations, 1.2-1.6 s and costs 11.9-65 (four of the eight above 13); on the pallets the exact
// Newton steps need inertia corrections all along (the smoothed edges and the edge cost are far
// from convex) and most runs end at 100 iterations after 4-6 s, so L-BFGS stays there.
// Projections of a learned guess take L-BFGS everywhere (exact: median 6 instead of 5 iterations,
// 3 times the time, single pallet).
bool costed_solve_uses_exact_hessian(terrain::TerrainKind env);

// The weight of the costs beside the distance when a learned guess for env is projected
// (SolverOptions::projection_cost_weight; stride plan, run and train eval take it): 0.03 on flat
// ground and the double pallet, 0.1 on the single pallet. Less weight, fewer iterations and
// slightly higher costs. Measured on 200 held-out tasks each (shipped nets, seed 1001), converged
// within 5 iterations / median cost / outliers at 0.1 and 0.03: flat 77 / 12.15 / 0 % and 83 /
// 12.21 / 0 %; double pallet 46 / 8.59 / 0 % and 62 / 9.01 / 0 %; single pallet 75 / 6.88 /
// 4.5 % and 79 % with 6.5 % outliers, so the single pallet keeps 0.1 (its plans' costs sit
// close to its filter threshold).
double projection_cost_weight(terrain::TerrainKind env);

// The variable scaling a projection of a learned guess for env takes (SolverOptions::
// projection_scale, factors per category on Formulation::scaling: base linear and base angular
// (node values and rates), feet (footholds and swing apexes), forces, switch times): flat ground
// 1, 1, 2, 3, 10; the pallets 1, 0.3, 3, 2, 10. With Formulation::scaling alone the guesses'
// first Newton steps were cut to 0.2-0.55 of their length by the fraction-to-boundary rule on the
// kinematic box's rows (the guesses' feet sit at its front and back faces, as the optimal plans'
// do, and the steps that repaired the dynamics moved them 1-5.6 cm through), and the iterates then
// closed in slowly. Chosen on tasks of another seed (2002, 100 per environment, shipped nets),
// converged within 5 iterations: single pallet 0.91 at 1, 1, 2, 3, 10 and 0.94 at 1, 0.3, 2, 2,
// 10; double pallet 0.67 and 0.90; flat ground 0.99 and 0.94. Dearer forces or base alone (3)
// took more iterations, cheaper forces (0.3) many more. The 200 held-out tasks of seed 1001:
// README. The pallets' feet went from 2 to 3 in the twelfth session (with the double pallet's
// projection_mu 3e-3 and the refinement of costly projections), within 5 iterations at 2, 3 and
// 4: double pallet seed 1001 93.5, 95.5, 96.0 %, seed 3003 (1000 tasks) 93.5, 94.0, 94.2 %, seed
// 2002 94.5, 96.0, 96.5 %; single pallet 1001 95.5, 96.0, 96.0 %, 3003 93.6, 93.7, 93.6 %; the
// outliers after refinement the same (0.1-1 %); 1.5 and the base's angular 0.2 or 0.5, the
// forces 1.5 or 3: no better. stride train's projections (gen --mode project, cycle) take it too.
std::array<double, kNumCategories> projection_scale(terrain::TerrainKind env);

// Whether a learned plan for env continues with the costed solve when its projection costs more
// than the weights' cost threshold (SolverOptions::refine_above_cost; `--refine-above auto` of
// stride plan, run and train eval): in every environment since the fifteenth session (before, not
// on flat ground; see below). Such a projection landed
// in a costly basin (mostly tasks at the task space's corners: 1.5 m back, 0.7 m aside, yawed 25-30
// degrees); the exact Hessian's Newton steps from it find a cheaper plan. Measured on held-out
// tasks (shipped nets, cycle-0 thresholds), outliers without and with: single pallet 2.0 -> 0.5 %
// (seed 1001, 200 tasks) and 3.5 -> 0.8 % (3003, 1000), double 0 -> 0 % and 2.1 -> 0.1 % (at
// mu 1e-3; at its projection_mu 3e-3 1.0 -> 0 % and 2.7 -> 0.1 %), the
// refined tasks 0.4 s each (median plans unchanged); from the heuristic instead (its costed
// L-BFGS solve) 15 of the single pallet's 35 outliers of seed 3003 end under the threshold, from
// the projected plan with L-BFGS 16, with the exact Hessian 25. Flat ground: 5.8 -> 2.2 % (3003),
// but the refined plan of the corner task -1.30,0.64,-0.45 (the exact optimum the heuristic's
// solve also finds) tripped RF_KFE's velocity limit at 7.0 s when walked, so flat ground kept the
// projection until the WBC bounded the swing legs' joint speeds (WbcParams::swing_velocity_limit).
// With that bound and the fifteenth session's flat net: outliers 3.6 -> 2.0 % (seed 3003, 1000
// tasks; within 25 iterations 96.4 -> 97.7 %), 3.6 % of the plans refined, 120-150 ms each (plan
// p99 89 ms); all 36 refined plans of those tasks walk to the goal (stride run --scenario flat
// --init learned), -1.30,0.64,-0.45 included.
bool learned_refines_costly_projections(terrain::TerrainKind env);

// The barrier parameter every projection for env keeps (SolverOptions::projection_mu; Ipopt's
// mu_init with the monotone rule; the learned guesses' projections, train eval's
// heuristic_project and train gen --mode project alike): 3e-3 on the double pallet, 1e-3
// elsewhere. A larger one keeps the iterates further inside the inequalities, which the guesses'
// first steps (cut short by the fraction-to-boundary rule where the guess violates the kinematic
// box) need, but the first feasible plan costs a little more. Measured with the shipped nets
// (cycle-0 thresholds), converged within 5 iterations at 1e-3 and 3e-3, and outliers before the
// refinement (learned_refines_costly_projections) and after it (stride train eval): double
// pallet, seed 3003's 1000 tasks 91.3 -> 93.5 %, 2.1 -> 2.7 %, 0.1 -> 0.1 %; seed 1001's 200
// 91.0 -> 93.5 %, 0 -> 1.0 %, 0 -> 0 %; seed 2002's 200 (a harness of the same settings) 94.0 ->
// 94.5 %, 0.5 -> 1.0 %, 0 -> 0 %; the plans cost 5-7 % more
// (seed 3003's median 8.62 -> 9.24, p90 14.3 -> 15.3). The single pallet (seed 3003)
// at 1e-3, 1.5e-3, 2e-3, 3e-3: 93.6, 93.1, 92.9, 91.5 % within 5, 3.5, 4.1, 4.7, 6.5 % outliers;
// flat ground 89.8, 90.7, 91.3, 88.8 %, 5.8, 6.2, 6.4, 6.6 % (no refinement there), so both keep
// 1e-3.
double projection_mu(terrain::TerrainKind env);

// The goal's position along the pallet's x, in the pallet frame.
double pallet_goal_u(terrain::TerrainKind env);

}  // namespace stride::nlp
