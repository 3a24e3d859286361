// The pallet localizer on rendered frames: the pose error with the base standing 1 to 2 m off,
// straight and at +-20 degrees; the last good pose (and its age) kept when the tags leave the view
// or are covered; outliers rejected, a moved pallet reacquired; no allocation per frame.
#include "stride/vision/pallet_localizer.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/alloc_counter.hpp"
#include "stride/sim/camera.hpp"
#include "vision_test_util.hpp"

namespace stride::vision {
namespace {

constexpr double kDeg = M_PI / 180.0;

const config::Calibration& calib() {
  static const config::Calibration c = config::load_calibration(test::calib_dir());
  return c;
}

terrain::Terrain pallet_at(terrain::TerrainKind kind, const terrain::PalletPose& pose) {
  terrain::Terrain t;
  t.kind = kind;
  t.pallet = pose;
  return t;
}

// The true scene, its camera, the detector and the localizer; frames at the camera's rate.
struct Rig {
  explicit Rig(terrain::TerrainKind kind, const terrain::PalletPose& pose = {2.0, 0.3, 0.1})
      : truth(pallet_at(kind, pose)) {}
  terrain::Terrain truth;
  sim::Camera camera{calib(), truth, {}};
  TagDetector detector;
  PalletLocalizer localizer{camera.model(), camera.base_from_camera(), truth.tag_set()};
  std::uint64_t frame = 0;

  TagDetections detect(const Eigen::Isometry3d& base) {
    TagDetections found;
    detector.detect(camera.render(sim::ExposureMotion::standing(base), frame).view(), found);
    return found;
  }
  FrameResult see(const Eigen::Isometry3d& base, const Eigen::Isometry3d& base_told) {
    const TagDetections found = detect(base);
    return localizer.update(found, base_told,
                            static_cast<double>(frame++) / camera.params().rate_hz);
  }
  FrameResult see(const Eigen::Isometry3d& base) { return see(base, base); }
  double position_error(const terrain::PalletPose& p) const {
    return std::hypot(p.x - truth.pallet.x, p.y - truth.pallet.y);
  }
  double yaw_error(const terrain::PalletPose& p) const {
    return std::abs(std::remainder(p.yaw - truth.pallet.yaw, 2 * M_PI));
  }
};

// docs/vision.md's table: every frame's own fit and the fused pose after 10 frames (2/3 s).
TEST(PalletLocalizerTest, PoseWithinACentimetreAndADegreeStandingOneToTwoMetresOff) {
  for (auto kind : {terrain::TerrainKind::kSinglePallet, terrain::TerrainKind::kDoublePallet}) {
    for (double distance : {1.0, 1.5, 2.0}) {
      for (double angle : {-20.0, 0.0, 20.0}) {
        Rig rig(kind);
        const Eigen::Isometry3d base =
            test::base_facing_pallet(rig.truth.pallet, distance, angle * kDeg);
        for (int k = 0; k < 10; ++k) {
          const FrameResult r = rig.see(base);
          ASSERT_EQ(r.outcome, FrameOutcome::kAccepted) << distance << " m " << angle << " deg";
          EXPECT_GE(r.tags_used, 2);
          EXPECT_LT(rig.position_error(r.measured), 0.01);
          EXPECT_LT(rig.yaw_error(r.measured), 1.0 * kDeg);
        }
        const PalletEstimate& e = rig.localizer.estimate();
        ASSERT_TRUE(e.valid);
        EXPECT_EQ(e.frames, 10);
        EXPECT_LT(rig.position_error(e.pose), 0.01) << distance << " m " << angle << " deg";
        EXPECT_LT(rig.yaw_error(e.pose), 1.0 * kDeg) << distance << " m " << angle << " deg";
      }
    }
  }
}

// The base pose told 1 cm too high or 0.5 degrees pitched: the free fit (the default) moves the
// pallet by millimetres, the fit held on the ground plane by centimetres (docs/vision.md).
TEST(PalletLocalizerTest, BaseHeightAndPitchErrorsBarelyMoveTheFreeFit) {
  Rig rig(terrain::TerrainKind::kDoublePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.5, 0.0);
  Eigen::Isometry3d high = base, pitched = base;
  high.translation().z() += 0.01;
  pitched.linear() =
      base.linear() * Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const TagDetections found = rig.detect(base);
  LocalizerParams held;
  held.hold_on_ground = true;
  for (const Eigen::Isometry3d& told : {high, pitched}) {
    PalletLocalizer free_fit(rig.camera.model(), rig.camera.base_from_camera(),
                             rig.truth.tag_set());
    PalletLocalizer ground_fit(rig.camera.model(), rig.camera.base_from_camera(),
                               rig.truth.tag_set(), held);
    const FrameResult f = free_fit.update(found, told, 0.0),
                      g = ground_fit.update(found, told, 0.0);
    ASSERT_EQ(f.outcome, FrameOutcome::kAccepted);
    ASSERT_EQ(g.outcome, FrameOutcome::kAccepted);
    EXPECT_LT(rig.position_error(f.measured), 0.006);
    EXPECT_GT(rig.position_error(g.measured), 0.02);
  }
  // Told the truth, the held fit is the more precise one.
  PalletLocalizer ground_fit(rig.camera.model(), rig.camera.base_from_camera(), rig.truth.tag_set(),
                             held);
  const FrameResult g = ground_fit.update(found, base, 0.0);
  ASSERT_EQ(g.outcome, FrameOutcome::kAccepted);
  EXPECT_LT(rig.position_error(g.measured), 0.002);
  EXPECT_LT(rig.yaw_error(g.measured), 0.2 * kDeg);
}

TEST(PalletLocalizerTest, KeepsTheLastPoseWithItsAgeWhenTheTagsLeaveTheView) {
  Rig rig(terrain::TerrainKind::kDoublePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.5, 0.0);
  for (int k = 0; k < 5; ++k) ASSERT_EQ(rig.see(base).outcome, FrameOutcome::kAccepted);
  const PalletEstimate before = rig.localizer.estimate();
  Eigen::Isometry3d away = base;
  away.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()) * base.linear();
  for (int k = 0; k < 10; ++k) {
    const FrameResult r = rig.see(away);
    EXPECT_EQ(r.outcome, FrameOutcome::kNoTags);
  }
  const PalletEstimate& after = rig.localizer.estimate();
  EXPECT_TRUE(after.valid);
  EXPECT_EQ(after.pose.x, before.pose.x);
  EXPECT_EQ(after.pose.yaw, before.pose.yaw);
  EXPECT_EQ(after.frames, 5);
  const double now = 15.0 / rig.camera.params().rate_hz;
  EXPECT_NEAR(after.age_s(now), 11.0 / rig.camera.params().rate_hz, 1e-12);  // last fused: frame 4
}

TEST(PalletLocalizerTest, CoveredTagsLeaveTheOthersOrTheLastPose) {
  Rig rig(terrain::TerrainKind::kSinglePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.2, 0.0);
  ASSERT_EQ(rig.see(base).outcome, FrameOutcome::kAccepted);
  // Cover two of the three tags (the renderer draws the pallet without them), then all three.
  terrain::Terrain covered = rig.truth;
  covered.tags = terrain::TagSet{};
  ASSERT_TRUE(covered.tags->push_back(rig.truth.tag_set()[1]));
  rig.camera.set_terrain(covered);
  FrameResult r = rig.see(base);
  EXPECT_EQ(r.outcome, FrameOutcome::kAccepted);
  EXPECT_EQ(r.tags_used, 1);
  EXPECT_LT(rig.position_error(r.measured), 0.01);
  covered.tags->clear();
  rig.camera.set_terrain(covered);
  const PalletEstimate before = rig.localizer.estimate();
  EXPECT_EQ(rig.see(base).outcome, FrameOutcome::kNoTags);
  EXPECT_EQ(rig.localizer.estimate().pose.x, before.pose.x);
}

// A base pose 0.2 m off (a jump of the estimator, say) puts the pallet 0.2 m off: rejected, the
// estimate kept; three such frames in a row that agree replace it.
TEST(PalletLocalizerTest, RejectsAnOutlierAndReacquiresAfterARunOfThem) {
  Rig rig(terrain::TerrainKind::kDoublePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.5, 10.0 * kDeg);
  for (int k = 0; k < 5; ++k) ASSERT_EQ(rig.see(base).outcome, FrameOutcome::kAccepted);
  const PalletEstimate good = rig.localizer.estimate();
  Eigen::Isometry3d told = base;
  told.translation().y() += 0.2;
  EXPECT_EQ(rig.see(base, told).outcome, FrameOutcome::kOutlier);
  EXPECT_EQ(rig.localizer.estimate().pose.y, good.pose.y);
  EXPECT_EQ(rig.see(base).outcome, FrameOutcome::kAccepted);  // the run is broken
  EXPECT_EQ(rig.see(base, told).outcome, FrameOutcome::kOutlier);
  EXPECT_EQ(rig.see(base, told).outcome, FrameOutcome::kOutlier);
  const FrameResult r = rig.see(base, told);
  EXPECT_EQ(r.outcome, FrameOutcome::kReacquired);
  EXPECT_NEAR(rig.localizer.estimate().pose.y, rig.truth.pallet.y + 0.2, 0.01);
  EXPECT_EQ(rig.localizer.estimate().frames, 1);
}

TEST(PalletLocalizerTest, GatesEachDetection) {
  Rig rig(terrain::TerrainKind::kSinglePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.5, 0.0);
  const TagDetections found = rig.detect(base);
  ASSERT_EQ(found.size(), 3u);
  TagDetections edited = found;
  edited[0].id = 7;                  // not one of this pallet's
  edited[1].decision_margin = 5.0f;  // too weak
  edited[2].hamming = 2;             // too many bits corrected
  FrameResult r = rig.localizer.update(edited, base, 0.0);
  EXPECT_EQ(r.outcome, FrameOutcome::kRejected);
  ASSERT_EQ(r.verdicts.size(), 3u);
  EXPECT_EQ(r.verdicts[0], TagVerdict::kUnknownId);
  EXPECT_EQ(r.verdicts[1], TagVerdict::kLowMargin);
  EXPECT_EQ(r.verdicts[2], TagVerdict::kTooManyBits);
  EXPECT_FALSE(rig.localizer.estimate().valid);
  // One tag seen 15 px to the side fits alone but not with the others: dropped, the other two
  // carry the frame.
  edited = found;
  for (Eigen::Vector2d& c : edited[1].corners) c.x() += 15.0;
  r = rig.localizer.update(edited, base, 0.1);
  EXPECT_EQ(r.outcome, FrameOutcome::kAccepted);
  EXPECT_EQ(r.verdicts[1], TagVerdict::kReprojection);
  EXPECT_EQ(r.tags_used, 2);
  edited = found;
  edited[0].id = 7;
  edited[1].id = 8;
  edited[2].id = 9;
  EXPECT_EQ(rig.localizer.update(edited, base, 0.2).outcome, FrameOutcome::kNoTags);
}

TEST(PalletLocalizerTest, AFitTooUncertainIsAmbiguous) {
  Rig rig(terrain::TerrainKind::kDoublePallet);
  LocalizerParams strict;
  strict.max_yaw_sigma_rad = 1e-5;
  PalletLocalizer localizer(rig.camera.model(), rig.camera.base_from_camera(), rig.truth.tag_set(),
                            strict);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 2.0, 0.0);
  const TagDetections found = rig.detect(base);
  const FrameResult r = localizer.update(found, base, 0.0);
  EXPECT_EQ(r.outcome, FrameOutcome::kAmbiguous);
  EXPECT_EQ(r.verdicts[0], TagVerdict::kUnused);
  EXPECT_FALSE(localizer.estimate().valid);
}

// Closer than about 0.74 m the camera looks over the face's tags; the top's (docs/vision.md) place
// the pallet alone, one tag or more of them, within 5 mm and 0.5 degrees in every frame.
TEST(PalletLocalizerTest, TheTopTagsPlaceThePalletFromCloseUp) {
  for (double angle : {0.0, 0.33, -0.33}) {
    for (double lateral : {0.0, 0.3, -0.3}) {
      for (double distance : {0.5, 0.6}) {
        Rig rig(terrain::TerrainKind::kDoublePallet);
        Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, distance, angle);
        const double h = rig.truth.pallet.yaw;
        base.translation() += lateral * Eigen::Vector3d(-std::sin(h), std::cos(h), 0.0);
        const TagDetections found = rig.detect(base);
        ASSERT_FALSE(found.empty()) << angle << " " << lateral << " " << distance;
        for (const TagDetection& d : found) EXPECT_GE(d.id, 13) << "a face tag seen from " << distance << " m";
        const FrameResult r = rig.localizer.update(found, base, 0.0);
        ASSERT_EQ(r.outcome, FrameOutcome::kAccepted) << angle << " " << lateral << " " << distance;
        EXPECT_LT(rig.position_error(rig.localizer.estimate().pose), 0.005) << angle << " " << lateral << " " << distance;
        EXPECT_LT(rig.yaw_error(rig.localizer.estimate().pose), 0.5 * M_PI / 180) << angle << " " << lateral << " " << distance;
      }
    }
  }
}

TEST(PalletLocalizerTest, UpdateAllocatesNothing) {
  Rig rig(terrain::TerrainKind::kDoublePallet);
  const Eigen::Isometry3d base = test::base_facing_pallet(rig.truth.pallet, 1.5, 0.0);
  const TagDetections found = rig.detect(base);
  ASSERT_EQ(found.size(), 3u);
  const core::AllocationScope scope;
  for (int k = 0; k < 3; ++k) rig.localizer.update(found, base, 0.1 * k);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(rig.localizer.estimate().valid);
}

}  // namespace
}  // namespace stride::vision
