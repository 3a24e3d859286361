// The trajectory optimization problem of the paper (TOWR's phase-based formulation with the
// analytic costs and terrain constraints of section III-A) as a plain NLP: variables with bounds,
// constraints with bounds, a cost, and their analytic derivatives with a sparsity pattern
// computed once at construction. No solver here (nlp/solver.hpp wraps Ipopt around it).
//
// Variables (the paper's count N = 12 T/dt + 20 S + 120, plus 2 S with phase timing):
//   base: cubic Hermite nodes every dt, each the CoM position and its velocity (6) and the
//     orientation as Euler ZYX angles (roll, pitch, yaw) and their rates (6);
//   feet, per foot: one position per stance (3, fixed through the stance) and one swing apex per
//     swing (x, y, z, vx, vy: the z rate is zero at the apex);
//   forces, per foot: 3 Hermite polynomials per stance; the nodes between them (force and rate,
//     6) are variables, the nodes at a lift-off or touch-down are zero (no force in swing), the
//     nodes at t = 0 and t = T are variables;
//   timing (variant kFull): per foot, the switch times between its phases (2 per step), bounded
//     to a window about the gait's nominal times (this is the "phase durations" of the paper with
//     their sum equal to the horizon built in; docs/nlp.md says why switch times).
#pragma once

#include <Eigen/Core>
#include <array>
#include <limits>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stride/terrain/height_map.hpp"

namespace stride::config {
struct Board;
}

namespace stride::nlp {

inline constexpr int kNumFeet = 4;  // LF, RF, LH, RH

enum class Gait { kTrot, kWalk };
// What a variable is, for the learned initializer's loss weights and reports.
enum class VariableCategory : std::uint8_t { kBaseLinear, kBaseAngular, kFoot, kForce, kTiming };
inline constexpr int kNumCategories = 5;
const char* category_name(VariableCategory category);  // "base_linear", ..., "timing"
enum class Variant { kFull, kFixPhases, kFixFeet };  // full; phases fixed; phases and feet fixed

const char* gait_name(Gait gait);
const char* variant_name(Variant variant);  // "full", "no_phase", "no_phase_feet"

// The single rigid body and its legs' reach, from the robot model at its nominal stance.
struct RobotParams {
  double mass = 30.0;
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Identity();  // about the CoM, base axes
  Eigen::Vector3d com_in_base = Eigen::Vector3d::Zero();
  // Nominal contact point of each foot relative to the CoM in base axes: the kinematic box centre.
  std::array<Eigen::Vector3d, kNumFeet> nominal_foot{};
  Eigen::Vector3d box_half = Eigen::Vector3d(0.20, 0.10, 0.12);  // box half extents, m
  double max_force = 1000.0;  // N, per foot
  double friction = 0.5;      // pyramid coefficient (the simulator's Coulomb coefficient is 0.8)
  double com_height() const { return -0.25 * (nominal_foot[0].z() + nominal_foot[1].z() + nominal_foot[2].z() + nominal_foot[3].z()); }
};

// From the board's URDF: model::composite_inertia at the nominal stance for mass and inertia, the
// feet's contact points (the sphere's bottom) at that stance for the box centres.
RobotParams robot_params_from_board(const config::Board& board);

// Each weight 0 switches its cost off.
struct CostWeights {
  double base_z_velocity = 0.0;  // int (zdot^2 + wd zddot^2)
  double base_angular_velocity = 0.0;  // int sum over Euler rates (rate^2 + wd acc^2)
  double force = 0.0;            // int (f_x^2 + f_y^2 + wd (fdot_x^2 + fdot_y^2)) over stances
  double normal_force = 0.0;     // int ((f_z - f_des)^2 + wd fdot_z^2) over stances
  double edge = 0.0;             // sum over footholds of the Gaussian step-edge penalty
  double swing_height = 0.0;     // sum over apexes of (z - mean neighbouring stance z - c)^2
  double swing_velocity = 0.0;   // int over swings of (|pdot|^2 + wd |pddot|^2) of the foot
  double derivative_weight = 0.05;  // wd, for all integral costs
  double edge_sigma = 0.03;         // m
  bool any() const {
    return base_z_velocity > 0 || base_angular_velocity > 0 || force > 0 || normal_force > 0 ||
           edge > 0 || swing_height > 0 || swing_velocity > 0;
  }
};

// The weights of the "with costs" rows: chosen so the costs are O(1..100) at the heuristic, below
// the constraints' scale (they shape the solution, the constraints keep it feasible).
CostWeights default_costs();

struct ProblemSpec {
  Gait gait = Gait::kTrot;
  terrain::TerrainKind env = terrain::TerrainKind::kFlat;
  double horizon = 3.5;  // s
  int steps = 14;        // swings over all feet
  double dt = 0.1;       // base node spacing and dynamics collocation
  Variant variant = Variant::kFull;
  CostWeights costs;     // all zero: the feasibility problem of TOWR
  double base_clearance = 0.30;   // CoM above each foot, m
  double swing_clearance = 0.05;  // apex above both neighbouring footholds, m
  double stand_time = 0.3;        // all four feet down at the start and at the end, s
  double timing_window = 0.10;    // switch times within this of their nominal values, s
                                  // (flat_spec: 0.05, see there)
  // Per axis, > 0: caps the kinematic box's half extent (robot.box_half); z for every variant, x
  // and y not for kFixFeet (the heuristic's evenly spaced footholds do not fit a capped box).
  // flat_spec: 0.13, 0.08, 0.04, so that the plans' feet stay within the legs' reach (docs/nlp.md).
  Eigen::Vector3d box_half_max = Eigen::Vector3d::Zero();
  // The walk's footfall cycle is LH, LF, RH, RF; walk_start = k starts it at the k-th of them.
  // pallet_spec(double pallet): 1 (LF first), so that the hind feet step last and reach the top
  // box with the CoM near the goal (docs/nlp.md).
  int walk_start = 0;
  // Every foot's last foothold at least this high; -inf: no bound. A bound on variables: kFixFeet
  // has no foothold variables and keeps the heuristic's footholds (nominal stance under the goal).
  // pallet_spec(double pallet): the top box's height minus 2 mm, so that all four feet end on top
  // and not on the smoothed edge (docs/nlp.md).
  double final_foothold_min_z = -std::numeric_limits<double>::infinity();
};

// The flat-ground trot (14 steps, 3.5 s) and the pallet walk (16 steps, 5.5 s) of the paper.
ProblemSpec flat_spec();
ProblemSpec pallet_spec(terrain::TerrainKind env);

// Start and goal of the CoM in the world: (x, y, yaw); heights follow the terrain.
struct Task {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();
};

// A named range of constraint rows (for tests and reports).
struct Block {
  std::string name;
  int first = 0;
  int count = 0;
};

// The planned motion at one instant.
struct State {
  Eigen::Vector3d com, com_velocity, euler, euler_rate, angular_velocity;  // world frame
  std::array<Eigen::Vector3d, kNumFeet> foot{}, force{};
  std::array<bool, kNumFeet> contact{};
};

class Formulation {
 public:
  Formulation(const ProblemSpec& spec, const RobotParams& robot, const terrain::HeightMap& map);
  ~Formulation();
  Formulation(const Formulation&) = delete;
  Formulation& operator=(const Formulation&) = delete;

  const ProblemSpec& spec() const;
  const RobotParams& robot() const;
  const terrain::HeightMap& terrain() const;

  int num_variables() const;
  int num_constraints() const;
  int jacobian_nonzeros() const;
  // Variables by category: base, feet, forces, timing.
  std::array<int, 4> variable_counts() const;
  const std::vector<Block>& constraint_blocks() const;
  const std::vector<VariableCategory>& variable_categories() const;
  // A fingerprint of the variable layout (spec fields that shape it, every variable's category
  // and node slot, the constraint count): learned weights carry it, and a mismatch means they were
  // trained for another problem. Independent of the task and of the cost weights.
  std::uint64_t layout_hash() const;
  // Moves a point of this problem rigidly in the world: rotates by yaw about z and then
  // translates by (dx, dy): positions, velocities, footholds and forces rotate, yaw adds. The
  // learned initializer predicts in the pallet's frame and is moved to the pallet's pose with it.
  void transform(Eigen::Ref<Eigen::VectorXd> x, double dx, double dy, double yaw) const;
  // Moves every variable stance foothold closer than `margin` to a step edge, or within 0.2 m of
  // one and more than 2 cm above or below the terrain, across the edge
  // normal to the nearest spot at least `margin` from any edge whose terrain height is closest to
  // the foothold's own z (so z says which level it meant), and puts it on the terrain there. A
  // regression's guess blends the two sides of an edge; this picks one. Returns how many moved.
  int snap_footholds(Eigen::Ref<Eigen::VectorXd> x, double margin) const;
  // For each base node value and rate that the task fixes at the first or the last node (lower
  // bound = upper bound), moves the same quantity at the other nodes by the offset the bounds will
  // make at that end, decaying as exp(-t / tau) with the time t from it. A regression's error at a
  // fixed state then fades over the next nodes instead of jumping between the clamped node and
  // the next (0.07 rad of yaw in 0.1 s at the start of a corner task: a costly bulge in the
  // Hermite spline). Changes nothing where the guess meets the fixed states; allocates nothing.
  void ease_into_fixed_base_states(Eigen::Ref<Eigen::VectorXd> x, double tau) const;

  // New start and goal: moves the bounds of the initial and final state (and in kFixFeet the
  // fixed footholds); drops the pins (unpin). Does not allocate but after pins.
  void set_task(const Task& task);

  // Replanning on the same time axis (docs/replanning.md): pins (lower bound = upper) every
  // variable that shapes the base and the feet of plan x on [0, t_h] (a non-zero term in a
  // value or rate at some t <= t_h), the landing foothold of a swing under way at t_h and the
  // force nodes up to t_h, at x's values; keeps each free switch time after t_h; and frees the
  // rows whose base and feet terms are all pinned (the past's: its rounding, or a foot measured
  // off its plan, would make them infeasible). A solve from x then keeps the plan on [0, t_h]. Returns how many it pinned.
  // Again: re-pins from the unpinned bounds. Allocates (the planner thread's).
  int pin_prefix(const double* x, double t_h);
  // After pin_prefix: the foothold of foot's stance in force at t (in x) pinned to p, and set in
  // x; false (nothing changed) when the foot is not in stance at t or that stance ends by t_h
  // (the swing after it has begun before the hand-over: moving its start would move the past).
  bool pin_stance_foothold(int foot, double t, double t_h, const Eigen::Vector3d& p, double* x);
  // The bounds as the task set them.
  void unpin();
  bool pinned() const;
  const Task& task() const;

  const Eigen::VectorXd& x_lower() const;
  const Eigen::VectorXd& x_upper() const;
  const Eigen::VectorXd& g_lower() const;
  const Eigen::VectorXd& g_upper() const;

  // The paper's heuristic initial guess for the current task.
  void heuristic(Eigen::Ref<Eigen::VectorXd> x) const;

  double cost(const double* x);
  void cost_gradient(const double* x, double* grad);
  int num_cost_terms() const;
  std::string cost_term_name(int term) const;
  // One weighted cost term and (if grad) its gradient, added into grad.
  double cost_term(int term, const double* x, double* grad);

  // The costs' Hessian in closed form (the integrals' second derivatives, switch times
  // included), as cost_hessian_entries() triplets in a fixed order: structure once, values per
  // point. A pair may appear more than once (the entries add up), each in the lower triangle.
  int cost_hessian_entries() const;
  void cost_hessian_structure(int* rows, int* cols) const;
  void cost_hessian_values(const double* x, double* values);

  void constraints(const double* x, double* g);
  void jacobian_structure(int* rows, int* cols) const;
  void jacobian_values(const double* x, double* values);
  // The same for the row units (row_units) whose first row is marked in row_mask (m entries); the
  // values of the other rows are left as they were. For differencing the Jacobian in one column
  // (a switch time, lagrangian_hessian.hpp): only the units that hold it need evaluating.
  void jacobian_rows(const double* x, double* values, const std::uint8_t* row_mask);
  // The constraints' part of the Lagrangian's Hessian, sum_i lambda_i d^2 g_i / dx^2, added into
  // values[index[i * n + j]] for i >= j (index: n * n, -1 for a pair not stored). With the switch
  // times fixed every row is a function G of a few 3-vectors q = A x linear in the variables, so
  // this is A^T (d^2 G) A (the angular dynamics' and the terrain's second derivatives by central
  // differences of their analytic first ones). switch_times: also their rows and columns, in
  // closed form: a switch time moves the local time and the duration of every polynomial of its
  // phase linearly, so q is A(T) x, and the Hessian gains A'^T (d^2 G) A' with A' = dq/dx over all
  // variables plus (lambda^T dG/dq) . d^2 q / dT (dT, dx) from each polynomial's second
  // derivatives (hermite::basis_second). Without it those rows and columns are left out
  // (lagrangian_hessian.hpp can difference them instead).
  void constraint_hessian(const double* x, const double* lambda, const int* index, double* values,
                          bool switch_times = false);
  // The pairs (i >= j, maybe repeated) where constraint_hessian is not zero at this point (above
  // 1e-8: with multipliers of order one, below it is rounding), and those of the terrain's
  // curvature (not zero near an edge); appended to pairs.
  void constraint_hessian_pairs(const double* x, const double* lambda, std::vector<std::pair<int, int>>& pairs,
                                bool switch_times = false);
  // The rows evaluated together, in row order: (first row, count); they tile 0..m.
  std::vector<std::pair<int, int>> row_units() const;

  // The scaling the solver should work in (Ipopt's user-scaling: scaled = scale * unscaled): forces
  // in units of the robot's weight over 4 and their rates over a tenth of a second, dynamics rows in
  // g and in the weight times 0.3 m, force rows in the weight over 4; everything else in metres,
  // radians and seconds, already O(1).
  void scaling(double* x_scale, double* g_scale) const;

  // Largest violation of a constraint or variable bound.
  double max_violation(const double* x);
  State sample(const double* x, double t);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stride::nlp
