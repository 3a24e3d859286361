// URDF as plain data: what stride reads from boards/<name>/robot.urdf. The URDF is the single source
// of truth for the rigid-body model, the NLP's single-rigid-body parameters and the simulator, so
// every consumer (model, nlp, sim) builds from this struct and never re-reads the XML itself.
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace stride::config {

using Vec3 = std::array<double, 3>;

// A pose as URDF writes it: translation, then roll-pitch-yaw (fixed axes X, Y, Z).
struct UrdfPose {
  Vec3 xyz{0.0, 0.0, 0.0};
  Vec3 rpy{0.0, 0.0, 0.0};
};

struct UrdfInertial {
  UrdfPose origin;  // centre of mass frame in the link frame
  double mass = 0.0;
  // About the centre of mass, in the inertial origin's axes.
  double ixx = 0.0, ixy = 0.0, ixz = 0.0, iyy = 0.0, iyz = 0.0, izz = 0.0;
};

enum class UrdfGeometryType { kBox, kCylinder, kSphere, kCapsule };

// Collision geometry for the simulator. Capsules are written the way Gazebo and many robot
// descriptions do (<capsule radius length/>); the parser also accepts cylinders, boxes and spheres.
struct UrdfCollision {
  UrdfPose origin;
  UrdfGeometryType type = UrdfGeometryType::kSphere;
  Vec3 box_size{0.0, 0.0, 0.0};  // kBox
  double radius = 0.0;           // kCylinder, kSphere, kCapsule
  double length = 0.0;           // kCylinder, kCapsule: along the local z axis, cylinder part only
};

struct UrdfLink {
  std::string name;
  bool has_inertial = false;
  UrdfInertial inertial;
  std::vector<UrdfCollision> collisions;
  int line = 0;  // line of the <link> element in the file, for error messages
};

enum class UrdfJointType { kRevolute, kContinuous, kPrismatic, kFixed, kFloating };

struct UrdfJoint {
  std::string name;
  UrdfJointType type = UrdfJointType::kFixed;
  std::string parent;
  std::string child;
  UrdfPose origin;            // child joint frame in the parent link frame
  Vec3 axis{1.0, 0.0, 0.0};   // in the joint frame, unit length after parsing
  double lower = 0.0, upper = 0.0;  // rad, revolute only
  double velocity = 0.0;            // rad/s limit
  double effort = 0.0;              // N m limit
  double damping = 0.0, friction = 0.0;
  int line = 0;
};

struct UrdfRobot {
  std::filesystem::path file;
  std::string name;
  std::string root_link;  // the link that is no joint's child: the floating base
  std::vector<UrdfLink> links;
  std::vector<UrdfJoint> joints;

  const UrdfLink* find_link(const std::string& name) const;
  const UrdfJoint* find_joint(const std::string& name) const;
};

// Parses and checks a URDF: well-formed XML, every link and joint named once, every joint's parent
// and child exist, one root, a tree (no cycles), positive masses and inertia matrices that are
// positive definite and satisfy the triangle inequality. Throws config::ConfigError naming the
// file, the line, the element and what is allowed.
UrdfRobot load_urdf(const std::filesystem::path& file);

}  // namespace stride::config
