#include "rtms/drivers/canopen/startup.hpp"

#include <algorithm>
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
    case StartupError::kWrongDevice:
      return "not the device the config expects";
    case StartupError::kWrongScaling:
      return "the device's scaling differs from the config";
    case StartupError::kMappingUnusable:
      return "the device refused remapping and its own mapping lacks an object needed";
    case StartupError::kMappingRefused:
      return "the device refused an entry of the mapping";
    case StartupError::kUnsupported:
      return "the device lacks what rtms needs";
  }
  return "?";
}

void NodeStartup::add(const SdoStep& s) {
  if (count_ == kMaxSteps)
    throw std::length_error("node " + std::to_string(node_) + " start-up: more than " +
                            std::to_string(kMaxSteps) + " SDO steps");
  if (s.size < 1 || s.size > 4)
    throw std::invalid_argument("node " + std::to_string(node_) + " start-up: object size " +
                                std::to_string(s.size) + " (a numeric object has 1…4 bytes)");
  if ((s.kind == SdoStep::Kind::kRead && s.slot >= kSlots) ||
      (s.kind == SdoStep::Kind::kReadText && s.slot >= kTextSlots))
    throw std::invalid_argument("node " + std::to_string(node_) + " start-up: no slot " +
                                std::to_string(s.slot));
  steps_[count_++] = s;
}

std::size_t NodeStartup::add_write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                   std::uint8_t size, bool optional) {
  SdoStep s{SdoStep::Kind::kWrite, index, sub, value, size};
  s.optional = optional;
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_verify(std::uint16_t index, std::uint8_t sub, std::uint32_t expected,
                                    std::uint8_t size, bool optional, std::uint32_t mask) {
  SdoStep s{SdoStep::Kind::kVerify, index, sub, expected, size};
  s.keep = mask;
  s.optional = optional;
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_read(std::uint16_t index, std::uint8_t sub, std::uint8_t slot,
                                  bool optional) {
  SdoStep s{SdoStep::Kind::kRead, index, sub, 0, 4};
  s.slot = slot;
  s.optional = optional;
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_read_text(std::uint16_t index, std::uint8_t sub, std::uint8_t slot) {
  SdoStep s{SdoStep::Kind::kReadText, index, sub, 0, 4};
  s.slot = slot;
  s.optional = true;  // CiA 301 makes the name and version objects optional
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_modify(std::uint16_t index, std::uint8_t sub, std::uint32_t keep,
                                    std::uint32_t set, std::uint8_t size, bool optional) {
  SdoStep s{SdoStep::Kind::kModify, index, sub, set, size};
  s.keep = keep;
  s.optional = optional;
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_check(std::uint8_t tag) {
  SdoStep s{SdoStep::Kind::kCheck, 0, 0, 0, 4};
  s.slot = tag;
  add(s);
  return count_ - 1;
}

std::size_t NodeStartup::add_jump() {
  add({SdoStep::Kind::kJump, 0, 0, 0, 4});
  return count_ - 1;
}

void NodeStartup::branch(std::size_t at, std::size_t to) {
  if (at >= count_ || to > kMaxSteps)
    throw std::invalid_argument("node " + std::to_string(node_) + " start-up: branch from step " +
                                std::to_string(at) + " to " + std::to_string(to));
  steps_[at].target = static_cast<std::uint16_t>(to);
}

std::string_view NodeStartup::text(std::uint8_t i) const noexcept {
  if (i >= kTextSlots) return {};
  return {texts_[i].data()};
}

void NodeStartup::begin() noexcept {
  phase_ = StartupPhase::kReset;
  error_ = StartupError::kNone;
  step_ = 0;
  request_out_ = false;
  verifying_ = false;
  booted_ = false;
  operational_ = false;
  boot_retries_ = 0;
  abort_code_ = 0;
  read_value_ = 0;
  modify_writing_ = false;
  present_ = 0;
  for (auto& t : texts_) t[0] = '\0';
  branched_.fill(false);
  skipped_.fill(false);
  branch_abort_ = 0;
  abort_at_.fill(0);
  check_ = {};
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
        modify_writing_ = false;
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
        if (boot_retries_ < timeouts_.boot_retries) {
          ++boot_retries_;  // the driver logs it (it sees boot_retries() move)
          phase_ = StartupPhase::kReset;
        } else {
          fail(StartupError::kNoBootUp);
        }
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

namespace {
bool is_missing_object(std::uint32_t code) noexcept {
  return code == sdo::kAbortNoObject || code == sdo::kAbortNoSubindex;
}
}  // namespace

void NodeStartup::on_abort(const SdoStep& s, std::uint32_t code) noexcept {
  request_out_ = false;
  modify_writing_ = false;
  sdo_.reset();
  if (s.optional && is_missing_object(code)) {
    skipped_[step_] = true;
    ++step_;
    return;
  }
  if (s.target != SdoStep::kNoBranch) {
    branched_[step_] = true;
    branch_abort_ = code;
    abort_at_[step_] = code;
    step_ = s.target;
    return;
  }
  abort_code_ = code;
  fail(StartupError::kSdoAborted);
}

void NodeStartup::configure(CanopenBus& bus, std::int64_t now_ns) noexcept {
  // Checks and jumps cost no frame: run them until a step needs the bus.
  while (step_ < count_ && !request_out_) {
    const SdoStep& s = steps_[step_];
    if (s.kind == SdoStep::Kind::kJump) {
      step_ = s.target;
      continue;
    }
    if (s.kind != SdoStep::Kind::kCheck) break;
    check_ = hooks_ != nullptr ? hooks_->check(*this, s.slot) : CheckResult::pass();
    if (!check_.ok) {
      fail(check_.error);
      return;
    }
    if (check_.branch && s.target != SdoStep::kNoBranch) {
      branched_[step_] = true;
      step_ = s.target;
      continue;
    }
    ++step_;
  }
  if (step_ >= count_) {
    phase_ = StartupPhase::kStart;
    send_start(bus, now_ns);
    return;
  }
  const SdoStep& s = steps_[step_];
  if (!request_out_) {
    const bool download = s.kind == SdoStep::Kind::kWrite;
    const can::CanFrame req = download
                                  ? sdo_.start_download(s.index, s.sub, s.value, s.size, now_ns)
                                  : sdo_.start_upload(s.index, s.sub, now_ns);
    if (bus.send(req) == can::SendResult::kOk)
      request_out_ = true;
    else
      sdo_.reset();
    return;
  }
  if (const auto abort = sdo_.poll(now_ns)) bus.send(*abort);
  const SdoStatus status = sdo_.status();
  if (s.kind == SdoStep::Kind::kReadText &&
      (status == SdoStatus::kAborted || status == SdoStatus::kProtocol)) {
    // A name or a version is for the log: a device that cannot give it (no object, no
    // segmented transfer, a garbled one) starts all the same, its text slot empty.
    request_out_ = false;
    sdo_.reset();
    ++step_;
    return;
  }
  switch (status) {
    case SdoStatus::kBusy:
      return;
    case SdoStatus::kAborted:
      on_abort(s, sdo_.abort_code());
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
  finish_step(s, now_ns);
}

void NodeStartup::finish_step(const SdoStep& s, std::int64_t now_ns) noexcept {
  request_out_ = false;
  const std::uint32_t mask = s.size >= 4 ? 0xFFFF'FFFFU : ((1U << (8U * s.size)) - 1U);
  switch (s.kind) {
    case SdoStep::Kind::kVerify: {
      read_value_ = sdo_.value();
      sdo_.reset();
      const std::uint32_t compared = s.keep != 0 ? (mask & s.keep) : mask;
      if ((read_value_ & compared) != (s.value & compared)) {
        // Not yet: a drive may take a few cycles to switch modes. Ask again until the
        // check's own timeout, which starts at its first wrong answer.
        if (!verifying_) {
          verifying_ = true;
          step_start_ns_ = now_ns;
        }
        if (now_ns - step_start_ns_ > timeouts_.verify_ns) fail(StartupError::kVerifyFailed);
        return;
      }
      verifying_ = false;
      break;
    }
    case SdoStep::Kind::kRead:
      slots_[s.slot] = sdo_.value();
      present_ |= 1U << s.slot;
      sdo_.reset();
      break;
    case SdoStep::Kind::kReadText: {
      const std::string_view t = sdo_.text();
      auto& dst = texts_[s.slot];
      const std::size_t n = std::min(t.size(), dst.size() - 1);
      for (std::size_t i = 0; i < n; ++i) dst[i] = t[i];
      dst[n] = '\0';
      sdo_.reset();
      break;
    }
    case SdoStep::Kind::kModify:
      if (!modify_writing_) {
        // The upload is in: write back what the node reports in `keep`, and our bits.
        read_value_ = sdo_.value();
        const std::uint32_t v = ((read_value_ & s.keep) | s.value) & mask;
        sdo_.reset();
        modify_writing_ = true;
        request_out_ = true;
        pending_ = sdo_.start_download(s.index, s.sub, v, s.size, now_ns);
        return;
      }
      modify_writing_ = false;
      sdo_.reset();
      break;
    case SdoStep::Kind::kWrite:
    case SdoStep::Kind::kCheck:
    case SdoStep::Kind::kJump:
      sdo_.reset();
      break;
  }
  ++step_;
}

}  // namespace rtms::drivers::canopen
