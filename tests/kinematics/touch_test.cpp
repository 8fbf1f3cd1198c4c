// Touch kinematics against central finite differences; the frame rotation's checks.

#include "rtms/kinematics/touch.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <numbers>
#include <random>

#include "rtms/kinematics/frames.hpp"
#include "rtms/kinematics/limits.hpp"

namespace rtms::kinematics {
namespace {

Vec3 random_touch_pose(std::mt19937_64& rng) {
  Vec3 m;
  for (int i = 0; i < 3; ++i) {
    const auto& r = kTouchRangeDeg[static_cast<std::size_t>(i)];
    m[i] = std::uniform_real_distribution<double>(r.lower_deg, r.upper_deg)(rng) *
           std::numbers::pi / 180.0;
  }
  return m;
}

TEST(Touch, HomePose) {
  const Touch touch;
  const Vec3 p = touch.position(Vec3::Zero());
  // Upper arm horizontal toward the operator, forearm hanging down.
  EXPECT_NEAR(p.x(), 0.0, 1e-15);
  EXPECT_NEAR(p.y(), -0.13335, 1e-15);
  EXPECT_NEAR(p.z(), 0.13335, 1e-15);
}

TEST(Touch, JacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(7);
  for (int variant = 0; variant < 2; ++variant) {
    TouchConfig k;
    if (variant == 1) {  // signs and offsets enter through the chain rule
      k.joint_sign = {-1.0, 1.0, -1.0};
      k.joint_offset_rad = {0.1, -0.2, 0.3};
      k.l1_m = 0.14;
    }
    const Touch touch(k);
    constexpr double h = 1e-6;
    for (int n = 0; n < 10'000; ++n) {
      const Vec3 m = random_touch_pose(rng);
      Mat3 J;
      const Vec3 p = touch.position_jacobian(m, J);
      ASSERT_LE((p - touch.position(m)).norm(), 0.0);
      for (int j = 0; j < 3; ++j) {
        Vec3 mp = m;
        Vec3 mm = m;
        mp[j] += h;
        mm[j] -= h;
        const Vec3 fd = (touch.position(mp) - touch.position(mm)) / (2 * h);
        ASSERT_LE((fd - J.col(j)).cwiseAbs().maxCoeff(), 1e-7) << "column " << j;
      }
    }
  }
}

TEST(Touch, LinkLengthsComeFromConfig) {
  TouchConfig k;
  k.l1_m = 0.2;
  k.l2_m = 0.1;
  const Vec3 p = Touch(k).position(Vec3::Zero());
  EXPECT_NEAR(p.y(), -0.1, 1e-15);
  EXPECT_NEAR(p.z(), 0.2, 1e-15);
}

TEST(FrameRotation, DefaultIsProperAndMapsSlaveForwardAwayFromOperator) {
  const FrameRotation R;
  EXPECT_TRUE(FrameRotation::check(R.matrix()).empty());
  EXPECT_LE((R.to_master(Vec3::UnitX()) - Vec3(0, 0, -1)).norm(), 0.0);
  EXPECT_LE((R.to_master(Vec3::UnitZ()) - Vec3(0, 1, 0)).norm(), 0.0);
  EXPECT_LE((R.to_slave(R.to_master(Vec3(1, 2, 3))) - Vec3(1, 2, 3)).norm(), 1e-15);
}

TEST(FrameRotation, RejectsReflectionsAndNonOrthonormal) {
  Mat3 reflection = Mat3::Identity();
  reflection(2, 2) = -1.0;
  EXPECT_THROW(FrameRotation::make(reflection), std::invalid_argument);
  EXPECT_NE(FrameRotation::check(reflection).find("det"), std::string::npos);
  Mat3 scaled = 1.01 * Mat3::Identity();
  EXPECT_NE(FrameRotation::check(scaled).find("orthonormal"), std::string::npos);
  Mat3 nan = Mat3::Identity();
  nan(0, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(FrameRotation::make(nan), std::invalid_argument);
  const Mat3 turn = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  EXPECT_NO_THROW(FrameRotation::make(turn));
}

}  // namespace
}  // namespace rtms::kinematics
