#include "rtms/drivers/canopen/bus_budget.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "rtms/drivers/can/bit_timing.hpp"

namespace rtms::drivers::can {

namespace {

FrameCount frames(std::string what, double per_cycle, std::uint8_t dlc) {
  return {std::move(what), per_cycle, dlc, per_cycle * frame_bits_unstuffed(false, dlc),
          per_cycle * frame_bits_worst_case(false, dlc)};
}

std::string percent(double fraction) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f %%", fraction * 100.0);
  return b;
}

std::string ordinal(std::uint32_t n) {
  const std::uint32_t tens = n % 100;
  const char* suffix = (tens >= 11 && tens <= 13) ? "th"
                       : n % 10 == 1              ? "st"
                       : n % 10 == 2              ? "nd"
                       : n % 10 == 3              ? "rd"
                                                  : "th";
  return std::to_string(n) + suffix;
}

std::string verdict(const BusLoad& l) {
  return percent(l.load_worst()) + (l.fits() ? ": fits" : ": does not fit");
}

/// Frames that come at their own rate, not the loop's: heartbeats and node guarding.
bool at_own_rate(const FrameCount& f) {
  return f.what == "heartbeats" || f.what.starts_with("guarding ");
}

/// Whether a group's nodes, when guarded, cost more than their heartbeats: then the
/// budget counts them guarded (a node uses one or the other, its start-up finds which).
bool counted_guarded(const NodeGroup& g) {
  if (g.guard_time_ms <= 0) return false;
  if (g.heartbeat_period_ms <= 0) return true;
  const double guard_bits = frame_bits_worst_case(false, 0) + frame_bits_worst_case(false, 1);
  return guard_bits / g.guard_time_ms > frame_bits_worst_case(false, 1) / g.heartbeat_period_ms;
}

/// The shortest period at which the bus carries `groups` within its limit: the cyclic
/// frames take the same bits at any period, the heartbeats' share grows with it.
std::optional<double> min_period_s(const BusSettings& bus, const std::vector<NodeGroup>& groups,
                                   double period_s) {
  const BusLoad l = bus_load(bus, groups, period_s);
  // The heartbeats come at their own rate: their bits per cycle grow with it. (An SDO
  // read's worst case, a whole read in one cycle, does not.)
  double heartbeat_bits = 0;
  for (const auto& f : l.frames)
    if (at_own_rate(f)) heartbeat_bits += f.bits_worst;
  const double per_cycle_bits = l.bits_worst - heartbeat_bits;
  const double room_bps = bus.max_bus_load * bus.bitrate_bps - heartbeat_bits / period_s;
  if (room_bps <= 0) return std::nullopt;
  return per_cycle_bits / room_bps;
}

/// A period rounded up to the whole microsecond loop.period_us is given in.
double whole_us(double period_s) { return std::ceil(period_s * 1e6) / 1e6; }

std::string period_text(double period_s) {
  const auto us = std::lround(period_s * 1e6);
  char b[96];
  std::snprintf(b, sizeof b, "loop.period_us: %ld or more (%.0f Hz at most)", us,
                1e6 / static_cast<double>(us));
  return b;
}

std::string group_name(const NodeGroup& g) { return "the " + g.kind + "s (" + g.owner + ")"; }

}  // namespace

BusLoad bus_load(const BusSettings& bus, const std::vector<NodeGroup>& groups, double period_s,
                 std::uint32_t tpdo_every_n) {
  BusLoad l;
  l.bus = bus;
  l.period_s = period_s;
  l.groups = groups;
  if (groups.empty()) return l;
  const double period_ms = period_s * 1e3;
  const double n_tpdo = 1.0 / static_cast<double>(std::max<std::uint32_t>(tpdo_every_n, 1));
  for (const auto& g : groups)
    if (g.rpdo_bytes > 0)
      l.frames.push_back(
          frames("RPDO (" + g.kind + ")", static_cast<double>(g.node_ids.size()), g.rpdo_bytes));
  // One SYNC per bus, whichever driver produces it.
  l.frames.push_back(frames("SYNC", 1.0, bus.sync_counter ? 1 : 0));
  for (const auto& g : groups)
    if (g.tpdo_bytes > 0)
      l.frames.push_back(frames("TPDO (" + g.kind + ")",
                                static_cast<double>(g.node_ids.size()) * n_tpdo, g.tpdo_bytes));
  double heartbeats = bus.master_heartbeat_ms > 0 ? period_ms / bus.master_heartbeat_ms : 0.0;
  for (const auto& g : groups)
    if (g.heartbeat_period_ms > 0 && !counted_guarded(g))
      heartbeats += static_cast<double>(g.node_ids.size()) * period_ms / g.heartbeat_period_ms;
  if (heartbeats > 0) l.frames.push_back(frames("heartbeats", heartbeats, 1));
  for (const auto& g : groups) {
    if (!counted_guarded(g)) continue;
    // The request is a remote frame: its DLC asks for 1 byte, it carries none.
    const double n = static_cast<double>(g.node_ids.size()) * period_ms / g.guard_time_ms;
    l.frames.push_back(frames("guarding requests (" + g.kind + ")", n, 0));
    l.frames.push_back(frames("guarding answers (" + g.kind + ")", n, 1));
  }
  for (const auto& g : groups) {
    if (g.sdo_read_period_ms <= 0) continue;
    const double n =
        2.0 * static_cast<double>(g.node_ids.size()) * period_ms / g.sdo_read_period_ms;
    FrameCount f = frames("SDO reads (" + g.kind + ")", n, 8);
    // A cycle that carries a read carries all of it.
    f.bits_worst = std::max(n, 2.0) * frame_bits_worst_case(false, 8);
    l.frames.push_back(f);
  }
  for (const auto& f : l.frames) {
    l.bits_nominal += f.bits_nominal;
    l.bits_worst += f.bits_worst;
  }
  return l;
}

std::vector<BusLoad> bus_budget(const std::vector<BusUse>& uses, double period_s) {
  struct Bus {
    BusSettings settings;
    std::string owner;
    std::vector<NodeGroup> groups;
  };
  std::vector<Bus> buses;
  for (const auto& u : uses) {
    auto it = std::find_if(buses.begin(), buses.end(),
                           [&](const Bus& b) { return b.settings.interface == u.bus.interface; });
    if (it == buses.end()) {
      buses.push_back({u.bus, u.bus_owner, {u.nodes}});
      continue;
    }
    const BusSettings& a = it->settings;
    const auto disagree = [&](const std::string& key, const std::string& mine,
                              const std::string& theirs) {
      throw std::invalid_argument(u.bus_owner + "." + key + ": " + mine + ", but " + it->owner +
                                  " has " + theirs + " for " + a.interface +
                                  " (the drivers of one interface share its bus)");
    };
    if (a.bitrate_bps != u.bus.bitrate_bps)
      disagree("bitrate", std::to_string(u.bus.bitrate_bps), std::to_string(a.bitrate_bps));
    if (a.max_bus_load != u.bus.max_bus_load)
      disagree("max_bus_load", std::to_string(u.bus.max_bus_load), std::to_string(a.max_bus_load));
    if (a.sync_counter != u.bus.sync_counter)
      disagree("sync_counter_overflow", u.bus.sync_counter ? "a counter" : "no counter",
               a.sync_counter ? "a counter" : "no counter");
    if (a.master_heartbeat_ms != u.bus.master_heartbeat_ms)
      disagree("master_heartbeat_ms", std::to_string(u.bus.master_heartbeat_ms),
               std::to_string(a.master_heartbeat_ms));
    for (const auto& g : it->groups)
      for (const std::uint8_t id : u.nodes.node_ids)
        if (std::find(g.node_ids.begin(), g.node_ids.end(), id) != g.node_ids.end())
          throw std::invalid_argument(u.nodes.owner + ".node_ids: node id " + std::to_string(id) +
                                      " on " + a.interface + " is also one of " + g.owner + "'s");
    it->groups.push_back(u.nodes);
  }
  std::vector<BusLoad> out;
  for (const auto& b : buses) out.push_back(bus_load(b.settings, b.groups, period_s));
  return out;
}

std::string load_line(const BusLoad& l) {
  char b[160];
  std::snprintf(b, sizeof b,
                "%s: %.0f bits per %.0f us cycle (%.0f worst case), %s of %.0f kbit/s"
                " (limit %s)",
                l.bus.interface.c_str(), l.bits_nominal, l.period_s * 1e6, l.bits_worst,
                percent(l.load_worst()).c_str(), l.bus.bitrate_bps / 1e3,
                percent(l.bus.max_bus_load).c_str());
  return b;
}

std::vector<std::string> advice(const BusLoad& l) {
  std::vector<std::string> out;
  const BusSettings& bus = l.bus;
  const auto& groups = l.groups;
  // Another interface for a driver's nodes (every later driver moved away from the first).
  for (std::size_t i = 1; i < groups.size(); ++i) {
    std::vector<NodeGroup> rest = groups;
    rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(i));
    const BusLoad stays = bus_load(bus, rest, l.period_s);
    const BusLoad moved = bus_load(bus, {groups[i]}, l.period_s);
    out.push_back(group_name(groups[i]) + " on an interface of their own: " + bus.interface + " " +
                  percent(stays.load_worst()) + ", the other " + percent(moved.load_worst()) +
                  (stays.fits() && moved.fits() ? ": fits" : ": does not fit"));
  }
  // Fewer mapped objects, where the driver can map fewer.
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const NodeGroup& g = groups[i];
    if (g.tpdo_bytes_reduced == 0 || g.tpdo_bytes_reduced >= g.tpdo_bytes) continue;
    std::vector<NodeGroup> fewer = groups;
    fewer[i].tpdo_bytes = g.tpdo_bytes_reduced;
    out.push_back(g.owner + "." + g.reduce_with + " (" + g.kind + " TPDOs of " +
                  std::to_string(g.tpdo_bytes_reduced) +
                  " bytes): " + verdict(bus_load(bus, fewer, l.period_s)));
  }
  // TPDOs every n-th SYNC.
  {
    std::uint32_t n = 2;
    while (n < kMaxSyncTransmissionType && !bus_load(bus, groups, l.period_s, n).fits()) ++n;
    const BusLoad every_n = bus_load(bus, groups, l.period_s, n);
    out.push_back(every_n.fits() ? "TPDOs every " + ordinal(n) + " SYNC (transmission type " +
                                       std::to_string(n) +
                                       "; the drivers map type 1 today): " + verdict(every_n)
                                 : "TPDOs even every " + ordinal(n) + " SYNC: " + verdict(every_n) +
                                       " (the RPDOs and the SYNC alone are too much)");
  }
  // A longer period.
  if (const auto p = min_period_s(bus, groups, l.period_s))
    out.push_back(period_text(whole_us(*p)) + ": " + verdict(bus_load(bus, groups, whole_us(*p))));
  else
    out.push_back("no loop period fits: the heartbeats alone exceed the limit");
  // A higher bitrate.
  {
    const double needed_bps = l.bits_worst / (bus.max_bus_load * l.period_s);
    const auto* it = std::find_if(std::begin(kCiaBitratesBps), std::end(kCiaBitratesBps),
                                  [&](std::uint32_t b) { return b >= needed_bps; });
    if (it != std::end(kCiaBitratesBps)) {
      BusSettings faster = bus;
      faster.bitrate_bps = *it;
      out.push_back("bitrate: " + std::to_string(*it) + ": " +
                    verdict(bus_load(faster, groups, l.period_s)));
    } else {
      char b[160];
      std::snprintf(b, sizeof b,
                    "no classic CAN bitrate fits: it would take %.0f kbit/s, and classic CAN "
                    "runs at %u kbit/s at most",
                    needed_bps / 1e3, kCiaBitratesBps[std::size(kCiaBitratesBps) - 1] / 1000U);
      out.push_back(b);
    }
  }
  // A split and a longer period together, when neither alone fits.
  for (std::size_t i = 1; i < groups.size(); ++i) {
    std::vector<NodeGroup> rest = groups;
    rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(i));
    const auto a = min_period_s(bus, rest, l.period_s);
    const auto b = min_period_s(bus, {groups[i]}, l.period_s);
    if (!a || !b) continue;
    const double p = whole_us(std::max(*a, *b));
    out.push_back(group_name(groups[i]) + " on an interface of their own and " + period_text(p) +
                  ": " + bus.interface + " " + percent(bus_load(bus, rest, p).load_worst()) +
                  ", the other " + percent(bus_load(bus, {groups[i]}, p).load_worst()) + ": fits");
  }
  return out;
}

}  // namespace rtms::drivers::can
