// URDF loading: the shipped robot parses into the tree the model and simulator build from, and
// each kind of broken file fails with file:line, the element and what is allowed.
#include "stride/config/urdf.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "config_test_util.hpp"
#include "stride/core/robot.hpp"

namespace stride::config {
namespace {

using test::config_error;
using test::expect_contains;
using test::line_of;
using test::read_text;
using test::replace_once;
using test::write_text;

std::filesystem::path shipped_urdf() { return test::board_dir() / "robot.urdf"; }

TEST(UrdfLoadTest, LoadsShippedRobot) {
  const UrdfRobot r = load_urdf(shipped_urdf());
  EXPECT_EQ(r.name, "anymal_c");
  EXPECT_EQ(r.root_link, "base");
  EXPECT_EQ(r.links.size(), 1u + 4u * 4u);
  EXPECT_EQ(r.joints.size(), 4u * 4u);
  int revolute = 0;
  double mass = 0.0;
  for (const auto& j : r.joints) revolute += j.type == UrdfJointType::kRevolute;
  for (const auto& l : r.links) mass += l.inertial.mass;
  EXPECT_EQ(revolute, core::kNumJoints);
  EXPECT_NEAR(mass, 30.229, 1e-9);

  const UrdfLink* base = r.find_link("base");
  ASSERT_NE(base, nullptr);
  EXPECT_DOUBLE_EQ(base->inertial.mass, 16.793);
  EXPECT_DOUBLE_EQ(base->inertial.iyy, 0.639695);
  ASSERT_EQ(base->collisions.size(), 1u);
  EXPECT_EQ(base->collisions[0].type, UrdfGeometryType::kBox);
  EXPECT_GT(base->line, 1);

  const UrdfJoint* rh_haa = r.find_joint("RH_HAA");
  ASSERT_NE(rh_haa, nullptr);
  EXPECT_EQ(rh_haa->parent, "base");
  EXPECT_DOUBLE_EQ(rh_haa->origin.xyz[0], -0.277);
  EXPECT_DOUBLE_EQ(rh_haa->origin.xyz[1], -0.116);
  EXPECT_DOUBLE_EQ(rh_haa->axis[0], 1.0);
  EXPECT_DOUBLE_EQ(rh_haa->effort, 40.0);
  EXPECT_DOUBLE_EQ(r.find_joint("LF_KFE")->axis[1], 1.0);
  EXPECT_DOUBLE_EQ(r.find_joint("LF_KFE")->upper, 0.0);
  EXPECT_DOUBLE_EQ(r.find_joint("LH_KFE")->lower, 0.0);

  EXPECT_EQ(r.find_link("LF_THIGH")->collisions.at(0).type, UrdfGeometryType::kCapsule);
  EXPECT_EQ(r.find_link("LF_SHANK")->collisions.at(0).type, UrdfGeometryType::kCapsule);
  const auto& foot = r.find_link("LF_FOOT")->collisions.at(0);
  EXPECT_EQ(foot.type, UrdfGeometryType::kSphere);
  EXPECT_DOUBLE_EQ(foot.radius, 0.03);
  EXPECT_EQ(r.find_joint("LF_shank_fixed_foot")->type, UrdfJointType::kFixed);
  for (const auto& f : core::kFootNames) EXPECT_NE(r.find_link(std::string(f)), nullptr);

  EXPECT_EQ(r.find_link("LF_TOE"), nullptr);
  EXPECT_EQ(r.find_joint("LF_XYZ"), nullptr);
}

TEST(UrdfLoadTest, NormalizesAxis) {
  test::ScratchDir dir;
  const auto file = dir.path() / "r.urdf";
  write_text(file, R"(<robot name="r">
  <link name="a"/>
  <link name="b"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j" type="continuous"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 2"/></joint>
</robot>)");
  const UrdfRobot r = load_urdf(file);
  EXPECT_DOUBLE_EQ(r.joints[0].axis[2], 1.0);
  EXPECT_FALSE(r.links[0].has_inertial);  // a massless frame is allowed
  EXPECT_EQ(r.root_link, "a");
}

TEST(UrdfLoadTest, RejectsMissingFile) {
  const std::string m = config_error([] { load_urdf("/nonexistent/robot.urdf"); });
  expect_contains(m, {"/nonexistent/robot.urdf", "cannot open"});
}

class UrdfErrorTest : public ::testing::Test {
 protected:
  void SetUp() override { text_ = read_text(shipped_urdf()); }
  std::filesystem::path file() const { return dir_.path() / "robot.urdf"; }

  std::string edit(const std::string& from, const std::string& to) {
    text_ = replace_once(text_, from, to);
    write_text(file(), text_);
    return config_error([&] { load_urdf(file()); });
  }
  std::string at(int line) const { return file().string() + ":" + std::to_string(line) + ":"; }
  // The first occurrence of `what` inside the element that starts with `start`.
  std::string edit_in(const std::string& start, const std::string& what, const std::string& to) {
    const std::string block = text_.substr(text_.find(start), 400);
    return edit(block, replace_once(block, what, to));
  }

  test::ScratchDir dir_;
  std::string text_;
};

TEST_F(UrdfErrorTest, RejectsUnknownJointType) {
  const std::string m =
      edit("<joint name=\"LF_HAA\" type=\"revolute\">", "<joint name=\"LF_HAA\" type=\"hinge\">");
  expect_contains(m, {at(line_of(text_, "type=\"hinge\"")), "joint[LF_HAA].type", "\"hinge\"",
                      "allowed: revolute, continuous, prismatic, fixed, floating"});
}

TEST_F(UrdfErrorTest, RejectsMissingMass) {
  const std::string m = edit_in("<link name=\"LF_HIP\">", "<mass value=\"1.424\"/>", "");
  expect_contains(m, {at(line_of(text_, "<inertial>", "<link name=\"LF_HIP\">")),
                      "link[LF_HIP].inertial", "missing <mass>"});
}

TEST_F(UrdfErrorTest, RejectsMissingInertia) {
  const std::string block = text_.substr(text_.find("<link name=\"RF_THIGH\">"), 400);
  const auto from = block.find("<inertia ");
  const std::string inertia = block.substr(from, block.find("/>", from) + 2 - from);
  const std::string m = edit_in("<link name=\"RF_THIGH\">", inertia, "");
  expect_contains(m, {"link[RF_THIGH].inertial", "missing <inertia>"});
}

TEST_F(UrdfErrorTest, RejectsNegativeMass) {
  const std::string m =
      edit_in("<link name=\"LH_SHANK\">", "<mass value=\"0.21\"/>", "<mass value=\"-0.21\"/>");
  expect_contains(m, {at(line_of(text_, "-0.21")), "link[LH_SHANK].inertial.mass.value", "-0.21",
                      "must be > 0"});
}

TEST_F(UrdfErrorTest, RejectsNonPositiveDefiniteInertia) {
  const std::string m = edit("ixx=\"0.217391\"", "ixx=\"-0.217391\"");
  expect_contains(m, {at(line_of(text_, "ixx=\"-0.217391\"")), "link[base].inertial.inertia",
                      "ixx=-0.217391", "not positive definite", "principal moments > 0"});
}

TEST_F(UrdfErrorTest, RejectsInertiaViolatingTriangleInequality) {
  const std::string m = edit("izz=\"0.625388\"", "izz=\"2.0\"");
  expect_contains(m, {"link[base].inertial.inertia", "izz=2", "triangle inequality",
                      "<= the sum of the others"});
}

TEST_F(UrdfErrorTest, RejectsJointToUnknownLink) {
  const std::string m =
      edit_in("<joint name=\"RF_HFE\"", "<parent link=\"RF_HIP\"/>", "<parent link=\"RF_HIPP\"/>");
  expect_contains(m, {at(line_of(text_, "<joint name=\"RF_HFE\"")), "joint[RF_HFE].parent",
                      "unknown link \"RF_HIPP\""});
}

TEST_F(UrdfErrorTest, RejectsTwoRoots) {
  const std::string m = edit("</robot>", "  <link name=\"orphan\"/>\n</robot>");
  expect_contains(m, {at(line_of(text_, "orphan")), "link[orphan]", "second root", "\"base\"",
                      "exactly one link"});
}

TEST_F(UrdfErrorTest, RejectsCycle) {
  const std::string m = edit("</robot>",
                             "  <link name=\"x\"/>\n  <link name=\"y\"/>\n"
                             "  <joint name=\"xy\" type=\"fixed\"><parent link=\"x\"/>"
                             "<child link=\"y\"/></joint>\n"
                             "  <joint name=\"yx\" type=\"fixed\"><parent link=\"y\"/>"
                             "<child link=\"x\"/></joint>\n</robot>");
  expect_contains(m, {at(line_of(text_, "<link name=\"x\"/>")), "link[x]", "cycle"});
}

TEST_F(UrdfErrorTest, RejectsLinkWithTwoParents) {
  const std::string m = edit("</robot>",
                             "  <joint name=\"extra\" type=\"fixed\"><parent link=\"base\"/>"
                             "<child link=\"LF_FOOT\"/></joint>\n</robot>");
  expect_contains(m, {at(line_of(text_, "name=\"extra\"")), "joint[extra].child",
                      "already the child of joint \"LF_shank_fixed_foot\"", "tree"});
}

TEST_F(UrdfErrorTest, RejectsDuplicateLinkName) {
  const std::string m = edit("</robot>", "  <link name=\"LF_HIP\"/>\n</robot>");
  expect_contains(
      m, {at(line_of(text_, "<link name=\"LF_HIP\"/>")), "link[LF_HIP]", "duplicate link name",
          "first at line " + std::to_string(line_of(text_, "<link name=\"LF_HIP\">"))});
}

TEST_F(UrdfErrorTest, RejectsDuplicateJointName) {
  const std::string m =
      edit("<joint name=\"RH_shank_fixed_foot\"", "<joint name=\"LH_shank_fixed_foot\"");
  expect_contains(m, {at(line_of(text_, "<joint name=\"LH_shank_fixed_foot\"", "RH leg")),
                      "joint[LH_shank_fixed_foot]", "duplicate joint name"});
}

TEST_F(UrdfErrorTest, RejectsTrailingGarbageInNumber) {
  const std::string m =
      edit_in("<link name=\"RH_HIP\">", "<mass value=\"1.424\"/>", "<mass value=\"1.0 abc\"/>");
  expect_contains(m, {at(line_of(text_, "1.0 abc")), "link[RH_HIP].inertial.mass.value",
                      "\"1.0 abc\"", "not a list of 1 finite number"});
}

TEST_F(UrdfErrorTest, RejectsWrongVectorLength) {
  const std::string m = edit("<origin xyz=\"0.277 0.116 0\"", "<origin xyz=\"0.277 0.116\"");
  expect_contains(m, {at(line_of(text_, "0.277 0.116\"")), "joint[LF_HAA].origin.xyz",
                      "has 2 numbers; expected 3"});
}

TEST_F(UrdfErrorTest, RejectsMissingLimit) {
  const std::string m =
      edit_in("<joint name=\"LF_KFE\"",
              "    <limit lower=\"-2.8\" upper=\"0.0\" effort=\"40\" velocity=\"12\"/>\n", "");
  expect_contains(m, {"joint[LF_KFE]", "missing <limit>"});
}

TEST_F(UrdfErrorTest, RejectsInvertedLimit) {
  const std::string m = edit_in("<joint name=\"LF_KFE\"", "lower=\"-2.8\" upper=\"0.0\"",
                                "lower=\"0.0\" upper=\"-2.8\"");
  expect_contains(m, {"joint[LF_KFE].limit", "lower 0 >= upper -2.8"});
}

TEST_F(UrdfErrorTest, RejectsUnsupportedCollisionShape) {
  const std::string m = edit("<box size=\"0.531 0.27 0.24\"/>", "<mesh filename=\"base.dae\"/>");
  expect_contains(m, {at(line_of(text_, "<mesh")), "link[base].collision[0].geometry", "<mesh>",
                      "allowed: <box>, <cylinder>, <sphere>, <capsule>"});
}

TEST_F(UrdfErrorTest, RejectsUnknownElement) {
  const std::string m =
      edit_in("<link name=\"LF_HIP\">", "<inertial>", "<inertail/>\n    <inertial>");
  expect_contains(m, {at(line_of(text_, "<inertail/>")), "link[LF_HIP]", "<inertail>",
                      "allowed: <inertial>, <visual>, <collision>"});
}

TEST_F(UrdfErrorTest, RejectsMalformedXml) {
  const std::string m = edit("  </link>\n\n  <!-- LF leg -->", "\n\n  <!-- LF leg -->");
  expect_contains(m, {file().string() + ":", "malformed XML"});
  // tinyxml2 reports the element left open: the base link, whose </link> was removed.
  expect_contains(m, {at(line_of(text_, "<link name=\"base\">")), "MISMATCHED_ELEMENT"});
}

}  // namespace
}  // namespace stride::config
