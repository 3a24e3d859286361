// URDF reader: tinyxml2 to config::UrdfRobot, with every check that the model, NLP and simulator
// would otherwise trip over much later and far less clearly (bad numbers, broken tree, impossible
// inertias). Visual elements are skipped: nothing onboard draws the robot.
#include "stride/config/urdf.hpp"

#include <tinyxml2.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include "numbers.hpp"
#include "stride/config/error.hpp"

namespace stride::config {

const UrdfLink* UrdfRobot::find_link(const std::string& link_name) const {
  for (const auto& l : links) {
    if (l.name == link_name) return &l;
  }
  return nullptr;
}

const UrdfJoint* UrdfRobot::find_joint(const std::string& joint_name) const {
  for (const auto& j : joints) {
    if (j.name == joint_name) return &j;
  }
  return nullptr;
}

namespace {

using tinyxml2::XMLElement;

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

class Reader {
 public:
  explicit Reader(std::filesystem::path file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const XMLElement* e, const std::string& key,
                         const std::string& message) const {
    throw ConfigError(file_, e ? e->GetLineNum() : 0, key, message);
  }

  // Elements a parent may hold; anything else is a typo or an unsupported feature, both of which
  // would otherwise be silently ignored.
  void check_children(const XMLElement* e, const std::string& key,
                      std::initializer_list<const char*> allowed) const {
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
      const bool ok = std::any_of(allowed.begin(), allowed.end(),
                                  [&](const char* a) { return std::string_view(a) == c->Name(); });
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + "<" + a + ">";
        fail(c, key, std::string("unknown element <") + c->Name() + ">; allowed: " + list);
      }
    }
  }

  const XMLElement* single_child(const XMLElement* e, const char* name, const std::string& key,
                                 bool required) const {
    const XMLElement* c = e->FirstChildElement(name);
    if (!c) {
      if (required) fail(e, key, std::string("missing <") + name + "> element");
      return nullptr;
    }
    if (const XMLElement* d = c->NextSiblingElement(name)) {
      fail(d, key, std::string("more than one <") + name + "> element");
    }
    return c;
  }

  const char* attr(const XMLElement* e, const char* name, const std::string& key,
                   bool required) const {
    const char* v = e->Attribute(name);
    if (!v && required) {
      fail(e, key, std::string("missing attribute ") + name + " on <" + e->Name() + ">");
    }
    return v;
  }

  std::string name_attr(const XMLElement* e, const std::string& what) const {
    const char* v = attr(e, "name", what, true);
    if (std::string(v).empty()) fail(e, what, "empty name attribute");
    return v;
  }

  std::vector<double> numbers(const XMLElement* e, const char* name, const std::string& key,
                              std::size_t count) const {
    const char* text = attr(e, name, key, true);
    const auto v = detail::parse_double_list(text);
    const std::string where = key + "." + name;
    if (!v) {
      fail(e, where,
           std::string("\"") + text + "\" is not a list of " + std::to_string(count) +
               " finite number" + (count == 1 ? "" : "s"));
    }
    if (v->size() != count) {
      fail(e, where,
           std::string("\"") + text + "\" has " + std::to_string(v->size()) +
               " numbers; expected " + std::to_string(count));
    }
    return *v;
  }

  double number(const XMLElement* e, const char* name, const std::string& key) const {
    return numbers(e, name, key, 1)[0];
  }

  double optional_number(const XMLElement* e, const char* name, const std::string& key,
                         double fallback) const {
    return e->Attribute(name) ? number(e, name, key) : fallback;
  }

  Vec3 vec3(const XMLElement* e, const char* name, const std::string& key, Vec3 fallback) const {
    if (!e->Attribute(name)) return fallback;
    const auto v = numbers(e, name, key, 3);
    return {v[0], v[1], v[2]};
  }

  UrdfPose origin(const XMLElement* parent, const std::string& key) const {
    UrdfPose pose;
    const XMLElement* o = single_child(parent, "origin", key, false);
    if (!o) return pose;
    pose.xyz = vec3(o, "xyz", key + ".origin", pose.xyz);
    pose.rpy = vec3(o, "rpy", key + ".origin", pose.rpy);
    return pose;
  }

  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path file_;
};

// Eigenvalues of a symmetric 3x3 matrix (closed form, Smith 1961): principal moments of inertia.
std::array<double, 3> symmetric_eigenvalues(double a, double b, double c, double d, double e,
                                            double f) {
  // Matrix [[a d e] [d b f] [e f c]].
  const double p1 = d * d + e * e + f * f;
  if (p1 == 0.0) return {a, b, c};
  const double q = (a + b + c) / 3.0;
  const double p2 = (a - q) * (a - q) + (b - q) * (b - q) + (c - q) * (c - q) + 2.0 * p1;
  const double p = std::sqrt(p2 / 6.0);
  const double b11 = (a - q) / p, b22 = (b - q) / p, b33 = (c - q) / p;
  const double b12 = d / p, b13 = e / p, b23 = f / p;
  const double det =
      b11 * (b22 * b33 - b23 * b23) - b12 * (b12 * b33 - b23 * b13) + b13 * (b12 * b23 - b22 * b13);
  const double r = std::clamp(det / 2.0, -1.0, 1.0);
  const double phi = std::acos(r) / 3.0;
  const double e1 = q + 2.0 * p * std::cos(phi);
  const double e3 = q + 2.0 * p * std::cos(phi + 2.0 * std::numbers::pi / 3.0);
  return {e1, 3.0 * q - e1 - e3, e3};
}

UrdfInertial read_inertial(const Reader& r, const XMLElement* e, const std::string& key) {
  r.check_children(e, key, {"origin", "mass", "inertia"});
  UrdfInertial in;
  in.origin = r.origin(e, key);
  const XMLElement* m = r.single_child(e, "mass", key, true);
  in.mass = r.number(m, "value", key + ".mass");
  if (!(in.mass > 0.0)) {
    r.fail(m, key + ".mass.value", fmt(in.mass) + " kg; a mass must be > 0");
  }
  const XMLElement* i = r.single_child(e, "inertia", key, true);
  const std::string ik = key + ".inertia";
  in.ixx = r.number(i, "ixx", ik);
  in.ixy = r.number(i, "ixy", ik);
  in.ixz = r.number(i, "ixz", ik);
  in.iyy = r.number(i, "iyy", ik);
  in.iyz = r.number(i, "iyz", ik);
  in.izz = r.number(i, "izz", ik);
  const auto ev = symmetric_eigenvalues(in.ixx, in.iyy, in.izz, in.ixy, in.ixz, in.iyz);
  const double lo = std::min({ev[0], ev[1], ev[2]});
  const std::string found = "ixx=" + fmt(in.ixx) + " iyy=" + fmt(in.iyy) + " izz=" + fmt(in.izz) +
                            " ixy=" + fmt(in.ixy) + " ixz=" + fmt(in.ixz) + " iyz=" + fmt(in.iyz);
  if (!(lo > 0.0)) {
    r.fail(i, ik,
           found + " is not positive definite (smallest principal moment " + fmt(lo) +
               "); an inertia matrix must have all principal moments > 0");
  }
  // A real body's principal moments satisfy the triangle inequality; the tolerance absorbs
  // rounding in files that give thin rods or flat plates.
  const double tol = 1e-9 * (ev[0] + ev[1] + ev[2]);
  for (int k = 0; k < 3; ++k) {
    if (ev[k] > ev[(k + 1) % 3] + ev[(k + 2) % 3] + tol) {
      r.fail(i, ik,
             found + " violates the triangle inequality of principal moments (" + fmt(ev[0]) +
                 ", " + fmt(ev[1]) + ", " + fmt(ev[2]) +
                 "); each must be <= the sum of the others");
    }
  }
  return in;
}

UrdfCollision read_collision(const Reader& r, const XMLElement* e, const std::string& key) {
  r.check_children(e, key, {"origin", "geometry"});
  UrdfCollision c;
  c.origin = r.origin(e, key);
  const XMLElement* g = r.single_child(e, "geometry", key, true);
  const std::string gk = key + ".geometry";
  const XMLElement* shape = g->FirstChildElement();
  if (!shape)
    r.fail(g, gk, "empty <geometry>; expected one of <box>, <cylinder>, <sphere>, <capsule>");
  if (shape->NextSiblingElement()) r.fail(g, gk, "more than one shape in <geometry>");
  const std::string type = shape->Name();
  const std::string sk = gk + "." + type;
  auto positive = [&](double v, const char* what) {
    if (!(v > 0.0)) r.fail(shape, sk + "." + what, fmt(v) + "; must be > 0");
    return v;
  };
  if (type == "box") {
    c.type = UrdfGeometryType::kBox;
    c.box_size = r.vec3(shape, "size", sk, {});
    if (!shape->Attribute("size")) r.fail(shape, sk, "missing attribute size on <box>");
    for (double v : c.box_size) positive(v, "size");
  } else if (type == "cylinder" || type == "capsule") {
    c.type = type == "cylinder" ? UrdfGeometryType::kCylinder : UrdfGeometryType::kCapsule;
    c.radius = positive(r.number(shape, "radius", sk), "radius");
    c.length = r.number(shape, "length", sk);
    // A capsule of zero cylinder length is a sphere, which is legitimate.
    if (c.type == UrdfGeometryType::kCylinder ? !(c.length > 0.0) : !(c.length >= 0.0)) {
      r.fail(shape, sk + ".length", fmt(c.length) + "; must be > 0");
    }
  } else if (type == "sphere") {
    c.type = UrdfGeometryType::kSphere;
    c.radius = positive(r.number(shape, "radius", sk), "radius");
  } else {
    r.fail(shape, gk,
           "unsupported collision shape <" + type +
               ">; allowed: <box>, <cylinder>, <sphere>, <capsule>");
  }
  return c;
}

UrdfLink read_link(const Reader& r, const XMLElement* e) {
  UrdfLink link;
  link.name = r.name_attr(e, "link");
  link.line = e->GetLineNum();
  const std::string key = "link[" + link.name + "]";
  r.check_children(e, key, {"inertial", "visual", "collision"});
  // A link without <inertial> is a massless frame (allowed by URDF); one with <inertial> must give
  // both mass and inertia.
  if (const XMLElement* in = r.single_child(e, "inertial", key, false)) {
    link.has_inertial = true;
    link.inertial = read_inertial(r, in, key + ".inertial");
  }
  int k = 0;
  for (const XMLElement* c = e->FirstChildElement("collision"); c;
       c = c->NextSiblingElement("collision"), ++k) {
    link.collisions.push_back(read_collision(r, c, key + ".collision[" + std::to_string(k) + "]"));
  }
  return link;
}

UrdfJoint read_joint(const Reader& r, const XMLElement* e) {
  UrdfJoint j;
  j.name = r.name_attr(e, "joint");
  j.line = e->GetLineNum();
  const std::string key = "joint[" + j.name + "]";
  r.check_children(e, key,
                   {"parent", "child", "origin", "axis", "limit", "dynamics", "safety_controller",
                    "calibration", "mimic"});
  static const std::map<std::string, UrdfJointType> kTypes = {
      {"revolute", UrdfJointType::kRevolute},
      {"continuous", UrdfJointType::kContinuous},
      {"prismatic", UrdfJointType::kPrismatic},
      {"fixed", UrdfJointType::kFixed},
      {"floating", UrdfJointType::kFloating}};
  const std::string type = r.attr(e, "type", key, true);
  const auto t = kTypes.find(type);
  if (t == kTypes.end()) {
    r.fail(e, key + ".type",
           "unknown joint type \"" + type +
               "\"; allowed: revolute, continuous, prismatic, fixed, floating");
  }
  j.type = t->second;
  j.parent = r.attr(r.single_child(e, "parent", key, true), "link", key + ".parent", true);
  j.child = r.attr(r.single_child(e, "child", key, true), "link", key + ".child", true);
  j.origin = r.origin(e, key);
  if (const XMLElement* a = r.single_child(e, "axis", key, false)) {
    j.axis = r.vec3(a, "xyz", key + ".axis", j.axis);
    const double n =
        std::sqrt(j.axis[0] * j.axis[0] + j.axis[1] * j.axis[1] + j.axis[2] * j.axis[2]);
    if (!(n > 1e-9)) r.fail(a, key + ".axis.xyz", "zero axis; expected a non-zero direction");
    for (double& v : j.axis) v /= n;
  }
  const bool needs_limit =
      j.type == UrdfJointType::kRevolute || j.type == UrdfJointType::kPrismatic;
  if (const XMLElement* l = r.single_child(e, "limit", key, needs_limit)) {
    const std::string lk = key + ".limit";
    // Stricter than the URDF spec (which defaults lower/upper to 0): a forgotten bound would lock
    // the joint in every consumer, so both are required for revolute and prismatic joints.
    if (needs_limit) {
      j.lower = r.number(l, "lower", lk);
      j.upper = r.number(l, "upper", lk);
      if (!(j.lower < j.upper)) {
        r.fail(l, lk,
               "lower " + fmt(j.lower) + " >= upper " + fmt(j.upper) + "; need lower < upper");
      }
    }
    j.effort = r.number(l, "effort", lk);
    j.velocity = r.number(l, "velocity", lk);
    if (!(j.effort > 0.0)) r.fail(l, lk + ".effort", fmt(j.effort) + "; must be > 0");
    if (!(j.velocity > 0.0)) r.fail(l, lk + ".velocity", fmt(j.velocity) + "; must be > 0");
  }
  if (const XMLElement* d = r.single_child(e, "dynamics", key, false)) {
    j.damping = r.optional_number(d, "damping", key + ".dynamics", 0.0);
    j.friction = r.optional_number(d, "friction", key + ".dynamics", 0.0);
    if (j.damping < 0.0) r.fail(d, key + ".dynamics.damping", fmt(j.damping) + "; must be >= 0");
    if (j.friction < 0.0) r.fail(d, key + ".dynamics.friction", fmt(j.friction) + "; must be >= 0");
  }
  return j;
}

// One root, every joint's links exist, every link has at most one parent, everything reachable.
void check_tree(const Reader& r, UrdfRobot& robot) {
  std::map<std::string, const UrdfJoint*> parent_of;
  std::map<std::string, std::vector<std::string>> children;
  for (const auto& j : robot.joints) {
    const std::string key = "joint[" + j.name + "]";
    if (!robot.find_link(j.parent)) {
      throw ConfigError(r.file(), j.line, key + ".parent",
                        "unknown link \"" + j.parent + "\"; a joint must connect declared links");
    }
    if (!robot.find_link(j.child)) {
      throw ConfigError(r.file(), j.line, key + ".child",
                        "unknown link \"" + j.child + "\"; a joint must connect declared links");
    }
    if (j.parent == j.child) {
      throw ConfigError(r.file(), j.line, key,
                        "connects link \"" + j.parent + "\" to itself (cycle)");
    }
    if (const auto it = parent_of.find(j.child); it != parent_of.end()) {
      throw ConfigError(r.file(), j.line, key + ".child",
                        "link \"" + j.child + "\" is already the child of joint \"" +
                            it->second->name + "\" (line " + std::to_string(it->second->line) +
                            "); a URDF must be a tree (a link has at most one parent)");
    }
    parent_of[j.child] = &j;
    children[j.parent].push_back(j.child);
  }
  std::vector<const UrdfLink*> roots;
  for (const auto& l : robot.links) {
    if (!parent_of.count(l.name)) roots.push_back(&l);
  }
  if (roots.size() > 1) {
    throw ConfigError(r.file(), roots[1]->line, "link[" + roots[1]->name + "]",
                      "second root link (the first is \"" + roots[0]->name + "\", line " +
                          std::to_string(roots[0]->line) +
                          "); exactly one link may be no joint's child");
  }
  if (roots.empty()) {
    throw ConfigError(r.file(), robot.links.front().line, "robot",
                      "no root link: every link is some joint's child, so the joints form a cycle");
  }
  robot.root_link = roots[0]->name;
  std::set<std::string> reached{robot.root_link};
  std::vector<std::string> stack{robot.root_link};
  while (!stack.empty()) {
    const std::string l = stack.back();
    stack.pop_back();
    for (const auto& c : children[l]) {
      if (reached.insert(c).second) stack.push_back(c);
    }
  }
  for (const auto& l : robot.links) {
    if (!reached.count(l.name)) {
      throw ConfigError(
          r.file(), l.line, "link[" + l.name + "]",
          "not reachable from the root \"" + robot.root_link + "\": its joints form a cycle");
    }
  }
}

}  // namespace

UrdfRobot load_urdf(const std::filesystem::path& file) {
  const Reader r(file);
  tinyxml2::XMLDocument doc;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    throw ConfigError(file, 0, "", "cannot open URDF file (no such file)");
  }
  if (doc.LoadFile(file.string().c_str()) != tinyxml2::XML_SUCCESS) {
    throw ConfigError(file, doc.ErrorLineNum(), "xml",
                      std::string("malformed XML: ") + (doc.ErrorStr() ? doc.ErrorStr() : ""));
  }
  const XMLElement* root = doc.RootElement();
  if (!root || std::string_view(root->Name()) != "robot") {
    r.fail(root, "robot", "the root element must be <robot>");
  }
  UrdfRobot robot;
  robot.file = file;
  robot.name = r.name_attr(root, "robot");
  r.check_children(root, "robot", {"link", "joint", "material", "gazebo", "transmission"});
  std::map<std::string, int> link_lines, joint_lines;
  for (const XMLElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
    const std::string_view n = e->Name();
    if (n == "link") {
      UrdfLink l = read_link(r, e);
      if (const auto [it, fresh] = link_lines.emplace(l.name, l.line); !fresh) {
        r.fail(e, "link[" + l.name + "]",
               "duplicate link name (first at line " + std::to_string(it->second) + ")");
      }
      robot.links.push_back(std::move(l));
    } else if (n == "joint") {
      UrdfJoint j = read_joint(r, e);
      if (const auto [it, fresh] = joint_lines.emplace(j.name, j.line); !fresh) {
        r.fail(e, "joint[" + j.name + "]",
               "duplicate joint name (first at line " + std::to_string(it->second) + ")");
      }
      robot.joints.push_back(std::move(j));
    }
  }
  if (robot.links.empty()) r.fail(root, "robot", "no <link> elements");
  check_tree(r, robot);
  return robot;
}

}  // namespace stride::config
