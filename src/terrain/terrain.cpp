// The terrain description: names, the boxes each kind is made of and the tags it carries.
#include "stride/terrain/terrain.hpp"

#include <Eigen/Geometry>

namespace stride::terrain {

std::string_view terrain_name(TerrainKind kind) {
  switch (kind) {
    case TerrainKind::kFlat:
      return "flat";
    case TerrainKind::kSinglePallet:
      return "single_pallet";
    case TerrainKind::kDoublePallet:
      return "double_pallet";
  }
  return "unknown";
}

bool parse_terrain(std::string_view name, TerrainKind& kind) {
  for (TerrainKind k : {TerrainKind::kFlat, TerrainKind::kSinglePallet, TerrainKind::kDoublePallet}) {
    if (terrain_name(k) == name) {
      kind = k;
      return true;
    }
  }
  return false;
}

int Terrain::boxes(std::array<Box, kMaxBoxes>& out) const {
  const Eigen::Matrix3d yaw =
      Eigen::AngleAxisd(pallet.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  int n = 0;
  auto add = [&](double along_x, double height) {
    Box& b = out[n++];
    b.centre = Eigen::Vector3d(pallet.x, pallet.y, 0.0) +
               yaw * Eigen::Vector3d(along_x, 0.0, height / 2);
    b.size = Eigen::Vector3d(kPalletLength, kPalletWidth, height);
    b.yaw = pallet.yaw;
  };
  switch (kind) {
    case TerrainKind::kFlat:
      break;
    case TerrainKind::kSinglePallet:
      add(0.0, kSinglePalletHeight);
      break;
    case TerrainKind::kDoublePallet:
      add(0.0, kDoubleFirstHeight);
      add(kDoubleEdgeSpacing, kDoubleSecondHeight);
      break;
  }
  return n;
}

TagPlacement front_face_tag(int id, double size_m, double face_x, double y, double z) {
  // Seen from -x: the tag's x (right) is the pallet's -y, its y (down) the pallet's -z, its z
  // (into the face) the pallet's +x.
  Eigen::Matrix3d r;
  r.col(0) = -Eigen::Vector3d::UnitY();
  r.col(1) = -Eigen::Vector3d::UnitZ();
  r.col(2) = Eigen::Vector3d::UnitX();
  return {id, size_m, Eigen::Vector3d(face_x, y, z), r};
}

TagPlacement top_tag(int id, double size_m, double x, double y, double top_z) {
  // Read from -x, looking down: x (right) is the pallet's -y, y (down the page) its -x, z (into
  // the surface) its -z.
  Eigen::Matrix3d r;
  r.col(0) = -Eigen::Vector3d::UnitY();
  r.col(1) = -Eigen::Vector3d::UnitX();
  r.col(2) = -Eigen::Vector3d::UnitZ();
  return {id, size_m, Eigen::Vector3d(x, y, top_z), r};
}

TagSet default_tags(TerrainKind kind) {
  TagSet tags;
  // Three tags across the face, 0.35 m apart, IDs rising from left to right as the robot sees
  // them: the outer pair's baseline gives the yaw, and two stay in view when the robot stands 1 m
  // off at 20 degrees (docs/vision.md).
  auto across_face = [&](int first_id, double size_m, double face_height) {
    for (int k = 0; k < 3; ++k) {
      const bool ok = tags.push_back(front_face_tag(first_id + k, size_m, -kPalletLength / 2,
                                                    0.35 * (1 - k), face_height / 2));
      (void)ok;  // 3 <= kMaxTags
    }
  };
  // And three on the first box's top behind its edge, IDs 10 on: the camera looks over the face's
  // tags from closer than about 0.74 m (docs/vision.md), and sees these instead.
  auto across_top = [&](int first_id, double size_m, double top_z) {
    for (int k = 0; k < 3; ++k) {
      const bool ok = tags.push_back(top_tag(first_id + k, size_m, -kPalletLength / 2 + kTopTagSetBackM,
                                             0.35 * (1 - k), top_z));
      (void)ok;  // 6 <= kMaxTags
    }
  };
  switch (kind) {
    case TerrainKind::kFlat:
      break;
    case TerrainKind::kSinglePallet:
      across_face(0, 0.12, kSinglePalletHeight);
      across_top(10, 0.12, kSinglePalletHeight);
      break;
    case TerrainKind::kDoublePallet:
      across_face(3, 0.10, kDoubleFirstHeight);
      across_top(13, 0.10, kDoubleFirstHeight);
      break;
  }
  return tags;
}

}  // namespace stride::terrain
