#pragma once
// One node's start-up as a non-blocking sequence, stepped once per cycle:
//
//   NMT reset communication → wait for the boot-up message (no boot-up within the boot
//   timeout: the reset again, a bounded number of times) → SDO steps in order
//   (identity, PDO mapping, modes, cycle, fault reactions, heartbeat times ...) → NMT
//   start → wait for the heartbeat to say operational.
//
// The SDO steps are a small program the driver builds at set-up: writes, checked reads
// (the mode display), reads into slots (identity, rated torque, a device's own PDO
// mapping), text reads (device name, versions: segmented SDO), read-modify-writes (a PDO
// COB-ID keeps the bits the device reports, e.g. bit 30 "no RTR"), checks the driver
// makes of what was read (StartupHooks: the wrong device, a rated torque that differs
// from the config, a fixed mapping without the objects needed), and jumps. A step may be
// optional (a device without the object skips it) or branch when the node refuses it
// (the mapping falls back to the device's fixed one); a check may branch too, on what it
// read (a drive whose 0x6502 offers profile torque but not cyclic synchronous torque).
//
// Every wait has a timeout on the caller's clock. Stepping from the cycle rather than
// blocking in open() means the same code runs against a rig, the in-process bus and a
// replayed log, all nodes start in parallel, and nothing ever waits on the bus.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "rtms/drivers/canopen/bus.hpp"
#include "rtms/drivers/canopen/sdo.hpp"

namespace rtms::drivers::canopen {

struct SdoStep {
  enum class Kind : std::uint8_t {
    kWrite,     ///< download `value`
    kVerify,    ///< upload until it reads `value` (over `size` bytes), or the verify timeout
    kRead,      ///< upload into value slot `slot`
    kReadText,  ///< upload (segmented) into text slot `slot`
    kModify,    ///< upload, then download (read & keep) | value
    kCheck,     ///< StartupHooks::check(node, slot): the driver judges what was read;
                ///< it may send the start-up on at `target` (CheckResult::branch)
    kJump,      ///< go on at step `target`
  };
  Kind kind = Kind::kWrite;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;  ///< written, expected, or the bits a kModify sets
  std::uint8_t size = 4;    ///< 1…4 bytes
  std::uint32_t keep = 0;   ///< kModify: the bits of the read value kept; kVerify: the
                            ///< bits compared (0: all of `size`)
  std::uint8_t slot = 0;    ///< kRead/kReadText: where; kCheck: the driver's tag
  /// An abort "object/sub-index does not exist" skips the step (a kRead's slot stays
  /// absent) instead of failing the start-up.
  bool optional = false;
  /// The step to go on at when the node aborts this one (kNoBranch: the start-up fails).
  /// A kJump's target.
  std::uint16_t target = kNoBranch;
  static constexpr std::uint16_t kNoBranch = 0xFFFF;
};

enum class StartupPhase : std::uint8_t {
  kIdle,       ///< not started
  kReset,      ///< the reset-communication command is to be sent
  kWaitBoot,   ///< waiting for the boot-up message
  kConfigure,  ///< SDO steps
  kStart,      ///< the start command is to be sent
  kWaitOperational,
  kDone,
  kFailed,
};
enum class StartupError : std::uint8_t {
  kNone,
  kNoBootUp,         ///< no boot-up within the boot timeout
  kSdoAborted,       ///< the node refused a step: abort_code()
  kSdoTimeout,       ///< the node did not answer a step
  kSdoProtocol,      ///< the node's answer made no sense (e.g. segmented)
  kVerifyFailed,     ///< a checked object kept another value (e.g. the mode display)
  kNotOperational,   ///< no operational heartbeat after the start command
  kWrongDevice,      ///< identity (0x1000 profile, 0x1018) differs from what is expected
  kWrongScaling,     ///< a scaling object (0x6076, 0x6001/0x6002) differs from the config
  kMappingUnusable,  ///< remapping refused and the fixed mapping lacks an object needed
  kMappingRefused,   ///< the device took the remap but refused one entry (named)
  kUnsupported,      ///< the device lacks what rtms needs (a torque mode, the period)
};
std::string_view to_string(StartupPhase p) noexcept;
std::string_view to_string(StartupError e) noexcept;

struct StartupTimeouts {
  /// reset → boot-up; start → operational. 10 s: a cabinet powered up with the PC has
  /// drives that take seconds to boot (DC bus charging, their own self-test).
  std::int64_t boot_ns = 10 * rt::kNsPerS;
  std::int64_t sdo_ns = 100 * rt::kNsPerMs;     ///< one SDO answer
  std::int64_t verify_ns = 100 * rt::kNsPerMs;  ///< a checked value to take effect
  /// A node silent for boot_ns after the reset gets the reset again, this many times,
  /// before the start-up fails with kNoBootUp (a node that missed the first reset while
  /// still powering up answers the next one).
  std::uint32_t boot_retries = 2;
};

class NodeStartup;

/// What a kCheck step found. ok = false fails the start-up with `error`; the rest names
/// the object, what was expected and what the node has, for the message.
struct CheckResult {
  bool ok = true;
  StartupError error = StartupError::kNone;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t expected = 0;
  std::uint32_t found = 0;
  /// kMappingUnusable: the mapping carries `expected` (an object rtms cannot fill)
  /// rather than lacking it.
  bool carries = false;
  /// ok: go on at the check step's branch target rather than the next step.
  bool branch = false;
  /// The SDO abort behind the failure (0: none): the node refused the object.
  std::uint32_t abort_code = 0;
  /// What to change, for the message (static or the driver's own storage: the check runs
  /// on the cycle's thread and cannot build text).
  std::string_view fix{};
  static CheckResult pass() noexcept { return {}; }
  static CheckResult take_branch() noexcept {
    CheckResult r;
    r.branch = true;
    return r;
  }
  static CheckResult fail(StartupError e, std::uint16_t index, std::uint8_t sub,
                          std::uint32_t expected, std::uint32_t found) noexcept {
    CheckResult r;
    r.ok = false;
    r.error = e;
    r.index = index;
    r.sub = sub;
    r.expected = expected;
    r.found = found;
    return r;
  }
};

/// The driver's judgement of what a node's start-up read. Called on the cycle's thread:
/// noexcept, allocation-free.
class StartupHooks {
 public:
  virtual CheckResult check(NodeStartup& startup, std::uint8_t tag) noexcept = 0;

 protected:
  ~StartupHooks() = default;
};

class NodeStartup {
 public:
  static constexpr std::size_t kMaxSteps = 160;
  static constexpr std::size_t kSlots = 32;
  static constexpr std::size_t kTextSlots = 3;
  static constexpr std::size_t kTextBytes = 64;  ///< with the NUL

  NodeStartup() noexcept = default;
  NodeStartup(std::uint8_t node, StartupTimeouts timeouts) noexcept
      : node_(node), timeouts_(timeouts), sdo_(node, timeouts.sdo_ns) {}

  /// Appends a step; each returns its position (a branch target). Throws
  /// std::length_error past kMaxSteps. Set-up.
  std::size_t add_write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                        std::uint8_t size, bool optional = false);
  std::size_t add_verify(std::uint16_t index, std::uint8_t sub, std::uint32_t expected,
                         std::uint8_t size, bool optional = false, std::uint32_t mask = 0);
  std::size_t add_read(std::uint16_t index, std::uint8_t sub, std::uint8_t slot,
                       bool optional = false);
  std::size_t add_read_text(std::uint16_t index, std::uint8_t sub, std::uint8_t slot);
  std::size_t add_modify(std::uint16_t index, std::uint8_t sub, std::uint32_t keep,
                         std::uint32_t set, std::uint8_t size, bool optional = false);
  std::size_t add_check(std::uint8_t tag);
  std::size_t add_jump();
  /// Where step `at` goes when the node aborts it (or, for a kJump, where it jumps).
  void branch(std::size_t at, std::size_t to);
  /// The next step's position.
  [[nodiscard]] std::size_t next_step() const noexcept { return count_; }
  /// Who judges the kCheck steps (must outlive the start-up). Set-up.
  void set_hooks(StartupHooks* hooks) noexcept { hooks_ = hooks; }

  /// (Re)starts the sequence from the reset. rt-safe.
  void begin() noexcept;
  /// Stops the sequence where it is (back to idle), e.g. when the bus went off. rt-safe.
  void abort() noexcept { phase_ = StartupPhase::kIdle; }
  /// One cycle of progress: sends at most one frame. rt-safe.
  void step(CanopenBus& bus, std::int64_t now_ns) noexcept;
  /// This node's SDO responses and heartbeats. rt-safe.
  void on_frame(const can::TimedFrame& f) noexcept;

  [[nodiscard]] StartupPhase phase() const noexcept { return phase_; }
  [[nodiscard]] bool done() const noexcept { return phase_ == StartupPhase::kDone; }
  [[nodiscard]] bool failed() const noexcept { return phase_ == StartupPhase::kFailed; }
  [[nodiscard]] StartupError error() const noexcept { return error_; }
  /// The step that failed (or is running), its abort code, and the value a failed
  /// check read.
  [[nodiscard]] const SdoStep& current_step() const noexcept { return steps_[step_]; }
  [[nodiscard]] std::size_t step_index() const noexcept { return step_; }
  [[nodiscard]] std::size_t step_count() const noexcept { return count_; }
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }
  [[nodiscard]] std::uint32_t read_value() const noexcept { return read_value_; }
  [[nodiscard]] std::uint64_t boot_ups() const noexcept { return boot_ups_; }
  /// Resets sent again for want of a boot-up since begin() (at most boot_retries).
  [[nodiscard]] std::uint32_t boot_retries() const noexcept { return boot_retries_; }
  /// Step `i` of the plan (i < step_count()): what the start-up would send, for the
  /// bring-up's listing (commissioning.hpp).
  [[nodiscard]] const SdoStep& step_at(std::size_t i) const noexcept { return steps_[i]; }
  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }
  /// What a failed kCheck found (the object, expected and found).
  [[nodiscard]] const CheckResult& check_result() const noexcept { return check_; }

  /// A kRead's value, or nothing when the node does not have the object (or the step has
  /// not run since begin()).
  [[nodiscard]] std::optional<std::uint32_t> slot(std::uint8_t i) const noexcept {
    if (i >= kSlots || (present_ & (1U << i)) == 0) return std::nullopt;
    return slots_[i];
  }
  /// A kReadText's text ("" when absent).
  [[nodiscard]] std::string_view text(std::uint8_t i) const noexcept;
  /// Whether step `at` was aborted by the node and took its branch (since begin()).
  [[nodiscard]] bool branched(std::size_t at) const noexcept {
    return at < kMaxSteps && branched_[at];
  }
  /// Whether optional step `at` was skipped: the node has no such object (since begin()).
  [[nodiscard]] bool skipped(std::size_t at) const noexcept {
    return at < kMaxSteps && skipped_[at];
  }
  /// The abort code that sent the start-up down a branch (0: none).
  [[nodiscard]] std::uint32_t branch_abort_code() const noexcept { return branch_abort_; }
  /// The abort code with which the node refused step `at` and sent it down its branch
  /// (0: it did not), since begin().
  [[nodiscard]] std::uint32_t branch_abort_code(std::size_t at) const noexcept {
    return at < kMaxSteps ? abort_at_[at] : 0;
  }

 private:
  void add(const SdoStep& s);
  void finish_step(const SdoStep& s, std::int64_t now_ns) noexcept;
  void on_abort(const SdoStep& s, std::uint32_t code) noexcept;
  void fail(StartupError e) noexcept;
  void send_start(CanopenBus& bus, std::int64_t now_ns) noexcept;
  void configure(CanopenBus& bus, std::int64_t now_ns) noexcept;

  std::uint8_t node_ = 1;
  StartupTimeouts timeouts_{};
  SdoClient sdo_{};
  std::array<SdoStep, kMaxSteps> steps_{};
  std::size_t count_ = 0;
  StartupPhase phase_ = StartupPhase::kIdle;
  StartupError error_ = StartupError::kNone;
  std::size_t step_ = 0;
  StartupHooks* hooks_ = nullptr;
  std::array<std::uint32_t, kSlots> slots_{};
  std::uint32_t present_ = 0;  // bit i: slot i was read
  std::array<std::array<char, kTextBytes>, kTextSlots> texts_{};
  std::array<bool, kMaxSteps> branched_{};
  std::array<bool, kMaxSteps> skipped_{};
  std::uint32_t branch_abort_ = 0;
  std::array<std::uint32_t, kMaxSteps> abort_at_{};
  CheckResult check_{};
  bool modify_writing_ = false;     // a kModify's upload is done, its download is out
  bool request_out_ = false;        // the current step's SDO request went out
  bool verifying_ = false;          // a check has read a wrong value at least once
  bool booted_ = false;             // a boot-up message since the reset
  bool operational_ = false;        // an operational heartbeat since the start command
  std::int64_t deadline_ns_ = 0;    // of the boot or operational wait
  std::int64_t step_start_ns_ = 0;  // a check's first wrong answer
  std::uint32_t abort_code_ = 0;
  std::uint32_t read_value_ = 0;
  std::uint64_t boot_ups_ = 0;
  std::uint32_t boot_retries_ = 0;        // resets sent again since begin()
  std::optional<can::CanFrame> pending_;  // an SDO abort the client wants sent
};

}  // namespace rtms::drivers::canopen
