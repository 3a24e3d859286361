// ReachProfile: the base lowering and pitch that keep a plan's stance legs in reach, on small
// hand-made plans.
#include <gtest/gtest.h>

#include <cmath>

#include "plan_test_util.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/wbc/reach_profile.hpp"

namespace stride::wbc {
namespace {

// HFE joints in base axes and the legs' reach, for both tests.
const std::array<Eigen::Vector3d, model::kNumFeet> kHip{
    Eigen::Vector3d(0.35, 0.2, 0.0), Eigen::Vector3d(0.35, -0.2, 0.0),
    Eigen::Vector3d(-0.35, 0.2, 0.0), Eigen::Vector3d(-0.35, -0.2, 0.0)};
const std::array<double, model::kNumFeet> kReach{0.56, 0.56, 0.56, 0.56};

TEST(ReachProfileTest, LowersTheBaseOnlyWhereAStanceFootIsOutOfReach) {
  PlanTable table(0.0025);
  ReachProfile profile;
  // At 0.5 m every foot is within reach at the start; as the base walks on, the hind feet fall
  // behind their hips (0.5 m at the end), and the lowering grows to its cap.
  fill_walk_plan(table, 0.5);
  core::AllocationScope scope;
  profile.compute(table, kHip, kReach, 0.02, 0.15, 0.3);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_NEAR(profile.at(0.0).z, 0.0, 1e-9);
  EXPECT_GT(profile.at(2.0).z, 0.1);
  EXPECT_LE(profile.peak(), 0.15 + 1e-12);
  // Never below the need: at 1.5 s the hind feet are 0.375 m behind their hips, 0.47 m under them.
  const double need = 0.47 - std::sqrt(0.54 * 0.54 - 0.375 * 0.375);
  EXPECT_GT(need, 0.05);
  EXPECT_GE(profile.at(1.5).z, need - 1e-6);
  // A plan low enough everywhere: no lowering.
  fill_walk_plan(table, 0.2);
  profile.compute(table, kHip, kReach, 0.02, 0.15, 0.3);
  EXPECT_DOUBLE_EQ(profile.peak(), 0.0);
}

TEST(ReachProfileTest, PitchesWithTheGroundUnderTheFeetAndLowersLessForIt) {
  PlanTable table(0.0025);
  // The front feet on a 16.5 cm step, the hind on the ground, 0.7 m behind; the base 0.6 m up.
  ASSERT_TRUE(table.begin(2.0));
  for (int k = 0; k < table.size(); ++k) {
    PlanSample& p = table.sample(k);
    p.base_position = Eigen::Vector3d(0.0, 0.0, 0.6);
    p.base_velocity.setZero();
    p.base_rotation.setIdentity();
    p.angular_velocity.setZero();
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      p.foot[leg] = Eigen::Vector3d(leg < 2 ? 0.35 : -0.35, leg % 2 == 0 ? 0.2 : -0.2, leg < 2 ? 0.195 : 0.03);
      p.force[leg] = Eigen::Vector3d(0.0, 0.0, 120.0);
      p.contact[leg] = true;
    }
  }
  table.finish();
  ReachProfile flat_base, pitched;
  flat_base.compute(table, kHip, kReach, 0.02, 0.2, 0.3);  // no pitch gain: the lowering alone
  core::AllocationScope scope;
  pitched.compute(table, kHip, kReach, 0.02, 0.2, 0.3, 1.0, 0.3);
  EXPECT_EQ(scope.count(), 0u);
  const double slope = std::atan2(0.165, 0.7);
  EXPECT_NEAR(pitched.at(1.0).pitch, slope, 1e-9);
  EXPECT_NEAR(pitched.peak_pitch(), slope, 1e-9);
  EXPECT_DOUBLE_EQ(flat_base.at(1.0).pitch, 0.0);
  // The hind hips 0.57 m above their feet, 3 cm beyond the 0.54 m: lowered that much unpitched;
  // nose up they come 8 cm down and need no lowering.
  EXPECT_NEAR(flat_base.at(1.0).z, 0.03, 1e-6);
  EXPECT_NEAR(pitched.at(1.0).z, 0.0, 1e-9);
  // Capped at max_pitch.
  pitched.compute(table, kHip, kReach, 0.02, 0.2, 0.3, 1.0, 0.1);
  EXPECT_NEAR(pitched.at(1.0).pitch, 0.1, 1e-9);
}

}  // namespace
}  // namespace stride::wbc
