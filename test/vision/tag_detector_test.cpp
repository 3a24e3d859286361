// The detector on rendered frames: each pallet's tags are found with their IDs and no bit
// corrected, their corners where the lens model projects them, nothing is found in frames without
// tags, and the same frame gives the same detections.
#include "stride/vision/tag_detector.hpp"

#include <gtest/gtest.h>

#include <random>
#include <set>
#include <stdexcept>

#include "stride/config/board.hpp"
#include "stride/sim/camera.hpp"
#include "stride/vision/tag_family.hpp"
#include "vision_test_util.hpp"

namespace stride::vision {
namespace {

const config::Calibration& calib() {
  static const config::Calibration c = config::load_calibration(test::calib_dir());
  return c;
}

// The face's three tags from 1 and 2 m, and from 1 m also the three on the first box's top (IDs
// 10 above the face's), each decoded cleanly; nothing else.
TEST(TagDetectorTest, FindsEachPalletsTagsWithTheirIds) {
  for (auto [kind, first_id] : {std::pair{terrain::TerrainKind::kSinglePallet, 0},
                                std::pair{terrain::TerrainKind::kDoublePallet, 3}}) {
    terrain::Terrain terrain;
    terrain.kind = kind;
    sim::Camera camera(calib(), terrain, {});
    TagDetector detector;
    for (double distance : {1.0, 2.0}) {
      const Eigen::Isometry3d base = test::base_facing_pallet(terrain.pallet, distance, 0.0);
      TagDetections found;
      const int n = detector.detect(camera.render(sim::ExposureMotion::standing(base), 0).view(), found);
      EXPECT_EQ(n, static_cast<int>(found.size()));
      std::set<int> ids;
      for (const TagDetection& d : found) {
        ids.insert(d.id);
        EXPECT_EQ(d.hamming, 0) << d.id;
        EXPECT_GT(d.decision_margin, 50.0f) << d.id;
      }
      std::set<int> expected{first_id, first_id + 1, first_id + 2};
      if (distance == 1.0) expected.insert({first_id + 10, first_id + 11, first_id + 12});
      for (int id : ids) EXPECT_TRUE(id <= first_id + 2 || (id >= first_id + 10 && id <= first_id + 12)) << id;
      for (int id : expected) EXPECT_TRUE(ids.count(id)) << id << " at " << distance << " m";
    }
  }
}

// The tags on a wall 1 m ahead through a strongly distorting lens: corners 0.15 px from the
// model's projection on average, 0.33 at worst (measured; the same without distortion), where a
// half-pixel convention error would put them 0.7 px off.
TEST(TagDetectorTest, CornersLieWhereTheLensModelProjectsThem) {
  config::Calibration c = calib();
  c.camera.distortion_coefficients = {-0.28, 0.07, 1e-3, -5e-4, 0.01};
  terrain::Terrain wall;
  wall.pallet = {0.0, 0.0, 0.0};
  wall.tags = terrain::TagSet{};
  int id = 20;
  for (double y : {-0.45, 0.0, 0.45}) {
    for (double z : {0.25, 0.75})
      ASSERT_TRUE(wall.tags->push_back(terrain::front_face_tag(id++, 0.12, 1.0, y, z)));
  }
  sim::CameraParams p;
  p.samples_per_pixel = 16;
  sim::Camera camera(c, wall, p);
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  world_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // looking along +x, level
  world_from_camera.translation() = Eigen::Vector3d(0.0, 0.0, 0.5);
  const Eigen::Isometry3d base = world_from_camera * camera.base_from_camera().inverse();
  TagDetector detector;
  TagDetections found;
  detector.detect(camera.render(sim::ExposureMotion::standing(base), 0).view(), found);
  ASSERT_EQ(found.size(), 6u);
  double worst = 0.0, sum = 0.0;
  for (const TagDetection& d : found) {
    const terrain::TagPlacement& t = (*wall.tags)[d.id - 20];
    const std::array<Eigen::Vector3d, 4> corners = tag_corners(t.size_m);
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector2d px;
      ASSERT_TRUE(camera.model().project(
          world_from_camera.inverse() * (t.rotation * corners[k] + t.position), px));
      worst = std::max(worst, (d.corners[k] - px).norm());
      sum += (d.corners[k] - px).norm();
    }
  }
  EXPECT_LT(sum / 24.0, 0.2);
  EXPECT_LT(worst, 0.4);
}

// 1000 seeded frames of both pallets without their tags, from 0.8 to 3 m and +-35 degrees, some
// with the base moving: tiles, joints and box edges make quads, none decodes.
TEST(TagDetectorTest, NoFalseDetectionInAThousandFramesWithoutTags) {
  const config::Board board =
      config::load_board(std::filesystem::path(STRIDE_SOURCE_DIR) / "boards" / "anymal_c");
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> distance(0.8, 3.0), angle(-0.6, 0.6), yaw(-0.3, 0.3),
      u(-1.0, 1.0);
  TagDetector detector;
  int frames = 0, detections = 0;
  for (auto kind : {terrain::TerrainKind::kSinglePallet, terrain::TerrainKind::kDoublePallet}) {
    terrain::Terrain terrain;
    terrain.kind = kind;
    terrain.tags = terrain::TagSet{};
    sim::Camera camera(calib(), terrain, sim::camera_params(board, 5));
    for (int k = 0; k < 500; ++k, ++frames) {
      Eigen::Isometry3d base = test::base_facing_pallet(terrain.pallet, distance(rng), angle(rng));
      base.linear() = Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ()) * base.linear();
      const Eigen::Vector3d v(0.5 * u(rng), 0.2 * u(rng), 0.1 * u(rng)),
          w(0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng));
      const sim::ExposureMotion motion =
          k % 2 ? sim::ExposureMotion::moving(base, v, w, camera.params().exposure_s)
                : sim::ExposureMotion::standing(base);
      TagDetections found;
      detections += detector.detect(camera.render(motion, k).view(), found);
    }
  }
  EXPECT_EQ(frames, 1000);
  EXPECT_EQ(detections, 0);
}

TEST(TagDetectorTest, SameFrameSameDetections) {
  terrain::Terrain terrain;
  terrain.kind = terrain::TerrainKind::kDoublePallet;
  sim::Camera a(calib(), terrain, {}), b(calib(), terrain, {});
  const Eigen::Isometry3d base = test::base_facing_pallet(terrain.pallet, 1.5, 0.2);
  TagDetector one_thread;
  TagDetectorParams p;
  p.threads = 2;
  TagDetector two_threads(p);
  TagDetections x, y;
  one_thread.detect(a.render(sim::ExposureMotion::standing(base), 9).view(), x);
  two_threads.detect(b.render(sim::ExposureMotion::standing(base), 9).view(), y);
  ASSERT_EQ(x.size(), 3u);
  ASSERT_EQ(x.size(), y.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(x[i].id, y[i].id);
    EXPECT_EQ(x[i].decision_margin, y[i].decision_margin);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(x[i].corners[k], y[i].corners[k]);
  }
}

TEST(TagDetectorTest, RejectsSettingsOutOfRange) {
  TagDetectorParams p;
  p.decimate = 0.5f;
  EXPECT_THROW(TagDetector{p}, std::invalid_argument);
  p = {};
  p.threads = 0;
  EXPECT_THROW(TagDetector{p}, std::invalid_argument);
  p = {};
  p.max_hamming = 4;
  EXPECT_THROW(TagDetector{p}, std::invalid_argument);
}

TEST(TagFamilyTest, PatternsAreLibapriltagsTag36h11) {
  const std::vector<TagPattern> all = tag36h11_patterns();
  ASSERT_EQ(all.size(), static_cast<std::size_t>(kTag36h11Codes));
  EXPECT_EQ(all[42], tag36h11_pattern(42));
  for (const TagPattern& p : {all[0], all[586]}) {
    for (int i = 0; i < kTagGridCells; ++i) {
      // White outer ring, black ring inside it.
      EXPECT_EQ(p[i], 1);
      EXPECT_EQ(p[9 * kTagGridCells + i], 1);
      if (i >= 1 && i <= 8) {
        EXPECT_EQ(p[1 * kTagGridCells + i], 0);
        EXPECT_EQ(p[i * kTagGridCells + 8], 0);
      }
    }
  }
  EXPECT_NE(all[0], all[1]);
  EXPECT_THROW(tag36h11_pattern(587), std::out_of_range);
}

}  // namespace
}  // namespace stride::vision
