// Calibration of one robot (calib/<robot>/): camera intrinsics in the ROS camera-calibration YAML
// layout, camera and IMU mounting on the base, and joint zero offsets. Loaded and checked once at
// start-up; plain data.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "stride/config/urdf.hpp"
#include "stride/core/robot.hpp"

namespace stride::config {

// camera.yaml, as written by ROS camera_calibration (row-major matrices).
struct CameraCalibration {
  std::string camera_name;
  int image_width = 0;
  int image_height = 0;
  std::array<double, 9> camera_matrix{};  // K
  std::string distortion_model;           // plumb_bob, rational_polynomial or equidistant
  std::vector<double> distortion_coefficients;
  std::array<double, 9> rectification_matrix{};  // R
  std::array<double, 12> projection_matrix{};    // P, 3 x 4

  double fx() const { return camera_matrix[0]; }
  double fy() const { return camera_matrix[4]; }
  double cx() const { return camera_matrix[2]; }
  double cy() const { return camera_matrix[5]; }
};

// A mounting pose in the base frame: translation, then roll-pitch-yaw (fixed axes X, Y, Z), the
// URDF convention. The camera pose is that of its optical frame (z forward, x right, y down).
using Pose = UrdfPose;

struct Calibration {
  std::filesystem::path dir;
  CameraCalibration camera;
  Pose camera_in_base;
  Pose imu_in_base;
  // Added to the drive's reading after the board's sign: q = sign * q_drive + offset.
  std::array<double, core::kNumJoints> joint_zero_offsets_rad{};  // in core::kJointNames order
};

// Loads calib_dir/camera.yaml, extrinsics.yaml and joint_offsets.yaml with the same strict rules as
// the board (known keys only, types, ranges, matrix sizes). Throws ConfigError.
Calibration load_calibration(const std::filesystem::path& calib_dir);

}  // namespace stride::config
