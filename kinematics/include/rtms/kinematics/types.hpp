#pragma once
// Fixed-size linear-algebra types shared by the kinematics and everything above it.
// Everything here is stack-allocated; none of it ever touches the heap.

#include <Eigen/Core>
#include <array>

namespace rtms::kinematics {

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

/// Number of joints of the slave arm and of the Touch's angle vector.
inline constexpr int kJoints = 6;
using JointVec = Vec6;

/// A rigid transform: rotation R and origin p of a child frame, expressed in its parent.
struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
};

}  // namespace rtms::kinematics
