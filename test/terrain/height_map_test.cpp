// Height maps: the exact layout matches the simulator's boxes, the smoothed height converges to it
// away from the edges, and every analytic gradient matches finite differences.
#include "stride/terrain/height_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace stride::terrain {
namespace {

TEST(HeightMapTest, FlatIsZeroEverywhere) {
  const HeightMap map(TerrainKind::kFlat);
  EXPECT_EQ(map.height(3.0, -2.0), 0.0);
  EXPECT_EQ(map.smooth_height(0.0, 0.0), 0.0);
  EXPECT_TRUE(std::isinf(map.edge_distance(0.0, 0.0)));
  EXPECT_EQ(map.edge_penalty(0.0, 0.0, 0.03), 0.0);
  EXPECT_NEAR(map.normal(1.0, 1.0).z(), 1.0, 1e-15);
}

TEST(HeightMapTest, SinglePalletIsTheBoxAtItsPose) {
  const PalletPose pose{1.5, 0.3, 0.4};
  const HeightMap map(TerrainKind::kSinglePallet, pose);
  const Eigen::Vector2d centre = map.to_world(0.0, 0.0);
  EXPECT_NEAR(centre.x(), 1.5, 1e-12);
  EXPECT_EQ(map.height(centre.x(), centre.y()), kSinglePalletHeight);
  const Eigen::Vector2d inside = map.to_world(0.55, 0.45);
  const Eigen::Vector2d outside_x = map.to_world(0.65, 0.0);
  const Eigen::Vector2d outside_y = map.to_world(0.0, -0.55);
  EXPECT_EQ(map.height(inside.x(), inside.y()), kSinglePalletHeight);
  EXPECT_EQ(map.height(outside_x.x(), outside_x.y()), 0.0);
  EXPECT_EQ(map.height(outside_y.x(), outside_y.y()), 0.0);
  EXPECT_NEAR(map.edge_distance(inside.x(), inside.y()), 0.05, 1e-12);
  const Eigen::Vector2d back = map.to_world(-0.7, 0.0);
  EXPECT_NEAR(map.edge_distance(back.x(), back.y()), 0.1, 1e-12);
}

TEST(HeightMapTest, DoublePalletStacksTheSecondBoxFortyCentimetresOn) {
  const HeightMap map(TerrainKind::kDoublePallet, {0.0, 0.0, 0.0});
  EXPECT_EQ(map.height(-0.7, 0.0), 0.0);
  EXPECT_NEAR(map.height(-0.5, 0.0), kDoubleFirstHeight, 1e-15);
  EXPECT_NEAR(map.height(-0.1, 0.0), kDoubleSecondHeight, 1e-15);
  EXPECT_NEAR(map.height(0.9, 0.0), kDoubleSecondHeight, 1e-15);
  EXPECT_EQ(map.height(1.1, 0.0), 0.0);
  // The 0.020 m step 0.40 m beyond the first edge is an edge too.
  EXPECT_NEAR(map.edge_distance(-0.25, 0.0), 0.05, 1e-12);
}

TEST(HeightMapTest, SmoothHeightMatchesExactAwayFromEdges) {
  const HeightMap map(TerrainKind::kDoublePallet, {0.2, -0.1, -0.3});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.5, 2.0);
  int checked = 0;
  for (int k = 0; k < 2000; ++k) {
    const double x = u(rng), y = u(rng);
    if (map.edge_distance(x, y) < 5 * map.smoothing()) continue;
    EXPECT_NEAR(map.smooth_height(x, y), map.height(x, y), 2e-3) << x << ", " << y;
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

TEST(HeightMapTest, GradientsMatchFiniteDifferences) {
  const HeightMap map(TerrainKind::kDoublePallet, {0.2, -0.1, 0.5}, 0.02);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 1.0);
  const double h = 1e-6;
  for (int k = 0; k < 300; ++k) {
    const double x = u(rng), y = u(rng);
    Eigen::Vector2d g, ge;
    map.smooth_height(x, y, &g);
    map.edge_penalty(x, y, 0.03, &ge);
    const double fx = (map.smooth_height(x + h, y) - map.smooth_height(x - h, y)) / (2 * h);
    const double fy = (map.smooth_height(x, y + h) - map.smooth_height(x, y - h)) / (2 * h);
    EXPECT_NEAR(g.x(), fx, 1e-5 * (1 + std::abs(fx)));
    EXPECT_NEAR(g.y(), fy, 1e-5 * (1 + std::abs(fy)));
    const double ex = (map.edge_penalty(x + h, y, 0.03) - map.edge_penalty(x - h, y, 0.03)) / (2 * h);
    const double ey = (map.edge_penalty(x, y + h, 0.03) - map.edge_penalty(x, y - h, 0.03)) / (2 * h);
    EXPECT_NEAR(ge.x(), ex, 1e-5 * (1 + std::abs(ex)));
    EXPECT_NEAR(ge.y(), ey, 1e-5 * (1 + std::abs(ey)));
  }
}

TEST(HeightMapTest, EdgePenaltyIsLocalToTheEdges) {
  const HeightMap map(TerrainKind::kSinglePallet, {0.0, 0.0, 0.0});
  EXPECT_NEAR(map.edge_penalty(-0.6, 0.0, 0.03), 1.0, 1e-6);  // on the climbed edge
  EXPECT_LT(map.edge_penalty(0.0, 0.0, 0.03), 1e-12);         // the middle of the top
  EXPECT_LT(map.edge_penalty(-0.8, 0.0, 0.03), 1e-9);
}

TEST(HeightMapTest, NamesRoundTrip) {
  TerrainKind k{};
  EXPECT_TRUE(parse_terrain("double_pallet", k));
  EXPECT_EQ(k, TerrainKind::kDoublePallet);
  EXPECT_FALSE(parse_terrain("stairs", k));
}

}  // namespace
}  // namespace stride::terrain
