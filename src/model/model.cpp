// Building the model from the URDF, and the configuration-space helpers.
#include "stride/model/model.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <sstream>

#include "stride/config/board.hpp"
#include "stride/config/error.hpp"
#include "stride/config/urdf.hpp"
#include "stride/model/geometry.hpp"

namespace stride::model {
namespace {

// Where a URDF link sits: the movable body it is rigidly attached to, and its frame in that body.
struct LinkPlacement {
  int body = -1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

[[noreturn]] void fail(const config::UrdfRobot& urdf, int line, const std::string& key,
                       const std::string& message) {
  throw config::ConfigError(urdf.file, line, key, message);
}

}  // namespace

Eigen::Matrix3d BodyInertia::about_com() const {
  if (mass <= 0.0) return rotational;
  const Eigen::Matrix3d h = skew(first_moment);
  return rotational + h * h / mass;
}

void BodyInertia::add(double m, const Eigen::Vector3d& c, const Eigen::Matrix3d& inertia_com) {
  const Eigen::Matrix3d sc = skew(c);
  mass += m;
  first_moment += m * c;
  rotational += inertia_com - m * sc * sc;
}

BodyInertia BodyInertia::transformed(const Eigen::Matrix3d& rotation,
                                     const Eigen::Vector3d& translation) const {
  BodyInertia out;
  out.mass = mass;
  const Eigen::Vector3d rh = rotation * first_moment;
  out.first_moment = rh + mass * translation;
  const Eigen::Matrix3d st = skew(translation);
  const Eigen::Matrix3d sh = skew(rh);
  out.rotational = rotation * rotational * rotation.transpose() - sh * st - st * sh - mass * st * st;
  return out;
}

BodyInertia& BodyInertia::operator+=(const BodyInertia& other) {
  mass += other.mass;
  first_moment += other.first_moment;
  rotational += other.rotational;
  return *this;
}

Model build_model(const config::UrdfRobot& urdf) {
  Model model;
  model.name = urdf.name;
  model.base_link = urdf.root_link;
  model.parent.fill(-2);
  model.parent[0] = -1;
  model.joint_rotation.fill(Eigen::Matrix3d::Identity());
  model.joint_translation.fill(Eigen::Vector3d::Zero());
  model.axis.fill(Eigen::Vector3d::Zero());

  std::map<std::string, LinkPlacement> placed;
  placed[urdf.root_link] = LinkPlacement{0, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()};

  // Walk the tree from the root; joints can come in any order in the file.
  std::vector<bool> done(urdf.joints.size(), false);
  for (bool progress = true; progress;) {
    progress = false;
    for (std::size_t k = 0; k < urdf.joints.size(); ++k) {
      const config::UrdfJoint& joint = urdf.joints[k];
      if (done[k]) continue;
      auto parent = placed.find(joint.parent);
      if (parent == placed.end()) continue;
      done[k] = true;
      progress = true;
      const LinkPlacement& p = parent->second;
      const Eigen::Matrix3d rotation = p.rotation * rpy_rotation(joint.origin.rpy);
      const Eigen::Vector3d translation = p.rotation * to_vector(joint.origin.xyz) + p.translation;
      switch (joint.type) {
        case config::UrdfJointType::kFixed:
          placed[joint.child] = LinkPlacement{p.body, rotation, translation};
          break;
        case config::UrdfJointType::kRevolute:
        case config::UrdfJointType::kContinuous: {
          const int index = core::joint_index(joint.name);
          if (index < 0) {
            fail(urdf, joint.line, "joint " + joint.name,
                 "revolute joint is not one of the 12 joints stride controls (LF_HAA ... RH_KFE)");
          }
          const int body = index + 1;
          model.parent[body] = p.body;
          model.joint_rotation[body] = rotation;
          model.joint_translation[body] = translation;
          model.axis[body] = to_vector(joint.axis).normalized();
          model.q_lower[index] = joint.lower;
          model.q_upper[index] = joint.upper;
          model.velocity_limit[index] = joint.velocity;
          model.effort_limit[index] = joint.effort;
          placed[joint.child] = LinkPlacement{body, Eigen::Matrix3d::Identity(),
                                              Eigen::Vector3d::Zero()};
          break;
        }
        default:
          fail(urdf, joint.line, "joint " + joint.name,
               "only revolute, continuous and fixed joints are supported below the floating base");
      }
    }
  }

  for (int j = 0; j < kNj; ++j) {
    const int body = j + 1;
    const std::string name(core::kJointNames[j]);
    if (model.parent[body] == -2) {
      fail(urdf, 0, "joint " + name, "missing: the URDF must have the 12 joints LF_HAA ... RH_KFE");
    }
  }
  // Each leg is a chain base -> HAA -> HFE -> KFE; the recursions rely on parents coming first.
  for (int leg = 0; leg < kNumFeet; ++leg) {
    const int haa = 3 * leg, hfe = haa + 1, kfe = haa + 2;
    model.leg_joints[leg] = {haa, hfe, kfe};
    const bool chain = model.parent[haa + 1] == 0 && model.parent[hfe + 1] == haa + 1 &&
                       model.parent[kfe + 1] == hfe + 1;
    if (!chain) {
      fail(urdf, urdf.find_joint(std::string(core::kJointNames[hfe]))->line,
           std::string("leg ") + std::string(core::kLegNames[leg]),
           "joints must form the chain base -> HAA -> HFE -> KFE");
    }
    const std::string foot(core::kFootNames[leg]);
    auto it = placed.find(foot);
    if (it == placed.end()) {
      fail(urdf, 0, "link " + foot, "foot link missing (must hang from the KFE link by fixed joints)");
    }
    if (it->second.body != kfe + 1) {
      fail(urdf, 0, "link " + foot, "foot link must be attached to the leg's KFE link");
    }
    model.foot_body[leg] = kfe + 1;
    model.foot_offset[leg] = it->second.translation;
    for (const config::UrdfCollision& c : urdf.find_link(foot)->collisions) {
      if (c.type == config::UrdfGeometryType::kSphere) model.foot_radius[leg] = c.radius;
    }
  }

  for (const config::UrdfLink& link : urdf.links) {
    auto it = placed.find(link.name);
    if (it == placed.end()) {
      fail(urdf, link.line, "link " + link.name, "not connected to the root link " + urdf.root_link);
    }
    if (!link.has_inertial) continue;
    const config::UrdfInertial& in = link.inertial;
    Eigen::Matrix3d inertia;
    inertia << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const LinkPlacement& p = it->second;
    const Eigen::Matrix3d r = p.rotation * rpy_rotation(in.origin.rpy);
    const Eigen::Vector3d com = p.rotation * to_vector(in.origin.xyz) + p.translation;
    model.inertia[p.body].add(in.mass, com, r * inertia * r.transpose());
    model.total_mass += in.mass;
  }
  return model;
}

ConfigVector neutral_configuration() {
  ConfigVector q = ConfigVector::Zero();
  q[6] = 1.0;  // quaternion w
  return q;
}

ConfigVector standing_configuration(const Model& model, const JointVector& joints) {
  ConfigVector q = neutral_configuration();
  q.tail<kNj>() = joints;
  // Foot heights with the base at the origin, by walking each leg's chain.
  double lowest = 0.0;
  for (int leg = 0; leg < kNumFeet; ++leg) {
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (int j : model.leg_joints[leg]) {
      const int b = j + 1;
      p = r * model.joint_translation[b] + p;
      r = r * model.joint_rotation[b] * Eigen::AngleAxisd(joints[j], model.axis[b]).toRotationMatrix();
    }
    const Eigen::Vector3d foot = r * model.foot_offset[leg] + p;
    lowest = std::min(lowest, foot.z() - model.foot_radius[leg]);
  }
  q[2] = -lowest;
  return q;
}

ConfigVector nominal_standing_configuration(const Model& model, const config::Board& board) {
  JointVector joints;
  for (int j = 0; j < kNj; ++j) joints[j] = board.joints[j].nominal_stance_rad;
  return standing_configuration(model, joints);
}

ConfigVector integrate(const ConfigVector& q, const TangentVector& v, double dt) {
  ConfigVector out = q;
  const Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
  const Eigen::Matrix3d r = quat.normalized().toRotationMatrix();
  const Eigen::Vector3d w = v.segment<3>(3) * dt;
  const Eigen::Vector3d u = v.head<3>() * dt;
  const double theta = w.norm();
  const Eigen::Matrix3d sw = skew(w);
  // SE(3) exponential: translation through the left Jacobian of SO(3).
  double c1, c2;
  if (theta < 1e-6) {
    c1 = 0.5 - theta * theta / 24.0;
    c2 = 1.0 / 6.0 - theta * theta / 120.0;
  } else {
    c1 = (1.0 - std::cos(theta)) / (theta * theta);
    c2 = (theta - std::sin(theta)) / (theta * theta * theta);
  }
  const Eigen::Matrix3d vmat = Eigen::Matrix3d::Identity() + c1 * sw + c2 * sw * sw;
  out.head<3>() = q.head<3>() + r * (vmat * u);
  Eigen::Quaterniond dq(Eigen::AngleAxisd(theta, theta > 0.0 ? Eigen::Vector3d(w / theta)
                                                              : Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond next = (quat.normalized() * dq).normalized();
  out[3] = next.x();
  out[4] = next.y();
  out[5] = next.z();
  out[6] = next.w();
  out.tail<kNj>() = q.tail<kNj>() + v.tail<kNj>() * dt;
  return out;
}

}  // namespace stride::model
