#pragma once
// One node's start-up as a non-blocking sequence, stepped once per cycle:
//
//   NMT reset communication → wait for the boot-up message → SDO writes and checks in
//   order (PDO mapping, modes, heartbeat times ...) → NMT start → wait for the
//   heartbeat to say operational.
//
// Every wait has a timeout on the caller's clock. Stepping from the cycle rather than
// blocking in open() means the same code runs against a rig, the in-process bus and a
// replayed log, all nodes start in parallel, and nothing ever waits on the bus.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "rtms/drivers/can/bus.hpp"
#include "rtms/drivers/can/sdo.hpp"

namespace rtms::drivers::canopen {

struct SdoStep {
  enum class Kind : std::uint8_t { kWrite, kVerify };
  Kind kind = Kind::kWrite;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;  ///< written, or expected (compared over `size` bytes)
  std::uint8_t size = 4;    ///< 1…4 bytes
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
  kNoBootUp,        ///< no boot-up within the boot timeout
  kSdoAborted,      ///< the node refused a step: abort_code()
  kSdoTimeout,      ///< the node did not answer a step
  kSdoProtocol,     ///< the node's answer made no sense (e.g. segmented)
  kVerifyFailed,    ///< a checked object kept another value (e.g. the mode display)
  kNotOperational,  ///< no operational heartbeat after the start command
};
std::string_view to_string(StartupPhase p) noexcept;
std::string_view to_string(StartupError e) noexcept;

struct StartupTimeouts {
  std::int64_t boot_ns = 2 * rt::kNsPerS;       ///< reset → boot-up; start → operational
  std::int64_t sdo_ns = 100 * rt::kNsPerMs;     ///< one SDO answer
  std::int64_t verify_ns = 100 * rt::kNsPerMs;  ///< a checked value to take effect
};

class NodeStartup {
 public:
  static constexpr std::size_t kMaxSteps = 48;

  NodeStartup() noexcept = default;
  NodeStartup(std::uint8_t node, StartupTimeouts timeouts) noexcept
      : node_(node), timeouts_(timeouts), sdo_(node, timeouts.sdo_ns) {}

  /// Appends a step. Throws std::length_error past kMaxSteps. Set-up.
  void add_write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size);
  void add_verify(std::uint16_t index, std::uint8_t sub, std::uint32_t expected, std::uint8_t size);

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
  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }

 private:
  void add(const SdoStep& s);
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
  bool request_out_ = false;        // the current step's SDO request went out
  bool verifying_ = false;          // a check has read a wrong value at least once
  bool booted_ = false;             // a boot-up message since the reset
  bool operational_ = false;        // an operational heartbeat since the start command
  std::int64_t deadline_ns_ = 0;    // of the boot or operational wait
  std::int64_t step_start_ns_ = 0;  // a check's first wrong answer
  std::uint32_t abort_code_ = 0;
  std::uint32_t read_value_ = 0;
  std::uint64_t boot_ups_ = 0;
  std::optional<can::CanFrame> pending_;  // an SDO abort the client wants sent
};

}  // namespace rtms::drivers::canopen
