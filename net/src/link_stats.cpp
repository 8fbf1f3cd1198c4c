#include "rtms/net/link_stats.hpp"

#include <cinttypes>
#include <cstdio>

namespace rtms::net {

std::uint64_t LinkStats::rejected_total() const noexcept {
  std::uint64_t sum = 0;
  for (std::uint64_t n : rejected) sum += n;
  return sum;
}

std::string to_string(const LinkStats& s) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line,
                "rx: %" PRIu64 " datagrams, %" PRIu64 " accepted, %" PRIu64 " handshakes, %" PRIu64
                " rejected, %" PRIu64 " lost, %" PRIu64 " reordered, %" PRIu64
                " session changes, %" PRIu64 " rx-ring drops, %" PRIu64 " kernel drops\n",
                s.datagrams_received, s.accepted, s.handshakes, s.rejected_total(), s.lost,
                s.reordered, s.session_changes, s.rx_ring_drops, s.kernel_drops);
  out += line;
  out += "rejected:";
  for (std::size_t i = 1; i < kRejectReasonCount; ++i) {
    std::snprintf(line, sizeof line, " %s %" PRIu64, to_string(static_cast<RejectReason>(i)),
                  s.rejected[i]);
    out += line;
  }
  out += '\n';
  std::snprintf(line, sizeof line,
                "rt: %" PRIu64 " consumed, %" PRIu64 " superseded; tx: %" PRIu64 " pushed, %" PRIu64
                " tx-ring drops, %" PRIu64 " sent, %" PRIu64 " send errors, %" PRIu64
                " without destination\n",
                s.consumed, s.superseded, s.tx_pushed, s.tx_ring_drops, s.sent, s.send_errors,
                s.tx_no_destination);
  out += line;
  return out;
}

}  // namespace rtms::net
