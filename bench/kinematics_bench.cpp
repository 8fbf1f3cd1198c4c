// HP3J kinematics against Orocos KDL on the same 1,024 seeded random poses.

#include <benchmark/benchmark.h>

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include "kdl_hp3j.hpp"
#include "random_poses.hpp"
#include "rtms/kinematics/hp3j.hpp"

namespace {

using rtms::kinematics::Hp3j;
using rtms::kinematics::JointVec;
using rtms::kinematics::Mat3;
using rtms::kinematics::Pose;

constexpr std::size_t kPoses = 1024;  // power of two: the index wraps with a mask

const std::vector<JointVec>& poses() {
  static const std::vector<JointVec> p = rtms::testing::random_hp3j_poses(kPoses, 42);
  return p;
}

const std::vector<KDL::JntArray>& kdl_poses() {
  static const std::vector<KDL::JntArray> p = [] {
    std::vector<KDL::JntArray> out;
    for (const auto& q : poses()) {
      KDL::JntArray a(6);
      for (unsigned i = 0; i < 6; ++i) a(i) = q[static_cast<int>(i)];
      out.push_back(a);
    }
    return out;
  }();
  return p;
}

void BM_Hp3jFk(benchmark::State& state) {
  const Hp3j arm;
  const auto& q = poses();
  std::size_t i = 0;
  for (auto _ : state) {
    Pose t = arm.fk(q[i++ & (kPoses - 1)]);
    benchmark::DoNotOptimize(t);
  }
}
BENCHMARK(BM_Hp3jFk);

void BM_Hp3jFkJac(benchmark::State& state) {
  const Hp3j arm;
  const auto& q = poses();
  std::size_t i = 0;
  Mat3 J;
  for (auto _ : state) {
    Pose t = arm.fk_position_jacobian(q[i++ & (kPoses - 1)], J);
    benchmark::DoNotOptimize(t);
    benchmark::DoNotOptimize(J);
  }
}
BENCHMARK(BM_Hp3jFkJac);

void BM_KdlFk(benchmark::State& state) {
  const KDL::Chain chain = rtms::testing::make_kdl_hp3j();
  KDL::ChainFkSolverPos_recursive fk(chain);
  const auto& q = kdl_poses();
  KDL::Frame f;
  std::size_t i = 0;
  for (auto _ : state) {
    fk.JntToCart(q[i++ & (kPoses - 1)], f);
    benchmark::DoNotOptimize(f);
  }
}
BENCHMARK(BM_KdlFk);

void BM_KdlFkJac(benchmark::State& state) {
  const KDL::Chain chain = rtms::testing::make_kdl_hp3j();
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac(chain);
  const auto& q = kdl_poses();
  KDL::Frame f;
  KDL::Jacobian J(6);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& qi = q[i++ & (kPoses - 1)];
    fk.JntToCart(qi, f);
    jac.JntToJac(qi, J);
    benchmark::DoNotOptimize(f);
    benchmark::DoNotOptimize(J.data);
  }
}
BENCHMARK(BM_KdlFkJac);

}  // namespace
