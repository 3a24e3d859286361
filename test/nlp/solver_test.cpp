// Solving: status mapping, flat-ground convergence from the heuristic, the pallet climbs, and
// the effect of the costs (the direction of the paper's Fig. 5).
#include "stride/nlp/solver.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <random>
#include <thread>

#include <sys/resource.h>

#include "stride/config/board.hpp"
#include "stride/nlp/scenario.hpp"

#include "anymal_robot.hpp"

namespace stride::nlp {
namespace {

const RobotParams& robot() { return test_support::anymal_robot(); }

TEST(SolverTest, MapsEveryIpoptStatus) {
  EXPECT_EQ(map_ipopt_status(0), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(1), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(2), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(3), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(4), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(5), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(6), SolveStatus::kConverged);
  EXPECT_EQ(map_ipopt_status(-1), SolveStatus::kMaxIter);
  EXPECT_EQ(map_ipopt_status(-2), SolveStatus::kInfeasible);
  EXPECT_EQ(map_ipopt_status(-3), SolveStatus::kError);
  EXPECT_EQ(map_ipopt_status(-4), SolveStatus::kMaxIter);
  for (int s : {-10, -11, -12, -13, -100, -101, -102, -199, 42}) {
    EXPECT_EQ(map_ipopt_status(s), SolveStatus::kError) << s;
  }
  EXPECT_STREQ(status_name(SolveStatus::kMaxIter), "max_iter");
}

// The flat trot from (-1.0, 0.2, 0.1) with its heuristic guess: the options-file tests' problem.
struct FlatStart {
  terrain::HeightMap flat;
  Formulation nlp{flat_spec(), robot(), flat};
  Eigen::VectorXd x0;
  FlatStart() {
    Task task;
    task.start = Eigen::Vector3d(-1.0, 0.2, 0.1);
    nlp.set_task(task);
    x0.resize(nlp.num_variables());
    nlp.heuristic(x0);
  }
};

// Ipopt's own default options file (./ipopt.opt) is never read: the directory the planner starts
// in cannot change the plan. A file named in the options is read, after stride's settings; a
// missing one is an error naming it.
TEST(SolverTest, ReadsOnlyTheNamedIpoptOptionsFile) {
  FlatStart start;
  Formulation& nlp = start.nlp;
  const Eigen::VectorXd& x0 = start.x0;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stride_ipopt_opt_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir);
  std::ofstream(dir / "ipopt.opt") << "max_iter 1\n";
  std::ofstream(dir / "two.opt") << "max_iter 2\n";
  SolverOptions options;
  Solver stray(nlp, options);
  const int free_iterations = stray.solve(x0).iterations;
  options.ipopt_options_file = (dir / "two.opt").string();
  Solver named(nlp, options);
  const int named_iterations = named.solve(x0).iterations;
  options.ipopt_options_file = (dir / "missing.opt").string();
  try {
    Solver missing(nlp, options);
    ADD_FAILURE() << "a missing options file was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("missing.opt"), std::string::npos) << e.what();
  }
  std::filesystem::current_path(cwd);
  std::filesystem::remove_all(dir);
  EXPECT_GT(free_iterations, 2);
  EXPECT_LE(named_iterations, 2);
}

// The options file also wins over the settings solve() makes for each kind of solve (a
// projection's barrier and slack pushes: Ipopt keeps what a file set), so it can override them:
// a projection with the file setting the slack pushes back to 1e-6 takes another path than one
// with stride's 3e-2.
TEST(SolverTest, OptionsFileOverridesThePerSolveSettings) {
  FlatStart start;
  Formulation& nlp = start.nlp;
  const Eigen::VectorXd& x0 = start.x0;
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / "stride_ipopt_per_solve_test.opt";
  SolverOptions options;
  options.project_only = true;
  options.max_iter = 3;
  Solver plain(nlp, options);
  const Eigen::VectorXd x_plain = plain.solve(x0).x;
  std::ofstream(file) << "slack_bound_push 3e-2\nslack_bound_frac 3e-2\n";
  options.ipopt_options_file = file.string();
  Solver same(nlp, options);
  const Eigen::VectorXd x_same = same.solve(x0).x;
  std::ofstream(file) << "slack_bound_push 1e-6\nslack_bound_frac 1e-6\n";
  Solver other(nlp, options);
  const Eigen::VectorXd x_other = other.solve(x0).x;
  std::filesystem::remove(file);
  EXPECT_LE((x_same - x_plain).lpNorm<Eigen::Infinity>(), 1e-12);  // the file repeats stride's values
  EXPECT_GT((x_other - x_plain).lpNorm<Eigen::Infinity>(), 1e-6);
}

// A projection's barrier parameter is nlp::projection_mu(env) unless the options give one: on the
// double pallet (3e-3) the default takes the same path as 3e-3 spelled out and another than the
// other environments' 1e-3; a value that is not a positive number is refused.
TEST(SolverTest, ProjectionMuDefaultsToTheEnvironmentsValue) {
  const auto env = terrain::TerrainKind::kDoublePallet;
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map(env, pallet);
  Formulation nlp(scenario_spec(env, true), robot(), map);
  nlp.set_task(scenario_task(env, {-1.0, 0.2, 0.1}, pallet));
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  SolverOptions options;
  options.project_only = true;
  options.max_iter = 3;
  auto project = [&](std::optional<double> mu) {
    options.projection_mu = mu;
    Solver solver(nlp, options);
    return Eigen::VectorXd(solver.solve(x0).x);
  };
  const Eigen::VectorXd x_default = project(std::nullopt);
  EXPECT_EQ(projection_mu(env), 3e-3);
  EXPECT_LE((project(3e-3) - x_default).lpNorm<Eigen::Infinity>(), 1e-12);
  EXPECT_GT((project(1e-3) - x_default).lpNorm<Eigen::Infinity>(), 1e-6);
  EXPECT_EQ(projection_mu(terrain::TerrainKind::kSinglePallet), 1e-3);
  EXPECT_EQ(projection_mu(terrain::TerrainKind::kFlat), 1e-3);
  for (const double bad : {0.0, -1e-3, std::numeric_limits<double>::quiet_NaN()}) {
    options.projection_mu = bad;
    EXPECT_THROW(Solver(nlp, options), std::invalid_argument) << bad;
  }
}

// A projection's scaling per variable category prices a change of that category: scaled up
// (here the forces, 5 times), the projection of the heuristic guess repairs the dynamics with
// smaller force changes and larger changes elsewhere. Costed solves do not use it.
TEST(SolverTest, ProjectionScaleKeepsAPricierCategoryNearerTheGuess) {
  FlatStart start;
  Formulation& nlp = start.nlp;
  const Eigen::VectorXd& x0 = start.x0;
  const std::vector<VariableCategory>& category = nlp.variable_categories();
  // The largest change of the forces (N) and of everything else (m, rad, s) from the guess.
  auto changes = [&](const Eigen::VectorXd& x) {
    double force = 0.0, other = 0.0;
    for (int i = 0; i < nlp.num_variables(); ++i) {
      double& c = category[i] == VariableCategory::kForce ? force : other;
      c = std::max(c, std::abs(x[i] - x0[i]));
    }
    return std::pair{force, other};
  };
  SolverOptions options;
  options.project_only = true;
  options.projection_scale = std::array<double, kNumCategories>{1.0, 1.0, 1.0, 1.0, 1.0};
  Solver plain(nlp, options);
  const SolveResult& a = plain.solve(x0);
  ASSERT_EQ(a.status, SolveStatus::kConverged);
  const auto [force_plain, other_plain] = changes(a.x);
  (*options.projection_scale)[static_cast<int>(VariableCategory::kForce)] = 5.0;
  Solver pricier(nlp, options);
  const SolveResult& b = pricier.solve(x0);
  ASSERT_EQ(b.status, SolveStatus::kConverged);
  const auto [force_pricier, other_pricier] = changes(b.x);
  EXPECT_LT(force_pricier, 0.5 * force_plain) << force_plain << " N";
  EXPECT_GT(other_pricier, other_plain);
  // Not a projection: the scale is not used, a costed solve is the same.
  const terrain::HeightMap flat;
  Formulation with_costs(scenario_spec(terrain::TerrainKind::kFlat, true), robot(), flat);
  ASSERT_TRUE(with_costs.spec().costs.any());
  with_costs.set_task(scenario_task(terrain::TerrainKind::kFlat, {-1.0, 0.2, 0.1}, {}));
  Eigen::VectorXd guess(with_costs.num_variables());
  with_costs.heuristic(guess);
  SolverOptions costed;
  costed.max_iter = 12;
  Solver costed_plain(with_costs, costed);
  const Eigen::VectorXd x_costed = costed_plain.solve(guess).x;
  costed.projection_scale = std::array<double, kNumCategories>{5.0, 5.0, 5.0, 5.0, 5.0};
  Solver costed_scaled(with_costs, costed);
  EXPECT_LE((costed_scaled.solve(guess).x - x_costed).lpNorm<Eigen::Infinity>(), 1e-12);
}

// A start point of the wrong size is an error, not a read past the end.
TEST(SolverTest, RejectsAStartOfTheWrongSize) {
  FlatStart start;
  Solver solver(start.nlp, SolverOptions{});
  const Eigen::VectorXd short_start = start.x0.head(start.x0.size() - 1);
  EXPECT_THROW(solver.solve(short_start), std::invalid_argument);
}

// A scale that is not a finite positive number is an error naming the category.
TEST(SolverTest, RejectsABadProjectionScale) {
  FlatStart start;
  SolverOptions options;
  for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    std::array<double, kNumCategories> scale{1.0, 1.0, 1.0, 1.0, 1.0};
    scale[static_cast<int>(VariableCategory::kTiming)] = bad;
    options.projection_scale = scale;
    try {
      Solver solver(start.nlp, options);
      ADD_FAILURE() << "no error for " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("projection_scale for timing"), std::string::npos) << e.what();
    }
  }
}

// A Solver re-used for another task (Ipopt re-optimizes with its structures kept) plans exactly
// what a fresh one plans: nothing of the previous solve (quasi-Newton pairs, multipliers,
// MUMPS's pivots) carries over.
TEST(SolverTest, ReSolvingEqualsAFreshSolve) {
  const terrain::HeightMap flat;
  Formulation nlp(flat_spec(), robot(), flat);
  Eigen::VectorXd x0(nlp.num_variables());
  Task a, b;
  a.start = Eigen::Vector3d(-1.2, 0.3, 0.2);
  b.start = Eigen::Vector3d(-0.8, -0.2, -0.1);
  for (bool project : {false, true}) {
    SolverOptions options;
    options.max_iter = 30;
    options.project_only = project;
    Solver reused(nlp, options);
    nlp.set_task(a);
    nlp.heuristic(x0);
    reused.solve(x0);
    nlp.set_task(b);
    nlp.heuristic(x0);
    const SolveResult again = reused.solve(x0);
    Solver fresh(nlp, options);
    const SolveResult& first = fresh.solve(x0);
    EXPECT_EQ(again.iterations, first.iterations) << project;
    EXPECT_EQ(again.status, first.status) << project;
    EXPECT_LE((again.x - first.x).lpNorm<Eigen::Infinity>(), 1e-9) << project;
  }
}

// Ipopt's step timing (getrusage, hundreds of calls an iteration) is answered without the system
// call inside a solve, on the solving thread only, and only where nothing reads Ipopt's CPU times:
// outside a solve, on another thread meanwhile, and when an options file asks for the timing
// statistics or sets a reachable max_cpu_time, getrusage is the kernel's.
TEST(SolverTest, IpoptsStepTimingSkipsTheSystemCallOnlyWhereNothingReadsIt) {
  const auto cpu_us = [](int who) {
    rusage u{};
    EXPECT_EQ(getrusage(who, &u), 0);
    return u.ru_utime.tv_sec * 1000000L + u.ru_utime.tv_usec;
  };
  FlatStart s;
  const long before = cpu_us(RUSAGE_SELF);
  const std::uint64_t calls_before = quiet_getrusage_calls();
  SolverOptions options;
  options.max_iter = 10;
  // Another thread asks meanwhile: real figures, and none of its calls are skipped.
  std::atomic<bool> solving{true};
  long other_self = 0;
  std::uint64_t other_skipped = 1;
  std::thread other([&] {
    do {
      other_self = cpu_us(RUSAGE_SELF);
    } while (solving.load());
    other_skipped = quiet_getrusage_calls();
  });
  int iterations = 0;
  {
    Solver solver(s.nlp, options);
    iterations = solver.solve(s.x0).iterations;
  }
  solving = false;
  other.join();
  ASSERT_GT(iterations, 2);
  // Ipopt timed its steps, and those calls skipped the kernel.
  EXPECT_GT(quiet_getrusage_calls() - calls_before, 50u * static_cast<std::uint64_t>(iterations));
  EXPECT_EQ(other_skipped, 0u);
  EXPECT_GT(other_self, 0);
  // Outside the solve the figures are real: the solve's CPU time shows, and no call is skipped.
  const std::uint64_t calls_after = quiet_getrusage_calls();
  EXPECT_GT(cpu_us(RUSAGE_SELF), before);
  EXPECT_GT(cpu_us(RUSAGE_THREAD), 0);
  EXPECT_EQ(quiet_getrusage_calls(), calls_after);
  // An options file that makes Ipopt read its CPU times (the statistics, printed nowhere at print
  // level 0 but collected; a CPU-time limit) keeps every call the kernel's.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "stride_rusage_test";
  std::filesystem::create_directories(dir);
  for (const char* line : {"print_timing_statistics yes\n", "max_cpu_time 100\n"}) {
    const std::filesystem::path file = dir / "timing.opt";
    std::ofstream(file) << line;
    options.ipopt_options_file = file.string();
    Solver timed(s.nlp, options);
    const std::uint64_t calls = quiet_getrusage_calls();
    EXPECT_GT(timed.solve(s.x0).iterations, 2) << line;
    EXPECT_EQ(quiet_getrusage_calls(), calls) << line;
  }
  std::filesystem::remove_all(dir);
}

// The time limit is per solve: a re-used Solver whose solves together take longer than the limit
// still converges on each (Ipopt 3.11's own max_cpu_time counted from the first solve, and a
// long gen or eval run stopped every solve after the first 30 s); one that is too short stops.
TEST(SolverTest, TimeLimitIsPerSolve) {
  const terrain::HeightMap flat;
  ProblemSpec spec = flat_spec();  // no costs: feasibility solves of 0.1-0.2 s
  Formulation nlp(spec, robot(), flat);
  Eigen::VectorXd x0(nlp.num_variables());
  SolverOptions options;
  options.time_limit_s = 1.0;
  Solver solver(nlp, options);
  double total_ms = 0.0;
  int solves = 0;
  for (; solves < 40 && total_ms < 2500.0; ++solves) {
    Task task;
    task.start = Eigen::Vector3d(-1.0 + 0.02 * solves, 0.1, 0.1);
    nlp.set_task(task);
    nlp.heuristic(x0);
    const SolveResult& r = solver.solve(x0);
    EXPECT_EQ(r.status, SolveStatus::kConverged) << "solve " << solves << " after " << total_ms << " ms";
    total_ms += r.solve_ms;
  }
  EXPECT_GT(total_ms, 1000.0 * options.time_limit_s) << solves << " solves";
  options.time_limit_s = 1e-4;
  Solver hurried(nlp, options);
  const SolveResult& r = hurried.solve(x0);
  EXPECT_EQ(r.status, SolveStatus::kMaxIter);
  EXPECT_LE(r.iterations, 1);
}

// prepare() builds what a solve needs before its first iteration and changes no result: a
// prepared solver's costed exact-Hessian solve and projection equal a fresh solver's, and its
// first iteration no longer holds the KKT matrices' analysis.
TEST(SolverTest, PreparingChangesNoResult) {
  const terrain::HeightMap flat;
  Formulation nlp(scenario_spec(terrain::TerrainKind::kFlat, true), robot(), flat);
  Task task;
  task.start = Eigen::Vector3d(-0.9, 0.25, 0.15);
  nlp.set_task(task);
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  for (bool project : {false, true}) {
    SolverOptions options;
    options.exact_hessian = !project;
    options.project_only = project;
    options.max_iter = 60;
    Solver fresh(nlp, options);
    const SolveResult a = fresh.solve(x0);
    Solver prepared(nlp, options);
    EXPECT_GT(prepared.prepare(x0), 0.0);
    const SolveResult b = prepared.solve(x0);
    EXPECT_EQ(a.iterations, b.iterations) << project;
    EXPECT_EQ(a.status, b.status) << project;
    EXPECT_LE((a.x - b.x).lpNorm<Eigen::Infinity>(), 1e-9) << project;
    EXPECT_EQ(b.trace_violation.size(), static_cast<size_t>(b.iterations) + 1) << project;
  }
}

// The two KKT solvers (SparseLdl through Ipopt's MA27 interface, and MUMPS) are two ways to the
// same Newton steps: flat ground's costed solve (exact Hessian) ends at the same optimum.
TEST(SolverTest, BothLinearSolversReachTheSameOptimum) {
  const terrain::HeightMap flat;
  ProblemSpec spec = scenario_spec(terrain::TerrainKind::kFlat, true);
  Formulation nlp(spec, robot(), flat);
  Task task;
  task.start = Eigen::Vector3d(-1.0, 0.2, 0.1);
  nlp.set_task(task);
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  SolveResult result[2];
  for (int k = 0; k < 2; ++k) {
    SolverOptions options;
    options.exact_hessian = true;
    options.linear_solver = k == 0 ? LinearSolver::kSparseLdl : LinearSolver::kMumps;
    Solver solver(nlp, options);
    result[k] = solver.solve(x0);
    EXPECT_EQ(result[k].status, SolveStatus::kConverged) << linear_solver_name(options.linear_solver);
    EXPECT_LE(result[k].max_violation, 1e-4) << linear_solver_name(options.linear_solver);
  }
  EXPECT_NEAR(result[0].cost, result[1].cost, 1e-5 * result[1].cost);
  EXPECT_LE(std::abs(result[0].iterations - result[1].iterations), 3);
  EXPECT_STREQ(linear_solver_name(LinearSolver::kSparseLdl), "ldl");
  EXPECT_STREQ(linear_solver_name(LinearSolver::kMumps), "mumps");
}

TEST(SolverTest, FlatTrotConvergesFromTheHeuristic) {
  const terrain::HeightMap flat;
  ProblemSpec spec = flat_spec();
  Formulation nlp(spec, robot(), flat);
  Solver solver(nlp);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ux(-1.5, -0.5), uy(-0.3, 0.3), uyaw(-0.5, 0.5);
  Eigen::VectorXd x0(nlp.num_variables());
  int ok = 0;
  const int tasks = 4;
  for (int k = 0; k < tasks; ++k) {
    Task task;
    task.start = Eigen::Vector3d(ux(rng), uy(rng), uyaw(rng));
    nlp.set_task(task);
    nlp.heuristic(x0);
    const SolveResult& r = solver.solve(x0);
    ok += r.max_violation <= 1e-4 && r.iterations <= 100;
    // Physically usable between the collocation points too: forces inside the friction pyramid
    // and below the limit, and a moderate base angular velocity, sampled every 5 ms.
    double worst_cone = -1e9, worst_fz = 0, worst_w = 0;
    for (int i = 0; i <= 700; ++i) {
      const State s = nlp.sample(r.x.data(), i * 0.005);
      worst_w = std::max(worst_w, s.angular_velocity.norm());
      for (const Eigen::Vector3d& f : s.force) {
        worst_cone = std::max({worst_cone, std::abs(f.x()) - robot().friction * f.z(),
                               std::abs(f.y()) - robot().friction * f.z()});
        worst_fz = std::max(worst_fz, f.z());
      }
    }
    EXPECT_LE(worst_cone, 1e-3) << k;
    EXPECT_LE(worst_fz, robot().max_force + 1e-3) << k;
    EXPECT_LT(worst_w, 3.0) << k;
  }
  EXPECT_GE(ok, tasks - 0);
}

}  // namespace
}  // namespace stride::nlp

namespace stride::nlp {
namespace {

struct PlanFigures {
  double peak_horizontal_force = 0, peak_roll_pitch_rate = 0, min_stance_edge_distance = 1e9;
  bool feet_on_top = true;     // every foot on the top (last) box at the end
  bool feet_on_pallet = true;  // every foot on one of the boxes at the end
  double max_violation = 0;
};

PlanFigures solve_pallet(terrain::TerrainKind env, bool costs, int iters,
                         const Eigen::Vector3d& start = {-1.0, 0.3, 0.2}) {
  const terrain::PalletPose pallet{1.2, 0.0, 0.0};
  const terrain::HeightMap map(env, pallet);
  ProblemSpec spec = pallet_spec(env);
  spec.variant = Variant::kFixPhases;
  if (costs) spec.costs = default_costs();
  Formulation nlp(spec, robot(), map);
  nlp.set_task(scenario_task(env, start, pallet));
  SolverOptions options;
  options.max_iter = iters;
  Solver solver(nlp, options);
  Eigen::VectorXd x0(nlp.num_variables());
  nlp.heuristic(x0);
  const SolveResult& r = solver.solve(x0);
  PlanFigures p;
  p.max_violation = r.max_violation;
  const double top = env == terrain::TerrainKind::kSinglePallet ? terrain::kSinglePalletHeight
                                                                 : terrain::kDoubleSecondHeight;
  for (int k = 0; k <= 550; ++k) {
    const State s = nlp.sample(r.x.data(), k * 0.01);
    p.peak_roll_pitch_rate = std::max(p.peak_roll_pitch_rate, s.angular_velocity.head<2>().norm());
    for (int f = 0; f < kNumFeet; ++f) {
      p.peak_horizontal_force = std::max(p.peak_horizontal_force, s.force[f].head<2>().norm());
      if (s.contact[f]) {
        p.min_stance_edge_distance =
            std::min(p.min_stance_edge_distance, map.edge_distance(s.foot[f].x(), s.foot[f].y()));
      }
      if (k == 550) {
        p.feet_on_pallet = p.feet_on_pallet && map.height(s.foot[f].x(), s.foot[f].y()) > 0.1 &&
                           std::abs(s.foot[f].z() - map.height(s.foot[f].x(), s.foot[f].y())) < 2e-3;
        p.feet_on_top = p.feet_on_top && std::abs(map.height(s.foot[f].x(), s.foot[f].y()) - top) < 1e-9 &&
                        std::abs(s.foot[f].z() - top) < 2e-3;
      }
    }
  }
  return p;
}

// With the costs the plans stay feasible (the solver's three phases) and are smoother, in the
// direction of the paper's Fig. 5, over six climbs (phase timing fixed): the peak roll/pitch rate
// drops on every one (about 1.0 -> 0.1..0.25 rad/s) and the stance footholds move off the edges;
// the peak horizontal force drops on most and on average (measured: 5 of 6, mean 54.5 -> 53.1 N;
// on -1.0,0.3,0.2 it rose, 53.5 -> 58.3 N). The force cost is an integral of the squared force,
// not its peak, and the costed phase stops at its iteration budget, so single peaks can move
// either way with rounding (a change of the Jacobian's pattern alone turned 49.7 into 58.3 N).
TEST(SolverTest, SinglePalletClimbEndsOnTopAndCostsSmoothIt) {
  const Eigen::Vector3d starts[] = {{-1.0, 0.3, 0.2},   {-1.0, 0.0, 0.0},   {-0.7, -0.4, 0.3},
                                    {-1.3, 0.5, -0.2}, {-0.8, 0.2, -0.4}, {-1.2, -0.6, 0.1}};
  int force_lower = 0;
  double plain_force = 0, smooth_force = 0;
  for (const Eigen::Vector3d& start : starts) {
    const PlanFigures plain = solve_pallet(terrain::TerrainKind::kSinglePallet, false, 100, start);
    const PlanFigures smooth = solve_pallet(terrain::TerrainKind::kSinglePallet, true, 100, start);
    EXPECT_LE(plain.max_violation, 1e-4) << start.transpose();
    EXPECT_LE(smooth.max_violation, 1e-4) << start.transpose();
    EXPECT_TRUE(plain.feet_on_top) << start.transpose();
    EXPECT_TRUE(smooth.feet_on_top) << start.transpose();
    EXPECT_GE(smooth.min_stance_edge_distance, 0.03) << start.transpose();
    EXPECT_LT(smooth.peak_roll_pitch_rate, plain.peak_roll_pitch_rate) << start.transpose();
    force_lower += smooth.peak_horizontal_force < plain.peak_horizontal_force;
    plain_force += plain.peak_horizontal_force / std::size(starts);
    smooth_force += smooth.peak_horizontal_force / std::size(starts);
    std::printf("single pallet from %5.2f %5.2f %5.2f: peak horizontal force %.1f -> %.1f N, peak "
                "roll/pitch rate %.3f -> %.3f rad/s, min stance edge distance %.3f -> %.3f m\n",
                start.x(), start.y(), start.z(), plain.peak_horizontal_force,
                smooth.peak_horizontal_force, plain.peak_roll_pitch_rate,
                smooth.peak_roll_pitch_rate, plain.min_stance_edge_distance,
                smooth.min_stance_edge_distance);
  }
  EXPECT_GE(force_lower, 4);  // a majority of the six
  EXPECT_LT(smooth_force, plain_force);
  std::printf("peak horizontal force lower on %d of 6, mean %.1f -> %.1f N\n", force_lower,
              plain_force, smooth_force);
}

// The double pallet walk ends with all four feet on the second box, off the edges, from starts
// across the task space. The bound on the last footholds (pallet_spec) is what puts them there,
// so this checks that the bounded problem is solved; the walk's rotation (LF first, the hind feet
// step last) is what makes it solvable: with LH first the bounded problem did not reach
// feasibility from the heuristic in 100 iterations (measured when the bound was introduced), and
// without the bound the left hind foot stayed on the first step, 0.13 m before the second edge.
// The last start, the task space's corner, was on a knife's edge with the last footholds bounded
// 1 cm under the top: a change of the KKT factorization's rounding (the x86-64-v3 build; AVX2
// kernels for the wide supernodes' products) turned its plan into one with the right hind foot on
// the second edge (z 0.1595, edge cost 103 against 6.7). The bound is 2 mm under the top since
// (pallet_spec), and that plan ends on top in both builds.
TEST(SolverTest, DoublePalletEndsWithAllFeetOnTheSecondBox) {
  const Eigen::Vector3d starts[] = {{-1.0, 0.3, 0.2}, {-0.7, -0.4, 0.3}, {-1.3, 0.5, -0.2}, {-1.5, -0.7, 0.5}};
  for (const Eigen::Vector3d& start : starts) {
    const PlanFigures p = solve_pallet(terrain::TerrainKind::kDoublePallet, true, 100, start);
    EXPECT_LE(p.max_violation, 1e-4) << start.transpose();
    EXPECT_TRUE(p.feet_on_pallet) << start.transpose();
    EXPECT_TRUE(p.feet_on_top) << start.transpose();
    EXPECT_GE(p.min_stance_edge_distance, 0.03) << start.transpose();
  }
}

}  // namespace
}  // namespace stride::nlp
