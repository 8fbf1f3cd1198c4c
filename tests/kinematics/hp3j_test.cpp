// HP3J forward kinematics and Jacobians against the seed's sanity value, central
// finite differences and an independent Orocos KDL chain.

#include "rtms/kinematics/hp3j.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/LU>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include "kdl_hp3j.hpp"
#include "random_poses.hpp"

namespace rtms::kinematics {
namespace {

constexpr std::size_t kPoses = 10'000;
constexpr std::uint64_t kSeed = 20261212;

TEST(Hp3j, ZeroPoseMatchesSeedSanityValue) {
  const Hp3j arm;
  const Pose tool = arm.fk(JointVec::Zero());
  EXPECT_NEAR(tool.p.x(), 0.4015, 1e-12);
  EXPECT_NEAR(tool.p.y(), 0.0, 1e-12);
  EXPECT_NEAR(tool.p.z(), 0.58, 1e-12);
  EXPECT_LE((tool.R - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Hp3j, FramesAreTheProductOfTheLocalTransforms) {
  const Hp3j arm;
  for (const auto& q : testing::random_hp3j_poses(200, kSeed)) {
    Hp3jFrames frames;
    arm.frames(q, frames);
    Pose acc;
    EXPECT_LE((frames[0].R - Mat3::Identity()).cwiseAbs().maxCoeff(), 0.0);
    for (int i = 0; i < 7; ++i) {
      const Pose t = arm.local_transform(i, i < 6 ? q[i] : 0.0);
      acc.p = acc.p + acc.R * t.p;
      acc.R = acc.R * t.R;
      const Pose& f = frames[static_cast<std::size_t>(i + 1)];
      ASSERT_LE((f.R - acc.R).cwiseAbs().maxCoeff(), 1e-12) << "frame " << i + 1;
      ASSERT_LE((f.p - acc.p).cwiseAbs().maxCoeff(), 1e-12) << "frame " << i + 1;
    }
  }
}

TEST(Hp3j, RotationIsProperOverRandomPoses) {
  const Hp3j arm;
  for (const auto& q : testing::random_hp3j_poses(kPoses, kSeed)) {
    const Pose tool = arm.fk(q);
    ASSERT_LE((tool.R.transpose() * tool.R - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    ASSERT_NEAR(tool.R.determinant(), 1.0, 1e-12);
  }
}

TEST(Hp3j, PositionJacobianMatchesCentralDifferences) {
  const Hp3j arm;
  constexpr double h = 1e-6;  // central-difference error ~ h²·|p'''| ≈ 1e-13 m/rad
  double worst = 0.0;
  for (const auto& q : testing::random_hp3j_poses(kPoses, kSeed)) {
    Mat3 J;
    const Pose tool = arm.fk_position_jacobian(q, J);
    ASSERT_LE((tool.p - arm.fk(q).p).norm(), 0.0);
    for (int j = 0; j < 3; ++j) {
      JointVec qp = q;
      JointVec qm = q;
      qp[j] += h;
      qm[j] -= h;
      const Vec3 fd = (arm.fk(qp).p - arm.fk(qm).p) / (2 * h);
      const double err = (fd - J.col(j)).cwiseAbs().maxCoeff();
      worst = std::max(worst, err);
      ASSERT_LE(err, 1e-7) << "column " << j;
    }
  }
  RecordProperty("worst_fd_error", ::testing::PrintToString(worst));
  std::printf("worst_fd_error = %.3e\n", worst);
}

TEST(Hp3j, GeometricJacobianMatchesCentralDifferences) {
  const Hp3j arm;
  constexpr double h = 1e-6;
  for (const auto& q : testing::random_hp3j_poses(1'000, kSeed + 1)) {
    Mat6 J;
    const Pose tool = arm.fk_geometric_jacobian(q, J);
    for (int j = 0; j < 6; ++j) {
      JointVec qp = q;
      JointVec qm = q;
      qp[j] += h;
      qm[j] -= h;
      const Pose a = arm.fk(qp);
      const Pose b = arm.fk(qm);
      const Vec3 v = (a.p - b.p) / (2 * h);
      // Angular velocity from Ṙ Rᵀ = [ω]×.
      const Mat3 W = ((a.R - b.R) / (2 * h)) * tool.R.transpose();
      const Vec3 w(W(2, 1), W(0, 2), W(1, 0));
      ASSERT_LE((v - J.block<3, 1>(0, j)).cwiseAbs().maxCoeff(), 1e-7) << "column " << j;
      ASSERT_LE((w - J.block<3, 1>(3, j)).cwiseAbs().maxCoeff(), 1e-7) << "column " << j;
    }
  }
}

TEST(Hp3j, AgreesWithKdl) {
  const Hp3j arm;
  const KDL::Chain chain = testing::make_kdl_hp3j();
  ASSERT_EQ(chain.getNrOfJoints(), 6u);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac(chain);
  KDL::JntArray qk(6);
  KDL::Frame frame;
  KDL::Jacobian jk(6);
  double worst = 0.0;
  for (const auto& q : testing::random_hp3j_poses(kPoses, kSeed)) {
    for (unsigned i = 0; i < 6; ++i) qk(i) = q[static_cast<int>(i)];
    ASSERT_GE(fk.JntToCart(qk, frame), 0);
    ASSERT_GE(jac.JntToJac(qk, jk), 0);
    Mat6 J;
    Mat3 Jp;
    const Pose tool = arm.fk_geometric_jacobian(q, J);
    (void)arm.fk_position_jacobian(q, Jp);
    for (int r = 0; r < 3; ++r) {
      worst = std::max(worst, std::abs(tool.p[r] - frame.p(r)));
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(tool.R(r, c) - frame.M(r, c)));
    }
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c)
        worst = std::max(
            worst, std::abs(J(r, c) - jk(static_cast<unsigned>(r), static_cast<unsigned>(c))));
    ASSERT_LE((Jp - J.block<3, 3>(0, 0)).cwiseAbs().maxCoeff(), 1e-15);
    ASSERT_LE(worst, 1e-12);
  }
  RecordProperty("worst_kdl_difference", ::testing::PrintToString(worst));
  std::printf("worst_kdl_difference = %.3e\n", worst);
}

TEST(Hp3j, LinkLengthsComeFromConfig) {
  Hp3jConfig k;
  k.a7_m = 0.2;
  k.d1_m = 0.3;
  const Pose tool = Hp3j(k).fk(JointVec::Zero());
  EXPECT_NEAR(tool.p.x(), k.d4_m + k.a7_m, 1e-12);
  EXPECT_NEAR(tool.p.z(), k.d1_m + k.a2_m + k.a3_m, 1e-12);
  // KDL built from the same config agrees too.
  const KDL::Chain chain = testing::make_kdl_hp3j(k);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::JntArray qk(6);
  KDL::Frame frame;
  ASSERT_GE(fk.JntToCart(qk, frame), 0);
  EXPECT_NEAR(frame.p.x(), tool.p.x(), 1e-12);
  EXPECT_NEAR(frame.p.z(), tool.p.z(), 1e-12);
}

}  // namespace
}  // namespace rtms::kinematics
