#include "rtms/kinematics/frames.hpp"

#include <Eigen/LU>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace rtms::kinematics {

std::string FrameRotation::check(const Mat3& R, double tolerance) {
  if (!R.allFinite()) return "the rotation has a non-finite entry";
  const double err = (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff();
  std::ostringstream msg;
  if (err > tolerance) {
    msg << "the rotation is not orthonormal: max |RᵀR − I| = " << err << " > " << tolerance;
    return msg.str();
  }
  const double det = R.determinant();
  if (std::abs(det - 1.0) > tolerance) {
    msg << "the rotation has det = " << det << " (a reflection); a proper rotation has det +1";
    return msg.str();
  }
  return {};
}

FrameRotation FrameRotation::make(const Mat3& R, double tolerance) {
  if (std::string why = check(R, tolerance); !why.empty()) throw std::invalid_argument(why);
  return FrameRotation(R);
}

}  // namespace rtms::kinematics
