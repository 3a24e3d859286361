// Calibration loading: the shipped simulation calibration loads, and each kind of bad camera,
// mounting or offset entry fails with file, line, key, value and what is allowed.
#include "stride/config/calibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "config_test_util.hpp"
#include "stride/core/robot.hpp"

namespace stride::config {
namespace {

using test::config_error;
using test::expect_contains;
using test::line_of;
using test::read_text;
using test::replace_once;
using test::write_text;

TEST(CalibrationLoadTest, LoadsShippedCalibration) {
  const Calibration c = load_calibration(test::calib_dir());
  EXPECT_EQ(c.camera.camera_name, "front_camera");
  EXPECT_EQ(c.camera.image_width, 640);
  EXPECT_EQ(c.camera.image_height, 480);
  EXPECT_DOUBLE_EQ(c.camera.fx(), 460.0);
  EXPECT_DOUBLE_EQ(c.camera.fy(), 460.0);
  EXPECT_DOUBLE_EQ(c.camera.cx(), 319.5);
  EXPECT_DOUBLE_EQ(c.camera.cy(), 239.5);
  EXPECT_EQ(c.camera.distortion_model, "plumb_bob");
  EXPECT_EQ(c.camera.distortion_coefficients.size(), 5u);
  EXPECT_DOUBLE_EQ(c.camera.projection_matrix[10], 1.0);
  // Forward-looking camera at the front of the base.
  EXPECT_GT(c.camera_in_base.xyz[0], 0.25);
  EXPECT_NEAR(c.camera_in_base.rpy[2], -std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(c.camera_in_base.rpy[0], -110.0 * std::numbers::pi / 180.0, 1e-12);
  // Small non-zero offsets, so that simulation runs exercise the offset path.
  EXPECT_DOUBLE_EQ(c.joint_zero_offsets_rad[core::joint_index("LF_HAA")], 0.012);
  EXPECT_DOUBLE_EQ(c.joint_zero_offsets_rad[core::joint_index("RH_KFE")], -0.029);
  for (double o : c.joint_zero_offsets_rad) {
    EXPECT_NE(o, 0.0);
    EXPECT_LE(std::abs(o), 0.03);
  }
}

class CalibrationErrorTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_.copy_from(test::calib_dir()); }

  // Applies one edit to calib/<file> and returns the error message of loading the directory.
  std::string edit(const std::string& name, const std::string& from, const std::string& to) {
    file_ = dir_.path() / name;
    text_ = replace_once(read_text(file_), from, to);
    write_text(file_, text_);
    return config_error([&] { load_calibration(dir_.path()); });
  }
  std::string at(const std::string& needle) const {
    return file_.string() + ":" + std::to_string(line_of(text_, needle)) + ":";
  }

  test::ScratchDir dir_;
  std::filesystem::path file_;
  std::string text_;
};

TEST_F(CalibrationErrorTest, RejectsDataSizeNotRowsTimesCols) {
  const std::string m =
      edit("camera.yaml", "data: [460.0, 0.0, 319.5, 0.0, 460.0, 239.5, 0.0, 0.0, 1.0]",
           "data: [460.0, 0.0, 319.5, 0.0, 460.0, 239.5, 0.0, 0.0]");
  expect_contains(m, {at("data: [460.0, 0.0, 319.5, 0.0, 460.0, 239.5, 0.0, 0.0]"),
                      "camera_matrix.data", "found 8 values", "rows * cols = 3 * 3 = 9"});
}

TEST_F(CalibrationErrorTest, RejectsWrongMatrixShape) {
  const std::string m = edit("camera.yaml",
                             "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [460.0, 0.0, "
                             "319.5, 0.0, 0.0, 460.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]",
                             "projection_matrix:\n  rows: 4\n  cols: 3\n  data: [460.0, 0.0, "
                             "319.5, 0.0, 0.0, 460.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]");
  expect_contains(m, {at("rows: 4"), "projection_matrix.rows", "found 4", "expected 3"});
}

TEST_F(CalibrationErrorTest, RejectsNonPositiveFocalLength) {
  const std::string m = edit("camera.yaml", "data: [460.0, 0.0, 319.5, 0.0, 460.0, 239.5",
                             "data: [460.0, 0.0, 319.5, 0.0, -460.0, 239.5");
  expect_contains(m, {at("-460.0"), "camera_matrix.data[4]", "fy = -460", "must be > 0"});
}

TEST_F(CalibrationErrorTest, RejectsPrincipalPointOutsideImage) {
  const std::string m = edit("camera.yaml", "data: [460.0, 0.0, 319.5, 0.0, 460.0",
                             "data: [460.0, 0.0, 700.0, 0.0, 460.0");
  expect_contains(m, {at("700.0"), "camera_matrix.data[2]", "cx = 700", "allowed (0, 640)"});
}

TEST_F(CalibrationErrorTest, RejectsUnknownDistortionModel) {
  const std::string m =
      edit("camera.yaml", "distortion_model: plumb_bob", "distortion_model: fisheye");
  expect_contains(m, {at("fisheye"), "distortion_model", "\"fisheye\"",
                      "allowed: plumb_bob, rational_polynomial, equidistant"});
}

TEST_F(CalibrationErrorTest, RejectsWrongDistortionCount) {
  const std::string m = edit("camera.yaml", "  cols: 5\n  data: [0.0, 0.0, 0.0, 0.0, 0.0]",
                             "  cols: 4\n  data: [0.0, 0.0, 0.0, 0.0]");
  expect_contains(m, {at("cols: 4"), "distortion_coefficients.cols", "found 4", "expected 5"});
}

TEST_F(CalibrationErrorTest, RejectsNonRotationRectification) {
  const std::string m = edit("camera.yaml", "data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]",
                             "data: [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]");
  expect_contains(m, {at("data: [2.0"), "rectification_matrix.data", "R R^T = I"});
}

TEST_F(CalibrationErrorTest, RejectsUnknownKey) {
  const std::string m =
      edit("camera.yaml", "camera_name: front_camera\n", "camera_name: front_camera\nfps: 30\n");
  expect_contains(m, {at("fps:"), "fps", "unknown key", "image_width"});
}

TEST_F(CalibrationErrorTest, RejectsStringImageSize) {
  const std::string m = edit("camera.yaml", "image_width: 640", "image_width: wide");
  expect_contains(m, {at("image_width"), "image_width", "\"wide\"", "expected an integer"});
}

TEST_F(CalibrationErrorTest, RejectsMissingPose) {
  const std::string m = edit("extrinsics.yaml",
                             "imu_in_base:\n  xyz: [0.0, 0.0, 0.03]\n  rpy: [0.0, 0.0, 0.0]\n", "");
  expect_contains(m, {"extrinsics.yaml", "imu_in_base", "missing key"});
}

TEST_F(CalibrationErrorTest, RejectsRpyInDegrees) {
  const std::string m =
      edit("extrinsics.yaml", "  rpy: [0.0, 0.0, 0.0]", "  rpy: [0.0, 0.0, 90.0]");
  expect_contains(m, {at("90.0"), "imu_in_base.rpy[2]", "found 90", "allowed [-pi, pi]"});
}

TEST_F(CalibrationErrorTest, RejectsTranslationOffTheRobot) {
  const std::string m = edit("extrinsics.yaml", "xyz: [0.30, 0.0, 0.05]", "xyz: [300, 0.0, 0.05]");
  expect_contains(m, {at("300"), "camera_in_base.xyz[0]", "found 300", "allowed [-1, 1]"});
}

TEST_F(CalibrationErrorTest, RejectsLargeJointOffset) {
  const std::string m = edit("joint_offsets.yaml", "  RF_KFE: -0.025", "  RF_KFE: 0.7");
  expect_contains(
      m, {at("RF_KFE"), "joint_zero_offsets_rad.RF_KFE", "found 0.7", "allowed [-0.5, 0.5]"});
}

TEST_F(CalibrationErrorTest, RejectsMissingJointOffset) {
  const std::string m = edit("joint_offsets.yaml", "  LH_HAA: 0.005\n", "");
  expect_contains(m, {"joint_offsets.yaml", "joint_zero_offsets_rad.LH_HAA", "missing key"});
}

TEST_F(CalibrationErrorTest, RejectsMalformedYaml) {
  const std::string m = edit("camera.yaml", "image_height: 480", "image_height: 480: 3");
  expect_contains(m, {at("image_height"), "malformed YAML", "column", "illegal map value"});
}

}  // namespace
}  // namespace stride::config
