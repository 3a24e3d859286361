// The sizes and names the robot fixes at compile time: 4 legs of 3 joints, ordered the ANYmal way
// (LF, RF, LH, RH; HAA, HFE, KFE). Every module indexes joints and feet in this order.
#pragma once

#include <array>
#include <string_view>

namespace stride::core {

inline constexpr int kNumLegs = 4;
inline constexpr int kJointsPerLeg = 3;
inline constexpr int kNumJoints = kNumLegs * kJointsPerLeg;  // 12
inline constexpr int kNq = 7 + kNumJoints;                   // 19: position, quaternion, joints
inline constexpr int kNv = 6 + kNumJoints;                   // 18: base twist, joint rates

inline constexpr std::array<std::string_view, kNumLegs> kLegNames = {"LF", "RF", "LH", "RH"};
inline constexpr std::array<std::string_view, kNumJoints> kJointNames = {
    "LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA", "RF_HFE", "RF_KFE",
    "LH_HAA", "LH_HFE", "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE"};
inline constexpr std::array<std::string_view, kNumLegs> kFootNames = {"LF_FOOT", "RF_FOOT",
                                                                       "LH_FOOT", "RH_FOOT"};

// Index of a joint name in kJointNames, or -1.
constexpr int joint_index(std::string_view name) {
  for (int i = 0; i < kNumJoints; ++i) {
    if (kJointNames[i] == name) return i;
  }
  return -1;
}

}  // namespace stride::core
