// The trainer: it learns a smooth nonlinear map to a small held-out error, reproduces constant
// outputs (fixed NLP variables) exactly, is deterministic given the seed, lets a loss weight buy
// accuracy for a column group, stops early, and refuses bad arguments with a clear message.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "stride/learn/fit.hpp"

namespace stride::learn {
namespace {

using ::testing::HasSubstr;

constexpr int kOutputs = 40;

struct Samples {
  Eigen::MatrixXd x, y;
};

// 3 inputs in [-1, 1] -> 40 outputs of sines, cosines and products at different frequencies,
// scales (0.1 to 10) and offsets, so that the per-column normalization matters.
Samples smooth_map(int rows, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Samples s{Eigen::MatrixXd(rows, 3), Eigen::MatrixXd(rows, kOutputs)};
  for (int i = 0; i < rows; ++i) {
    for (int c = 0; c < 3; ++c) s.x(i, c) = u(gen);
    const double x0 = s.x(i, 0), x1 = s.x(i, 1), x2 = s.x(i, 2);
    for (int k = 0; k < kOutputs; ++k) {
      const double a = 0.5 + 0.06 * k;
      const double scale = k % 3 == 0 ? 10.0 : (k % 3 == 1 ? 0.1 : 1.0);
      double f = 0.0;
      switch (k % 4) {
        case 0:
          f = std::sin(a * x0 + x1);
          break;
        case 1:
          f = std::cos(a * x1 - 0.5 * x2);
          break;
        case 2:
          f = x0 * x1 + 0.5 * x2 * x2 * a;
          break;
        default:
          f = std::sin(x0) * std::cos(a * x2);
          break;
      }
      s.y(i, k) = (k - 20) + scale * f;
    }
  }
  return s;
}

Eigen::MatrixXd predict(const Mlp& mlp, const Eigen::MatrixXd& x) {
  Eigen::MatrixXd y(x.rows(), mlp.outputs());
  std::vector<double> in(mlp.inputs()), out(mlp.outputs());
  for (int i = 0; i < x.rows(); ++i) {
    for (int c = 0; c < mlp.inputs(); ++c) in[c] = x(i, c);
    mlp.infer(in.data(), out.data());
    for (int j = 0; j < mlp.outputs(); ++j) y(i, j) = out[j];
  }
  return y;
}

// Per column: mean squared error over the variance of the truth, i.e. the error relative to
// predicting the mean (1.0).
Eigen::VectorXd relative_error(const Eigen::MatrixXd& predicted, const Eigen::MatrixXd& truth) {
  Eigen::VectorXd e(truth.cols());
  for (int j = 0; j < truth.cols(); ++j) {
    const double mean = truth.col(j).mean();
    e[j] = (predicted.col(j) - truth.col(j)).squaredNorm() /
           (truth.col(j).array() - mean).square().sum();
  }
  return e;
}

FitOptions small_options() {
  FitOptions o;
  o.hidden = {16, 16};
  o.max_epochs = 20;
  o.batch = 32;
  o.learning_rate = 3e-3;
  return o;
}

TEST(FitTest, LearnsASmoothMapToASmallHeldOutError) {
  const Samples train = smooth_map(600, 1), test = smooth_map(500, 2);
  FitOptions o;
  o.hidden = {64, 64};
  o.max_epochs = 400;
  o.patience = 60;
  o.batch = 32;
  o.learning_rate = 3e-3;
  FitReport report;
  int calls = 0;
  const Mlp mlp = fit(train.x, train.y, Eigen::VectorXd::Ones(kOutputs), o, &report,
                      [&](int epoch, double train_loss, double validation_loss) {
                        EXPECT_EQ(epoch, ++calls);
                        EXPECT_TRUE(std::isfinite(train_loss) && std::isfinite(validation_loss));
                      });
  EXPECT_EQ(mlp.sizes(), (std::vector<int>{3, 64, 64, kOutputs}));
  const Eigen::VectorXd error = relative_error(predict(mlp, test.x), test.y);
  RecordProperty("mean_relative_error", std::to_string(error.mean()));
  EXPECT_LT(error.mean(), 2e-3) << "per column: " << error.transpose();
  EXPECT_LT(error.maxCoeff(), 1e-2) << "per column: " << error.transpose();

  EXPECT_EQ(calls, report.epochs);
  EXPECT_EQ(report.train_rows + report.validation_rows, 600);
  EXPECT_EQ(report.validation_rows, 90);  // 15 %
  ASSERT_EQ(report.validation_curve.size(), static_cast<std::size_t>(report.epochs));
  ASSERT_GE(report.best_epoch, 1);
  EXPECT_EQ(report.validation_loss, report.validation_curve[report.best_epoch - 1]);
  EXPECT_EQ(report.train_loss, report.train_curve[report.best_epoch - 1]);
  for (double v : report.validation_curve) EXPECT_GE(v, report.validation_loss);
  EXPECT_LT(report.validation_loss, 1e-2 * report.validation_curve.front());
}

TEST(FitTest, ConstantOutputsAreReproducedExactly) {
  Samples s = smooth_map(200, 3);
  Eigen::MatrixXd y(200, kOutputs + 3);
  y << s.y.leftCols(10), Eigen::VectorXd::Constant(200, 0.1), s.y.rightCols(kOutputs - 10),
      Eigen::VectorXd::Constant(200, -2.5), Eigen::VectorXd::Zero(200);
  const Mlp mlp = fit(s.x, y, Eigen::VectorXd::Ones(kOutputs + 3), small_options(), nullptr, {});
  // Far outside the training inputs too: a fixed variable is fixed everywhere.
  const Eigen::MatrixXd x = 3.0 * Eigen::MatrixXd::Random(50, 3);
  const Eigen::MatrixXd p = predict(mlp, x);
  // The file stores float32 means: exact up to that rounding (0.1f), bit-exact for -2.5 and 0.
  EXPECT_TRUE((p.col(10).array() == static_cast<double>(0.1f)).all()) << p.col(10).transpose();
  EXPECT_TRUE((p.col(kOutputs + 1).array() == -2.5).all()) << p.col(kOutputs + 1).transpose();
  EXPECT_TRUE((p.col(kOutputs + 2).array() == 0.0).all()) << p.col(kOutputs + 2).transpose();
  EXPECT_GT((p.col(0).array() - p(0, 0)).abs().maxCoeff(), 0.0);  // the others do vary
}

TEST(FitTest, SameSeedGivesIdenticalBytesAnotherSeedDiffers) {
  const Samples s = smooth_map(300, 4);
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(kOutputs);
  FitOptions o = small_options();
  FitReport r1, r2;
  const std::vector<std::uint8_t> a = fit(s.x, s.y, w, o, &r1, {}).to_bytes();
  const std::vector<std::uint8_t> b = fit(s.x, s.y, w, o, &r2, {}).to_bytes();
  EXPECT_EQ(a, b);
  EXPECT_EQ(r1.validation_curve, r2.validation_curve);
  o.seed = 2;
  const std::vector<std::uint8_t> c = fit(s.x, s.y, w, o, nullptr, {}).to_bytes();
  ASSERT_EQ(a.size(), c.size());
  EXPECT_NE(a, c);
}

TEST(FitTest, OutputWeightConcentratesAccuracy) {
  // A net too small for all 40 outputs: the weight decides where its capacity goes.
  const Samples train = smooth_map(400, 5), test = smooth_map(400, 6);
  FitOptions o;
  o.hidden = {12};
  o.max_epochs = 300;
  o.patience = 300;
  o.batch = 32;
  o.learning_rate = 1e-2;
  Eigen::VectorXd w = Eigen::VectorXd::Ones(kOutputs);
  const Eigen::VectorXd plain =
      relative_error(predict(fit(train.x, train.y, w, o, nullptr, {}), test.x), test.y);
  w.head(10).setConstant(100.0);
  const Eigen::VectorXd weighted =
      relative_error(predict(fit(train.x, train.y, w, o, nullptr, {}), test.x), test.y);
  const double plain_group = plain.head(10).mean(), weighted_group = weighted.head(10).mean();
  const double plain_rest = plain.tail(30).mean(), weighted_rest = weighted.tail(30).mean();
  // Measured: 0.3 to 0.6 of the unweighted error over ten seed and data combinations (0.42
  // here); a fit that ignored the weights would give exactly 1.
  EXPECT_LT(weighted_group, 0.7 * plain_group)
      << "group error " << plain_group << " -> " << weighted_group;
  EXPECT_GT(weighted_rest, plain_rest) << "the rest pays for it";
}

TEST(FitTest, StopsWhenValidationStopsImproving) {
  // Pure noise: nothing generalizes, so validation stops improving within a few epochs.
  std::mt19937 gen(9);
  std::normal_distribution<double> noise;
  Eigen::MatrixXd x(100, 3), y(100, 5);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = noise(gen);
  for (int i = 0; i < y.size(); ++i) y.data()[i] = noise(gen);
  FitOptions o = small_options();
  o.max_epochs = 2000;
  o.patience = 10;
  FitReport report;
  fit(x, y, Eigen::VectorXd::Ones(5), o, &report, {});
  EXPECT_LT(report.epochs, 2000);
  EXPECT_EQ(report.epochs, report.best_epoch + o.patience);
}

TEST(FitTest, LearningRateDropsGoOnFromTheBestWeightsToALowerLoss) {
  const Samples s = smooth_map(400, 3);
  FitOptions o;
  o.hidden = {32, 32};
  o.max_epochs = 3000;
  o.patience = 15;
  o.batch = 32;
  o.learning_rate = 1e-2;  // coarse: the validation loss stalls early at this step size
  FitReport plain, dropped;
  fit(s.x, s.y, Eigen::VectorXd::Ones(kOutputs), o, &plain, {});
  EXPECT_TRUE(plain.drop_epochs.empty());
  o.lr_drops = 2;
  fit(s.x, s.y, Eigen::VectorXd::Ones(kOutputs), o, &dropped, {});
  ASSERT_EQ(dropped.drop_epochs.size(), 2u);
  // Until the first stall both runs are the same (same seed); the first drop comes where the plain
  // run stopped, and the dropped run ends `patience` epochs after its best epoch or its last drop.
  EXPECT_EQ(dropped.drop_epochs[0], plain.epochs);
  for (int e = 0; e < plain.epochs; ++e) EXPECT_EQ(dropped.validation_curve[e], plain.validation_curve[e]);
  EXPECT_EQ(dropped.epochs, std::max(dropped.best_epoch, dropped.drop_epochs[1]) + o.patience);
  EXPECT_GT(dropped.best_epoch, plain.best_epoch);
  EXPECT_LT(dropped.validation_loss, 0.8 * plain.validation_loss);
  RecordProperty("validation_loss_plain", std::to_string(plain.validation_loss));
  RecordProperty("validation_loss_dropped", std::to_string(dropped.validation_loss));
}

TEST(FitTest, WarmStartBeginsAtTheGivenNet) {
  const Samples s = smooth_map(300, 4), other = smooth_map(300, 5);
  FitOptions o = small_options();
  o.max_epochs = 60;
  const Mlp first = fit(s.x, s.y, Eigen::VectorXd::Ones(kOutputs), o, nullptr, {});
  // One epoch at a negligible step size on other data: the net stays the given one, normalization
  // included (the other data's statistics would move it).
  FitOptions warm = o;
  warm.warm_start = first;
  warm.max_epochs = 1;
  warm.learning_rate = 1e-9;
  const Mlp again = fit(other.x, other.y, Eigen::VectorXd::Ones(kOutputs), warm, nullptr, {});
  EXPECT_EQ(again.out_mean(), first.out_mean());
  EXPECT_EQ(again.in_std(), first.in_std());
  EXPECT_LT((predict(again, s.x) - predict(first, s.x)).cwiseAbs().maxCoeff(), 1e-4);
  // A column constant in the new data (a fixed variable) is reproduced exactly, as in a cold fit,
  // though the given net had learned it varying; the other columns stay the given net's.
  Samples fixed = other;
  fixed.y.col(3).setConstant(7.5);
  const Mlp held = fit(fixed.x, fixed.y, Eigen::VectorXd::Ones(kOutputs), warm, nullptr, {});
  const Eigen::MatrixXd p = predict(held, s.x);
  for (int i = 0; i < p.rows(); ++i) EXPECT_EQ(p(i, 3), static_cast<double>(7.5f));
  EXPECT_LT((p.col(4) - predict(first, s.x).col(4)).cwiseAbs().maxCoeff(), 1e-4);
  // A random start lands elsewhere after that one epoch.
  FitOptions cold = warm;
  cold.warm_start = Mlp();
  const Mlp fresh = fit(other.x, other.y, Eigen::VectorXd::Ones(kOutputs), cold, nullptr, {});
  EXPECT_GT((predict(fresh, s.x) - predict(first, s.x)).cwiseAbs().maxCoeff(), 1.0);
  // Sizes must agree.
  FitOptions wide = warm;
  wide.hidden = {32, 16};
  EXPECT_THROW(fit(other.x, other.y, Eigen::VectorXd::Ones(kOutputs), wide, nullptr, {}), std::invalid_argument);
}

// warm_renormalize: the fit takes the new data's normalization and re-expresses the warm net in
// it, so it still begins at the warm net's function; a column the warm net's data held constant
// but the new data vary is measured in its new spread.
TEST(FitTest, RenormalizedWarmStartBeginsAtTheSameFunctionInTheDataScaling) {
  const Samples s = smooth_map(300, 4), other = smooth_map(300, 5);
  FitOptions o = small_options();
  o.max_epochs = 60;
  Samples narrow = s;
  narrow.y.col(2).setConstant(0.25);  // constant for the warm net: stored std min_std
  const Mlp first = fit(narrow.x, narrow.y, Eigen::VectorXd::Ones(kOutputs), o, nullptr, {});
  ASSERT_LE(first.out_std()[2], 1e-5f);
  FitOptions warm = o;
  warm.warm_start = first;
  warm.warm_renormalize = true;
  warm.max_epochs = 1;
  warm.learning_rate = 1e-9;
  Samples shifted = other;
  shifted.x.col(0).array() += 3.0;  // other input statistics
  shifted.y.col(1).array() = 10.0 * shifted.y.col(1).array() + 4.0;  // other output statistics
  const Mlp again = fit(shifted.x, shifted.y, Eigen::VectorXd::Ones(kOutputs), warm, nullptr, {});
  EXPECT_NE(again.in_mean(), first.in_mean());
  EXPECT_NE(again.out_std(), first.out_std());
  EXPECT_GT(again.out_std()[2], 1e-3f);  // column 2 varies in these data
  const Eigen::MatrixXd before = predict(first, s.x), after = predict(again, s.x);
  for (int j = 0; j < kOutputs; ++j) {
    const double scale = std::max(1.0, before.col(j).cwiseAbs().maxCoeff());
    EXPECT_LT((after.col(j) - before.col(j)).cwiseAbs().maxCoeff(), 1e-3 * scale) << "column " << j;
  }
  // Without the flag the warm net's normalization is kept.
  warm.warm_renormalize = false;
  const Mlp kept = fit(shifted.x, shifted.y, Eigen::VectorXd::Ones(kOutputs), warm, nullptr, {});
  EXPECT_EQ(kept.in_mean(), first.in_mean());
}

// The message of the std::invalid_argument fit() throws, or "" if it did not throw one.
std::string fit_error(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y, const Eigen::VectorXd& w,
                      const FitOptions& o) {
  try {
    fit(x, y, w, o, nullptr, {});
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(FitTest, BadArgumentsThrow) {
  const Samples s = smooth_map(20, 7);
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(kOutputs);
  FitOptions o = small_options();
  o.max_epochs = 1;

  EXPECT_THAT(fit_error(s.x.topRows(19), s.y, w, o), HasSubstr("19 rows but outputs have 20"));
  EXPECT_THAT(fit_error(s.x.topRows(7), s.y.topRows(7), w, o), HasSubstr("at least 8"));
  EXPECT_THAT(fit_error(s.x, s.y, w.head(39), o), HasSubstr("output_weight has 39 entries"));
  Eigen::VectorXd negative = w;
  negative[4] = -1.0;
  EXPECT_THAT(fit_error(s.x, s.y, negative, o), HasSubstr("output_weight[4]"));
  EXPECT_THAT(fit_error(s.x, s.y, Eigen::VectorXd::Zero(kOutputs), o), HasSubstr("all zero"));
  Eigen::MatrixXd bad_x = s.x;
  bad_x(3, 1) = std::nan("");
  EXPECT_THAT(fit_error(bad_x, s.y, w, o), HasSubstr("inputs(3, 1)"));
  Eigen::MatrixXd bad_y = s.y;
  bad_y(5, 2) = INFINITY;
  EXPECT_THAT(fit_error(s.x, bad_y, w, o), HasSubstr("outputs(5, 2)"));
  for (double holdout : {0.0, -0.1, 0.6}) {
    FitOptions h = o;
    h.holdout = holdout;
    EXPECT_THAT(fit_error(s.x, s.y, w, h), HasSubstr("holdout"));
  }
  FitOptions deep = o;
  deep.hidden = {4, 4, 4, 4, 4, 4};
  EXPECT_THAT(fit_error(s.x, s.y, w, deep), HasSubstr("hidden layers"));
  FitOptions zero_width = o;
  zero_width.hidden = {4, 0};
  EXPECT_THAT(fit_error(s.x, s.y, w, zero_width), HasSubstr("hidden[1]"));
  FitOptions no_batch = o;
  no_batch.batch = 0;
  EXPECT_THAT(fit_error(s.x, s.y, w, no_batch), HasSubstr("batch"));
  FitOptions no_rate = o;
  no_rate.learning_rate = 0.0;
  EXPECT_THAT(fit_error(s.x, s.y, w, no_rate), HasSubstr("learning_rate"));
  FitOptions negative_drops = o;
  negative_drops.lr_drops = -1;
  EXPECT_THAT(fit_error(s.x, s.y, w, negative_drops), HasSubstr("lr_drops -1"));
  FitOptions no_drop = o;
  no_drop.lr_drop_factor = 1.0;
  EXPECT_THAT(fit_error(s.x, s.y, w, no_drop), HasSubstr("lr_drop_factor"));
  FitOptions warm_wide = o;
  warm_wide.warm_start = Mlp({3, 8, 8, kOutputs}, Activation::kTanh);
  EXPECT_THAT(fit_error(s.x, s.y, w, warm_wide), HasSubstr("warm-start"));

  EXPECT_EQ(fit_error(s.x, s.y, w, o), "");  // and the unmodified call is fine
}

}  // namespace
}  // namespace stride::learn
