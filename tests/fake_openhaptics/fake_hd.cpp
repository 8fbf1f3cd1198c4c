#include <HD/hd.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "fake_hd_control.hpp"

namespace fake_hd {
namespace {
struct Scheduled {
  HDSchedulerCallback cb;
  void* data;
  HDSchedulerHandle handle;
};
std::vector<Scheduled>& scheduled() {
  static std::vector<Scheduled> s;
  return s;
}
HDErrorInfo& last_error() {
  static HDErrorInfo e{HD_SUCCESS, 0, 0};
  return e;
}
}  // namespace

State& state() {
  static State s;
  return s;
}

void reset() {
  state() = State{};
  scheduled().clear();
  last_error() = {HD_SUCCESS, 0, 0};
}

void tick() {
  if (!state().scheduler_running) return;
  auto copy = scheduled();
  for (const auto& s : copy)
    if (s.cb(s.data) == HD_CALLBACK_DONE) hdUnschedule(s.handle);
}

}  // namespace fake_hd

using fake_hd::state;

extern "C" {

HHD hdInitDevice(HDstring name) {
  state().calls.push_back(std::string("hdInitDevice:") + (name ? name : "default"));
  if (state().init_error) {
    fake_hd::last_error() = {state().init_error, 42, HD_INVALID_HANDLE};
    state().init_error = 0;
    return HD_INVALID_HANDLE;
  }
  state().initialised = true;
  return 1;
}
void hdDisableDevice(HHD) {
  state().calls.push_back("hdDisableDevice");
  state().initialised = false;
}
HDErrorInfo hdGetError(void) {
  const HDErrorInfo e = fake_hd::last_error();
  fake_hd::last_error() = {HD_SUCCESS, 0, 0};
  return e;
}
void hdEnable(HDenum cap) {
  state().calls.push_back("hdEnable:" + std::to_string(cap));
  if (cap == HD_FORCE_OUTPUT) state().force_enabled = true;
}
void hdDisable(HDenum cap) {
  state().calls.push_back("hdDisable:" + std::to_string(cap));
  if (cap == HD_FORCE_OUTPUT) state().force_enabled = false;
}
void hdBeginFrame(HHD) {}
void hdEndFrame(HHD) {
  if (state().frame_error) {
    fake_hd::last_error() = {state().frame_error, 7, 1};
    state().frame_error = 0;
  }
}
void hdGetDoublev(HDenum p, HDdouble* v) {
  if (p == HD_CURRENT_JOINT_ANGLES)
    std::copy(state().joint_angles.begin(), state().joint_angles.end(), v);
  if (p == HD_CURRENT_GIMBAL_ANGLES)
    std::copy(state().gimbal_angles.begin(), state().gimbal_angles.end(), v);
}
void hdGetIntegerv(HDenum p, HDint* v) {
  if (p == HD_CURRENT_BUTTONS) *v = state().buttons;
}
void hdSetDoublev(HDenum p, const HDdouble* v) {
  if (p == HD_CURRENT_FORCE) std::copy(v, v + 3, state().force.begin());
  if (p == HD_CURRENT_JOINT_TORQUE) std::copy(v, v + 3, state().joint_torque.begin());
}
HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void* data, HDushort) {
  static HDSchedulerHandle next = 1;
  state().calls.push_back("hdScheduleAsynchronous");
  fake_hd::scheduled().push_back({cb, data, next});
  return next++;
}
void hdUnschedule(HDSchedulerHandle h) {
  state().calls.push_back("hdUnschedule");
  auto& s = fake_hd::scheduled();
  s.erase(std::remove_if(s.begin(), s.end(), [h](const auto& x) { return x.handle == h; }),
          s.end());
}
void hdStartScheduler(void) {
  state().calls.push_back("hdStartScheduler");
  state().scheduler_running = true;
}
void hdStopScheduler(void) {
  state().calls.push_back("hdStopScheduler");
  state().scheduler_running = false;
}
void hdSetSchedulerRate(unsigned long rate) {
  state().calls.push_back("hdSetSchedulerRate:" + std::to_string(rate));
  state().scheduler_rate = rate;
}

}  // extern "C"
