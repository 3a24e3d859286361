#include "stride/learn/fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

namespace stride::learn {
namespace {

// mt19937_64 is specified bit for bit by the standard; the distributions are not, so the
// conversions to doubles and bounded integers are done here to keep runs reproducible everywhere.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::uint64_t below(std::uint64_t n) {  // uniform in [0, n), rejection avoids modulo bias
    const std::uint64_t limit =
        std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % n;
    std::uint64_t x;
    do x = engine_();
    while (x >= limit);
    return x % n;
  }
  void shuffle(std::vector<int>& v) {
    for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[below(i)]);
  }

 private:
  std::mt19937_64 engine_;
};

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("fit: " + what); }

void check_finite(const Eigen::MatrixXd& m, const char* name) {
  if (m.allFinite()) return;
  for (int c = 0; c < m.cols(); ++c)
    for (int r = 0; r < m.rows(); ++r)
      if (!std::isfinite(m(r, c))) {
        std::ostringstream s;
        s << name << '(' << r << ", " << c << ") is " << m(r, c) << ", expected a finite value";
        bad(s.str());
      }
}

void check_arguments(const Eigen::MatrixXd& inputs, const Eigen::MatrixXd& outputs,
                     const Eigen::VectorXd& output_weight, const FitOptions& o) {
  if (inputs.rows() != outputs.rows())
    bad("inputs have " + std::to_string(inputs.rows()) + " rows but outputs have " +
        std::to_string(outputs.rows()));
  if (inputs.rows() < 8)
    bad(std::to_string(inputs.rows()) + " rows, expected at least 8 (samples are rows)");
  for (const auto& [m, name] : {std::pair{&inputs, "inputs"}, std::pair{&outputs, "outputs"}})
    if (m->cols() < 1 || m->cols() > kMaxLayerSize)
      bad(std::string(name) + " have " + std::to_string(m->cols()) + " columns, expected 1.." +
          std::to_string(kMaxLayerSize));
  if (output_weight.size() != outputs.cols())
    bad("output_weight has " + std::to_string(output_weight.size()) +
        " entries, expected one per output column (" + std::to_string(outputs.cols()) + ")");
  for (int j = 0; j < output_weight.size(); ++j)
    if (!std::isfinite(output_weight[j]) || output_weight[j] < 0.0)
      bad("output_weight[" + std::to_string(j) + "] is " + std::to_string(output_weight[j]) +
          ", expected a finite value >= 0");
  if (!(output_weight.sum() > 0.0)) bad("output_weight is all zero: nothing to fit");
  check_finite(inputs, "inputs");
  check_finite(outputs, "outputs");
  if (!(o.holdout > 0.0 && o.holdout <= 0.5))
    bad("holdout " + std::to_string(o.holdout) + " outside (0, 0.5]");
  if (o.hidden.size() > kMaxLayers - 1)
    bad(std::to_string(o.hidden.size()) + " hidden layers, at most " +
        std::to_string(kMaxLayers - 1));
  for (std::size_t i = 0; i < o.hidden.size(); ++i)
    if (o.hidden[i] < 1 || o.hidden[i] > kMaxLayerSize)
      bad("hidden[" + std::to_string(i) + "] = " + std::to_string(o.hidden[i]) + ", expected 1.." +
          std::to_string(kMaxLayerSize));
  if (o.activation != Activation::kTanh && o.activation != Activation::kRelu)
    bad("activation " + std::to_string(static_cast<std::uint32_t>(o.activation)) + " is unknown");
  if (o.max_epochs < 1) bad("max_epochs " + std::to_string(o.max_epochs) + ", expected >= 1");
  if (o.batch < 1) bad("batch " + std::to_string(o.batch) + ", expected >= 1");
  if (o.patience < 1) bad("patience " + std::to_string(o.patience) + ", expected >= 1");
  if (!(o.learning_rate > 0.0 && std::isfinite(o.learning_rate)))
    bad("learning_rate " + std::to_string(o.learning_rate) + ", expected a finite value > 0");
  if (o.lr_drops < 0) bad("lr_drops " + std::to_string(o.lr_drops) + ", expected >= 0");
  if (!(o.lr_drop_factor > 1.0 && std::isfinite(o.lr_drop_factor)))
    bad("lr_drop_factor " + std::to_string(o.lr_drop_factor) + ", expected a finite value > 1");
  if (!(o.weight_decay >= 0.0 && std::isfinite(o.weight_decay)))
    bad("weight_decay " + std::to_string(o.weight_decay) + ", expected a finite value >= 0");
  if (o.output_std_floor.size() != 0 && o.output_std_floor.size() != outputs.cols())
    bad("output_std_floor has " + std::to_string(o.output_std_floor.size()) + " entries, expected " +
        std::to_string(outputs.cols()) + " (one per output) or none");
  if (o.output_std_floor.size() != 0 && !(o.output_std_floor.array() >= 0.0).all())
    bad("output_std_floor must be finite and >= 0");
  if (!(o.min_std > 0.0 && std::isfinite(o.min_std)))
    bad("min_std " + std::to_string(o.min_std) + ", expected a finite value > 0");
}

// Mean and population std of each column of m over `rows`.
void column_stats(const Eigen::MatrixXd& m, const std::vector<int>& rows, Eigen::VectorXd* mean,
                  Eigen::VectorXd* sd, std::vector<bool>* all_equal) {
  const int d = static_cast<int>(m.cols());
  mean->setZero(d);
  sd->setZero(d);
  all_equal->assign(d, true);
  for (int j = 0; j < d; ++j) {
    double sum = 0.0;
    for (int r : rows) {
      sum += m(r, j);
      if (m(r, j) != m(rows.front(), j)) (*all_equal)[j] = false;
    }
    // A column that is one value exactly gets that value, not a rounded sum / n.
    (*mean)[j] = (*all_equal)[j] ? m(rows.front(), j) : sum / static_cast<double>(rows.size());
    double sq = 0.0;
    for (int r : rows) sq += (m(r, j) - (*mean)[j]) * (m(r, j) - (*mean)[j]);
    (*sd)[j] = std::sqrt(sq / static_cast<double>(rows.size()));
  }
}

// (m(rows, :) - mean) / std as float, samples as columns (the layout of the mini-batches).
Eigen::MatrixXf normalized_columns(const Eigen::MatrixXd& m, const std::vector<int>& rows,
                                   const Eigen::VectorXf& mean, const Eigen::VectorXf& sd) {
  Eigen::MatrixXf out(m.cols(), static_cast<int>(rows.size()));
  for (int k = 0; k < out.cols(); ++k)
    for (int j = 0; j < out.rows(); ++j)
      out(j, k) = static_cast<float>((m(rows[k], j) - double{mean[j]}) / double{sd[j]});
  return out;
}

struct Layer {
  Eigen::MatrixXf w, gw, mw, vw;  // weight, its gradient and Adam moments
  Eigen::VectorXf b, gb, mb, vb;
};

// The network in training form: every buffer is sized once for `cap` samples and the mini-batch
// uses its first columns, so an epoch is matrix-matrix products and element-wise passes only.
class Trainer {
 public:
  Trainer(const std::vector<int>& sizes, Activation act, int cap, Eigen::VectorXf loss_weight)
      : act_(act), loss_weight_(std::move(loss_weight)) {
    const int num_layers = static_cast<int>(sizes.size()) - 1;
    layers_.resize(num_layers);
    for (int l = 0; l < num_layers; ++l) {
      Layer& L = layers_[l];
      const int rows = sizes[l + 1], cols = sizes[l];
      L.w.setZero(rows, cols);
      L.gw = L.mw = L.vw = L.w;
      L.b.setZero(rows);
      L.gb = L.mb = L.vb = L.b;
    }
    x_.setZero(sizes.front(), cap);
    y_.setZero(sizes.back(), cap);
    for (int l = 0; l + 1 < num_layers; ++l)
      hidden_.emplace_back(Eigen::MatrixXf::Zero(sizes[l + 1], cap));
    for (int l = 0; l < num_layers; ++l)
      delta_.emplace_back(Eigen::MatrixXf::Zero(sizes[l + 1], cap));
    out_.setZero(sizes.back(), cap);
  }

  std::vector<Layer>& layers() { return layers_; }
  Eigen::MatrixXf& x() { return x_; }
  Eigen::MatrixXf& y() { return y_; }

  // Network outputs for the first c columns of x() into out_.
  void forward(int c) {
    const int n = static_cast<int>(layers_.size());
    for (int l = 0; l < n; ++l) {
      Eigen::Ref<Eigen::MatrixXf> z = (l + 1 < n ? hidden_[l] : out_).leftCols(c);
      z.noalias() = layers_[l].w * input(l).leftCols(c);
      z.colwise() += layers_[l].b;
      if (l + 1 < n) {
        if (act_ == Activation::kTanh)
          z.array() = z.array().tanh();
        else
          z.array() = z.array().max(0.0f);
      }
    }
  }

  // Weighted loss of the first c columns against y(), mean over the columns.
  double loss(int c) const {
    const Eigen::VectorXf row_sq =
        (out_.leftCols(c) - y_.leftCols(c)).array().square().rowwise().sum();
    return row_sq.cast<double>().dot(loss_weight_.cast<double>()) / c;
  }

  // Gradients of loss(c) (after forward(c)) into gw, gb.
  void backward(int c) {
    const int n = static_cast<int>(layers_.size());
    delta_[n - 1].leftCols(c) =
        ((out_.leftCols(c) - y_.leftCols(c)).array().colwise() * loss_weight_.array()) *
        (2.0f / static_cast<float>(c));
    for (int l = n - 1; l >= 0; --l) {
      Layer& L = layers_[l];
      const Eigen::Ref<const Eigen::MatrixXf> d = delta_[l].leftCols(c);
      L.gw.noalias() = d * input(l).leftCols(c).transpose();
      L.gb = d.rowwise().sum();
      if (l == 0) break;
      Eigen::Ref<Eigen::MatrixXf> prev = delta_[l - 1].leftCols(c);
      const Eigen::Ref<const Eigen::MatrixXf> h = hidden_[l - 1].leftCols(c);
      prev.noalias() = L.w.transpose() * d;
      if (act_ == Activation::kTanh)
        prev.array() *= 1.0f - h.array().square();
      else
        prev.array() *= (h.array() > 0.0f).cast<float>();
    }
  }

  // One Adam step (t = 1-based step count) with L2 weight decay on the weights.
  void adam_step(long t, double learning_rate, double weight_decay) {
    constexpr double kBeta1 = 0.9, kBeta2 = 0.999;
    constexpr float kEps = 1e-8f;
    const auto step_size =
        static_cast<float>(learning_rate / (1.0 - std::pow(kBeta1, static_cast<double>(t))));
    const auto v_scale =
        static_cast<float>(1.0 / std::sqrt(1.0 - std::pow(kBeta2, static_cast<double>(t))));
    const auto wd = static_cast<float>(weight_decay);
    const auto update = [&](auto& p, auto& g, auto& m, auto& v, float decay) {
      if (decay != 0.0f) g.array() += decay * p.array();
      m.array() = float(kBeta1) * m.array() + float(1.0 - kBeta1) * g.array();
      v.array() = float(kBeta2) * v.array() + float(1.0 - kBeta2) * g.array().square();
      p.array() -= step_size * m.array() / (v.array().sqrt() * v_scale + kEps);
    };
    for (Layer& L : layers_) {
      update(L.w, L.gw, L.mw, L.vw, wd);
      update(L.b, L.gb, L.mb, L.vb, 0.0f);
    }
  }

 private:
  const Eigen::MatrixXf& input(int l) const { return l == 0 ? x_ : hidden_[l - 1]; }

  Activation act_;
  Eigen::VectorXf loss_weight_;  // normalized to sum 1 over the trained columns, 0 elsewhere
  std::vector<Layer> layers_;
  Eigen::MatrixXf x_, y_, out_;
  std::vector<Eigen::MatrixXf> hidden_;  // activations of the hidden layers
  std::vector<Eigen::MatrixXf> delta_;   // d loss / d pre-activation of each layer
};

// The warm net's layer l re-expressed for another normalization (the fit's, from the data), so
// that the net computes the same function: the first layer takes inputs scaled by the new
// (mean, std) instead of the warm net's, the last layer's outputs are unscaled by the new ones.
// Float arithmetic, as the file stores it.
void renormalize_layer(const Mlp& warm, int l, int num_layers, const Eigen::VectorXf& in_mean,
                       const Eigen::VectorXf& in_std, const Eigen::VectorXf& out_mean,
                       const Eigen::VectorXf& out_std, Layer& layer) {
  if (l == 0) {
    // W (t - m) / s + b = W diag(s' / s) (t - m') / s' + b + W (m' - m) / s
    const Eigen::VectorXf shift = (in_mean - warm.in_mean()).cwiseQuotient(warm.in_std());
    layer.b += layer.w * shift;
    layer.w = layer.w * in_std.cwiseQuotient(warm.in_std()).asDiagonal();
  }
  if (l + 1 == num_layers) {
    // m + s (W h + b) = m' + s' (W' h + b'): W' = diag(s / s') W, b' = (m + s b - m') / s'
    const Eigen::VectorXf ratio = warm.out_std().cwiseQuotient(out_std);
    layer.b = (warm.out_mean() + warm.out_std().cwiseProduct(layer.b) - out_mean).cwiseQuotient(out_std);
    layer.w = ratio.asDiagonal() * layer.w;
  }
}

}  // namespace

Mlp fit(const Eigen::MatrixXd& inputs, const Eigen::MatrixXd& outputs,
        const Eigen::VectorXd& output_weight, const FitOptions& options, FitReport* report,
        const std::function<void(int, double, double)>& progress) {
  check_arguments(inputs, outputs, output_weight, options);
  const int n = static_cast<int>(inputs.rows());
  const int d_in = static_cast<int>(inputs.cols());
  const int d_out = static_cast<int>(outputs.cols());
  Rng rng(options.seed);

  // Random split: the rows may come ordered (a sweep over the task parameters).
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  rng.shuffle(order);
  const int n_val = std::clamp(static_cast<int>(std::lround(options.holdout * n)), 1, n / 2);
  std::vector<int> val_rows(order.begin(), order.begin() + n_val);
  std::vector<int> train_rows(order.begin() + n_val, order.end());
  const int n_train = static_cast<int>(train_rows.size());

  // Normalization from the training rows, rounded to float as the file stores it, so training
  // sees exactly what infer() will compute.
  Eigen::VectorXd mean, sd;
  std::vector<bool> all_equal;
  column_stats(inputs, train_rows, &mean, &sd, &all_equal);
  Eigen::VectorXf in_mean = mean.cast<float>(), in_std(d_in);
  for (int j = 0; j < d_in; ++j)
    in_std[j] = sd[j] > options.min_std ? static_cast<float>(sd[j]) : 1.0f;
  column_stats(outputs, train_rows, &mean, &sd, &all_equal);
  Eigen::VectorXf out_mean = mean.cast<float>(), out_std(d_out);
  std::vector<bool> constant(d_out);
  for (int j = 0; j < d_out; ++j) {
    constant[j] = !(sd[j] > options.min_std);
    const double floor = options.output_std_floor.size() == d_out ? options.output_std_floor[j] : 0.0;
    out_std[j] = constant[j] ? std::max(static_cast<float>(options.min_std),
                                        std::numeric_limits<float>::min())
                             : static_cast<float>(std::max(sd[j], floor));
  }

  // Loss weights over the trained columns. A column with weight 0 or a constant one keeps a zero
  // output row (its gradient is exactly zero, and so is its Adam step): it predicts out_mean.
  Eigen::VectorXf loss_weight = Eigen::VectorXf::Zero(d_out);
  double weight_sum = 0.0;
  for (int j = 0; j < d_out; ++j)
    if (!constant[j]) weight_sum += output_weight[j];
  if (weight_sum > 0.0)
    for (int j = 0; j < d_out; ++j)
      if (!constant[j]) loss_weight[j] = static_cast<float>(output_weight[j] / weight_sum);

  std::vector<int> sizes;
  sizes.push_back(d_in);
  sizes.insert(sizes.end(), options.hidden.begin(), options.hidden.end());
  sizes.push_back(d_out);
  const bool warm = options.warm_start.num_layers() > 0;
  if (warm) {
    if (options.warm_start.sizes() != sizes || options.warm_start.activation() != options.activation) {
      throw std::invalid_argument("fit: the warm-start net's layer sizes or activation differ from the fit's");
    }
    if (!options.warm_renormalize) {
      in_mean = options.warm_start.in_mean();
      in_std = options.warm_start.in_std();
    }
    // A column constant in these data keeps the data's value (and min_std), so that it is
    // reproduced exactly as in a cold fit; its output row is zeroed below.
    for (int j = 0; j < d_out; ++j) {
      if (constant[j] || options.warm_renormalize) continue;
      out_mean[j] = options.warm_start.out_mean()[j];
      out_std[j] = options.warm_start.out_std()[j];
    }
  }
  Mlp mlp(sizes, options.activation);
  mlp.set_normalization(in_mean, in_std, out_mean, out_std);

  const int batch = std::min(options.batch, n_train);
  Trainer trainer(sizes, options.activation, std::max(batch, 1), loss_weight);
  std::vector<Layer>& layers = trainer.layers();
  const int num_layers = static_cast<int>(layers.size());
  // Xavier-uniform for tanh layers and the linear output, He-uniform for relu layers.
  for (int l = 0; l < num_layers; ++l) {
    const double fan_in = sizes[l], fan_out = sizes[l + 1];
    const bool relu = options.activation == Activation::kRelu && l + 1 < num_layers;
    const double a = relu ? std::sqrt(6.0 / fan_in) : std::sqrt(6.0 / (fan_in + fan_out));
    Eigen::MatrixXf& w = layers[l].w;
    for (int r = 0; r < w.rows(); ++r) {
      const bool trained = l + 1 < num_layers || loss_weight[r] > 0.0f;
      for (int c = 0; c < w.cols(); ++c) {
        const double u = rng.uniform();  // drawn either way: the stream does not depend on data
        w(r, c) = trained ? static_cast<float>((2.0 * u - 1.0) * a) : 0.0f;
      }
    }
    if (warm) {
      layers[l].w = options.warm_start.weight(l);
      layers[l].b = options.warm_start.bias(l);
      if (options.warm_renormalize) renormalize_layer(options.warm_start, l, num_layers, in_mean, in_std, out_mean, out_std, layers[l]);
      if (l + 1 == num_layers) {
        for (int r = 0; r < w.rows(); ++r) {
          if (loss_weight[r] == 0.0f) w.row(r).setZero(), layers[l].b[r] = 0.0f;
        }
      }
    }
  }

  const Eigen::MatrixXf x_train = normalized_columns(inputs, train_rows, in_mean, in_std);
  const Eigen::MatrixXf x_val = normalized_columns(inputs, val_rows, in_mean, in_std);
  Eigen::MatrixXf y_train = normalized_columns(outputs, train_rows, out_mean, out_std);
  Eigen::MatrixXf y_val = normalized_columns(outputs, val_rows, out_mean, out_std);
  for (int j = 0; j < d_out; ++j)
    if (constant[j]) y_train.row(j).setZero(), y_val.row(j).setZero();  // tiny std would blow up

  FitReport local;
  FitReport& rep = report ? *report : local;
  rep = FitReport{};
  rep.train_rows = n_train;
  rep.validation_rows = n_val;

  std::vector<Eigen::MatrixXf> best_w(num_layers);
  std::vector<Eigen::VectorXf> best_b(num_layers);
  for (int l = 0; l < num_layers; ++l) best_w[l] = layers[l].w, best_b[l] = layers[l].b;

  if (weight_sum > 0.0) {  // otherwise every output is constant or unweighted: nothing to train
    double best_val = std::numeric_limits<double>::infinity();
    long step = 0;
    double learning_rate = options.learning_rate;
    int drops_left = options.lr_drops;
    int since = 0;  // epoch of the best weights or of the last drop, whichever is later
    std::vector<int> perm(n_train);
    for (int i = 0; i < n_train; ++i) perm[i] = i;
    for (int epoch = 1; epoch <= options.max_epochs; ++epoch) {
      rng.shuffle(perm);
      double train_sum = 0.0;
      for (int start = 0; start < n_train; start += batch) {
        const int c = std::min(batch, n_train - start);
        for (int k = 0; k < c; ++k) {
          trainer.x().col(k) = x_train.col(perm[start + k]);
          trainer.y().col(k) = y_train.col(perm[start + k]);
        }
        trainer.forward(c);
        train_sum += trainer.loss(c) * c;
        trainer.backward(c);
        trainer.adam_step(++step, learning_rate, options.weight_decay);
      }
      const double train_loss = train_sum / n_train;

      double val_sum = 0.0;
      for (int start = 0; start < n_val; start += batch) {
        const int c = std::min(batch, n_val - start);
        trainer.x().leftCols(c) = x_val.middleCols(start, c);
        trainer.y().leftCols(c) = y_val.middleCols(start, c);
        trainer.forward(c);
        val_sum += trainer.loss(c) * c;
      }
      const double val_loss = val_sum / n_val;

      rep.epochs = epoch;
      rep.train_curve.push_back(train_loss);
      rep.validation_curve.push_back(val_loss);
      if (progress) progress(epoch, train_loss, val_loss);
      if (val_loss < best_val) {
        best_val = val_loss;
        rep.best_epoch = epoch;
        since = epoch;
        rep.train_loss = train_loss;
        rep.validation_loss = val_loss;
        for (int l = 0; l < num_layers; ++l) best_w[l] = layers[l].w, best_b[l] = layers[l].b;
      } else if (epoch - since >= options.patience) {
        if (drops_left == 0) break;
        --drops_left;
        learning_rate /= options.lr_drop_factor;
        rep.drop_epochs.push_back(epoch);
        since = epoch;
        for (int l = 0; l < num_layers; ++l) {
          layers[l].w = best_w[l], layers[l].b = best_b[l];
          layers[l].mw.setZero(), layers[l].vw.setZero(), layers[l].mb.setZero(), layers[l].vb.setZero();
        }
        step = 0;  // Adam's bias correction restarts with its moments
      }
    }
  }
  for (int l = 0; l < num_layers; ++l) mlp.set_layer(l, best_w[l], best_b[l]);
  return mlp;
}

}  // namespace stride::learn
