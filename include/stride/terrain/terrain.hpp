// The one description of the terrain: its kind (flat ground, the single pallet, the double pallet)
// and the pallet's pose, the solid boxes it is made of and the AprilTags the pallet carries. The
// planner's height map, the simulator's world and its camera are all built from it, so the robot
// plans on the terrain it walks on and sees the tags the camera renders.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "stride/core/fixed_vector.hpp"

namespace stride::terrain {

enum class TerrainKind : std::uint8_t { kFlat, kSinglePallet, kDoublePallet };

// Pose of the pallet(s) on the ground: (x, y) of the reference point and yaw about world z.
// single_pallet: the centre of the pallet's footprint, its 1.2 m side along the pallet's x (the
// robot walks along +x onto it). double_pallet: the centre of the first (0.145 m) box's footprint;
// the second (0.165 m) box is shifted +0.40 m along the pallet's x, so the robot meets a 0.145 m
// step, then 0.40 m later a 0.020 m one (the overlap is one solid stack).
struct PalletPose {
  double x = 1.2;
  double y = 0.0;
  double yaw = 0.0;
};

inline constexpr double kPalletLength = 1.2;  // along the pallet's x
inline constexpr double kPalletWidth = 1.0;
inline constexpr double kSinglePalletHeight = 0.165;
inline constexpr double kDoubleFirstHeight = 0.145;
inline constexpr double kDoubleSecondHeight = 0.165;
inline constexpr double kDoubleEdgeSpacing = 0.40;

// "flat", "single_pallet", "double_pallet".
std::string_view terrain_name(TerrainKind kind);
// Returns false when the name is none of those.
bool parse_terrain(std::string_view name, TerrainKind& kind);

// A solid box standing on the ground: its centre and full sizes in the box's frame, yawed about
// world z.
struct Box {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // world
  Eigen::Vector3d size = Eigen::Vector3d::Zero();    // along the box's x, y, z
  double yaw = 0.0;
};

inline constexpr int kMaxBoxes = 2;

// A tag36h11 tag fixed to the pallet. The tag frame is apriltag's: origin at the tag's centre, x
// along the tag's columns and y along its rows as the family draws it (right and down for a
// viewer in front of it), z into the surface it is stuck on. Sizes and IDs: docs/vision.md.
struct TagPlacement {
  int id = 0;
  double size_m = 0.0;  // edge of the black border (8 of the tag's 10 cells)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // tag centre in the pallet frame
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // pallet from tag
};

inline constexpr int kMaxTags = 8;
using TagSet = core::FixedVector<TagPlacement, kMaxTags>;

// The pallet frame: origin at PalletPose's reference point on the ground, x along the pallet's
// length (the robot walks along +x), z up. A tag on the face at pallet x = face_x that looks
// towards -x (the approaching robot), its centre at lateral y and height z, upright.
TagPlacement front_face_tag(int id, double size_m, double face_x, double y, double z);
// A tag lying on a top surface at height top_z, its centre at (x, y), read from the -x side.
TagPlacement top_tag(int id, double size_m, double x, double y, double top_z);
// The tags each kind carries by default: three on the -x step face, then three of the same size on
// the first box's top, kTopTagSetBackM behind its edge, IDs 10 above the face's (none on flat
// ground). single_pallet: IDs 0, 1, 2 of 0.12 m on the 0.165 m face, 10, 11, 12 on top;
// double_pallet: IDs 3, 4, 5 of 0.10 m on the first box's 0.145 m face (the second box's 0.020 m
// riser holds none), 13, 14, 15 on its top.
TagSet default_tags(TerrainKind kind);
// The top tags' centres behind the first box's edge (m): their white border clear of the edge.
inline constexpr double kTopTagSetBackM = 0.30;

// A patch of the ground with a friction of its own (ice, a wet plate: the estimator's slip test,
// docs/estimator.md): contacts whose point lies within `radius` of (x, y) horizontally take `mu`
// instead of the run's friction. radius 0: none. The simulator's only; the planner ignores it.
struct FrictionPatch {
  double x = 0.0, y = 0.0, radius = 0.0, mu = 0.0;
  bool any() const { return radius > 0.0; }
};

struct Terrain {
  TerrainKind kind = TerrainKind::kFlat;
  PalletPose pallet;
  FrictionPatch slip_patch{};
  // The first box's own friction (every face of it; the simulator's only, like slip_patch), or
  // negative: the run's. A wet or oily first step (stride run --box-friction).
  double first_box_mu = -1.0;
  // The tags on the pallet; unset: default_tags(kind). An empty set is a pallet without tags.
  std::optional<TagSet> tags{};

  // The boxes on the ground plane, in a fixed order (first box first); the rest of `out` is left
  // as it is. Returns how many.
  int boxes(std::array<Box, kMaxBoxes>& out) const;
  // The tags in effect (`tags`, else the kind's defaults).
  TagSet tag_set() const { return tags ? *tags : default_tags(kind); }
};

}  // namespace stride::terrain
