#pragma once
// A node's start-up plan (NodeStartup's steps) held against the device's Electronic Data
// Sheet, offline: what `rtms-slave --check-config` prints before any bus opens.
//
// The plan is walked as the start-up runs it, with the dictionary standing for the device:
// - a read needs the object readable, a write writable (CiA 306 AccessType), a
//   read-modify-write both; the size the step sends must be its DataType's;
// - a written value must lie within the entry's LowLimit…HighLimit (signed types read
//   signed, however the file writes the number: EPOS2's 0xFD is −3);
// - a PDO mapping word (0x1600…, 0x1A00… sub 1…64) must name an object the dictionary
//   has, PDO-mappable (PDOMapping=1), with as many bits as its DataType, and the PDO's
//   communication object (0x1400…, 0x1800… sub 1) must exist;
// - an object the dictionary lacks: an optional step is skipped (a note says what the
//   start-up does without it), any other is an error;
// - a step the device would refuse where the start-up has a branch (a fixed mapping read
//   back instead of the remap) takes the branch, as the start-up would, and the note says
//   so — except a refused mapping entry after the mapping was cleared with no smaller
//   mapping to fall back on: the start-up would then read an empty mapping and fail;
// - the branches the device's answers decide at start-up (a refusal the EDS does not
//   foresee, the driver's check of 0x6502 sending it to profile torque) are walked too,
//   as alternatives: each of their steps is held against the dictionary and its line says
//   what it found and when the start-up comes there, never an error (the path the EDS
//   predicts is the one judged); one line per step either way;
// - the driver's own checks of what was read (identity, scaling, a fixed mapping) are
//   listed, not judged: they need the device's answers. The identity the EDS states
//   (0x1000's profile, VendorNumber, ProductNumber) is held against the profile and the
//   config's expected identity instead.
// Each error names the node, the object (index:sub and its name) and the fix. Set-up code:
// it allocates.

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "rtms/drivers/can/transport.hpp"
#include "rtms/drivers/canopen/device_setup.hpp"
#include "rtms/drivers/canopen/eds.hpp"
#include "rtms/drivers/canopen/startup.hpp"

namespace rtms::drivers::canopen {

/// What a config does about an object the start-up writes: the key that sets it, and
/// what the start-up does (or how to avoid the write) when the device lacks it.
struct ObjectKey {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::string key;     ///< e.g. "quick_stop_decel_rad_s2" ("" when no key sets it);
                       ///< "loop.…" is the config's own, not under the driver's params
  std::string absent;  ///< e.g. "the drive keeps its own ramp" / "set it to 0 for this axis"
  /// The fix of a value outside the EDS's limits, when "KEY: a value within LOW…HIGH" is
  /// not it (0x60C2 is set by the loop period; 0x1016:1 packs the node id with the time).
  std::string range_fix = {};
};

struct PlanCheckInput {
  const NodeStartup* plan = nullptr;
  const EdsDevice* eds = nullptr;
  std::string label;            ///< "cia402 axis 1 (node 1)"
  std::string params_path;      ///< "drivers.servo.params": where the keys are
  std::uint16_t profile = 0;    ///< 402 or 406: held against the EDS's 0x1000
  ExpectedIdentity identity{};  ///< the config's, held against [DeviceInfo]
  std::span<const ObjectKey> keys;
};

enum class StepVerdict : std::uint8_t {
  kOk,           ///< the dictionary has it as the step needs
  kNote,         ///< skipped or branched, as the start-up would: no error
  kUnchecked,    ///< a driver's check or a jump: nothing to hold against the dictionary
  kAlternative,  ///< on a branch the device's answers decide: held against the
                 ///< dictionary, told, never an error
  kNotReached,   ///< on a branch the EDS rules out (after a refusal it foresees)
  kError,        ///< the start-up would fail here
};

struct StepReport {
  std::size_t step = 0;
  StepVerdict verdict = StepVerdict::kOk;
  std::string line;  ///< "step 12: write 0x6071:00 target torque = 0 (2 bytes): ok"
};

struct PlanReport {
  std::vector<StepReport> steps;
  /// Each failure: "LABEL: 0x6085:00 quick stop deceleration: …; fix: …".
  std::vector<std::string> errors;
  std::size_t notes = 0;
  [[nodiscard]] bool ok() const noexcept { return errors.empty(); }
};

/// Holds `in.plan` against `in.eds` (both non-null).
[[nodiscard]] PlanReport check_plan(const PlanCheckInput& in);

/// A CAN transport that sends nothing and receives nothing: a driver built on a bus over
/// it lays out its start-up plan and no frame leaves (the config check's offline plan).
[[nodiscard]] std::unique_ptr<can::Transport> silent_transport();

}  // namespace rtms::drivers::canopen
