// The terrain description's tags: the defaults sit flat on the step face they belong to, inside it,
// with their white border; each placement is a rotation; a given tag set replaces the defaults.
#include "stride/terrain/terrain.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <set>

namespace stride::terrain {
namespace {

// Three tags on the step face, facing the robot, and three on the first box's top behind its
// edge, facing up (IDs 10 above the face's), each whole on its surface with its white border.
TEST(TerrainTagsTest, DefaultTagsLieOnTheStepFaceAndTheFirstTop) {
  for (auto [kind, height] : {std::pair{TerrainKind::kSinglePallet, kSinglePalletHeight},
                              std::pair{TerrainKind::kDoublePallet, kDoubleFirstHeight}}) {
    const TagSet tags = default_tags(kind);
    ASSERT_EQ(tags.size(), 6u);
    std::set<int> ids;
    for (int k = 0; k < 6; ++k) {
      const TagPlacement& t = tags[k];
      ids.insert(t.id);
      EXPECT_NEAR((t.rotation.transpose() * t.rotation - Eigen::Matrix3d::Identity()).norm(), 0.0,
                  1e-15);
      EXPECT_NEAR(t.rotation.determinant(), 1.0, 1e-15);
      const double half = t.size_m * 10.0 / 8.0 / 2.0;  // with the white border (10 of 8 cells)
      EXPECT_LT(std::abs(t.position.y()) + half, kPalletWidth / 2);
      if (k < 3) {
        // z into the face (+x), y down, on the face plane.
        EXPECT_NEAR((t.rotation.col(2) - Eigen::Vector3d::UnitX()).norm(), 0.0, 1e-15);
        EXPECT_NEAR((t.rotation.col(1) + Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
        EXPECT_DOUBLE_EQ(t.position.x(), -kPalletLength / 2);
        EXPECT_GT(t.position.z() - half, 0.0);
        EXPECT_LT(t.position.z() + half, height);
      } else {
        EXPECT_EQ(t.id, tags[k - 3].id + 10);
        // z into the top (down), on the first box's top, clear of its edge and within the box.
        EXPECT_NEAR((t.rotation.col(2) + Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
        EXPECT_DOUBLE_EQ(t.position.z(), height);
        EXPECT_GT(t.position.x() - half, -kPalletLength / 2);
        EXPECT_LT(t.position.x() + half, -kPalletLength / 2 + kDoubleEdgeSpacing);
      }
    }
    EXPECT_EQ(ids.size(), 6u);
  }
  EXPECT_EQ(default_tags(TerrainKind::kFlat).size(), 0u);
}

TEST(TerrainTagsTest, IdsDifferBetweenThePallets) {
  std::set<int> ids;
  for (auto kind : {TerrainKind::kSinglePallet, TerrainKind::kDoublePallet}) {
    for (const TagPlacement& t : default_tags(kind)) EXPECT_TRUE(ids.insert(t.id).second) << t.id;
  }
}

TEST(TerrainTagsTest, TopTagFacesUp) {
  const TagPlacement t = top_tag(9, 0.16, 0.1, 0.2, kSinglePalletHeight);
  EXPECT_NEAR((t.rotation.col(2) + Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
  EXPECT_NEAR(t.rotation.determinant(), 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(t.position.z(), kSinglePalletHeight);
}

TEST(TerrainTagsTest, GivenTagsReplaceTheDefaults) {
  Terrain terrain;
  terrain.kind = TerrainKind::kSinglePallet;
  EXPECT_EQ(terrain.tag_set().size(), 6u);
  terrain.tags = TagSet{};
  EXPECT_EQ(terrain.tag_set().size(), 0u);
  ASSERT_TRUE(terrain.tags->push_back(front_face_tag(42, 0.1, -0.6, 0.0, 0.08)));
  ASSERT_EQ(terrain.tag_set().size(), 1u);
  EXPECT_EQ(terrain.tag_set()[0].id, 42);
}

}  // namespace
}  // namespace stride::terrain
