// The rigid-body algorithms checked against finite differences, against each other and against a
// planar statics computation done by hand from the URDF's numbers.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <random>

#include "stride/config/urdf.hpp"
#include "stride/core/alloc_counter.hpp"
#include "stride/model/algorithms.hpp"

namespace stride::model {
namespace {

class ModelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    urdf_ = new config::UrdfRobot(
        config::load_urdf(std::string(STRIDE_SOURCE_DIR) + "/boards/anymal_c/robot.urdf"));
    model_ = new Model(build_model(*urdf_));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete urdf_;
  }

  ConfigVector random_configuration() {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    ConfigVector q;
    q.head<3>() << u(rng_), u(rng_), 0.5 + 0.2 * u(rng_);
    Eigen::Vector4d quat(u(rng_), u(rng_), u(rng_), u(rng_));
    quat.normalize();
    q.segment<4>(3) = quat;
    for (int j = 0; j < kNj; ++j) {
      const double lo = model_->q_lower[j], hi = model_->q_upper[j];
      q[7 + j] = lo + (hi - lo) * 0.5 * (1.0 + u(rng_));
    }
    return q;
  }
  TangentVector random_tangent(double scale) {
    std::uniform_real_distribution<double> u(-scale, scale);
    TangentVector v;
    for (int k = 0; k < kNv; ++k) v[k] = u(rng_);
    return v;
  }

  static config::UrdfRobot* urdf_;
  static Model* model_;
  std::mt19937 rng_{20261213};
};
config::UrdfRobot* ModelTest::urdf_ = nullptr;
Model* ModelTest::model_ = nullptr;

TEST_F(ModelTest, HasTheExpectedStructure) {
  EXPECT_GT(model_->total_mass, 20.0);
  EXPECT_LT(model_->total_mass, 60.0);
  for (int leg = 0; leg < kNumFeet; ++leg) {
    EXPECT_EQ(model_->foot_body[leg], 3 * leg + 3);
    EXPECT_GT(model_->foot_offset[leg].norm(), 0.1) << "foot " << leg << " sits at its knee";
  }
}

TEST_F(ModelTest, FootJacobiansMatchFiniteDifferences) {
  Data data(*model_), probe(*model_);
  const double eps = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const ConfigVector q = random_configuration();
    foot_jacobians(*model_, data, q);
    for (int k = 0; k < kNv; ++k) {
      TangentVector e = TangentVector::Zero();
      e[k] = 1.0;
      foot_jacobians(*model_, probe, integrate(q, e, eps));
      std::array<Eigen::Vector3d, kNumFeet> plus = probe.foot_position;
      foot_jacobians(*model_, probe, integrate(q, e, -eps));
      for (int leg = 0; leg < kNumFeet; ++leg) {
        const Eigen::Vector3d fd = (plus[leg] - probe.foot_position[leg]) / (2.0 * eps);
        EXPECT_LT((fd - data.foot_jacobian[leg].col(k)).norm(), 1e-7)
            << "trial " << trial << " leg " << leg << " column " << k;
      }
    }
  }
}

TEST_F(ModelTest, JdotTimesVMatchesFiniteDifferences) {
  Data data(*model_), probe(*model_);
  const double eps = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const ConfigVector q = random_configuration();
    const TangentVector v = random_tangent(2.0);
    foot_kinematics(*model_, data, q, v);
    foot_jacobians(*model_, probe, integrate(q, v, eps));
    std::array<Eigen::Vector3d, kNumFeet> plus;
    for (int leg = 0; leg < kNumFeet; ++leg) plus[leg] = probe.foot_jacobian[leg] * v;
    foot_jacobians(*model_, probe, integrate(q, v, -eps));
    for (int leg = 0; leg < kNumFeet; ++leg) {
      const Eigen::Vector3d fd = (plus[leg] - probe.foot_jacobian[leg] * v) / (2.0 * eps);
      EXPECT_LT((fd - data.foot_jdot_v[leg]).norm(), 1e-5 * (1.0 + fd.norm()))
          << "trial " << trial << " leg " << leg << ": fd " << fd.transpose() << " analytic "
          << data.foot_jdot_v[leg].transpose();
      EXPECT_LT((data.foot_velocity[leg] - data.foot_jacobian[leg] * v).norm(), 1e-12);
    }
  }
}

TEST_F(ModelTest, MassMatrixIsSymmetricPositiveDefinite) {
  Data data(*model_);
  for (int trial = 0; trial < 50; ++trial) {
    const MassMatrix& m = crba(*model_, data, random_configuration());
    EXPECT_LT((m - m.transpose()).cwiseAbs().maxCoeff(), 1e-12);
    Eigen::SelfAdjointEigenSolver<MassMatrix> eig(m);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 1e-6) << "trial " << trial;
    EXPECT_NEAR(m(0, 0), model_->total_mass, 1e-9);
  }
}

// An independent check of M: the kinetic energy 1/2 v'Mv against the sum over bodies of
// 1/2 m |v_com|^2 + 1/2 w' I w, with each body's velocity taken by finite differences of its
// placement along q(t) = q (+) v t (so neither the CRBA nor any velocity recursion is involved).
TEST_F(ModelTest, MassMatrixGivesTheKineticEnergyOfTheBodies) {
  Data data(*model_), plus(*model_), minus(*model_);
  const double eps = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const ConfigVector q = random_configuration();
    const TangentVector v = random_tangent(2.0);
    const double t_crba = 0.5 * v.dot(crba(*model_, data, q) * v);
    forward_kinematics(*model_, plus, integrate(q, v, eps));
    forward_kinematics(*model_, minus, integrate(q, v, -eps));
    forward_kinematics(*model_, data, q);
    double t_bodies = 0.0;
    for (int i = 0; i < kNumBodies; ++i) {
      const BodyInertia& in = model_->inertia[i];
      const Eigen::Vector3d c = in.com();
      const Eigen::Vector3d vc = ((plus.o_r[i] * c + plus.o_p[i]) - (minus.o_r[i] * c + minus.o_p[i])) / (2.0 * eps);
      const Eigen::Matrix3d rdot = (plus.o_r[i] - minus.o_r[i]) / (2.0 * eps);
      const Eigen::Matrix3d w_hat = rdot * data.o_r[i].transpose();
      const Eigen::Vector3d w(w_hat(2, 1), w_hat(0, 2), w_hat(1, 0));
      const Eigen::Matrix3d i_world = data.o_r[i] * in.about_com() * data.o_r[i].transpose();
      t_bodies += 0.5 * in.mass * vc.squaredNorm() + 0.5 * w.dot(i_world * w);
    }
    EXPECT_NEAR(t_crba, t_bodies, 1e-6 * (1.0 + t_bodies)) << "trial " << trial;
  }
}

TEST_F(ModelTest, RneaEqualsMassMatrixTimesAccelerationPlusNonlinearEffects) {
  Data data(*model_);
  for (int trial = 0; trial < 50; ++trial) {
    const ConfigVector q = random_configuration();
    const TangentVector v = random_tangent(3.0), a = random_tangent(10.0);
    const TangentVector tau = rnea(*model_, data, q, v, a);
    const MassMatrix m = crba(*model_, data, q);
    const TangentVector h = nonlinear_effects(*model_, data, q, v);
    EXPECT_LT((tau - (m * a + h)).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
  }
}

// d/dt (1/2 v'Mv) along a motion with v-dot = 0 equals v'(C v): so v' M-dot v = 2 v' (h - g), the
// power form of the skew-symmetry of M-dot - 2C.
TEST_F(ModelTest, MassMatrixDerivativeSatisfiesPowerIdentity) {
  Data data(*model_);
  const double eps = 1e-6;
  for (int trial = 0; trial < 50; ++trial) {
    const ConfigVector q = random_configuration();
    const TangentVector v = random_tangent(3.0);
    const MassMatrix m_plus = crba(*model_, data, integrate(q, v, eps));
    const MassMatrix m_minus = crba(*model_, data, integrate(q, v, -eps));
    const double lhs = v.dot((m_plus - m_minus) / (2.0 * eps) * v);
    const TangentVector h = nonlinear_effects(*model_, data, q, v);
    const TangentVector g = generalized_gravity(*model_, data, q);
    const double rhs = 2.0 * v.dot(h - g);
    EXPECT_NEAR(lhs, rhs, 1e-5 * (1.0 + std::abs(rhs))) << "trial " << trial;
  }
}

// Gravity torques of the sagittal joints with HAA = 0 and the base level: planar statics from the
// URDF's own numbers (joint origins, link masses and centres of mass), without the model's
// spatial algebra. V = sum m g z, and for a rotation about +y a point at horizontal lever x from the
// axis has dz/dtheta = -x, so the generalized gravity is -g * sum(m x).
TEST_F(ModelTest, GravityTorquesMatchPlanarStatics) {
  Data data(*model_);
  const double gravity = 9.81;
  // World x of a point (x, z) of a frame rotated by theta about y.
  auto world_x = [](double theta, double x, double z) {
    return x * std::cos(theta) + z * std::sin(theta);
  };
  for (int leg = 0; leg < kNumFeet; ++leg) {
    const std::string name(core::kLegNames[leg]);
    const config::UrdfJoint* haa = urdf_->find_joint(name + "_HAA");
    const config::UrdfJoint* hfe = urdf_->find_joint(name + "_HFE");
    const config::UrdfJoint* kfe = urdf_->find_joint(name + "_KFE");
    ASSERT_TRUE(haa && hfe && kfe);
    for (const config::UrdfJoint* j : {haa, hfe, kfe}) {
      ASSERT_EQ(j->origin.rpy, (config::Vec3{0.0, 0.0, 0.0})) << "the hand computation assumes it";
    }
    ASSERT_EQ(hfe->axis, (config::Vec3{0.0, 1.0, 0.0}));
    ASSERT_EQ(kfe->axis, (config::Vec3{0.0, 1.0, 0.0}));
    // Mass and first moments (x, z) of the thigh in its frame, of shank plus foot in the shank's.
    double thigh_mx = 0.0, thigh_mz = 0.0;
    double lower_m = 0.0, lower_mx = 0.0, lower_mz = 0.0;
    for (const config::UrdfLink& link : urdf_->links) {
      if (!link.has_inertial) continue;
      const double m = link.inertial.mass;
      double x = link.inertial.origin.xyz[0], z = link.inertial.origin.xyz[2];
      if (link.name == name + "_THIGH") {
        thigh_mx += m * x;
        thigh_mz += m * z;
      } else if (link.name == name + "_SHANK" || link.name == name + "_FOOT") {
        if (link.name == name + "_FOOT") {  // hangs from the shank by one fixed joint
          for (const config::UrdfJoint& j : urdf_->joints) {
            if (j.child != link.name) continue;
            ASSERT_EQ(j.parent, name + "_SHANK");
            ASSERT_EQ(j.origin.rpy, (config::Vec3{0.0, 0.0, 0.0}));
            x += j.origin.xyz[0];
            z += j.origin.xyz[2];
          }
        }
        lower_m += m;
        lower_mx += m * x;
        lower_mz += m * z;
      }
    }
    const double sign = leg < 2 ? 1.0 : -1.0;
    const double q_hfe = 0.6 * sign, q_kfe = -1.1 * sign;
    ConfigVector q = neutral_configuration();
    q[7 + 3 * leg + 1] = q_hfe;
    q[7 + 3 * leg + 2] = q_kfe;
    const TangentVector& g = generalized_gravity(*model_, data, q);

    const double lower_x = world_x(q_hfe + q_kfe, lower_mx, lower_mz);
    EXPECT_NEAR(g[6 + 3 * leg + 2], -gravity * lower_x, 1e-9) << name << "_KFE";
    const double knee_x = world_x(q_hfe, kfe->origin.xyz[0], kfe->origin.xyz[2]);
    const double hfe_mx = world_x(q_hfe, thigh_mx, thigh_mz) + lower_m * knee_x + lower_x;
    EXPECT_NEAR(g[6 + 3 * leg + 1], -gravity * hfe_mx, 1e-9) << name << "_HFE";
  }
  // The base carries the whole weight: its vertical force row is m g, its horizontal rows zero.
  const TangentVector& g = generalized_gravity(*model_, data, neutral_configuration());
  EXPECT_NEAR(g[2], model_->total_mass * gravity, 1e-9);
  EXPECT_NEAR(g[0], 0.0, 1e-12);
  EXPECT_NEAR(g[1], 0.0, 1e-12);
}

TEST_F(ModelTest, CompositeInertiaMatchesCentreOfMassAndMassMatrix) {
  Data data(*model_);
  const ConfigVector q = random_configuration();
  const SingleRigidBody body = composite_inertia(*model_, data, q);
  EXPECT_NEAR(body.mass, model_->total_mass, 1e-12);
  const Eigen::Vector3d com = center_of_mass(*model_, data, q);
  EXPECT_LT((base_rotation(q) * body.com_in_base + q.head<3>() - com).norm(), 1e-12);
  // The base block of M is the composite inertia about the base origin.
  const MassMatrix& m = crba(*model_, data, q);
  const Eigen::Vector3d c = body.com_in_base;
  Eigen::Matrix3d sc;
  sc << 0, -c.z(), c.y(), c.z(), 0, -c.x(), -c.y(), c.x(), 0;
  const Eigen::Matrix3d about_origin = body.inertia_about_com - body.mass * sc * sc;
  EXPECT_LT((m.block<3, 3>(3, 3) - about_origin).cwiseAbs().maxCoeff(), 1e-10);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(body.inertia_about_com);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
}

TEST_F(ModelTest, StandingConfigurationPutsTheFeetOnTheGround) {
  Data data(*model_);
  JointVector joints;
  joints << 0.0, 0.6, -1.1, 0.0, 0.6, -1.1, 0.0, -0.6, 1.1, 0.0, -0.6, 1.1;
  const ConfigVector q = standing_configuration(*model_, joints);
  foot_jacobians(*model_, data, q);
  double lowest = 1e9;
  for (int leg = 0; leg < kNumFeet; ++leg) {
    EXPECT_GT(model_->foot_radius[leg], 0.0);
    lowest = std::min(lowest, data.foot_position[leg].z() - model_->foot_radius[leg]);
  }
  EXPECT_NEAR(lowest, 0.0, 1e-12);
  EXPECT_GT(q[2], 0.3);
}

TEST_F(ModelTest, AlgorithmsDoNotAllocate) {
  ASSERT_TRUE(core::allocation_hooks_linked());
  Data data(*model_);
  const ConfigVector q = random_configuration();
  const TangentVector v = random_tangent(1.0), a = random_tangent(1.0);
  core::AllocationScope scope;
  forward_kinematics(*model_, data, q);
  foot_jacobians(*model_, data, q);
  foot_kinematics(*model_, data, q, v);
  rnea(*model_, data, q, v, a);
  crba(*model_, data, q);
  nonlinear_effects(*model_, data, q, v);
  generalized_gravity(*model_, data, q);
  center_of_mass(*model_, data, q);
  composite_inertia(*model_, data, q);
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace stride::model
