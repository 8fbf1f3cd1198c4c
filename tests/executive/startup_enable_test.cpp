// startup.enable (config/src/schema.cpp): auto enables the drives once every driver is
// ready; manual holds READY — torque zero, the drives not enabled, the wait announced —
// until the operator's enable (request_start: the console's `enable`, SIGUSR2).

#include <gtest/gtest.h>

#include "slave_harness.hpp"

namespace rtms::executive::testing {
namespace {

bool any_enable(const RecordingServo& servo) { return servo.enables > 0; }

bool has_line(const std::vector<std::string>& lines, const std::string& part) {
  for (const auto& l : lines)
    if (l.find(part) != std::string::npos) return true;
  return false;
}

TEST(StartupEnable, AutoEnablesOnceReady) {
  const auto track = still_track(start_pose());
  Slave s(sim_config({"startup.enable=auto"}), &track);
  EXPECT_TRUE(s.run_until(SupervisorState::kRunning));
  EXPECT_TRUE(any_enable(*s.servo));
}

TEST(StartupEnable, ManualWaitsInReadyForTheOperatorsEnable) {
  const auto track = still_track(start_pose());
  Slave s(sim_config({"startup.enable=manual"}), &track);
  ASSERT_TRUE(s.run_until(SupervisorState::kReady));
  s.exec->run(2000);
  EXPECT_EQ(s.exec->supervisor().state(), SupervisorState::kReady) << "2 s: still waiting";
  EXPECT_TRUE(s.exec->waiting_for_enable());
  EXPECT_FALSE(any_enable(*s.servo)) << "nothing enabled while waiting";
  for (const auto& u : s.servo->commands) ASSERT_TRUE(u.isZero(0.0));
  const auto lines = s.exec->drain_log(s.clock.now_ns());
  EXPECT_TRUE(has_line(lines, "READY: waiting for the operator's enable (startup.enable: manual)"));
  EXPECT_FALSE(has_line(s.exec->drain_log(s.clock.now_ns()), "waiting for the operator's enable"))
      << "said once";

  s.exec->request_start();
  EXPECT_TRUE(s.run_until(SupervisorState::kRunning, 2000));
  EXPECT_FALSE(s.exec->waiting_for_enable());
  EXPECT_TRUE(any_enable(*s.servo));
}

TEST(StartupEnable, AnUnknownValueIsRefused) {
  EXPECT_THROW(sim_config({"startup.enable=later"}), config::ConfigErrors);
}

}  // namespace
}  // namespace rtms::executive::testing
