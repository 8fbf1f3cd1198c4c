#pragma once
// The virtual rig's devices on the MuJoCo arm (transport: sim of the cia402 and cia406
// drivers; used by the registry's CANopen factories). The rig is built from the drivers' own
// parameters — node ids, counts per revolution, gear ratios, directions, offsets, rated torques —
// so it is the rig the config describes; it therefore cannot find a wrong gear ratio or sign in
// that config, only what the bus and the CANopen start-up do with it.
//
//   drive i (SimCia402Drive) ── JointLoad ──┐
//                                            ├─ ArmStepper: once per cycle, when the drives
//   encoder i (SimCia406Encoder) ← arm q ────┘  of every bus have handled their SYNC, one
//                                               mj_step with their torques (joint i's
//                                               brake closing, holding after its
//                                               brake_engage_ms, when drive i is neither in
//                                               operation enabled nor in quick stop
//                                               active, or its 0x60FE sets the brake)
//
// The drives may sit on several buses (the servo's per-axis interfaces), each bus with
// its own SYNC and its own clock following the loop's. The arm steps when every drives'
// bus has handled the cycle's SYNC, so each step takes every drive's torque of that
// cycle whichever bus carries it; a bus whose SYNC does not come (off, or its master
// stalled) holds no step back for more than a cycle: a bus's second SYNC before the
// others' steps the arm with the torques it has.
//
// Joint torque = direction · gear_ratio · motor torque (the drive's ‰ of 0x6076);
// motor angle = direction · gear_ratio · q + offset (in rad of motor), reported by the
// drive in counts; the encoder reports EncoderScale::raw(q).
//
// A drive or encoder whose config carries an EDS (Cia402Config::eds, Cia406Config::eds) is
// built from it (sim_cia402.hpp, sim_cia406.hpp): the vendor's dictionary, the model's
// behaviour. Such an encoder turns with the joint as EncoderScale says (its shaft at
// direction · gear_ratio · q plus offset_counts / counts_per_rev revolutions) and counts
// by its own 0x6000/0x6001/0x6501 — so a config whose counts_per_rev is not the device's
// reads a wrong angle, as on a rig. What a file leaves without a value and a given device
// reports (Elmo's 0x6502) is SimEdsOverrides'.

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/cia406.hpp"
#include "rtms/sim/factories.hpp"
#include "rtms/sim/sim_arm.hpp"
#include "rtms/sim/sim_cia402.hpp"
#include "rtms/sim/virtual_bus.hpp"

namespace rtms::drivers::detail {

class ArmStepper;

/// One drive's load: one joint of the arm.
class JointLoad final : public canopen::DriveLoad {
 public:
  JointLoad() = default;
  JointLoad(ArmStepper* stepper, std::size_t joint, const canopen::AxisScale& scale) noexcept
      : stepper_(stepper), joint_(joint), scale_(scale) {}
  void command(double motor_torque_nm, bool powered, bool brake_closed) noexcept override;
  [[nodiscard]] double motor_angle_rad() const noexcept override;

 private:
  ArmStepper* stepper_ = nullptr;
  std::size_t joint_ = 0;
  canopen::AxisScale scale_{};
};

/// Steps the arm once per cycle with the six drives' torques (see the header), and
/// injects the drive fault (the bus-off is the bus's own: VirtualBusConfig).
class ArmStepper final {
 public:
  ArmStepper(std::shared_ptr<SimArm> arm, const canopen::Cia402Config& c,
             DriveFaultInjection faults);
  ArmStepper(const ArmStepper&) = delete;
  ArmStepper& operator=(const ArmStepper&) = delete;
  /// Takes `bus`'s SYNCs into the step (each bus that carries drives, once). Set-up.
  void listen(can::VirtualBus& bus);
  /// The SYNC of the `tap`th bus listened to was handled by its devices. rt-safe.
  void on_sync(std::size_t tap) noexcept;
  /// Arm steps taken so far.
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }
  void set_torque(std::size_t joint, double nm, bool powered, bool brake_closed = false) noexcept;
  [[nodiscard]] const SimArm& arm() const noexcept { return *arm_; }
  void set_drive(std::size_t axis, canopen::SimCia402Drive* d) noexcept { drives_[axis] = d; }
  JointLoad& load(std::size_t axis) noexcept { return loads_[axis]; }

 private:
  struct Tap final : can::SyncListener {
    ArmStepper* stepper = nullptr;
    std::size_t index = 0;
    void after_sync() noexcept override { stepper->on_sync(index); }
  };
  void step() noexcept;

  std::shared_ptr<SimArm> arm_;
  std::array<Tap, canopen::kAxes> taps_{};
  std::size_t tap_count_ = 0;
  std::uint32_t synced_ = 0;  ///< bit k: tap k's SYNC handled since the last step
  std::uint64_t steps_ = 0;
  DriveFaultInjection faults_;
  std::array<JointLoad, canopen::kAxes> loads_{};
  std::array<canopen::SimCia402Drive*, canopen::kAxes> drives_{};
  JointVec torque_nm_ = JointVec::Zero();
  std::uint32_t braked_ = 0x3F;
  std::uint32_t closing_ = 0;  ///< bit i: drive i powered, its brake commanded closed
  bool fault_injected_ = false;
};

/// The simulated drives' own speed loop (their quick stop's), on the joint side: a
/// drive's factory P loop by default, not tuned for the arm (gravity drags the ramp and
/// the hold at its end); a PI loop tuned for the arm with speed_integral_ms > 0.
struct VirtualDriveTuning {
  JointVec speed_gain_nms = JointVec::Constant(20.0);  ///< N·m per rad/s at the joint
  JointVec speed_integral_ms = JointVec::Zero();
};

/// A value a device built from an EDS reports where its file gives none.
struct SimDefault {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;
};
/// The SimDefaults of every drive, and of every encoder, built from an EDS.
struct SimEdsOverrides {
  std::vector<SimDefault> drives;
  std::vector<SimDefault> encoders;
};

/// Puts drive i on buses[i] (the same bus for drives that share one), all acting on
/// `arm`; the stepper is kept alive by the buses' owner (returned). Set-up.
std::shared_ptr<ArmStepper> add_virtual_drives(
    const std::array<can::VirtualBus*, canopen::kAxes>& buses, std::shared_ptr<SimArm> arm,
    const canopen::Cia402Config& c, const DriveFaultInjection& faults,
    const VirtualDriveTuning& tuning = {}, const SimEdsOverrides& overrides = {});
/// The six drives on one bus.
std::shared_ptr<ArmStepper> add_virtual_drives(can::VirtualBus& bus, std::shared_ptr<SimArm> arm,
                                               const canopen::Cia402Config& c,
                                               const DriveFaultInjection& faults,
                                               const VirtualDriveTuning& tuning = {},
                                               const SimEdsOverrides& overrides = {});
/// Puts six encoders on `bus` reading `arm`. Set-up.
void add_virtual_encoders(can::VirtualBus& bus, std::shared_ptr<SimArm> arm,
                          const canopen::Cia406Config& c, const SimEdsOverrides& overrides = {});

}  // namespace rtms::drivers::detail
