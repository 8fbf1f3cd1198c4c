#include "rtms/sim/virtual_rig.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "rtms/sim/sim_cia406.hpp"

namespace rtms::drivers::detail {

namespace {

// Real devices take a while to boot, each its own; spreading the boot-ups spreads the
// start-ups and so the heartbeats, which otherwise all fall into one cycle.
constexpr std::int64_t kBootBaseNs = 20 * rt::kNsPerMs;
constexpr std::int64_t kBootStepNs = 7 * rt::kNsPerMs;

}  // namespace

void JointLoad::command(double motor_torque_nm, bool powered, bool brake_closed) noexcept {
  stepper_->set_torque(joint_, scale_.direction * scale_.gear_ratio * motor_torque_nm, powered,
                       brake_closed);
}

double JointLoad::motor_angle_rad() const noexcept {
  const double q = stepper_->arm().q_rad()[static_cast<Eigen::Index>(joint_)];
  return static_cast<double>(scale_.offset_counts) * 2.0 * std::numbers::pi /
             scale_.counts_per_rev +
         scale_.direction * scale_.gear_ratio * q;
}

ArmStepper::ArmStepper(std::shared_ptr<SimArm> arm, const canopen::Cia402Config& c,
                       DriveFaultInjection faults)
    : arm_(std::move(arm)), faults_(faults) {
  for (std::size_t i = 0; i < canopen::kAxes; ++i) loads_[i] = JointLoad(this, i, c.scale[i]);
}

void ArmStepper::set_torque(std::size_t joint, double nm, bool powered,
                            bool brake_closed) noexcept {
  const auto j = static_cast<Eigen::Index>(joint);
  torque_nm_[j] = powered ? nm : 0.0;
  const std::uint32_t bit = 1U << joint;
  braked_ = powered ? (braked_ & ~bit) : (braked_ | bit);
  closing_ = powered && brake_closed ? (closing_ | bit) : (closing_ & ~bit);
}

void ArmStepper::listen(can::VirtualBus& bus) {
  Tap& t = taps_.at(tap_count_);
  t.stepper = this;
  t.index = tap_count_++;
  bus.set_sync_listener(&t);
}

void ArmStepper::on_sync(std::size_t tap) noexcept {
  const std::uint32_t bit = 1U << tap;
  if ((synced_ & bit) != 0) step();  // another bus's SYNC did not come: step without it
  synced_ |= bit;
  if (synced_ == (1U << tap_count_) - 1) step();
}

void ArmStepper::step() noexcept {
  synced_ = 0;
  ++steps_;
  arm_->step(torque_nm_, braked_, closing_);
  const double t = arm_->time_s();
  if (faults_.at_s > 0.0 && !fault_injected_ && t >= faults_.at_s) {
    fault_injected_ = true;
    canopen::SimCia402Drive* d = drives_[static_cast<std::size_t>(faults_.axis - 1)];
    if (d != nullptr) {
      d->set_stay_in_fault(faults_.persists);
      d->inject_fault(faults_.code, true);
    }
  }
}

std::shared_ptr<ArmStepper> add_virtual_drives(
    const std::array<can::VirtualBus*, canopen::kAxes>& buses, std::shared_ptr<SimArm> arm,
    const canopen::Cia402Config& c, const DriveFaultInjection& faults,
    const VirtualDriveTuning& tuning, const SimEdsOverrides& overrides) {
  auto stepper = std::make_shared<ArmStepper>(std::move(arm), c, faults);
  for (std::size_t i = 0; i < canopen::kAxes; ++i) {
    can::VirtualBus& bus = *buses[i];
    canopen::SimCia402Drive::Plant plant;
    plant.rated_torque_nm = c.scale[i].rated_torque_nm;
    plant.counts_per_rev = c.scale[i].counts_per_rev;
    const double g = c.scale[i].gear_ratio;
    const auto k = static_cast<Eigen::Index>(i);
    plant.speed_gain_nms = tuning.speed_gain_nms[k] / (g * g);
    plant.speed_integral_s = tuning.speed_integral_ms[k] / 1000.0;
    const std::string name = "drive" + std::to_string(i + 1);
    auto& d = c.eds[i]
                  ? bus.add_device<canopen::SimCia402Drive>(name, c.node_ids[i], plant, *c.eds[i])
                  : bus.add_device<canopen::SimCia402Drive>(name, c.node_ids[i], plant);
    if (c.eds[i])
      for (const SimDefault& o : overrides.drives) d.set_default(o.index, o.sub, o.value);
    d.attach_load(&stepper->load(i));
    d.set_boot_delay_ns(kBootBaseNs + static_cast<std::int64_t>(i) * kBootStepNs);
    stepper->set_drive(i, &d);
    if (std::find(buses.begin(), buses.begin() + static_cast<std::ptrdiff_t>(i), buses[i]) ==
        buses.begin() + static_cast<std::ptrdiff_t>(i))
      stepper->listen(bus);
  }
  return stepper;
}

std::shared_ptr<ArmStepper> add_virtual_drives(can::VirtualBus& bus, std::shared_ptr<SimArm> arm,
                                               const canopen::Cia402Config& c,
                                               const DriveFaultInjection& faults,
                                               const VirtualDriveTuning& tuning,
                                               const SimEdsOverrides& overrides) {
  std::array<can::VirtualBus*, canopen::kAxes> all{};
  all.fill(&bus);
  return add_virtual_drives(all, std::move(arm), c, faults, tuning, overrides);
}

void add_virtual_encoders(can::VirtualBus& bus, std::shared_ptr<SimArm> arm,
                          const canopen::Cia406Config& c, const SimEdsOverrides& overrides) {
  for (std::size_t i = 0; i < canopen::kEncoders; ++i) {
    const canopen::EncoderScale scale = c.scale[i];
    const auto joint = static_cast<Eigen::Index>(i);
    const std::string name = "encoder" + std::to_string(i + 1);
    // From an EDS: the shaft's revolutions, which the encoder counts by its own resolution.
    auto turns = [arm, scale, joint] {
      return scale.direction * scale.gear_ratio * arm->q_rad()[joint] / (2.0 * std::numbers::pi) +
             static_cast<double>(scale.offset_counts) / scale.counts_per_rev;
    };
    auto& e = c.eds[i] ? bus.add_device<canopen::SimCia406Encoder>(name, c.node_ids[i],
                                                                   std::move(turns), *c.eds[i])
                       : bus.add_device<canopen::SimCia406Encoder>(
                             name, c.node_ids[i],
                             [arm, scale, joint] { return scale.raw(arm->q_rad()[joint]); });
    if (c.eds[i])
      for (const SimDefault& o : overrides.encoders) e.set_default(o.index, o.sub, o.value);
    // After the drives' (add_virtual_drives), so no two nodes boot together.
    e.set_boot_delay_ns(kBootBaseNs + static_cast<std::int64_t>(6 + i) * kBootStepNs +
                        3 * rt::kNsPerMs);
  }
}

}  // namespace rtms::drivers::detail
