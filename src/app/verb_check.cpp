// stride check: load a board and a calibration with full validation, build the model from the
// URDF, and print what a person checks before flashing: mass, joints, buses, stance height.
#include <cstdio>
#include <string>
#include <vector>

#include "stride/app/cli.hpp"
#include "stride/app/json.hpp"
#include "stride/app/verbs.hpp"
#include "stride/config/board.hpp"
#include "stride/config/calibration.hpp"
#include "stride/config/summary.hpp"
#include "stride/learn/embedded_weights.hpp"
#include "stride/learn/initializer.hpp"
#include "stride/model/algorithms.hpp"
#include "stride/nlp/scenario.hpp"

namespace stride::app {

int verb_check(int argc, char** argv) {
  Args args("stride check",
            "Validate boards/<name>/board.yaml, its URDF and calib/<robot>/ strictly (a missing or\n"
            "unknown key, a wrong type, a value out of range, a URDF that does not match the\n"
            "board: each is an error naming file, key, value and what is allowed; exit 1).");
  args.option("board", "DIR", "board directory", "boards/anymal_c")
      .option("calib", "DIR", "calibration directory", "calib/anymal_c_sim")
      .flag("json", "print the summary as JSON");
  int code = 0;
  if (!args.parse(argc, argv, 2, code)) return code;

  const config::Board board = config::load_board(resolve_data_path(args.get("board")));
  const config::Calibration calib = config::load_calibration(resolve_data_path(args.get("calib")));
  const model::Model model = model::build_model(board.urdf);
  model::Data data(model);
  const model::ConfigVector q = model::nominal_standing_configuration(model, board);
  const model::SingleRigidBody body = model::composite_inertia(model, data, q);

  // The learned initializers built into this binary, each against the NLP it is for (throws,
  // naming the file, when one was trained for another layout).
  std::vector<std::string> weights;
  const nlp::RobotParams robot = nlp::robot_params_from_board(board);
  for (auto env : {terrain::TerrainKind::kFlat, terrain::TerrainKind::kSinglePallet, terrain::TerrainKind::kDoublePallet}) {
    const terrain::HeightMap map(env, learn::kCanonicalPallet);
    const nlp::Formulation f(nlp::scenario_spec(env, true), robot, map);
    const std::string name = learn::weights_name(f.spec());
    for (const learn::EmbeddedWeights& w : learn::embedded_weights()) {
      if (name == w.name) {
        learn::LearnedInitializer::embedded(f);
        weights.push_back(name);
      }
    }
  }

  if (args.flag_set("json")) {
    JsonWriter w;
    w.begin_object()
        .field("board", board.name)
        .field("valid", true)
        .field("mass_kg", model.total_mass)
        .field("joints", model::kNj)
        .field("control_rate_hz", board.control_rate_hz)
        .field("stance_base_height_m", q[2]);
    w.key("buses").begin_array();
    for (const config::CanBusConfig& bus : board.buses) {
      w.begin_object().field("interface", bus.interface).field("bitrate", bus.bitrate);
      w.key("drives").begin_array();
      for (int j : bus.joints) {
        w.begin_object()
            .field("joint", board.joints[j].name)
            .field("id", static_cast<long>(board.joints[j].drive_id))
            .end_object();
      }
      w.end_array().end_object();
    }
    w.end_array();
    w.key("camera").begin_object().field("width", calib.camera.image_width).field("height", calib.camera.image_height).end_object();
    w.key("learned_initializers").begin_array();
    for (const std::string& n : weights) w.value(n);
    w.end_array();
    w.key("inertia_about_com_kgm2").begin_array();
    for (int k = 0; k < 3; ++k) w.value(body.inertia_about_com(k, k));
    w.end_array();
    w.end_object();
    std::printf("%s\n", w.str().c_str());
    return 0;
  }
  std::printf("%s", config::summary(board, calib).c_str());
  std::printf("model: nq %d, nv %d, %d revolute joints, mass %.3f kg\n", model::kNq, model::kNv,
              model::kNj, model.total_mass);
  std::printf("nominal stance: base height %.3f m, CoM in base (%.3f, %.3f, %.3f) m,\n"
              "  inertia about CoM diag (%.3f, %.3f, %.3f) kg m^2\n",
              q[2], body.com_in_base.x(), body.com_in_base.y(), body.com_in_base.z(),
              body.inertia_about_com(0, 0), body.inertia_about_com(1, 1),
              body.inertia_about_com(2, 2));
  std::printf("learned initializers (layout checked): %s\n", weights.empty() ? "none" : "");
  for (const std::string& n : weights) std::printf("  weights/%s.bin\n", n.c_str());
  std::printf("OK\n");
  return 0;
}

}  // namespace stride::app
