// The learned initializer: layout check, inference, frame change, bounds.
#include "stride/learn/initializer.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "stride/learn/embedded_weights.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::learn {

std::string weights_name(const nlp::ProblemSpec& spec) {
  return std::string(nlp::gait_name(spec.gait)) + "_" + std::string(terrain::terrain_name(spec.env));
}

LearnedInitializer::LearnedInitializer(Mlp mlp, const nlp::Formulation& nlp, std::string origin,
                                       double cost_threshold)
    : mlp_(std::move(mlp)), nlp_(&nlp), origin_(std::move(origin)),
      cost_threshold_(cost_threshold > 0.0 && std::isfinite(cost_threshold)
                          ? cost_threshold
                          : std::numeric_limits<double>::infinity()) {
  const nlp::ProblemSpec& spec = nlp.spec();
  char what[400];
  auto fail = [&](const char* detail) {
    throw std::runtime_error(origin_ + ": " + detail + " (the NLP: " + weights_name(spec) + ", " +
                             nlp::variant_name(spec.variant) + ", " +
                             std::to_string(nlp.num_variables()) +
                             " variables); retrain with `stride train cycle` and export");
  };
  if (mlp_.inputs() != kTaskInputs) {
    std::snprintf(what, sizeof what, "network has %d inputs, the task has %d", mlp_.inputs(), kTaskInputs);
    fail(what);
  }
  if (mlp_.outputs() != nlp.num_variables()) {
    std::snprintf(what, sizeof what, "network has %d outputs, the NLP %d variables", mlp_.outputs(),
                  nlp.num_variables());
    fail(what);
  }
  if (mlp_.layout_hash() != nlp.layout_hash()) {
    std::snprintf(what, sizeof what, "layout hash %016llx does not match the NLP's %016llx",
                  static_cast<unsigned long long>(mlp_.layout_hash()),
                  static_cast<unsigned long long>(nlp.layout_hash()));
    fail(what);
  }
}

LearnedInitializer LearnedInitializer::embedded(const nlp::Formulation& nlp) {
  const std::string name = weights_name(nlp.spec());
  const std::string file = "weights/" + name + ".bin";
  for (const EmbeddedWeights& w : embedded_weights()) {
    if (name == w.name) {
      return LearnedInitializer(Mlp::from_bytes(w.data, w.size, file + " (embedded)"), nlp,
                                file + " (embedded)", w.cost_threshold);
    }
  }
  throw std::runtime_error("no learned initializer for " + name + " in this executable: " + file +
                           " was not there at build time (train it with `stride train cycle`, "
                           "export it, rebuild), or use --init heuristic");
}

LearnedInitializer LearnedInitializer::from_file(const std::string& path, const nlp::Formulation& nlp) {
  return LearnedInitializer(Mlp::load(path), nlp, path, read_fit_report(path, "cost_threshold").value_or(0.0));
}

double LearnedInitializer::refine_above_cost() const {
  return nlp::learned_refines_costly_projections(nlp_->spec().env) ? cost_threshold_
                                                                    : std::numeric_limits<double>::infinity();
}

std::optional<double> read_fit_report(const std::string& weights_path, const std::string& key) {
  std::ifstream report(weights_path + ".txt");
  std::string line;
  while (std::getline(report, line)) {
    std::istringstream words(line);
    std::string k;
    double value = 0.0;
    if (words >> k >> value && k == key) return value;
  }
  return std::nullopt;
}

void LearnedInitializer::guess(const Eigen::Vector3d& task, const terrain::PalletPose& pallet,
                               Eigen::Ref<Eigen::VectorXd> x) const {
  if (x.size() != mlp_.outputs()) {
    throw std::invalid_argument(origin_ + ": guess into " + std::to_string(x.size()) + " variables, the network has " +
                                std::to_string(mlp_.outputs()));
  }
  mlp_.infer(task.data(), x.data());
  // Trained with the pallet at the origin of the world, heading 0 (kCanonicalPallet).
  if (nlp_->spec().env != terrain::TerrainKind::kFlat) {
    nlp_->transform(x, pallet.x, pallet.y, pallet.yaw);
  }
  // Footholds blended across a step edge: onto the level the network's height says, kEdgeMargin off
  // the edge (the edge cost's intent).
  nlp_->snap_footholds(x, kEdgeMargin);
  // The start and goal states the task fixes: reached smoothly (the clamp below then moves
  // nothing there).
  nlp_->ease_into_fixed_base_states(x, kFixedStateEase);
  x = x.cwiseMax(nlp_->x_lower()).cwiseMin(nlp_->x_upper());
}

}  // namespace stride::learn
