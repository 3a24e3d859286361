// The Hessian of the Lagrangian (analytic, the switch times' rows by differences) against
// directional differences of its gradient, and solves with it.
#include "stride/nlp/lagrangian_hessian.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>

#include "stride/config/board.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride/nlp/solver.hpp"

#include "anymal_robot.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() { return test_support::anymal_robot(); }

// H v from the stored lower triangle against (grad L(x + e v) - grad L(x - e v)) / 2e at random
// points (heuristic plus noise), random multipliers and directions: every entry the pattern
// misses, or any wrong analytic block or switch-time entry, shows as a difference.
// lambda_scale 0 checks the costs' part alone (entries many orders below the constraints',
// row by row); 1 the whole Lagrangian (against the largest row). The objective is cost_weight
// times the costs, plus (proximity) a random positive diagonal's 1/2 sum d_i (x_i - c_i)^2, the
// projection's form.
// variant: kFixPhases has no switch times (all analytic). feet_on_edges: every foothold with a
// terrain row is moved to 4 mm past the nearest step edge, where the smoothed height bends most.
void check_products(terrain::TerrainKind env, double lambda_scale, double cost_weight = 1.0, bool proximity = false,
                    Variant variant = Variant::kFull, bool feet_on_edges = false,
                    LagrangianHessian::SwitchTimes switch_mode = LagrangianHessian::SwitchTimes::kAnalytic) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map(env, pallet);
  ProblemSpec spec = scenario_spec(env, true);
  spec.variant = variant;
  Formulation nlp(spec, robot(), map);
  nlp.set_task(scenario_task(env, {-1.0, 0.2, 0.1}, pallet));
  LagrangianHessian hessian(nlp, switch_mode);
  const int n = nlp.num_variables(), m = nlp.num_constraints(), nnz = nlp.jacobian_nonzeros();
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  const int switch_times = static_cast<int>(std::count(category.begin(), category.end(), VariableCategory::kTiming));
  EXPECT_EQ(hessian.switch_times(), switch_times);
  // Only the switch times are differenced, and only when asked.
  EXPECT_EQ(hessian.differenced_columns(), switch_mode == LagrangianHessian::SwitchTimes::kDifferenced ? switch_times : 0);
  EXPECT_EQ(switch_times == 0, variant != Variant::kFull);
  std::vector<int> jr(nnz), jc(nnz);
  std::vector<double> jv(nnz);
  nlp.jacobian_structure(jr.data(), jc.data());
  // The footholds' x variables of the terrain rows.
  std::vector<int> foothold_x;
  for (const Block& b : nlp.constraint_blocks()) {
    if (b.name != "terrain") continue;
    for (int r = b.first; r < b.first + b.count; ++r) {
      int col = n;
      for (int k = 0; k < nnz; ++k) {
        if (jr[k] == r) col = std::min(col, jc[k]);
      }
      foothold_x.push_back(col);
    }
  }
  int on_edges = 0;
  const double sigma = 0.7;
  std::mt19937 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int trial = 0; trial < 2; ++trial) {
    Eigen::VectorXd x(n), lambda(m), v(n);
    nlp.heuristic(x);
    for (int i = 0; i < n; ++i) {
      if (category[i] == VariableCategory::kTiming) {  // anywhere in its window
        x[i] = nlp.x_lower()[i] + std::uniform_real_distribution<double>(0.05, 0.95)(rng) * (nlp.x_upper()[i] - nlp.x_lower()[i]);
      } else {
        const double s = category[i] == VariableCategory::kForce ? 20.0 : 0.03;
        x[i] = std::clamp(x[i] + s * normal(rng), nlp.x_lower()[i], nlp.x_upper()[i]);
      }
      v[i] = nlp.x_lower()[i] == nlp.x_upper()[i] ? 0.0 : normal(rng);
    }
    if (feet_on_edges) {
      for (int c : foothold_x) {
        const double y = x[c + 1];
        double best = 0.0, at = x[c];
        for (double u = x[c] - 0.4; u <= x[c] + 0.4; u += 5e-4) {
          Eigen::Vector2d g;
          map.smooth_height(u, y, &g);
          if (std::abs(g.x()) > best) {
            best = std::abs(g.x());
            at = u;
          }
        }
        if (best < 1.0) continue;  // no edge within reach
        x[c] = at + 0.004;
        ++on_edges;
      }
    }
    for (int i = 0; i < m; ++i) lambda[i] = lambda_scale * normal(rng);
    Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(n), centre = x;
    if (proximity) {
      for (int i = 0; i < n; ++i) diagonal[i] = std::exp(normal(rng));
    }
    auto grad_lagrangian = [&](const Eigen::VectorXd& at) {
      Eigen::VectorXd g(n);
      nlp.cost_gradient(at.data(), g.data());
      g = sigma * (cost_weight * g + diagonal.cwiseProduct(at - centre));
      nlp.jacobian_values(at.data(), jv.data());
      for (int k = 0; k < nnz; ++k) g[jc[k]] += lambda[jr[k]] * jv[k];
      return g;
    };
    std::vector<double> values(hessian.nonzeros());
    hessian.values(x.data(), sigma, lambda.data(), cost_weight, proximity ? diagonal.data() : nullptr, values.data());
    Eigen::VectorXd hv = Eigen::VectorXd::Zero(n);
    for (int k = 0; k < hessian.nonzeros(); ++k) {
      const int i = hessian.rows()[k], j = hessian.cols()[k];
      ASSERT_GE(i, j);
      hv[i] += values[k] * v[j];
      if (i != j) hv[j] += values[k] * v[i];
    }
    const double e = 1e-6;
    const Eigen::VectorXd fd = (grad_lagrangian(x + e * v) - grad_lagrangian(x - e * v)) / (2 * e);
    const double scale = fd.lpNorm<Eigen::Infinity>();
    for (int i = 0; i < n; ++i) {
      const double tol = lambda_scale > 0 ? 1e-4 * (1.0 + scale) : 1e-4 * std::abs(fd[i]) + 1e-7 * scale;
      EXPECT_NEAR(hv[i], fd[i], tol) << "row " << i << " (" << category_name(category[i]) << ")";
    }
  }
  if (feet_on_edges) {
    EXPECT_GT(on_edges, 4);
  }
}

// jacobian_rows evaluates the marked row units exactly as jacobian_values does and leaves the
// others' values alone; the units tile the rows.
TEST(LagrangianHessianTest, PartialJacobianEvaluatesOnlyTheMarkedUnits) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map(terrain::TerrainKind::kSinglePallet, pallet);
  Formulation nlp(scenario_spec(terrain::TerrainKind::kSinglePallet, true), robot(), map);
  nlp.set_task(scenario_task(terrain::TerrainKind::kSinglePallet, {-1.0, 0.2, 0.1}, pallet));
  const int m = nlp.num_constraints(), nnz = nlp.jacobian_nonzeros();
  const std::vector<std::pair<int, int>> units = nlp.row_units();
  int next = 0;
  for (const auto& [first, count] : units) {
    ASSERT_EQ(first, next);
    ASSERT_GT(count, 0);
    next = first + count;
  }
  ASSERT_EQ(next, m);
  std::vector<int> jr(nnz), jc(nnz);
  nlp.jacobian_structure(jr.data(), jc.data());
  Eigen::VectorXd x(nlp.num_variables());
  nlp.heuristic(x);
  x.array() += 0.01;
  std::vector<double> full(nnz), part(nnz, -777.0);
  nlp.jacobian_values(x.data(), full.data());
  std::vector<std::uint8_t> mask(m, 0), marked_row(m, 0);
  for (size_t u = 0; u < units.size(); u += 3) {
    mask[units[u].first] = 1;
    for (int r = units[u].first; r < units[u].first + units[u].second; ++r) marked_row[r] = 1;
  }
  nlp.jacobian_rows(x.data(), part.data(), mask.data());
  int evaluated = 0;
  for (int k = 0; k < nnz; ++k) {
    if (marked_row[jr[k]]) {
      EXPECT_EQ(part[k], full[k]) << "row " << jr[k] << " col " << jc[k];
      ++evaluated;
    } else {
      EXPECT_EQ(part[k], -777.0) << "row " << jr[k] << " (not marked) was written";
    }
  }
  EXPECT_GT(evaluated, nnz / 5);
  EXPECT_LT(evaluated, nnz / 2);
}

TEST(LagrangianHessianTest, ProductsMatchDirectionalDifferencesFlat) { check_products(terrain::TerrainKind::kFlat, 1.0); }

TEST(LagrangianHessianTest, ProductsMatchDirectionalDifferencesPallet) {
  check_products(terrain::TerrainKind::kSinglePallet, 1.0);
}

// Without switch times the constraints' part is all analytic; the terrain's curvature with the
// footholds on the step edges.
TEST(LagrangianHessianTest, ProductsMatchDirectionalDifferencesFixedPhases) {
  check_products(terrain::TerrainKind::kFlat, 1.0, 1.0, false, Variant::kFixPhases);
  check_products(terrain::TerrainKind::kSinglePallet, 1.0, 1.0, false, Variant::kFixPhases);
}

TEST(LagrangianHessianTest, ProductsMatchDirectionalDifferencesFootholdsOnEdges) {
  check_products(terrain::TerrainKind::kSinglePallet, 1.0, 1.0, false, Variant::kFull, true);
  check_products(terrain::TerrainKind::kDoublePallet, 1.0, 1.0, false, Variant::kFixPhases, true);
}

// The switch times' rows and columns by the earlier forward differences still match.
TEST(LagrangianHessianTest, ProductsMatchDirectionalDifferencesDifferencedSwitchTimes) {
  check_products(terrain::TerrainKind::kFlat, 1.0, 1.0, false, Variant::kFull, false,
                 LagrangianHessian::SwitchTimes::kDifferenced);
  check_products(terrain::TerrainKind::kSinglePallet, 1.0, 1.0, false, Variant::kFull, false,
                 LagrangianHessian::SwitchTimes::kDifferenced);
}

// Entry by entry, the closed-form switch-time rows and columns against central differences of the
// Lagrangian's gradient in each switch time (step 1e-5: truncation and rounding near 1e-7 of the
// entries; the solver's forward differences are only good to a few 1e-5; a grid time within the
// step of a force segment's knot would break a column's differences: none at this seed), at random points and
// multipliers, on all three terrains: the products above see a random combination of each row;
// here a wrong entry cannot hide behind a large one in its row. The entries that touch no switch
// time are the same code in both modes and must agree exactly.
TEST(LagrangianHessianTest, ClosedFormSwitchTimesMatchCentralDifferencesEntryByEntry) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  for (terrain::TerrainKind env :
       {terrain::TerrainKind::kFlat, terrain::TerrainKind::kSinglePallet, terrain::TerrainKind::kDoublePallet}) {
    const terrain::HeightMap map(env, pallet);
    Formulation nlp(scenario_spec(env, true), robot(), map);
    nlp.set_task(scenario_task(env, {-1.1, 0.3, -0.2}, pallet));
    LagrangianHessian closed(nlp, LagrangianHessian::SwitchTimes::kAnalytic);
    LagrangianHessian differenced(nlp, LagrangianHessian::SwitchTimes::kDifferenced);
    ASSERT_EQ(closed.rows(), differenced.rows());
    ASSERT_EQ(closed.cols(), differenced.cols());
    ASSERT_GT(closed.switch_times(), 20);
    const int n = nlp.num_variables(), m = nlp.num_constraints(), nnz = nlp.jacobian_nonzeros();
    const std::vector<VariableCategory>& category = nlp.variable_categories();
    std::vector<int> jr(nnz), jc(nnz);
    std::vector<double> jv(nnz);
    nlp.jacobian_structure(jr.data(), jc.data());
    const double sigma = 0.7;
    std::mt19937 rng(5);
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int trial = 0; trial < 2; ++trial) {
      Eigen::VectorXd x(n), lambda(m);
      nlp.heuristic(x);
      for (int i = 0; i < n; ++i) {
        if (category[i] == VariableCategory::kTiming) {
          x[i] = nlp.x_lower()[i] + std::uniform_real_distribution<double>(0.05, 0.95)(rng) * (nlp.x_upper()[i] - nlp.x_lower()[i]);
        } else {
          const double sd = category[i] == VariableCategory::kForce ? 20.0 : 0.03;
          x[i] = std::clamp(x[i] + sd * normal(rng), nlp.x_lower()[i], nlp.x_upper()[i]);
        }
      }
      for (int i = 0; i < m; ++i) lambda[i] = normal(rng);
      std::vector<double> a(closed.nonzeros()), d(closed.nonzeros());
      closed.values(x.data(), sigma, lambda.data(), 1.0, nullptr, a.data());
      differenced.values(x.data(), sigma, lambda.data(), 1.0, nullptr, d.data());
      auto grad_lagrangian = [&](const Eigen::VectorXd& at) {
        Eigen::VectorXd g(n);
        nlp.cost_gradient(at.data(), g.data());
        g *= sigma;
        nlp.jacobian_values(at.data(), jv.data());
        for (int k = 0; k < nnz; ++k) g[jc[k]] += lambda[jr[k]] * jv[k];
        return g;
      };
      // Column j of the Hessian for each switch time j; entries not stored must be zero there.
      std::vector<Eigen::VectorXd> column(n);
      for (int j = 0; j < n; ++j) {
        if (category[j] != VariableCategory::kTiming) continue;
        const double h = 1e-5;
        Eigen::VectorXd xp = x, xm = x;
        xp[j] += h;
        xm[j] -= h;
        column[j] = (grad_lagrangian(xp) - grad_lagrangian(xm)) / (2 * h);
      }
      std::vector<Eigen::VectorXd> stored(n);
      for (int j = 0; j < n; ++j) {
        if (category[j] == VariableCategory::kTiming) stored[j] = Eigen::VectorXd::Zero(n);
      }
      int timed_entries = 0, nonzero_timed = 0;
      for (int k = 0; k < closed.nonzeros(); ++k) {
        const int i = closed.rows()[k], j = closed.cols()[k];
        const bool ti = category[i] == VariableCategory::kTiming, tj = category[j] == VariableCategory::kTiming;
        if (!ti && !tj) {
          EXPECT_EQ(a[k], d[k]) << "entry (" << i << ", " << j << ")";
          continue;
        }
        ++timed_entries;
        if (std::abs(a[k]) > 1e-6) ++nonzero_timed;
        if (tj) stored[j][i] = a[k];
        if (ti) stored[i][j] = a[k];
      }
      for (int j = 0; j < n; ++j) {
        if (category[j] != VariableCategory::kTiming) continue;
        // Per entry: relative 1e-5 of itself, plus 1e-8 of the column's largest (the differences'
        // rounding; a column mixes force entries of order 1e3 with box entries of order 0.1).
        const double scale = column[j].lpNorm<Eigen::Infinity>();
        for (int i = 0; i < n; ++i) {
          EXPECT_NEAR(stored[j][i], column[j][i], 1e-5 * std::abs(column[j][i]) + 1e-8 * (1.0 + scale))
              << "entry (" << i << ", " << j << ") of " << terrain::terrain_name(env) << ", trial " << trial;
        }
      }
      EXPECT_GT(timed_entries, 1000);
      EXPECT_GT(nonzero_timed, timed_entries / 2);
    }
  }
}

TEST(LagrangianHessianTest, CostPartMatchesRowByRow) {
  check_products(terrain::TerrainKind::kFlat, 0.0);
  check_products(terrain::TerrainKind::kSinglePallet, 0.0);
}

// The projection's objective: a share of the costs and the proximity diagonal.
TEST(LagrangianHessianTest, ProjectionObjectiveMatches) {
  check_products(terrain::TerrainKind::kSinglePallet, 0.0, 0.03, true);
  check_products(terrain::TerrainKind::kFlat, 1.0, 0.1, true);
}

// Ipopt with the exact Hessian solves the flat feasibility problem from the heuristic.
TEST(LagrangianHessianTest, SolverWithTheExactHessianConverges) {
  const terrain::HeightMap flat;
  Formulation nlp(flat_spec(), robot(), flat);
  nlp.set_task(scenario_task(terrain::TerrainKind::kFlat, {-1.0, 0.2, 0.1}, {}));
  SolverOptions options;
  options.exact_hessian = true;
  Solver solver(nlp, options);
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  const SolveResult& r = solver.solve(x0);
  EXPECT_EQ(r.status, SolveStatus::kConverged);
  EXPECT_LE(r.max_violation, 1e-4);
}

// With the costs, the exact Hessian (after the L-BFGS feasibility phase) ends at Ipopt's optimum,
// feasible, at no higher a cost than the L-BFGS phases reach on the same task.
TEST(LagrangianHessianTest, CostedFlatSolveWithTheExactHessianReachesAnOptimum) {
  const terrain::HeightMap flat;
  Formulation nlp(scenario_spec(terrain::TerrainKind::kFlat, true), robot(), flat);
  SolverOptions exact_options;
  exact_options.exact_hessian = true;
  Solver exact(nlp, exact_options);
  Solver lbfgs(nlp, SolverOptions{});
  Eigen::VectorXd x0(nlp.num_variables());
  for (const Eigen::Vector3d& task : {Eigen::Vector3d(-1.5, 0.0, 0.0), Eigen::Vector3d(0.9, 0.4, -0.3)}) {
    nlp.set_task(scenario_task(terrain::TerrainKind::kFlat, task, {}));
    nlp.heuristic(x0);
    const SolveResult r = exact.solve(x0);
    EXPECT_EQ(r.status, SolveStatus::kConverged) << task.transpose();
    EXPECT_EQ(r.ipopt_status, 0) << "Ipopt's Solve_Succeeded, task " << task.transpose();
    EXPECT_LE(r.max_violation, 1e-4);
    // The swing-velocity cost holds the feet to walkable speeds (without it the optimum of
    // -1.5,0,0 swung a foot at 8.8 m/s between the kinematic-box nodes).
    double vmax = 0.0;
    const double dt = 0.005;
    for (double t = dt; t <= nlp.spec().horizon; t += dt) {
      const State a = nlp.sample(r.x.data(), t - dt), b = nlp.sample(r.x.data(), t);
      for (int f = 0; f < kNumFeet; ++f) vmax = std::max(vmax, (b.foot[f] - a.foot[f]).norm() / dt);
    }
    EXPECT_LT(vmax, 3.5) << "m/s, task " << task.transpose();
    const SolveResult q = lbfgs.solve(x0);
    EXPECT_LE(r.cost, q.cost + 1e-6) << task.transpose();
  }
}

// An options file that picks the Hessian behind exact_hessian's back is refused, naming the file.
TEST(LagrangianHessianTest, OptionsFileCannotSwitchTheHessian) {
  const terrain::HeightMap flat;
  Formulation nlp(flat_spec(), robot(), flat);
  const std::string file = ::testing::TempDir() + "stride_hessian.opt";
  std::ofstream(file) << "hessian_approximation exact\n";
  SolverOptions options;
  options.ipopt_options_file = file;
  try {
    Solver solver(nlp, options);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stride::nlp
