#pragma once
// Test-only CiA 402 drive on the in-process bus: the drive state machine on the
// controlwords CiA 402 Table 28 defines, cyclic synchronous torque (mode 10) into a
// one-mass plant, and fault injection (faults with and without EMCY, a drive that stays
// in fault or clears itself, a refused mode, an ignored controlword).

#include <vector>

#include "fake_canopen_node.hpp"
#include "rtms/drivers/can/cia402.hpp"

namespace rtms::drivers::testing {

/// A CiA 402 drive in cyclic synchronous torque mode with a one-mass plant behind it.
class FakeCia402Drive final : public FakeCanopenNode {
 public:
  struct Plant {
    double inertia_kgm2 = 2e-4;  ///< motor side
    double damping_nms = 1e-3;   ///< viscous, motor side
    double rated_torque_nm = 0.64;
    double counts_per_rev = 131072.0;
  };
  FakeCia402Drive(can::Transport& endpoint, const rt::Clock& clock, std::uint8_t node, Plant plant);

  [[nodiscard]] canopen::DriveState drive_state() const noexcept { return state_; }
  [[nodiscard]] std::int16_t applied_permille() const noexcept { return applied_permille_; }
  [[nodiscard]] double motor_angle_rad() const noexcept { return theta_rad_; }
  void set_motor_angle_rad(double theta) noexcept { theta_rad_ = theta; }
  [[nodiscard]] std::uint16_t controlword() const;
  /// Every controlword the drive acted on, in order, without repeats.
  [[nodiscard]] const std::vector<std::uint16_t>& controlword_history() const {
    return cw_history_;
  }

  /// A fault: fault reaction, then fault; with `emcy`, an EMCY with `code` first.
  void inject_fault(std::uint16_t code, bool emcy = true);
  /// A reset edge does not clear the fault.
  void set_stay_in_fault(bool on) noexcept { stay_in_fault_ = on; }
  /// The drive leaves fault by itself after `syncs` SYNCs (0: never).
  void set_auto_clear_fault(int syncs) noexcept { auto_clear_after_ = syncs; }
  /// 0x6061 never shows mode 10.
  void set_refuse_mode(bool on) noexcept { refuse_mode_ = on; }
  /// 0x6061 shows the new mode only after this many reads.
  void set_mode_delay_reads(int n) noexcept { mode_delay_reads_ = n; }
  /// The drive ignores controlwords (stuck in its state).
  void set_ignore_controlword(bool on) noexcept { ignore_cw_ = on; }
  /// Leaves operation enabled by itself (e.g. safe torque off), without a fault.
  void drop_out_of_operation() noexcept { state_ = canopen::DriveState::kSwitchOnDisabled; }

 protected:
  void on_sync(std::int64_t now_ns) override;
  void on_written(std::uint16_t index, std::uint8_t sub, std::uint32_t value) override;
  void on_read(std::uint16_t index, std::uint8_t sub) override;
  void on_master_lost() override;
  void on_rpdo_deadline() override;
  void on_step(std::int64_t now_ns) override;

 private:
  void run_state_machine(std::uint16_t cw);
  void publish();

  Plant plant_;
  canopen::DriveState state_ = canopen::DriveState::kSwitchOnDisabled;
  std::uint16_t prev_cw_ = 0;
  std::vector<std::uint16_t> cw_history_;
  bool stay_in_fault_ = false;
  int auto_clear_after_ = 0;
  int syncs_in_fault_ = 0;
  bool refuse_mode_ = false;
  int mode_delay_reads_ = 0;
  int mode_reads_ = 0;
  bool ignore_cw_ = false;
  std::int16_t applied_permille_ = 0;
  double theta_rad_ = 0.0;
  double omega_rad_s_ = 0.0;
  std::int64_t last_sync_ns_ = -1;
};

}  // namespace rtms::drivers::testing
