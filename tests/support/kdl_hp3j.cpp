#include "kdl_hp3j.hpp"

#include <kdl/frames.hpp>
#include <kdl/joint.hpp>
#include <kdl/segment.hpp>

namespace rtms::testing {

KDL::Chain make_kdl_hp3j(const kinematics::Hp3jConfig& k) {
  using KDL::Frame;
  using KDL::Joint;
  using KDL::Rotation;
  using KDL::Segment;
  using KDL::Vector;
  // Each seed transform ⁱT_{i+1}(q) = [Aᵢ·Rz(q), p]: KDL's segment pose is
  // joint(q)·tip, so the constant part of the next transform becomes this segment's tip.
  // Rotation(...) takes its nine entries row by row.
  KDL::Chain chain;
  chain.addSegment(Segment("base", Joint(Joint::None), Frame(Vector(0, 0, k.d1_m))));
  chain.addSegment(Segment("s", Joint(Joint::RotZ), Frame(Rotation(0, 1, 0, 0, 0, 1, 1, 0, 0))));
  chain.addSegment(Segment("l", Joint(Joint::RotZ), Frame(Vector(k.a2_m, 0, 0))));
  chain.addSegment(Segment("u", Joint(Joint::RotZ),
                           Frame(Rotation(1, 0, 0, 0, 0, 1, 0, -1, 0), Vector(k.a3_m, k.d4_m, 0))));
  chain.addSegment(Segment("r", Joint(Joint::RotZ), Frame(Rotation(1, 0, 0, 0, 0, -1, 0, 1, 0))));
  chain.addSegment(Segment("b", Joint(Joint::RotZ), Frame(Rotation(1, 0, 0, 0, 0, 1, 0, -1, 0))));
  chain.addSegment(Segment("t", Joint(Joint::RotZ),
                           Frame(Rotation(0, 0, 1, 0, -1, 0, 1, 0, 0), Vector(0, 0, k.a7_m))));
  return chain;
}

}  // namespace rtms::testing
