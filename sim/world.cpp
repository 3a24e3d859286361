// The ODE world of the simulation target: the robot from the URDF and model::Model, the terrain,
// and robot-terrain contacts. See include/stride/sim/world.hpp.
#include "stride/sim/world.hpp"

#include "stride/model/geometry.hpp"

#include <ode/ode.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "stride/config/urdf.hpp"

namespace stride::sim {
namespace {

// Enough for every robot geom against every terrain geom at 4 points each (17 x 3 x 4 = 204).
constexpr int kMaxContacts = 256;

using model::rpy_rotation;
using model::to_vector;

void to_ode(const Eigen::Matrix3d& r, dMatrix3 out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[4 * i + j] = r(i, j);
    out[4 * i + 3] = 0.0;
  }
}

Eigen::Matrix3d from_ode(const dReal* r) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = r[4 * i + j];
  }
  return m;
}

Eigen::Vector3d from_ode3(const dReal* p) { return {p[0], p[1], p[2]}; }

// ODE's global init is process-wide; the per-thread collision data is allocated by the thread that
// builds the world, which is the one that steps it (the simulation is single-threaded).
void init_ode_once() {
  static std::once_flag flag;
  std::call_once(flag, [] { dInitODE2(0); });
  dAllocateODEDataForThread(dAllocateMaskAll);
}

// ODE's non-fatal messages (dMessage) go through one process-wide handler with no user data. While
// any World exists it is this one: an LCP message ("LCP internal error, s <= 0", which the many
// resting contacts of the lying settle produce routinely and the solver recovers from) is counted
// on the World stepping on this thread instead of printed; any other message is still printed.
// Errors and debug messages (dError, dDebug: real failures) keep ODE's printing handlers.
thread_local int* t_lcp_counter = nullptr;  // the stepping World's count, or null (muted)
std::mutex g_handler_mutex;
int g_worlds = 0;
dMessageFunction* g_previous_handler = nullptr;

void message_handler(int num, const char* msg, va_list ap) {
  if (num == d_ERR_LCP) {
    if (t_lcp_counter) ++*t_lcp_counter;
    return;
  }
  std::fprintf(stderr, "ODE Message %d: ", num);
  std::vfprintf(stderr, msg, ap);
  std::fputc('\n', stderr);
}

void acquire_message_handler() {
  const std::lock_guard<std::mutex> lock(g_handler_mutex);
  if (g_worlds++ == 0) {
    g_previous_handler = dGetMessageHandler();
    dSetMessageHandler(message_handler);
  }
}

void release_message_handler() {
  const std::lock_guard<std::mutex> lock(g_handler_mutex);
  if (--g_worlds == 0) dSetMessageHandler(g_previous_handler);
}

// Routes LCP messages on this thread to `counter` (null: drop them) for one scope.
class LcpCounterScope {
 public:
  explicit LcpCounterScope(int* counter) : previous_(t_lcp_counter) { t_lcp_counter = counter; }
  ~LcpCounterScope() { t_lcp_counter = previous_; }
  LcpCounterScope(const LcpCounterScope&) = delete;
  LcpCounterScope& operator=(const LcpCounterScope&) = delete;

 private:
  int* previous_;
};

// A contact point on the low-friction patch (horizontally within its radius).
bool on_patch(const terrain::FrictionPatch& patch, const dReal* pos) {
  const double dx = pos[0] - patch.x, dy = pos[1] - patch.y;
  return patch.any() && dx * dx + dy * dy <= patch.radius * patch.radius;
}

}  // namespace

model::JointVector lying_joint_angles() {
  // Thighs swung back (front) / forward (hind) to 1.15 rad, knees folded to 2.5 rad and the hips
  // abducted outward by 0.5 rad. With the hips straight no pose inside the board's knee limit
  // (2.7 rad) gets knees and feet above the belly, so the ground would fold the knees onto their
  // URDF stops; abducted, the folded legs rest on their knees and feet beside the body.
  model::JointVector q;
  q << 0.5, 1.15, -2.5, -0.5, 1.15, -2.5, 0.5, -1.15, 2.5, -0.5, -1.15, 2.5;
  return q;
}

struct World::Impl {
  dWorldID world = nullptr;
  dJointGroupID contact_group = nullptr;
  std::array<dBodyID, model::kNumBodies> bodies{};
  std::array<dJointID, model::kNj> hinges{};
  // Centre of mass of each body in its link frame (ODE keeps the body origin at the COM).
  std::array<Eigen::Vector3d, model::kNumBodies> com{};

  struct RobotGeom {
    dGeomID geom;
    int body;
    int foot;  // leg index if this is a foot sphere, else -1
  };
  std::vector<RobotGeom> robot_geoms;
  std::vector<dGeomID> terrain_geoms;  // [0] is the ground plane, then boxes
  dGeomID ray = nullptr;
  dGeomID probe = nullptr;

  std::array<dContactGeom, 4> scratch{};
  std::array<dJointFeedback, kMaxContacts> feedback{};
  std::array<int, kMaxContacts> contact_foot{};
  dSurfaceParameters surface{};
  bool handler_acquired = false;

  ~Impl() {
    for (auto& g : robot_geoms) dGeomDestroy(g.geom);
    for (dGeomID g : terrain_geoms) dGeomDestroy(g);
    if (ray) dGeomDestroy(ray);
    if (probe) dGeomDestroy(probe);
    if (contact_group) dJointGroupDestroy(contact_group);
    if (world) dWorldDestroy(world);  // destroys bodies and joints
    if (handler_acquired) release_message_handler();
  }
};

World::World(const config::UrdfRobot& urdf, const model::Model& model, const SimParams& params)
    : impl_(std::make_unique<Impl>()), model_(model), params_(params) {
  auto check = [](bool ok, const char* name, double value, const char* allowed) {
    if (!ok) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.9g", value);
      throw std::invalid_argument(std::string("sim: SimParams.") + name + " is " + buf +
                                  "; allowed " + allowed);
    }
  };
  check(params.step_s > 0.0, "step_s", params.step_s, "> 0 s");
  check(params.friction >= 0.0, "friction", params.friction, ">= 0");
  check(params.terrain.slip_patch.radius >= 0.0 && params.terrain.slip_patch.mu >= 0.0, "terrain.slip_patch",
        params.terrain.slip_patch.any() ? params.terrain.slip_patch.mu : params.terrain.slip_patch.radius,
        "radius >= 0 m and mu >= 0");
  check(params.contact_stiffness > 0.0, "contact_stiffness", params.contact_stiffness, "> 0 N/m");
  check(params.contact_damping >= 0.0, "contact_damping", params.contact_damping, ">= 0 N s/m");
  check(params.max_contacts_per_pair >= 1 && params.max_contacts_per_pair <= 4,
        "max_contacts_per_pair", params.max_contacts_per_pair, "1..4");
  check(std::isfinite(params.standing_drop_m) && params.standing_drop_m >= 0.0, "standing_drop_m",
        params.standing_drop_m, ">= 0 m");
  init_ode_once();
  Impl& s = *impl_;
  acquire_message_handler();
  s.handler_acquired = true;
  s.world = dWorldCreate();
  dWorldSetGravity(s.world, model.gravity.x(), model.gravity.y(), model.gravity.z());
  dWorldSetAutoDisableFlag(s.world, 0);
  // A thin surface layer lets resting contacts keep touching instead of chattering.
  dWorldSetContactSurfaceLayer(s.world, 0.0002);
  // A little global constraint softness (still about 4e8 N/m equivalent at 0.5 ms with ERP 0.2)
  // makes the dense LCP of the many lying contacts better conditioned: settling runs about twice
  // as fast as with the double-precision default of 1e-10.
  dWorldSetCFM(s.world, 1e-6);
  s.contact_group = dJointGroupCreate(0);

  build_bodies(urdf);
  // Hinges are attached at q = 0, so that ODE's hinge angle is the URDF angle with no offset.
  const model::ConfigVector q0 = build_hinges();
  build_geoms(urdf);
  build_terrain();
  reserve_step_memory();
  set_state(q0, model::TangentVector::Zero());
}

World::~World() = default;

void World::build_bodies(const config::UrdfRobot& urdf) {
  Impl& s = *impl_;
  for (int b = 0; b < model::kNumBodies; ++b) {
    const model::BodyInertia& in = model_.inertia[b];
    if (!(in.mass > 0.0)) {
      const std::string body =
          b == 0 ? "the base (" + model_.base_link + ")"
                 : "the body moved by joint " + std::string(core::kJointNames[b - 1]);
      char mass[32];
      std::snprintf(mass, sizeof mass, "%g", in.mass);
      throw std::invalid_argument("sim: " + body + " has mass " + mass + " kg in the model of " +
                                  urdf.file.string() + "; ODE needs every body's mass > 0");
    }
    s.com[b] = in.com();
    const Eigen::Matrix3d ic = in.about_com();
    dMass m;
    dMassSetZero(&m);
    dMassSetParameters(&m, in.mass, 0.0, 0.0, 0.0, ic(0, 0), ic(1, 1), ic(2, 2), ic(0, 1), ic(0, 2),
                       ic(1, 2));
    s.bodies[b] = dBodyCreate(s.world);
    dBodySetMass(s.bodies[b], &m);
    // Gyroscopic term on: the legs spin fast relative to their small inertias.
    dBodySetGyroscopicMode(s.bodies[b], 1);
  }

}

model::ConfigVector World::build_hinges() {
  Impl& s = *impl_;
  model::ConfigVector q0 = model::neutral_configuration();
  q0[2] = 1.0;
  set_state(q0, model::TangentVector::Zero());
  for (int j = 0; j < model::kNj; ++j) {
    const int b = j + 1;
    const int p = model_.parent[b];
    const dReal* pp = dBodyGetPosition(s.bodies[p]);
    const Eigen::Matrix3d rp = from_ode(dBodyGetRotation(s.bodies[p]));
    const Eigen::Vector3d parent_origin = from_ode3(pp) - rp * s.com[p];
    const Eigen::Vector3d anchor = parent_origin + rp * model_.joint_translation[b];
    const Eigen::Vector3d axis = rp * model_.joint_rotation[b] * model_.axis[b];
    dJointID h = dJointCreateHinge(s.world, nullptr);
    // body1 = child, body2 = parent: the angle and the torque are the child's rotation about the
    // axis relative to the parent, the URDF sign.
    dJointAttach(h, s.bodies[b], s.bodies[p]);
    dJointSetHingeAnchor(h, anchor.x(), anchor.y(), anchor.z());
    dJointSetHingeAxis(h, axis.x(), axis.y(), axis.z());
    dJointSetHingeParam(h, dParamLoStop, model_.q_lower[j]);
    dJointSetHingeParam(h, dParamHiStop, model_.q_upper[j]);
    // Hard but not explosive end stops at 0.5 ms.
    dJointSetHingeParam(h, dParamStopERP, 0.2);
    dJointSetHingeParam(h, dParamStopCFM, 1e-6);
    dJointSetHingeParam(h, dParamBounce, 0.0);
    s.hinges[j] = h;
  }

  return q0;
}

void World::build_geoms(const config::UrdfRobot& urdf) {
  Impl& s = *impl_;
  // Where each URDF link sits in its movable body: walk the tree as model::build_model does.
  struct Placement {
    int body;
    Eigen::Matrix3d r;
    Eigen::Vector3d p;
  };
  std::map<std::string, Placement> placed;
  placed[urdf.root_link] = {0, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()};
  for (bool progress = true; progress;) {
    progress = false;
    for (const config::UrdfJoint& joint : urdf.joints) {
      if (placed.count(joint.child) || !placed.count(joint.parent)) continue;
      const Placement& parent = placed.at(joint.parent);
      progress = true;
      if (joint.type == config::UrdfJointType::kFixed) {
        placed[joint.child] = {parent.body, parent.r * rpy_rotation(joint.origin.rpy),
                               parent.r * to_vector(joint.origin.xyz) + parent.p};
      } else {
        placed[joint.child] = {core::joint_index(joint.name) + 1, Eigen::Matrix3d::Identity(),
                               Eigen::Vector3d::Zero()};
      }
    }
  }
  for (const config::UrdfLink& link : urdf.links) {
    auto it = placed.find(link.name);
    if (it == placed.end() || it->second.body < 0) continue;
    const Placement& pl = it->second;
    int foot = -1;
    for (int leg = 0; leg < model::kNumFeet; ++leg) {
      if (link.name == core::kFootNames[leg]) foot = leg;
    }
    for (const config::UrdfCollision& c : link.collisions) {
      dGeomID g = nullptr;
      switch (c.type) {
        case config::UrdfGeometryType::kBox:
          g = dCreateBox(nullptr, c.box_size[0], c.box_size[1], c.box_size[2]);
          break;
        case config::UrdfGeometryType::kSphere:
          g = dCreateSphere(nullptr, c.radius);
          if (foot >= 0) foot_radius_[foot] = std::max(foot_radius_[foot], c.radius);
          break;
        case config::UrdfGeometryType::kCapsule:
          g = dCreateCapsule(nullptr, c.radius, c.length);
          break;
        case config::UrdfGeometryType::kCylinder:
          g = dCreateCylinder(nullptr, c.radius, c.length);
          break;
      }
      dGeomSetBody(g, s.bodies[pl.body]);
      const Eigen::Matrix3d r = pl.r * rpy_rotation(c.origin.rpy);
      const Eigen::Vector3d p = pl.r * to_vector(c.origin.xyz) + pl.p - s.com[pl.body];
      dGeomSetOffsetPosition(g, p.x(), p.y(), p.z());
      dMatrix3 rm;
      to_ode(r, rm);
      dGeomSetOffsetRotation(g, rm);
      s.robot_geoms.push_back({g, pl.body, foot});
    }
  }

}

// Static geoms with no body and in no space; every robot geom is tested against every terrain
// geom in a fixed order, so there is no self collision and the order is deterministic.
void World::build_terrain() {
  Impl& s = *impl_;
  s.terrain_geoms.push_back(dCreatePlane(nullptr, 0.0, 0.0, 1.0, 0.0));
  std::array<terrain::Box, terrain::kMaxBoxes> boxes;
  const int num_boxes = params_.terrain.boxes(boxes);
  for (int i = 0; i < num_boxes; ++i) {
    const terrain::Box& box = boxes[i];
    dGeomID g = dCreateBox(nullptr, box.size.x(), box.size.y(), box.size.z());
    dGeomSetPosition(g, box.centre.x(), box.centre.y(), box.centre.z());
    dMatrix3 rm;
    to_ode(Eigen::AngleAxisd(box.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(), rm);
    dGeomSetRotation(g, rm);
    s.terrain_geoms.push_back(g);
  }
  s.ray = dCreateRay(nullptr, 100.0);
  s.probe = dCreateSphere(nullptr, 0.03);

  const double hk = params_.step_s * params_.contact_stiffness;
  s.surface.mode = dContactApprox1 | dContactSoftERP | dContactSoftCFM;
  s.surface.mu = params_.friction;
  s.surface.soft_erp = hk / (hk + params_.contact_damping);
  s.surface.soft_cfm = 1.0 / (hk + params_.contact_damping);

}

void World::reserve_step_memory() {
  Impl& s = *impl_;
  // Reserve ODE's step working memory generously up front and never shrink it, so that the
  // arena is allocated once here instead of inside the control loop.
  dWorldStepReserveInfo reserve{};
  reserve.struct_size = sizeof(reserve);
  reserve.reserve_factor = 2.0f;
  reserve.reserve_minimum = 1u << 20;
  dWorldSetStepMemoryReservationPolicy(s.world, &reserve);

  // Warm-up: one step with the worst case of kMaxContacts contact joints, so that ODE's step
  // arena and the contact joint group's obstack reach their largest size here, not in the loop
  // (measured: without this the first step allocates 12 blocks and the first contact step one
  // more). ODE keeps both between steps. The state is restored afterwards; time is not advanced.
  {
    dContact contact{};
    contact.surface = s.surface;
    for (int k = 0; k < kMaxContacts; ++k) {
      const double x = 0.01 * (k % 16) - 0.08, y = 0.01 * (k / 16) - 0.08;
      contact.geom.pos[0] = x;
      contact.geom.pos[1] = y;
      contact.geom.pos[2] = 1.0 - 0.12;
      contact.geom.normal[2] = 1.0;
      contact.geom.depth = 0.0;
      dJointID cj = dJointCreateContact(s.world, s.contact_group, &contact);
      dJointAttach(cj, s.bodies[0], nullptr);
      dJointSetFeedback(cj, &s.feedback[k]);
    }
    // The stacked contacts are degenerate on purpose (dLCP says "s <= 0"); only the memory
    // sizing matters, so this step's LCP messages are dropped, not counted.
    const LcpCounterScope mute(nullptr);
    dWorldStep(s.world, params_.step_s);
    dJointGroupEmpty(s.contact_group);
  }
}


void World::set_state(const model::ConfigVector& q, const model::TangentVector& v) {
  Impl& s = *impl_;
  std::array<Eigen::Matrix3d, model::kNumBodies> r;
  std::array<Eigen::Vector3d, model::kNumBodies> p, w, lin;
  const Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
  r[0] = quat.normalized().toRotationMatrix();
  p[0] = q.head<3>();
  lin[0] = r[0] * v.head<3>();
  w[0] = r[0] * v.segment<3>(3);
  for (int b = 1; b < model::kNumBodies; ++b) {
    const int j = b - 1;
    const int pa = model_.parent[b];
    r[b] = r[pa] * model_.joint_rotation[b] *
           Eigen::AngleAxisd(q[7 + j], model_.axis[b]).toRotationMatrix();
    p[b] = p[pa] + r[pa] * model_.joint_translation[b];
    w[b] = w[pa] + r[b] * model_.axis[b] * v[6 + j];
    lin[b] = lin[pa] + w[pa].cross(p[b] - p[pa]);
  }
  for (int b = 0; b < model::kNumBodies; ++b) {
    const Eigen::Vector3d c = r[b] * s.com[b];
    const Eigen::Vector3d pc = p[b] + c;
    const Eigen::Vector3d vc = lin[b] + w[b].cross(c);
    dBodySetPosition(s.bodies[b], pc.x(), pc.y(), pc.z());
    dMatrix3 rm;
    to_ode(r[b], rm);
    dBodySetRotation(s.bodies[b], rm);
    dBodySetLinearVel(s.bodies[b], vc.x(), vc.y(), vc.z());
    dBodySetAngularVel(s.bodies[b], w[b].x(), w[b].y(), w[b].z());
    dBodySetForce(s.bodies[b], 0.0, 0.0, 0.0);
    dBodySetTorque(s.bodies[b], 0.0, 0.0, 0.0);
  }
  tau_.setZero();
}

void World::settle_lying(double duration_s) {
  model::ConfigVector q = model::neutral_configuration();
  q.tail<model::kNj>() = lying_joint_angles();
  q[2] = 0.125;  // box half height (0.12 m) and a few mm
  place_at_start(q);
  set_state(q, model::TangentVector::Zero());
  const auto n = static_cast<std::int64_t>(std::llround(duration_s / params_.step_s));
  for (std::int64_t i = 0; i < n; ++i) step();
  time_s_ = 0.0;
  steps_ = 0;
}

void World::place_at_start(model::ConfigVector& q) const {
  if (params_.start_x == 0.0 && params_.start_y == 0.0 && params_.start_yaw == 0.0) return;
  q[0] = params_.start_x;
  q[1] = params_.start_y;
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(params_.start_yaw, Eigen::Vector3d::UnitZ()));
  const Eigen::Quaterniond now(q[6], q[3], q[4], q[5]);  // (w, x, y, z) from x y z w
  const Eigen::Quaterniond r = turn * now;
  q[3] = r.x();
  q[4] = r.y();
  q[5] = r.z();
  q[6] = r.w();
}

void World::apply_joint_torques(const model::JointVector& tau) { tau_ = tau; }

void World::apply_base_force(const Eigen::Vector3d& force_world) { base_force_ = force_world; }

void World::step() {
  Impl& s = *impl_;
  dJointGroupEmpty(s.contact_group);
  num_contacts_ = 0;
  const int per_pair = params_.max_contacts_per_pair;  // 1..4, checked in the constructor
  for (const Impl::RobotGeom& rg : s.robot_geoms) {
    for (std::size_t gi = 0; gi < s.terrain_geoms.size(); ++gi) {
      dGeomID tg = s.terrain_geoms[gi];
      const int n = dCollide(rg.geom, tg, per_pair, s.scratch.data(), sizeof(dContactGeom));
      for (int k = 0; k < n && num_contacts_ < kMaxContacts; ++k) {
        dContact contact{};
        contact.surface = s.surface;
        contact.geom = s.scratch[k];
        if (on_patch(params_.terrain.slip_patch, contact.geom.pos)) contact.surface.mu = params_.terrain.slip_patch.mu;
        if (gi == 1 && params_.terrain.first_box_mu >= 0.0) contact.surface.mu = params_.terrain.first_box_mu;
        dJointID cj = dJointCreateContact(s.world, s.contact_group, &contact);
        dJointAttach(cj, dGeomGetBody(rg.geom), nullptr);
        dJointSetFeedback(cj, &s.feedback[num_contacts_]);
        s.contact_foot[num_contacts_] = rg.foot;
        ++num_contacts_;
      }
    }
  }
  for (int j = 0; j < model::kNj; ++j) dJointAddHingeTorque(s.hinges[j], tau_[j]);
  dBodyAddForce(s.bodies[0], base_force_.x(), base_force_.y(), base_force_.z());
  {
    const LcpCounterScope count(&solver_warnings_);
    dWorldStep(s.world, params_.step_s);
  }
  for (FootContact& f : feet_) f = FootContact{};
  for (int k = 0; k < num_contacts_; ++k) {
    const int leg = s.contact_foot[k];
    if (leg < 0) continue;
    feet_[leg].in_contact = true;
    feet_[leg].force_world += from_ode3(s.feedback[k].f1);
  }
  ++steps_;
  time_s_ = static_cast<double>(steps_) * params_.step_s;
}

Eigen::Matrix3d World::base_rotation() const {
  return from_ode(dBodyGetRotation(impl_->bodies[0]));
}

Eigen::Vector3d World::base_position() const {
  return from_ode3(dBodyGetPosition(impl_->bodies[0])) - base_rotation() * impl_->com[0];
}

Eigen::Vector4d World::base_quaternion_xyzw() const {
  const dReal* q = dBodyGetQuaternion(impl_->bodies[0]);  // w, x, y, z
  return {q[1], q[2], q[3], q[0]};
}

Eigen::Vector3d World::base_angular_velocity_world() const {
  return from_ode3(dBodyGetAngularVel(impl_->bodies[0]));
}

Eigen::Vector3d World::base_linear_velocity_world() const {
  const Eigen::Vector3d vc = from_ode3(dBodyGetLinearVel(impl_->bodies[0]));
  return vc - base_angular_velocity_world().cross(base_rotation() * impl_->com[0]);
}

Eigen::Matrix<double, 6, 1> World::base_twist_body() const {
  const Eigen::Matrix3d rt = base_rotation().transpose();
  Eigen::Matrix<double, 6, 1> t;
  t.head<3>() = rt * base_linear_velocity_world();
  t.tail<3>() = rt * base_angular_velocity_world();
  return t;
}

model::JointVector World::joint_positions() const {
  model::JointVector q;
  for (int j = 0; j < model::kNj; ++j) q[j] = dJointGetHingeAngle(impl_->hinges[j]);
  return q;
}

model::JointVector World::joint_velocities() const {
  model::JointVector qd;
  for (int j = 0; j < model::kNj; ++j) qd[j] = dJointGetHingeAngleRate(impl_->hinges[j]);
  return qd;
}

model::ConfigVector World::configuration() const {
  model::ConfigVector q;
  q.head<3>() = base_position();
  q.segment<4>(3) = base_quaternion_xyzw();
  q.tail<model::kNj>() = joint_positions();
  return q;
}

model::TangentVector World::velocity() const {
  model::TangentVector v;
  v.head<6>() = base_twist_body();
  v.tail<model::kNj>() = joint_velocities();
  return v;
}

Eigen::Vector3d World::foot_position(int leg) const {
  const int b = model_.foot_body[leg];
  const Eigen::Vector3d local = model_.foot_offset[leg] - impl_->com[b];
  dVector3 out;
  dBodyGetRelPointPos(impl_->bodies[b], local.x(), local.y(), local.z(), out);
  return from_ode3(out);
}

double World::total_mass() const {
  double m = 0.0;
  for (dBodyID b : impl_->bodies) {
    dMass mass;
    dBodyGetMass(b, &mass);
    m += mass.mass;
  }
  return m;
}

double World::terrain_height(double x, double y) const {
  constexpr double kTop = 50.0;
  dGeomRaySet(impl_->ray, x, y, kTop, 0.0, 0.0, -1.0);
  double best = 0.0;
  for (dGeomID g : impl_->terrain_geoms) {
    dContactGeom c;
    if (dCollide(impl_->ray, g, 1, &c, sizeof(c)) > 0) best = std::max(best, kTop - c.depth);
  }
  return best;
}

bool World::probe_touches_box(const Eigen::Vector3d& p, double radius) const {
  dGeomSphereSetRadius(impl_->probe, radius);
  dGeomSetPosition(impl_->probe, p.x(), p.y(), p.z());
  for (std::size_t k = 1; k < impl_->terrain_geoms.size(); ++k) {
    dContactGeom c;
    if (dCollide(impl_->probe, impl_->terrain_geoms[k], 1, &c, sizeof(c)) > 0) return true;
  }
  return false;
}

}  // namespace stride::sim
