#pragma once
// An Orocos KDL chain of the HP3J, written straight from the seed's frame table
// (docs/study.md) without using rtms's kinematics: the independent reference that the
// tests and the benchmark compare rtms against. Test/benchmark dependency only.

#include <kdl/chain.hpp>

#include "rtms/kinematics/hp3j.hpp"

namespace rtms::testing {

KDL::Chain make_kdl_hp3j(const kinematics::Hp3jConfig& config = {});

}  // namespace rtms::testing
