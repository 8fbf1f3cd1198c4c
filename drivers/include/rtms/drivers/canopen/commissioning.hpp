#pragma once
// Commissioning a CANopen rig before its loop is ever closed (docs/can-canopen.md,
// "Bringing up an unknown drive"):
//
// - the bring-up (Bringup): every node reset (NMT reset communication), its boot-up
//   awaited (boot timeout, the reset again a bounded number of times), its identity read
//   (0x1000, 0x1018, the name and versions) and, for each object the drivers' start-up
//   would write or check, the value the node has now. Only SDO uploads and NMT resets go
//   out: no NMT start, so no PDO and no controlword reaches a drive — nothing enables;
// - the jog (Jog): one axis enabled alone, at the small torque limit the start-up wrote
//   to 0x6072, for a short time; its drive's position (0x6064, through the servo's gear,
//   direction and counts) must move as its joint encoder does, or the axis is refused
//   with both readings (judge_direction); with the brake test, the brake is commanded
//   closed first (0x60FE:2 and :1 bit 0) and no motion is allowed (judge_brake).
//
// Neither runs in the rt loop: they are the operator's tools on the main thread, which
// calls step() about once a millisecond.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/cia402.hpp"
#include "rtms/drivers/canopen/sdo.hpp"
#include "rtms/drivers/canopen/startup.hpp"
#include "rtms/drivers/interfaces.hpp"

namespace rtms::drivers::canopen {

/// One node the bring-up visits.
struct BringupNode {
  std::shared_ptr<CanopenBus> bus;
  std::string interface;  ///< "can0", for the lines
  std::uint8_t node = 1;
  std::string label;          ///< "cia402 axis 1"
  std::vector<SdoStep> plan;  ///< its driver's start-up (plan_of)
};
/// A driver's start-up steps, in order (NodeStartup::step_at).
[[nodiscard]] std::vector<SdoStep> plan_of(const NodeStartup& st);

/// What a node answered to one upload.
struct ObjectRead {
  enum class Result : std::uint8_t { kValue, kAbsent, kAborted, kTimedOut };
  Result result = Result::kTimedOut;
  std::uint32_t value = 0;
  std::uint32_t abort_code = 0;
  std::string text;  ///< a text object's contents
};

struct NodeScan {
  bool booted = false;
  std::uint32_t resets = 0;  ///< NMT resets sent (1 + the retries)
  std::int64_t boot_ms = 0;  ///< from the first reset to the boot-up
  ObjectRead device_type, vendor, product, revision, serial, name, hardware, software;
  /// One per plan step (absent kValue for a step that reads nothing: a check, a jump).
  std::vector<std::optional<ObjectRead>> before;
};

struct BringupOptions {
  std::int64_t boot_timeout_ns = 10 * rt::kNsPerS;
  std::uint32_t boot_retries = 2;
  std::int64_t sdo_timeout_ns = 100 * rt::kNsPerMs;
};

class Bringup {
 public:
  using Progress = std::function<void(const std::string&)>;
  /// Attaches every node to its bus (throws as CanopenBus::attach does). Set-up.
  Bringup(std::vector<BringupNode> nodes, const rt::Clock& clock, BringupOptions options,
          Progress progress);
  ~Bringup();
  Bringup(const Bringup&) = delete;
  Bringup& operator=(const Bringup&) = delete;

  /// One step (main thread, about every ms): polls the buses, advances the boot wait and
  /// the uploads. True once every node is scanned or given up on.
  bool step();
  [[nodiscard]] const std::vector<NodeScan>& scans() const noexcept { return scans_; }
  [[nodiscard]] const std::vector<BringupNode>& nodes() const noexcept { return nodes_; }
  /// The nodes that never sent their boot-up, by index into nodes().
  [[nodiscard]] std::vector<std::size_t> silent_nodes() const;

 private:
  struct Sink;
  struct Upload {
    std::uint16_t index;
    std::uint8_t sub;
    ObjectRead* into;
  };
  void step_boot(std::size_t i, std::int64_t now);
  void step_scan(std::size_t i, std::int64_t now);
  void queue_uploads(std::size_t i);
  void on_frame(std::size_t i, const can::TimedFrame& f) noexcept;

  std::vector<BringupNode> nodes_;
  const rt::Clock& clock_;
  BringupOptions options_;
  Progress progress_;
  std::vector<NodeScan> scans_;
  std::vector<std::unique_ptr<Sink>> sinks_;
  enum class Phase : std::uint8_t { kReset, kWaitBoot, kScan, kDone, kSilent };
  struct State {
    Phase phase = Phase::kReset;
    std::int64_t deadline_ns = 0, first_reset_ns = -1;
    bool booted = false;
    SdoClient sdo;
    std::vector<Upload> uploads;
    std::size_t next = 0;
    bool out = false;
    std::optional<can::CanFrame> reply;
  };
  std::vector<State> states_;
};

/// The bring-up's listing of one node: identity, then each plan step with the value read
/// before it ("now …" or "not present").
[[nodiscard]] std::vector<std::string> describe_scan(const BringupNode& node, const NodeScan& scan);

// --- The jog and the brake test ------------------------------------------------------------

/// A verdict on what the drive's 0x6064 and the joint encoder did.
struct JogVerdict {
  bool ok = false;
  std::string message;            ///< both readings, and why
  std::int64_t drive_counts = 0;  ///< 0x6064's change
  double drive_joint_rad = 0.0;   ///< that change at the joint (gear, direction, counts)
  double encoder_rad = 0.0;       ///< the joint encoder's change
};

struct JogLimits {
  double min_motion_rad = 0.05 * 3.14159265358979 / 180.0;  ///< less: no motion to judge
  double ratio_tolerance = 0.25;  ///< drive/encoder must be within 1 ± this
  double brake_tolerance_rad = 0.05 * 3.14159265358979 / 180.0;  ///< most motion, brake closed
};

/// The direction check: both moved at least min_motion, the same way, by the configured
/// ratio (the servo's scale turns 0x6064 into the joint's angle). `axis` is 0-based.
[[nodiscard]] JogVerdict judge_direction(std::size_t axis, const AxisScale& scale,
                                         std::int64_t drive_counts, double encoder_rad,
                                         const JogLimits& limits);
/// The brake test: neither moved beyond brake_tolerance.
[[nodiscard]] JogVerdict judge_brake(std::size_t axis, const AxisScale& scale,
                                     std::int64_t drive_counts, double encoder_rad,
                                     const JogLimits& limits);

struct JogOptions {
  std::size_t axis = 0;     ///< 0-based
  int direction = 1;        ///< +1 or −1: the joint's way (the servo's direction applied)
  double duration_s = 0.5;  ///< torque on for at most this long
  double max_travel_rad = 5.0 * 3.14159265358979 / 180.0;  ///< torque off once moved this far
  std::int16_t torque_permille = 50;  ///< the target torque (0x6072 limits it too)
  bool brake_test = false;  ///< brake closed (0x60FE) before the torque, no motion allowed
  std::int64_t enable_step_timeout_ns = 2 * rt::kNsPerS;
  std::int64_t sdo_timeout_ns = 100 * rt::kNsPerMs;
  JogLimits limits{};
};

/// One axis enabled alone after the drives' start-up: the caller made the Cia402Servo
/// start the drives (PDOs mapped, 0x6072 at the jog's limit, NMT operational) and then
/// let it go (its nodes detached); the Jog attaches the six nodes, sends RPDO1 to each
/// (controlword 0 and no torque to the five others) and the SYNC, reads TPDO1, and the
/// encoder through `encoder`.
class Jog {
 public:
  Jog(std::shared_ptr<CanopenBus> bus, const std::array<std::uint8_t, kAxes>& nodes,
      const AxisScale& scale, Encoder& encoder, JogOptions options,
      std::function<void(const std::string&)> progress);
  ~Jog();
  Jog(const Jog&) = delete;
  Jog& operator=(const Jog&) = delete;
  /// One cycle (main thread, each ms). True once the verdict is in.
  bool step();
  [[nodiscard]] const JogVerdict& verdict() const noexcept { return verdict_; }

 private:
  struct Sink;
  enum class Phase : std::uint8_t { kWaitTpdo, kBrake, kEnable, kTorque, kDisable, kDone };
  void on_frame(std::size_t i, const can::TimedFrame& f) noexcept;
  void send_outputs();
  void step_brake(std::int64_t now);
  void step_enable(std::int64_t now);
  void finish(JogVerdict v);

  std::shared_ptr<CanopenBus> bus_;
  std::array<std::uint8_t, kAxes> nodes_;
  AxisScale scale_;
  Encoder& encoder_;
  JogOptions options_;
  std::function<void(const std::string&)> progress_;
  std::vector<std::unique_ptr<Sink>> sinks_;
  Phase phase_ = Phase::kWaitTpdo;
  std::array<std::uint16_t, kAxes> statusword_{};
  std::array<bool, kAxes> have_tpdo_{};
  std::int32_t position_ = 0;
  std::uint16_t controlword_ = cw::kDisableVoltage;
  std::int16_t torque_ = 0;
  SdoClient sdo_;
  int brake_step_ = 0;
  bool sdo_out_ = false;
  std::int64_t phase_start_ns_ = 0;
  DriveState seen_ = DriveState::kUnknown;
  std::int32_t start_counts_ = 0;
  double start_q_rad_ = 0.0;
  JointReading reading_{};
  std::optional<JogVerdict> pending_;
  JogVerdict verdict_;
};

}  // namespace rtms::drivers::canopen
