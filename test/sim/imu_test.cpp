// The simulated IMU's noise: Box-Muller over std::mt19937_64, so a seed gives the same samples on
// every standard library, with the white-noise level the board's density asks for.
#include "stride/sim/imu.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "sim_test_util.hpp"
#include "stride/model/model.hpp"
#include "stride/sim/world.hpp"

namespace stride::sim {
namespace {

using test::board;
using test::robot_model;

// Gyro white noise only, on a world that is never stepped: each sample is pure noise.
std::vector<double> gyro_x_samples(std::uint64_t seed, int n, double dt) {
  World world(board().urdf, robot_model(), SimParams{});
  config::ImuConfig noise;
  noise.rate_hz = 400.0;
  noise.gyro_noise_density = 1e-3;
  Imu imu(noise, config::Pose{}, seed);
  imu.reset(world);
  std::vector<double> out;
  for (int i = 0; i < n; ++i) out.push_back(imu.sample(world, dt, i).angular_velocity[0]);
  return out;
}

TEST(SimImuTest, WhiteNoiseHasTheDensitysSigma) {
  const double dt = 0.0025;
  const int n = 20000;
  const std::vector<double> x = gyro_x_samples(7, n, dt);
  double mean = 0.0, var = 0.0;
  for (double v : x) mean += v / n;
  for (double v : x) var += (v - mean) * (v - mean) / (n - 1);
  const double sigma = 1e-3 / std::sqrt(dt);
  EXPECT_LT(std::abs(mean), 4.0 * sigma / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(var), sigma, 0.03 * sigma);
}

TEST(SimImuTest, SameSeedSameNoiseOnEveryLibrary) {
  const std::vector<double> a = gyro_x_samples(42, 3, 0.0025);
  EXPECT_EQ(a, gyro_x_samples(42, 3, 0.0025));
  EXPECT_NE(a, gyro_x_samples(43, 3, 0.0025));
  // Pinned: Box-Muller over mt19937_64 (both fully specified), not std::normal_distribution,
  // whose algorithm differs between libstdc++, libc++ and MSVC. Each sample draws 12 deviates
  // (gyro bias, accel bias, gyro noise, accel noise); gyro x noise is the 7th, times
  // 1e-3 / sqrt(0.0025) = 0.02. The tolerance leaves room for a libm's last-bit log/sin/cos.
  const double expected[3] = {-0.014689120700838386, 0.045471330142859624, -0.0068574148806976676};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], expected[i], 1e-15) << i;
}

}  // namespace
}  // namespace stride::sim
