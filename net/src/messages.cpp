#include "rtms/net/messages.hpp"

namespace rtms::net {

PeerState to_peer_state(rt::SupervisorState state) noexcept {
  switch (state) {
    case rt::SupervisorState::kBoot:
      return PeerState::kBoot;
    case rt::SupervisorState::kReady:
      return PeerState::kReady;
    case rt::SupervisorState::kRunning:
      return PeerState::kRunning;
    case rt::SupervisorState::kHold:
      return PeerState::kHold;
    case rt::SupervisorState::kFault:
      return PeerState::kFault;
    case rt::SupervisorState::kStopping:
      return PeerState::kStopping;
  }
  return PeerState::kUnknown;
}

const char* to_string(PeerState state) noexcept {
  switch (state) {
    case PeerState::kUnknown:
      return "UNKNOWN";
    case PeerState::kBoot:
      return "BOOT";
    case PeerState::kReady:
      return "READY";
    case PeerState::kRunning:
      return "RUNNING";
    case PeerState::kHold:
      return "HOLD";
    case PeerState::kFault:
      return "FAULT";
    case PeerState::kStopping:
      return "STOPPING";
  }
  return "?";
}

const char* to_string(RejectReason reason) noexcept {
  switch (reason) {
    case RejectReason::kNone:
      return "none";
    case RejectReason::kSize:
      return "size";
    case RejectReason::kMagic:
      return "magic";
    case RejectReason::kVersion:
      return "version";
    case RejectReason::kType:
      return "type";
    case RejectReason::kTag:
      return "tag";
    case RejectReason::kFlags:
      return "flags";
    case RejectReason::kNonFinite:
      return "non_finite";
    case RejectReason::kRange:
      return "range";
    case RejectReason::kOld:
      return "old";
    case RejectReason::kDuplicate:
      return "duplicate";
    case RejectReason::kSession:
      return "session";
    case RejectReason::kPeer:
      return "peer";
    case RejectReason::kSyntax:
      return "syntax";
  }
  return "?";
}

static_assert(static_cast<std::size_t>(RejectReason::kSyntax) + 1 == kRejectReasonCount,
              "kRejectReasonCount must follow the last RejectReason");

}  // namespace rtms::net
