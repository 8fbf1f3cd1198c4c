#pragma once
// A recorded session as master input: the master's angles and buttons read back from an
// MCAP recording (telemetry.format: mcap) — the slave's `/rtms/slave/cycle` (its m*_deg
// are the master angles it received) or the master's `/rtms/master/cycle`. Set-up code.

#include <string>

#include "rtms/sim/master_csv.hpp"

namespace rtms::executive {

/// Throws std::runtime_error naming the file, and the message, of the first defect: no
/// cycle channel, a message that is not a cycle record, times not strictly increasing, a
/// non-finite angle, a file the MCAP reader refuses.
drivers::MasterTrack master_track_from_mcap(const std::string& path);

}  // namespace rtms::executive
