#include "rtms/kinematics/hp3j.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace rtms::kinematics {
namespace {

// The chain is evaluated on the columns (x, y, z) of each ⁰Rᵢ: right-multiplying by
// the signed permutation Aᵢ only relabels and negates columns, and Rz(q) mixes two
// of them, so each step costs a dozen multiply-adds instead of a 3×3 product.
struct Columns {
  Vec3 x, y, z, p;
};

// Rotate the (x, y) column pair about z by the angle with cosine c and sine s.
inline void spin(Columns& f, const Vec3& a, const Vec3& b, const Vec3& z, double c,
                 double s) noexcept {
  f.x = c * a + s * b;
  f.y = c * b - s * a;
  f.z = z;
}

struct Chain {
  std::array<Columns, 8> f;
};

inline void evaluate(const Hp3jConfig& k, const JointVec& q, Chain& ch) noexcept {
  double s[6];
  double c[6];
  for (int i = 0; i < 6; ++i) {
    s[i] = std::sin(q[i]);
    c[i] = std::cos(q[i]);
  }
  auto& f = ch.f;
  f[0] = {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(), Vec3::Zero()};
  // ⁰T₁: A = I, origin [0, 0, d1].
  spin(f[1], f[0].x, f[0].y, f[0].z, c[0], s[0]);
  f[1].p = Vec3(0.0, 0.0, k.d1_m);
  // ¹T₂: A columns (z, x, y) of the parent; origin 0.
  spin(f[2], f[1].z, f[1].x, f[1].y, c[1], s[1]);
  f[2].p = f[1].p;
  // ²T₃: A = I, origin [a2, 0, 0].
  spin(f[3], f[2].x, f[2].y, f[2].z, c[2], s[2]);
  f[3].p = f[2].p + k.a2_m * f[2].x;
  // ³T₄: A columns (x, −z, y); origin [a3, d4, 0].
  spin(f[4], f[3].x, -f[3].z, f[3].y, c[3], s[3]);
  f[4].p = f[3].p + k.a3_m * f[3].x + k.d4_m * f[3].y;
  // ⁴T₅: A columns (x, z, −y); origin 0.
  spin(f[5], f[4].x, f[4].z, -f[4].y, c[4], s[4]);
  f[5].p = f[4].p;
  // ⁵T₆: A columns (x, −z, y); origin 0.
  spin(f[6], f[5].x, -f[5].z, f[5].y, c[5], s[5]);
  f[6].p = f[5].p;
  // ⁶T₇: constant [0 0 1; 0 −1 0; 1 0 0], origin [0, 0, a7].
  f[7].x = f[6].z;
  f[7].y = -f[6].y;
  f[7].z = f[6].x;
  f[7].p = f[6].p + k.a7_m * f[6].z;
}

inline Pose to_pose(const Columns& f) noexcept {
  Pose out;
  out.R.col(0) = f.x;
  out.R.col(1) = f.y;
  out.R.col(2) = f.z;
  out.p = f.p;
  return out;
}

}  // namespace

Pose Hp3j::local_transform(int i, double q_rad) const noexcept {
  const double c = std::cos(q_rad);
  const double s = std::sin(q_rad);
  Pose t;
  switch (i) {
    case 0:
      t.R << c, -s, 0, s, c, 0, 0, 0, 1;
      t.p = Vec3(0, 0, config_.d1_m);
      break;
    case 1:
      t.R << s, c, 0, 0, 0, 1, c, -s, 0;
      break;
    case 2:
      t.R << c, -s, 0, s, c, 0, 0, 0, 1;
      t.p = Vec3(config_.a2_m, 0, 0);
      break;
    case 3:
      t.R << c, -s, 0, 0, 0, 1, -s, -c, 0;
      t.p = Vec3(config_.a3_m, config_.d4_m, 0);
      break;
    case 4:
      t.R << c, -s, 0, 0, 0, -1, s, c, 0;
      break;
    case 5:
      t.R << c, -s, 0, 0, 0, 1, -s, -c, 0;
      break;
    default:
      t.R << 0, 0, 1, 0, -1, 0, 1, 0, 0;
      t.p = Vec3(0, 0, config_.a7_m);
      break;
  }
  return t;
}

void Hp3j::frames(const JointVec& q_rad, Hp3jFrames& out) const noexcept {
  Chain ch;
  evaluate(config_, q_rad, ch);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = to_pose(ch.f[i]);
}

Pose Hp3j::fk(const JointVec& q_rad) const noexcept {
  Chain ch;
  evaluate(config_, q_rad, ch);
  return to_pose(ch.f[7]);
}

Pose Hp3j::fk_position_jacobian(const JointVec& q_rad, Mat3& J) const noexcept {
  Chain ch;
  evaluate(config_, q_rad, ch);
  const Vec3& p7 = ch.f[7].p;
  // Joint i turns about zᵢ through pᵢ, so ∂p₇/∂qᵢ = zᵢ × (p₇ − pᵢ).
  for (int i = 0; i < 3; ++i) {
    const auto& fi = ch.f[static_cast<std::size_t>(i + 1)];
    J.col(i) = fi.z.cross(p7 - fi.p);
  }
  return to_pose(ch.f[7]);
}

Pose Hp3j::fk_geometric_jacobian(const JointVec& q_rad, Mat6& J) const noexcept {
  Chain ch;
  evaluate(config_, q_rad, ch);
  const Vec3& p7 = ch.f[7].p;
  for (int i = 0; i < 6; ++i) {
    const auto& fi = ch.f[static_cast<std::size_t>(i + 1)];
    J.block<3, 1>(0, i) = fi.z.cross(p7 - fi.p);
    J.block<3, 1>(3, i) = fi.z;
  }
  return to_pose(ch.f[7]);
}

}  // namespace rtms::kinematics
