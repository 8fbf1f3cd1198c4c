#include "rtms/drivers/can/startup.hpp"

#include <stdexcept>
#include <string>

namespace rtms::drivers::canopen {

std::string_view to_string(StartupPhase p) noexcept {
  switch (p) {
    case StartupPhase::kIdle:
      return "idle";
    case StartupPhase::kReset:
      return "reset";
    case StartupPhase::kWaitBoot:
      return "waiting for boot-up";
    case StartupPhase::kConfigure:
      return "configuring";
    case StartupPhase::kStart:
      return "starting";
    case StartupPhase::kWaitOperational:
      return "waiting for operational";
    case StartupPhase::kDone:
      return "done";
    case StartupPhase::kFailed:
      return "failed";
  }
  return "?";
}

std::string_view to_string(StartupError e) noexcept {
  switch (e) {
    case StartupError::kNone:
      return "none";
    case StartupError::kNoBootUp:
      return "no boot-up message";
    case StartupError::kSdoAborted:
      return "SDO aborted by the node";
    case StartupError::kSdoTimeout:
      return "SDO timed out";
    case StartupError::kSdoProtocol:
      return "SDO protocol error";
    case StartupError::kVerifyFailed:
      return "object kept another value";
    case StartupError::kNotOperational:
      return "node did not become operational";
  }
  return "?";
}

void NodeStartup::add(const SdoStep& s) {
  if (count_ == kMaxSteps)
    throw std::length_error("node " + std::to_string(node_) + " start-up: more than " +
                            std::to_string(kMaxSteps) + " SDO steps");
  if (s.size < 1 || s.size > 4)
    throw std::invalid_argument("node " + std::to_string(node_) + " start-up: object size " +
                                std::to_string(s.size) + " (expedited SDO carries 1…4 bytes)");
  steps_[count_++] = s;
}

void NodeStartup::add_write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                            std::uint8_t size) {
  add({SdoStep::Kind::kWrite, index, sub, value, size});
}

void NodeStartup::add_verify(std::uint16_t index, std::uint8_t sub, std::uint32_t expected,
                             std::uint8_t size) {
  add({SdoStep::Kind::kVerify, index, sub, expected, size});
}

void NodeStartup::begin() noexcept {
  phase_ = StartupPhase::kReset;
  error_ = StartupError::kNone;
  step_ = 0;
  request_out_ = false;
  verifying_ = false;
  booted_ = false;
  operational_ = false;
  abort_code_ = 0;
  read_value_ = 0;
  pending_.reset();
  sdo_.reset();
}

void NodeStartup::fail(StartupError e) noexcept {
  phase_ = StartupPhase::kFailed;
  error_ = e;
}

void NodeStartup::send_start(CanopenBus& bus, std::int64_t now_ns) noexcept {
  // A refused send is tried again next cycle.
  if (bus.send(nmt_frame(NmtCommand::kStart, node_)) != can::SendResult::kOk) return;
  operational_ = false;
  phase_ = StartupPhase::kWaitOperational;
  deadline_ns_ = now_ns + timeouts_.boot_ns;
}

void NodeStartup::on_frame(const can::TimedFrame& f) noexcept {
  if (const auto state = decode_heartbeat(f.frame); state && node_of(f.frame.id) == node_) {
    if (*state == NmtState::kBootUp) {
      ++boot_ups_;
      booted_ = true;
      // A node that reboots while being configured has forgotten what it was told:
      // configure it again from the first step.
      if (phase_ == StartupPhase::kConfigure || phase_ == StartupPhase::kStart ||
          phase_ == StartupPhase::kWaitOperational) {
        phase_ = StartupPhase::kConfigure;
        step_ = 0;
        request_out_ = false;
        verifying_ = false;
        sdo_.reset();
      }
    } else if (*state == NmtState::kOperational && phase_ == StartupPhase::kWaitOperational) {
      operational_ = true;
    }
    return;
  }
  if (phase_ == StartupPhase::kConfigure && request_out_) {
    if (auto reply = sdo_.on_frame(f.frame)) pending_ = reply;
  }
}

void NodeStartup::step(CanopenBus& bus, std::int64_t now_ns) noexcept {
  if (pending_ && bus.send(*pending_) == can::SendResult::kOk) pending_.reset();
  switch (phase_) {
    case StartupPhase::kIdle:
    case StartupPhase::kDone:
    case StartupPhase::kFailed:
      return;

    case StartupPhase::kReset:
      // A refused send is tried again next cycle; the boot timeout starts once it is out.
      if (bus.send(nmt_frame(NmtCommand::kResetCommunication, node_)) != can::SendResult::kOk)
        return;
      booted_ = false;
      phase_ = StartupPhase::kWaitBoot;
      deadline_ns_ = now_ns + timeouts_.boot_ns;
      return;

    case StartupPhase::kWaitBoot:
      if (booted_) {
        phase_ = StartupPhase::kConfigure;
        step_ = 0;
        request_out_ = false;
        verifying_ = false;
      } else if (now_ns > deadline_ns_) {
        fail(StartupError::kNoBootUp);
      }
      return;

    case StartupPhase::kConfigure:
      configure(bus, now_ns);
      return;

    case StartupPhase::kStart:
      send_start(bus, now_ns);
      return;

    case StartupPhase::kWaitOperational:
      if (operational_)
        phase_ = StartupPhase::kDone;
      else if (now_ns > deadline_ns_)
        fail(StartupError::kNotOperational);
      return;
  }
}

void NodeStartup::configure(CanopenBus& bus, std::int64_t now_ns) noexcept {
  if (step_ == count_) {
    phase_ = StartupPhase::kStart;
    send_start(bus, now_ns);
    return;
  }
  const SdoStep& s = steps_[step_];
  if (!request_out_) {
    const can::CanFrame req = s.kind == SdoStep::Kind::kWrite
                                  ? sdo_.start_download(s.index, s.sub, s.value, s.size, now_ns)
                                  : sdo_.start_upload(s.index, s.sub, now_ns);
    if (bus.send(req) == can::SendResult::kOk)
      request_out_ = true;
    else
      sdo_.reset();
    return;
  }
  if (const auto abort = sdo_.poll(now_ns)) bus.send(*abort);
  switch (sdo_.status()) {
    case SdoStatus::kBusy:
      return;
    case SdoStatus::kAborted:
      abort_code_ = sdo_.abort_code();
      fail(StartupError::kSdoAborted);
      return;
    case SdoStatus::kTimedOut:
      abort_code_ = sdo_.abort_code();
      fail(StartupError::kSdoTimeout);
      return;
    case SdoStatus::kProtocol:
    case SdoStatus::kIdle:
      abort_code_ = sdo_.abort_code();
      fail(StartupError::kSdoProtocol);
      return;
    case SdoStatus::kDone:
      break;
  }
  request_out_ = false;
  sdo_.reset();
  if (s.kind == SdoStep::Kind::kVerify) {
    const std::uint32_t mask = s.size >= 4 ? 0xFFFF'FFFFU : ((1U << (8U * s.size)) - 1U);
    read_value_ = sdo_.value();
    if ((read_value_ & mask) != (s.value & mask)) {
      // Not yet: a drive may take a few cycles to switch modes. Ask again until the
      // check's own timeout, which starts at its first wrong answer.
      if (!verifying_) {
        verifying_ = true;
        step_start_ns_ = now_ns;
      }
      if (now_ns - step_start_ns_ > timeouts_.verify_ns) fail(StartupError::kVerifyFailed);
      return;
    }
  }
  verifying_ = false;
  ++step_;
}

}  // namespace rtms::drivers::canopen
