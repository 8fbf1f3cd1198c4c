#pragma once
// A whole CAN rig in one process, on a virtual clock: six simulated CiA 402 drives, six
// simulated CiA 406 encoders (reading their drive's motor angle through the gear), the in-process
// bus, and the two real drivers on one shared CANopen bus — cycled the way the rt
// thread cycles them:
//
//   t = k · period:        encoder.read()  → servo.command()      (the master)
//   t + response delay:    every fake device steps                (the rig's answer)
//
// The master's view of the bus goes through a RecordingTransport, so a test can write
// the session as a candump log (the golden test does).

#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include "rtms/drivers/can/candump.hpp"
#include "rtms/drivers/can/replay.hpp"
#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/drivers/driver_log.hpp"
#include "rtms/rt/alloc_guard.hpp"
#include "rtms/rt/clock.hpp"
#include "rtms/sim/inproc_bus.hpp"
#include "rtms/sim/sim_cia402.hpp"
#include "rtms/sim/sim_cia406.hpp"

namespace rtms::drivers::testing {

/// A wall-clock-like start (the time of can-utils' example line), µs-aligned so a
/// candump log at 6 decimals holds every stamp exactly.
inline constexpr std::int64_t kRigStartNs = 1'436'509'052'249'713'000;
inline constexpr std::int64_t kRigPeriodNs = rt::kNsPerMs;

using canopen::SimCia402Drive;
using canopen::SimCia406Encoder;

/// Forwards to a transport owned elsewhere (a CanopenBus owns its transport; the tests
/// keep the endpoint).
class BorrowedTransport final : public can::Transport {
 public:
  explicit BorrowedTransport(can::Transport& t) : t_(t) {}
  can::SendResult send(const can::CanFrame& f) noexcept override { return t_.send(f); }
  bool receive(can::TimedFrame& out) noexcept override { return t_.receive(out); }
  void set_filters(std::span<const can::CanFilter> f) override { t_.set_filters(f); }
  [[nodiscard]] can::TransportCounters counters() const noexcept override { return t_.counters(); }
  [[nodiscard]] bool fd_capable() const noexcept override { return t_.fd_capable(); }
  [[nodiscard]] std::string_view name() const noexcept override { return t_.name(); }

 private:
  can::Transport& t_;
};

inline canopen::Cia402Config rig_servo_config() {
  canopen::Cia402Config c;
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    c.scale[i].counts_per_rev = 131072;
    c.scale[i].gear_ratio = 50;
    c.scale[i].rated_torque_nm = 0.64;
    c.scale[i].direction = (i % 2 == 0) ? 1.0 : -1.0;
  }
  return c;
}

inline canopen::Cia406Config rig_encoder_config() {
  canopen::Cia406Config c;
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    c.scale[i].counts_per_rev = 262144;
    c.scale[i].gear_ratio = 1;
    c.scale[i].direction = (i % 2 == 0) ? 1.0 : -1.0;
  }
  return c;
}

/// Every line the drivers logged since the last call (test side: allocates).
inline std::vector<std::string> drain(DriverLog& log) {
  std::vector<std::string> lines;
  LogLine line;
  while (log.pop(line)) lines.emplace_back(line.text());
  return lines;
}

/// Whether one of `lines` has every one of `parts`.
inline bool any_line(const std::vector<std::string>& lines, const std::vector<std::string>& parts) {
  for (const auto& l : lines) {
    bool all = true;
    for (const auto& p : parts) all = all && l.find(p) != std::string::npos;
    if (all) return true;
  }
  return false;
}

struct RigOptions {
  bool servo = true;
  bool encoders = true;
  canopen::Cia402Config servo_config = rig_servo_config();
  canopen::Cia406Config encoder_config = rig_encoder_config();
  canopen::BusConfig bus_config{};
  std::int64_t response_delay_ns = 200 * rt::kNsPerUs;
};

/// The drives alone on the bus (the encoders' start-ups out of the way).
inline RigOptions drives_only() {
  RigOptions o;
  o.encoders = false;
  return o;
}

class CanRig {
 public:
  explicit CanRig(const RigOptions& o = {})
      : options_(o),
        clock_(kRigStartNs),
        bus_(clock_),
        master_ep_(bus_.add_endpoint("can0")),
        recorder_(master_ep_, clock_) {
    for (std::size_t i = 0; i < canopen::kAxes; ++i) {
      SimCia402Drive::Plant plant;
      plant.rated_torque_nm = o.servo_config.scale[i].rated_torque_nm;
      plant.counts_per_rev = o.servo_config.scale[i].counts_per_rev;
      auto& ep = bus_.add_endpoint("drive" + std::to_string(i + 1));
      drives_[i] = std::make_unique<SimCia402Drive>(ep, clock_, o.servo_config.node_ids[i], plant);
      auto& eep = bus_.add_endpoint("encoder" + std::to_string(i + 1));
      const canopen::EncoderScale es = o.encoder_config.scale[i];
      const double gear = o.servo_config.scale[i].gear_ratio;
      const double dir = o.servo_config.scale[i].direction;
      SimCia402Drive* d = drives_[i].get();
      // The encoder sits on the joint: joint angle = direction · motor angle / gear.
      encoders_[i] = std::make_unique<SimCia406Encoder>(
          eep, clock_, o.encoder_config.node_ids[i],
          [d, es, gear, dir] { return es.raw(dir * d->motor_angle_rad() / gear); });
    }
    canopen_ = std::make_shared<canopen::CanopenBus>(std::make_unique<BorrowedTransport>(recorder_),
                                                     clock_, o.bus_config);
    if (o.encoders) encoder_ = std::make_unique<canopen::Cia406Encoder>(canopen_, o.encoder_config);
    if (o.servo) servo_ = std::make_unique<canopen::Cia402Servo>(canopen_, o.servo_config);
  }

  /// One loop cycle with `torque_nm` commanded; with `guard`, the master's calls (and
  /// only they) run with it armed.
  void cycle(const JointVec& torque_nm = JointVec::Zero(), rt::AllocGuard* guard = nullptr) {
    clock_.advance_to_ns(next_cycle_ns_);
    if (guard != nullptr) guard->arm();
    master_calls(torque_nm);
    if (guard != nullptr) guard->disarm();
    drain_recording();
    clock_.advance_ns(options_.response_delay_ns);
    step_devices();
    next_cycle_ns_ += period_ns_;
    ++cycles_;
  }
  /// The master's half of a cycle (for tests that arm the allocation guard around it).
  void master_calls(const JointVec& torque_nm) {
    // As the slave's cycle: the cycle-start hook first (the SYNC in cycle_start placement).
    if (encoder_) encoder_->cycle_start();
    if (servo_) servo_->cycle_start();
    if (encoder_) read_status_ = encoder_->read(reading_);
    if (servo_) command_status_ = servo_->command(torque_nm);
  }
  void step_devices() {
    for (auto& d : drives_) d->step();
    for (auto& e : encoders_) e->step();
  }
  /// The master stalls for `ns` (an overrun): the devices run on, stepped every period.
  void stall(std::int64_t ns) {
    const std::int64_t end = next_cycle_ns_ + ns;
    while (next_cycle_ns_ < end) {
      clock_.advance_to_ns(next_cycle_ns_ + options_.response_delay_ns);
      step_devices();
      next_cycle_ns_ += period_ns_;
    }
  }
  /// Cycles until `done` (true) or `max_cycles` (false).
  bool run_until(const std::function<bool()>& done, int max_cycles,
                 const std::function<JointVec()>& torque = {}) {
    for (int k = 0; k < max_cycles; ++k) {
      if (done()) return true;
      cycle(torque ? torque() : JointVec::Zero());
    }
    return done();
  }
  void run(int cycles, const JointVec& torque_nm = JointVec::Zero()) {
    for (int k = 0; k < cycles; ++k) cycle(torque_nm);
  }
  /// Both drivers through their start-ups.
  bool start_up(int max_cycles = 400) {
    return run_until([this] { return started(); }, max_cycles);
  }
  [[nodiscard]] bool started() const {
    if (servo_ && !servo_->started()) return false;
    if (encoder_)
      for (std::size_t i = 0; i < canopen::kEncoders; ++i)
        if (!encoder_->encoder(i).running) return false;
    return true;
  }
  /// Start-up, then enable() until every axis is in operation.
  bool enable(int max_cycles = 100) {
    if (!start_up()) return false;
    servo_->enable();
    return run_until([this] { return servo_->status().enabled; }, max_cycles);
  }

  void set_period_ns(std::int64_t p) { period_ns_ = p; }
  void set_response_delay_ns(std::int64_t d) { options_.response_delay_ns = d; }
  /// Records the master's view of the bus as candump lines into `out` from now on.
  void record_to(std::ostream& out) { writer_ = std::make_unique<can::CandumpWriter>(out, "can0"); }

  rt::VirtualClock& clock() { return clock_; }
  can::InProcessBus& bus() { return bus_; }
  can::InProcessEndpoint& master_endpoint() { return master_ep_; }
  canopen::CanopenBus& canopen() { return *canopen_; }
  std::shared_ptr<canopen::CanopenBus> canopen_ptr() { return canopen_; }
  canopen::Cia402Servo& servo() { return *servo_; }
  canopen::Cia406Encoder& encoder() { return *encoder_; }
  SimCia402Drive& drive(std::size_t i) { return *drives_[i]; }
  SimCia406Encoder& encoder_device(std::size_t i) { return *encoders_[i]; }
  [[nodiscard]] IoStatus command_status() const { return command_status_; }
  [[nodiscard]] IoStatus read_status() const { return read_status_; }
  [[nodiscard]] const JointReading& reading() const { return reading_; }
  [[nodiscard]] long cycles() const { return cycles_; }
  [[nodiscard]] std::int64_t next_cycle_ns() const { return next_cycle_ns_; }

 private:
  void drain_recording() {
    can::RecordedFrame r;
    while (recorder_.pop(r))
      if (writer_) writer_->write(r.t_ns, r.frame);
  }

  RigOptions options_;
  rt::VirtualClock clock_;
  can::InProcessBus bus_;
  can::InProcessEndpoint& master_ep_;
  can::RecordingTransport recorder_;
  std::array<std::unique_ptr<SimCia402Drive>, canopen::kAxes> drives_;
  std::array<std::unique_ptr<SimCia406Encoder>, canopen::kEncoders> encoders_;
  std::shared_ptr<canopen::CanopenBus> canopen_;
  std::unique_ptr<canopen::Cia406Encoder> encoder_;
  std::unique_ptr<canopen::Cia402Servo> servo_;
  std::unique_ptr<can::CandumpWriter> writer_;
  JointReading reading_{};
  IoStatus command_status_ = IoStatus::kDown;
  IoStatus read_status_ = IoStatus::kDown;
  std::int64_t next_cycle_ns_ = kRigStartNs;
  std::int64_t period_ns_ = kRigPeriodNs;
  long cycles_ = 0;
};

}  // namespace rtms::drivers::testing
