// stride train end to end on a small flat-ground run, as a user (or a batch scheduler) runs it:
// gen with two workers, resume after an interruption without losing or repeating tasks, shards
// and merge, fit, export, and stride plan from the fitted weights; and the errors for bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <set>

#include "stride/config/board.hpp"
#include "stride/learn/dataset.hpp"
#include "stride/learn/initializer.hpp"
#include "stride/nlp/scenario.hpp"
#include "stride_cli.hpp"

namespace {

namespace fs = std::filesystem;

std::string temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("stride_train_test_" + name);
  fs::remove_all(dir);
  return dir.string();
}

std::vector<stride::learn::Record> records(const std::string& dir) {
  std::vector<stride::learn::Record> all;
  for (const std::string& f : stride::learn::dataset_files(dir)) {
    std::vector<stride::learn::Record> r = stride::learn::read_dataset(f);
    all.insert(all.end(), r.begin(), r.end());
  }
  return all;
}

std::set<std::int64_t> indices(const std::vector<stride::learn::Record>& recs) {
  std::set<std::int64_t> s;
  for (const auto& r : recs) s.insert(r.index);
  return s;
}

// Projection from the heuristic: a flat task in ~0.3 s, enough for the pipeline's plumbing.
const std::string kGen = "train gen --env flat --mode project --iters 60 --seed 5 ";

TEST(TrainTest, GenResumesShardsMergeFitExportAndPlan) {
  const std::string dir = temp_dir("pipeline");
  const Output first = run_stride(kGen + "--tasks 10 --jobs 2 --out " + dir + "/run");
  ASSERT_EQ(first.exit_code, 0) << first.out;
  EXPECT_NE(first.out.find("10/10"), std::string::npos) << first.out;  // the progress line
  std::vector<stride::learn::Record> recs = records(dir + "/run");
  ASSERT_EQ(recs.size(), 10u);
  EXPECT_EQ(indices(recs).size(), 10u);
  for (const auto& r : recs) {
    EXPECT_EQ(r.status, 0) << r.index;  // converged
    EXPECT_LE(r.max_violation, 1e-4);
    EXPECT_EQ(r.task, stride::learn::sample_task(stride::terrain::TerrainKind::kFlat, 5, r.index));
  }

  // Interrupted: a torn record at the end of one part, and the run asked for more tasks.
  const std::vector<std::string> parts = stride::learn::dataset_files(dir + "/run");
  ASSERT_EQ(parts.size(), 2u);  // one per worker
  fs::resize_file(parts[0], fs::file_size(parts[0]) - 100);
  const Output resumed = run_stride(kGen + "--tasks 12 --jobs 2 --out " + dir + "/run");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.out;
  recs = records(dir + "/run");
  EXPECT_EQ(recs.size(), 12u);  // the torn task solved again, two new ones, nothing twice
  EXPECT_EQ(indices(recs).size(), 12u);
  const Output again = run_stride(kGen + "--tasks 12 --jobs 2 --out " + dir + "/run");
  EXPECT_NE(again.out.find("already solved"), std::string::npos) << again.out;
  EXPECT_EQ(records(dir + "/run").size(), 12u);

  // Shards on "two machines" cover the same tasks; merge joins them.
  for (int k = 0; k < 2; ++k) {
    const Output o = run_stride(kGen + "--tasks 12 --jobs 1 --shard " + std::to_string(k) + "/2 --out " +
                                dir + "/shard" + std::to_string(k));
    ASSERT_EQ(o.exit_code, 0) << o.out;
  }
  const Output merged = run_stride("train merge --out " + dir + "/merged.bin --data " + dir + "/shard0 --data " +
                                   dir + "/shard1");
  ASSERT_EQ(merged.exit_code, 0) << merged.out;
  const std::vector<stride::learn::Record> m = stride::learn::read_dataset(dir + "/merged.bin");
  ASSERT_EQ(m.size(), 12u);
  for (size_t i = 0; i < m.size(); ++i) {
    EXPECT_EQ(m[i].index, static_cast<std::int64_t>(i));
    // The same task solved the same way gives the same plan on any machine.
    for (const auto& r : recs) {
      if (r.index == m[i].index) {
        EXPECT_LT((r.x - m[i].x).cwiseAbs().maxCoeff(), 1e-9) << r.index;
      }
    }
  }

  // Fit a small net, export it, plan from it.
  const Output fit = run_stride("train fit --env flat --data " + dir + "/merged.bin --hidden 16,16 --epochs 40 --out " +
                                dir + "/net.bin");
  ASSERT_EQ(fit.exit_code, 0) << fit.out;
  EXPECT_NE(read_file(dir + "/net.bin.txt").find("cost_threshold"), std::string::npos);
  const Output exported = run_stride("train export --env flat --weights " + dir + "/net.bin --to " + dir);
  ASSERT_EQ(exported.exit_code, 0) << exported.out;
  EXPECT_TRUE(fs::exists(dir + "/trot_flat.bin"));
  const Output plan = run_stride("plan --env flat --task -0.8,0.2,0.1 --init learned --weights " + dir +
                                 "/trot_flat.bin --json");
  EXPECT_EQ(json_value(plan.out, "init"), "learned") << plan.out;
  EXPECT_EQ(json_value(plan.out, "status"), "converged") << plan.out;
  EXPECT_EQ(json_value(plan.out, "hessian"), "limited-memory") << "a projection takes L-BFGS: " << plan.out;
  EXPECT_EQ(json_value(plan.out, "refined"), "false") << "flat ground's learned plans are not refined: " << plan.out;
  EXPECT_EQ(plan.exit_code, 0);
  {
    // The result's violation per constraint block and of the bounds, all within the tolerance.
    const std::size_t at = plan.out.find("\"violation_by_block\": {");
    ASSERT_NE(at, std::string::npos) << plan.out;
    const std::string blocks = plan.out.substr(at + 22, plan.out.find('}', at) - at - 22);
    for (const char* name : {"dynamics", "kinematic_box", "terrain", "force_hull", "variable_bounds"}) {
      const double v = json_number(blocks, name);
      EXPECT_TRUE(v >= 0.0 && v <= 1e-4) << name << " " << v << " in " << blocks;
    }
  }
  // The flat net for the pallet problem (another layout): refused, naming the file.
  const Output wrong = run_stride("plan --env single_pallet --task -1,0,0 --init learned --weights " + dir + "/net.bin");
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(wrong.out.find(dir + "/net.bin"), std::string::npos) << wrong.out;
  EXPECT_NE(wrong.out.find("outputs"), std::string::npos) << wrong.out;
  // --refine-above takes auto, off or a positive cost.
  for (const char* bad : {"x", "0", "-3", "nan"}) {
    const Output o = run_stride(std::string("plan --env single_pallet --task -1,0,0 --init learned --refine-above ") + bad);
    EXPECT_EQ(o.exit_code, 2) << bad;
    EXPECT_NE(o.out.find("expected auto, off or a positive cost"), std::string::npos) << o.out;
  }
  // An eval on the training seed is refused (not held out).
  const Output same_seed = run_stride("train eval --env flat --tasks 2 --seed 5 --weights " + dir +
                                      "/net.bin --no-shipped --out " + dir + "/eval");
  EXPECT_EQ(same_seed.exit_code, 2);
  EXPECT_NE(same_seed.out.find("trained on"), std::string::npos) << same_seed.out;
  // A learned-only evaluation: the given net alone (the threshold: the shipped net's report).
  const Output only = run_stride("train eval --env flat --tasks 2 --seed 6 --weights " + dir +
                                 "/net.bin --no-shipped --no-heuristic --no-heuristic-project --json --out " + dir + "/eval1");
  EXPECT_EQ(only.exit_code, 0) << only.out;
  EXPECT_NE(only.out.find("\"name\": \"cycle1\""), std::string::npos) << only.out;
  EXPECT_EQ(only.out.find("\"name\": \"heuristic"), std::string::npos) << only.out;
  EXPECT_NE(only.out.find("\"refined_fraction\""), std::string::npos) << "a projection's entry: " << only.out;
  const Output none = run_stride("train eval --env flat --tasks 2 --seed 6 --no-shipped --no-heuristic --no-heuristic-project --out " + dir + "/eval2");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.out.find("nothing to evaluate"), std::string::npos) << none.out;
  fs::remove_all(dir);
}

// Algorithm 1 on a tiny flat run: heuristic data, fit, re-optimization from the net, refit with
// cycle 0's threshold; rerunning resumes (everything is there: nothing is solved or fitted again).
// --hessian auto: the exact Hessian for a costed solve on flat ground, L-BFGS on the pallets and
// without costs; the choice is in the JSON.
TEST(PlanTest, HessianAutoPicksExactForCostedFlatSolvesOnly) {
  const Output flat = run_stride("plan --env flat --task -1.0,0.2,0.2 --json");
  EXPECT_EQ(json_value(flat.out, "hessian"), "exact") << flat.out;
  EXPECT_EQ(json_value(flat.out, "status"), "converged") << flat.out;
  const Output lbfgs = run_stride("plan --env flat --task -1.0,0.2,0.2 --hessian limited-memory --iters 5 --json");
  EXPECT_EQ(json_value(lbfgs.out, "hessian"), "limited-memory") << lbfgs.out;
  const Output feasibility = run_stride("plan --env flat --task -1.0,0.2,0.2 --no-costs --json");
  EXPECT_EQ(json_value(feasibility.out, "hessian"), "limited-memory") << feasibility.out;
  const Output pallet = run_stride("plan --env single_pallet --task -1.0,0.2,0.2 --iters 5 --json");
  EXPECT_EQ(json_value(pallet.out, "hessian"), "limited-memory") << pallet.out;
}

TEST(TrainTest, CycleRunsAlgorithmOneAndResumes) {
  const std::string dir = temp_dir("cycle");
  const std::string cmd = "train cycle --env flat --dir " + dir +
                          " --tasks 10 --seed 7 --loops 1 --nh 40 --ntheta 100 --hidden2 32,32 --hidden3 32,32,32 "
                          "--epochs 300 --jobs 2";
  const Output first = run_stride(cmd);
  ASSERT_EQ(first.exit_code, 0) << first.out;
  EXPECT_TRUE(fs::exists(dir + "/cycle1.bin"));
  ASSERT_TRUE(fs::exists(dir + "/cycle2.bin"));
  EXPECT_EQ(records(dir + "/cycle1").size(), 10u);  // the same tasks, from the first net's guesses
  auto line = [](const std::string& text, const std::string& key) {
    const size_t at = text.find("\n" + key + " ");
    return at == std::string::npos ? std::string() : text.substr(at + 1, text.find('\n', at + 1) - at - 1);
  };
  const std::string r1 = read_file(dir + "/cycle1.bin.txt"), r2 = read_file(dir + "/cycle2.bin.txt");
  EXPECT_FALSE(line(r1, "cost_threshold").empty());
  EXPECT_EQ(line(r1, "cost_threshold"), line(r2, "cost_threshold"));  // one filter for all cycles
  EXPECT_NE(line(r2, "hidden"), line(r1, "hidden"));                   // 3 hidden layers later
  const auto stamp = fs::last_write_time(dir + "/cycle2.bin");
  const Output again = run_stride(cmd);
  ASSERT_EQ(again.exit_code, 0) << again.out;
  EXPECT_NE(again.out.find("already solved"), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("fit skipped"), std::string::npos) << again.out;
  EXPECT_EQ(fs::last_write_time(dir + "/cycle2.bin"), stamp);
  fs::remove_all(dir);
}

// The fine-tuning targets of the shipped single-pallet net (weights/README.md): only the tasks
// whose learned guess costs more than a limit, each solved to the optimum of the projection's
// objective (Ipopt converged, not stopped at the first feasible iterate). A rerun solves nothing
// again and adds nothing; another limit is another run.
TEST(TrainTest, GenProximalSolvesOnlyTheCostlyGuessesToConvergence) {
  using stride::terrain::TerrainKind;
  const std::string dir = temp_dir("proximal");
  const TerrainKind env = TerrainKind::kSinglePallet;
  const stride::terrain::HeightMap map(env, stride::learn::kCanonicalPallet);
  stride::nlp::Formulation nlp(
      stride::nlp::scenario_spec(env, true),
      stride::nlp::robot_params_from_board(stride::config::load_board(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c")),
      map);
  stride::learn::LearnedInitializer init = stride::learn::LearnedInitializer::embedded(nlp);
  constexpr int kTasks = 16, kCostly = 3;
  std::vector<std::pair<double, std::int64_t>> cost;  // the guesses' costs, task by task
  Eigen::VectorXd x(nlp.num_variables());
  for (std::int64_t i = 0; i < kTasks; ++i) {
    const Eigen::Vector3d task = stride::learn::sample_task(env, 43, i);
    nlp.set_task(stride::nlp::scenario_task(env, task, stride::learn::kCanonicalPallet));
    init.guess(task, stride::learn::kCanonicalPallet, x);
    cost.emplace_back(nlp.cost(x.data()), i);
  }
  std::sort(cost.begin(), cost.end(), std::greater<>());
  const double limit = 0.5 * (cost[kCostly - 1].first + cost[kCostly].first);
  std::set<std::int64_t> costly;
  for (int k = 0; k < kCostly; ++k) costly.insert(cost[k].second);
  char c[32];
  std::snprintf(c, sizeof c, "%.17g", limit);
  const std::string cmd = "train gen --env single_pallet --init learned --mode proximal --projection-cost 20 --seed 43 "
                          "--tasks 16 --jobs 2 --guess-cost-above " + std::string(c) + " --out " + dir;
  const Output o = run_stride(cmd);
  ASSERT_EQ(o.exit_code, 0) << o.out;
  EXPECT_NE(o.out.find("converged 3, max_iter 0, infeasible 0, error 0, skipped 13"), std::string::npos) << o.out;
  std::vector<stride::learn::Record> recs = records(dir);
  EXPECT_EQ(indices(recs), costly);
  for (const auto& r : recs) {
    EXPECT_EQ(r.status, 0) << r.index;
    EXPECT_LE(r.max_violation, 1e-4) << r.index;
    const auto guess = std::find_if(cost.begin(), cost.end(), [&](const auto& e) { return e.second == r.index; });
    ASSERT_NE(guess, cost.end());
    EXPECT_LT(r.cost, guess->first) << r.index;  // a cheaper plan than the guess
  }
  const Output again = run_stride(cmd);
  ASSERT_EQ(again.exit_code, 0) << again.out;
  EXPECT_NE(again.out.find("16/16"), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("converged 0, max_iter 0, infeasible 0, error 0, skipped 13"), std::string::npos) << again.out;
  EXPECT_EQ(records(dir).size(), recs.size());
  const Output other = run_stride("train gen --env single_pallet --init learned --mode proximal --projection-cost 20 "
                                  "--seed 43 --tasks 16 --jobs 2 --guess-cost-above 1 --out " + dir);
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_NE(other.out.find("another run"), std::string::npos) << other.out;
  fs::remove_all(dir);
}

TEST(TrainTest, BadInputGivesClearErrors) {
  const std::string dir = temp_dir("errors");
  Output o = run_stride(kGen + "--tasks 2 --shard 3/2 --out " + dir);
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.out.find("--shard '3/2'"), std::string::npos) << o.out;
  o = run_stride("train gen --env moon --out " + dir);
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.out.find("--env 'moon'"), std::string::npos) << o.out;
  o = run_stride("train nosuchstep");
  EXPECT_EQ(o.exit_code, 2);
  o = run_stride("train gen --env flat --mode fast --out " + dir);  // a choice names the allowed ones
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.out.find("--mode 'fast': expected one of: full, project, proximal"), std::string::npos) << o.out;
  o = run_stride("train gen --env flat --mode proximal --guess-cost-above 5 --out " + dir);
  EXPECT_EQ(o.exit_code, 2);  // the selection is by the learned guess's cost
  EXPECT_NE(o.out.find("--guess-cost-above selects tasks by the learned guess: give --init learned"),
            std::string::npos) << o.out;
  o = run_stride("plan --env flat --task -1,0,0 --low-rank dense");
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.out.find("--low-rank 'dense': expected one of: extended, sherman-morrison"), std::string::npos) << o.out;
  // A run into a directory holding another run's data is refused, naming the file.
  ASSERT_EQ(run_stride(kGen + "--tasks 1 --jobs 1 --out " + dir).exit_code, 0);
  o = run_stride("train gen --env flat --mode project --iters 60 --seed 6 --tasks 1 --jobs 1 --out " + dir);
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.out.find("another run"), std::string::npos) << o.out;
  // Not a weights file: stride plan names it.
  const Output net = run_stride("train fit --env flat --data " + dir + " --out " + dir + "/x.bin");
  EXPECT_NE(net.exit_code, 0);  // one task is not enough to fit
  EXPECT_NE(net.out.find("fewer than 8"), std::string::npos) << net.out;
  o = run_stride("plan --env single_pallet --task -1,0,0 --init learned --weights " + dir + "/part-0-of-1-w0.bin");
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.out.find("part-0-of-1-w0.bin"), std::string::npos) << o.out;
  fs::remove_all(dir);
}

}  // namespace
