// Calibration readers: ROS camera-calibration YAML, sensor mounting poses and joint zero offsets,
// with the same strict rules as board.yaml.
#include "stride/config/calibration.hpp"

#include <cmath>
#include <map>
#include <numbers>

#include "stride/config/error.hpp"
#include "yaml_reader.hpp"

namespace stride::config {

namespace {

using detail::format_number;
using detail::join_key;
using detail::YamlReader;

// {rows, cols, data}: data must hold rows * cols numbers and the shape must be the expected one.
std::vector<double> read_matrix(const YamlReader& r, const YAML::Node& n, const std::string& key,
                                int rows, int cols) {
  r.expect_map(n, key, {"rows", "cols", "data"});
  const auto nr = r.integer_in(n["rows"], key + ".rows", 1, 64);
  const auto nc = r.integer_in(n["cols"], key + ".cols", 1, 64);
  const auto data = r.numbers(n["data"], key + ".data", -1);
  if (static_cast<std::int64_t>(data.size()) != nr * nc) {
    r.fail(n["data"], key + ".data",
           "found " + std::to_string(data.size()) + " values; rows * cols = " + std::to_string(nr) +
               " * " + std::to_string(nc) + " = " + std::to_string(nr * nc));
  }
  if (nr != rows) {
    r.fail(n["rows"], key + ".rows",
           "found " + std::to_string(nr) + "; expected " + std::to_string(rows));
  }
  if (nc != cols) {
    r.fail(n["cols"], key + ".cols",
           "found " + std::to_string(nc) + "; expected " + std::to_string(cols));
  }
  return data;
}

// Fails unless m[i] equals want (the fixed entries of K and P).
void expect_entry(const YamlReader& r, const YAML::Node& data, const std::string& key,
                  const std::vector<double>& m, std::size_t i, double want) {
  if (m[i] != want) {
    r.fail(data, key + ".data[" + std::to_string(i) + "]",
           "found " + format_number(m[i]) + "; expected " + format_number(want));
  }
}

void expect_positive(const YamlReader& r, const YAML::Node& data, const std::string& key,
                     const std::vector<double>& m, std::size_t i, const char* what) {
  if (!(m[i] > 0.0)) {
    r.fail(data, key + ".data[" + std::to_string(i) + "]",
           "found " + std::string(what) + " = " + format_number(m[i]) + "; must be > 0");
  }
}

void expect_inside(const YamlReader& r, const YAML::Node& data, const std::string& key,
                   const std::vector<double>& m, std::size_t i, const char* what, int size,
                   const char* size_name) {
  if (!(m[i] > 0.0 && m[i] < size)) {
    r.fail(data, key + ".data[" + std::to_string(i) + "]",
           "found " + std::string(what) + " = " + format_number(m[i]) + "; allowed (0, " +
               std::to_string(size) + ") (inside " + size_name + ")");
  }
}

CameraCalibration read_camera(const std::filesystem::path& file) {
  const YamlReader r(file);
  const YAML::Node& n = r.root();
  r.expect_map(n, "",
               {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
                "distortion_coefficients", "rectification_matrix", "projection_matrix"});
  CameraCalibration c;
  c.image_width = static_cast<int>(r.integer_in(n["image_width"], "image_width", 1, 16384));
  c.image_height = static_cast<int>(r.integer_in(n["image_height"], "image_height", 1, 16384));
  c.camera_name = r.string(n["camera_name"], "camera_name");

  const auto k = read_matrix(r, n["camera_matrix"], "camera_matrix", 3, 3);
  const YAML::Node kd = n["camera_matrix"]["data"];
  expect_positive(r, kd, "camera_matrix", k, 0, "fx");
  expect_positive(r, kd, "camera_matrix", k, 4, "fy");
  expect_inside(r, kd, "camera_matrix", k, 2, "cx", c.image_width, "image_width");
  expect_inside(r, kd, "camera_matrix", k, 5, "cy", c.image_height, "image_height");
  for (std::size_t i : {3u, 6u, 7u}) expect_entry(r, kd, "camera_matrix", k, i, 0.0);
  expect_entry(r, kd, "camera_matrix", k, 8, 1.0);
  std::copy(k.begin(), k.end(), c.camera_matrix.begin());

  static const std::map<std::string, int> kModels = {
      {"plumb_bob", 5}, {"rational_polynomial", 8}, {"equidistant", 4}};
  c.distortion_model = r.string(n["distortion_model"], "distortion_model");
  const auto model = kModels.find(c.distortion_model);
  if (model == kModels.end()) {
    r.fail(n["distortion_model"], "distortion_model",
           "found \"" + c.distortion_model +
               "\"; allowed: plumb_bob, rational_polynomial, equidistant");
  }
  c.distortion_coefficients =
      read_matrix(r, n["distortion_coefficients"], "distortion_coefficients", 1, model->second);

  const auto rm = read_matrix(r, n["rectification_matrix"], "rectification_matrix", 3, 3);
  // R rotates the camera into the rectified frame: it must be a rotation (R R^T = I, det +1).
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double dot = 0.0;
      for (int l = 0; l < 3; ++l) dot += rm[3 * i + l] * rm[3 * j + l];
      if (std::abs(dot - (i == j ? 1.0 : 0.0)) > 1e-5) {
        r.fail(n["rectification_matrix"]["data"], "rectification_matrix.data",
               "not a rotation matrix (rows " + std::to_string(i) + " and " + std::to_string(j) +
                   " have dot product " + format_number(dot) + "); expected R R^T = I");
      }
    }
  }
  const double det = rm[0] * (rm[4] * rm[8] - rm[5] * rm[7]) -
                     rm[1] * (rm[3] * rm[8] - rm[5] * rm[6]) +
                     rm[2] * (rm[3] * rm[7] - rm[4] * rm[6]);
  if (det < 0.0) {
    r.fail(n["rectification_matrix"]["data"], "rectification_matrix.data",
           "determinant " + format_number(det) + "; expected a rotation (determinant +1)");
  }
  std::copy(rm.begin(), rm.end(), c.rectification_matrix.begin());

  const auto p = read_matrix(r, n["projection_matrix"], "projection_matrix", 3, 4);
  const YAML::Node pd = n["projection_matrix"]["data"];
  expect_positive(r, pd, "projection_matrix", p, 0, "fx'");
  expect_positive(r, pd, "projection_matrix", p, 5, "fy'");
  expect_inside(r, pd, "projection_matrix", p, 2, "cx'", c.image_width, "image_width");
  expect_inside(r, pd, "projection_matrix", p, 6, "cy'", c.image_height, "image_height");
  for (std::size_t i : {4u, 8u, 9u, 11u}) expect_entry(r, pd, "projection_matrix", p, i, 0.0);
  expect_entry(r, pd, "projection_matrix", p, 10, 1.0);
  std::copy(p.begin(), p.end(), c.projection_matrix.begin());
  return c;
}

Pose read_pose(const YamlReader& r, const YAML::Node& n, const std::string& key) {
  r.expect_map(n, key, {"xyz", "rpy"});
  Pose pose;
  const auto xyz = r.numbers(n["xyz"], key + ".xyz", 3);
  const auto rpy = r.numbers(n["rpy"], key + ".rpy", 3);
  for (int i = 0; i < 3; ++i) {
    // A sensor on the base sits within a metre of its centre; more is a unit error (mm for m).
    if (std::abs(xyz[i]) > 1.0) {
      r.fail(n["xyz"], key + ".xyz[" + std::to_string(i) + "]",
             "found " + format_number(xyz[i]) + " m; allowed [-1, 1]");
    }
    if (std::abs(rpy[i]) > std::numbers::pi + 1e-9) {
      r.fail(n["rpy"], key + ".rpy[" + std::to_string(i) + "]",
             "found " + format_number(rpy[i]) + " rad; allowed [-pi, pi] (radians, not degrees)");
    }
    pose.xyz[i] = xyz[i];
    pose.rpy[i] = rpy[i];
  }
  return pose;
}

}  // namespace

Calibration load_calibration(const std::filesystem::path& calib_dir) {
  Calibration c;
  c.dir = calib_dir;
  c.camera = read_camera(calib_dir / "camera.yaml");

  {
    const YamlReader r(calib_dir / "extrinsics.yaml");
    r.expect_map(r.root(), "", {"camera_in_base", "imu_in_base"});
    c.camera_in_base = read_pose(r, r.root()["camera_in_base"], "camera_in_base");
    c.imu_in_base = read_pose(r, r.root()["imu_in_base"], "imu_in_base");
  }
  {
    const YamlReader r(calib_dir / "joint_offsets.yaml");
    r.expect_map(r.root(), "", {"joint_zero_offsets_rad"});
    const YAML::Node n = r.root()["joint_zero_offsets_rad"];
    r.expect_map(n, "joint_zero_offsets_rad",
                 std::vector<std::string_view>(core::kJointNames.begin(), core::kJointNames.end()));
    for (int j = 0; j < core::kNumJoints; ++j) {
      const std::string name(core::kJointNames[j]);
      // Larger offsets mean a drive was zeroed in the wrong place, not a calibration.
      c.joint_zero_offsets_rad[j] =
          r.number_in(n[name], "joint_zero_offsets_rad." + name, -0.5, 0.5);
    }
  }
  return c;
}

}  // namespace stride::config
