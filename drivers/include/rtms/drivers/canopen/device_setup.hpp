#pragma once
// What the start-ups of the CiA 402 drives and the CiA 406 encoders have in common,
// built on NodeStartup (startup.hpp):
// - identity: 0x1000 (device type: the profile in its low word), 0x1018 (vendor id,
//   product code, revision, serial), 0x1008/0x1009/0x100A (device name, hardware and
//   software versions, segmented SDO), checked against the profile and the config's
//   expected values, and logged;
// - PDO set-up that any device accepts: the COB-ID by read-modify-write (bit 30 "no
//   RTR" stays as the device reports it), the remap in CiA 301's order (invalid, count 0,
//   entries, count, valid), and, when the device refuses the remap, its own fixed
//   mapping read back and used if it carries the objects needed;
// - the PDOs rtms does not use switched off (bit 31 of their COB-IDs set, read back), so
//   a device's factory PDOs (Elmo ships RPDO2/TPDO2 valid, encoders send a TPDO2 on every
//   SYNC) cannot put traffic on the bus the budget does not count;
// - the messages a failed start-up leaves in the driver log.

#include <cstdint>
#include <optional>

#include "rtms/drivers/canopen/pdo.hpp"
#include "rtms/drivers/canopen/startup.hpp"
#include "rtms/drivers/driver_log.hpp"

namespace rtms::drivers::canopen {

/// CiA 301 communication objects the start-ups read and write.
namespace od301 {
inline constexpr std::uint16_t kDeviceType = 0x1000;  ///< low word: the device profile
inline constexpr std::uint16_t kDeviceName = 0x1008;
inline constexpr std::uint16_t kHardwareVersion = 0x1009;
inline constexpr std::uint16_t kSoftwareVersion = 0x100A;
inline constexpr std::uint16_t kCyclePeriod = 0x1006;        ///< µs
inline constexpr std::uint16_t kConsumerHeartbeat = 0x1016;  ///< sub 1: node << 16 | ms
/// Error behaviour, sub 1: the NMT state a communication error (the heartbeat consumer's
/// timeout, bus-off) sends the device to: 0 pre-operational, 1 no change, 2 stopped.
inline constexpr std::uint16_t kErrorBehaviour = 0x1029;
inline constexpr std::uint16_t kProducerHeartbeat = 0x1017;  ///< ms
inline constexpr std::uint16_t kIdentity = 0x1018;  ///< 1 vendor, 2 product, 3 rev, 4 serial
inline constexpr std::uint16_t kRpdo1Communication = 0x1400;  ///< 1 COB-ID, 2 type, 5 deadline ms
inline constexpr std::uint16_t kRpdo1Mapping = 0x1600;
inline constexpr std::uint16_t kTpdo1Communication = 0x1800;  ///< 1 COB-ID, 2 type
inline constexpr std::uint16_t kTpdo1Mapping = 0x1A00;
/// PDOs 1…4 of the pre-defined connection set: RPDOn at 0x1400 + n − 1, TPDOn at 0x1800 + n − 1.
inline constexpr std::uint8_t kPdosPerDirection = 4;
/// Transmission type 1: a TPDO on every SYNC; for an RPDO, act on the next SYNC.
inline constexpr std::uint8_t kSynchronousEverySync = 1;
inline constexpr std::uint16_t kProfileDrive = 402;    ///< CiA 402, in 0x1000's low word
inline constexpr std::uint16_t kProfileEncoder = 406;  ///< CiA 406
}  // namespace od301

/// The identity the config expects; an absent value is not checked.
struct ExpectedIdentity {
  std::optional<std::uint32_t> vendor_id;
  std::optional<std::uint32_t> product_code;
  std::optional<std::uint32_t> revision;
};

/// The NodeStartup slots the shared steps use; a driver's own reads start at kFirstFree.
namespace slot {
inline constexpr std::uint8_t kDeviceType = 0;
inline constexpr std::uint8_t kVendorId = 1;
inline constexpr std::uint8_t kProductCode = 2;
inline constexpr std::uint8_t kRevision = 3;
inline constexpr std::uint8_t kSerial = 4;
inline constexpr std::uint8_t kFirstFree = 5;
inline constexpr std::uint8_t kTextName = 0;
inline constexpr std::uint8_t kTextHardware = 1;
inline constexpr std::uint8_t kTextSoftware = 2;
/// A fixed mapping read back takes 9 slots: the count and 8 mapping words.
inline constexpr std::uint8_t kMappingSlots = 9;
}  // namespace slot

/// Appends the identity reads (0x1000, 0x1018:1…4, the three texts). Set-up.
void add_identity_reads(NodeStartup& st);
/// The profile in 0x1000 and the config's expected values. rt-safe.
[[nodiscard]] CheckResult check_identity(const NodeStartup& st, std::uint16_t profile,
                                         const ExpectedIdentity& expected) noexcept;
/// "CiA 402 device "name", hardware …, software …, vendor 0x…, product 0x…, revision
/// 0x…, serial 0x…". rt-safe.
void describe_identity(LogLine& line, const NodeStartup& st);

struct PdoSetup {
  std::uint16_t communication = 0;  ///< 0x1400 or 0x1800
  std::uint16_t mapping = 0;        ///< 0x1600 or 0x1A00
  std::uint32_t cob_id = 0;
  const PdoLayout* layout = nullptr;  ///< the mapping rtms wants
  /// Tried when the device refuses an entry of `layout` (e.g. an encoder that cannot map
  /// its alarms): a smaller mapping with what is needed. Null: none.
  const PdoLayout* fallback = nullptr;
  std::uint8_t transmission_type = od301::kSynchronousEverySync;
  /// An RPDO's 0x1400:05 (0: not written). Optional: a drive without the object (Elmo,
  /// Kollmorgen AKD2G, Trinamic) skips it, and the driver says what guards it then.
  std::uint16_t deadline_ms = 0;
  std::uint8_t slot_base = 0;  ///< where a fixed mapping is read to (kMappingSlots slots)
  std::uint8_t check_tag = 0;  ///< the driver's check of a fixed mapping
};
/// Where a PDO's set-up steps are, to tell afterwards which mapping the device took.
struct PdoSteps {
  std::size_t clear = 0;         ///< count 0: its refusal means the mapping is fixed
  std::size_t wanted_first = 0;  ///< the wanted entries and count
  std::size_t wanted_last = 0;
  std::size_t fallback_first = 0;  ///< the fallback's (empty range without one)
  std::size_t fallback_last = 0;
  std::size_t deadline = kNoStep;  ///< 0x1400:05's write (kNoStep: none)
  static constexpr std::size_t kNoStep = NodeStartup::kMaxSteps;
};
enum class PdoMapping : std::uint8_t { kWanted, kFallback, kFixed };
/// Appends one PDO's set-up. Set-up.
PdoSteps add_pdo_setup(NodeStartup& st, const PdoSetup& p);
/// Appends the switch-off of every RPDO and TPDO of 1…4 but those below `rpdos_used` and
/// `tpdos_used` (1: PDO1 kept): bit 31 set by read-modify-write, then read back. A device
/// without one of them skips it. Set-up.
void add_unused_pdos_off(NodeStartup& st, std::uint8_t rpdos_used, std::uint8_t tpdos_used);
/// Which mapping a finished start-up left on the device. rt-safe.
[[nodiscard]] PdoMapping mapping_in_use(const NodeStartup& st, const PdoSteps& steps) noexcept;
/// The fixed mapping a start-up read back into slot_base…, if it is a valid layout.
/// rt-safe.
[[nodiscard]] std::optional<PdoLayout> read_back_mapping(const NodeStartup& st,
                                                         std::uint8_t slot_base) noexcept;
/// The failure of a fixed mapping that lacks `missing` (a mapping word's index:sub).
[[nodiscard]] CheckResult mapping_lacks(const NodeStartup& st, const PdoSetup& p,
                                        const PdoEntry& missing) noexcept;
/// A device that took the remap (its count 0 written) but refused an entry, of the wanted
/// mapping and of the fallback if there is one: a kMappingRefused failure naming the
/// entry (expected: its mapping word, sub: its place) and the abort (the fallback's, when
/// both were refused). Its mapping is then empty, not the device's own, so "its own
/// mapping lacks the statusword" would mislead. pass() when no entry was refused or the
/// device refused the remap as a whole (a fixed mapping: mapping_lacks judges it).
/// rt-safe.
[[nodiscard]] CheckResult mapping_refused(const NodeStartup& st, const PdoSetup& p,
                                          const PdoSteps& steps) noexcept;

/// The object's name for messages ("vendor id", "motor rated torque"), or "".
[[nodiscard]] std::string_view object_name(std::uint16_t index, std::uint8_t sub) noexcept;
/// Why a start-up failed, with the step's object and the SDO abort's CiA 301 name, or
/// the check's expected and found values. rt-safe.
void describe_startup_failure(LogLine& line, const NodeStartup& st);
/// A boot-up that did not come: "no boot-up within N ms, NMT reset again (retry k of
/// n)". rt-safe.
void describe_boot_retry(LogLine& line, const NodeStartup& st, std::int64_t boot_timeout_ns,
                         std::uint32_t retries);

}  // namespace rtms::drivers::canopen
