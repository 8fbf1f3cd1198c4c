#pragma once
// The detail numbers the slave executive gives the supervisor with each fault, so that a
// log line "RUNNING -> FAULT: driver fault (detail 103)" says which device or joint.
// docs/programs.md ("Fault details") lists them for operators.

#include <cstdint>

namespace rtms::executive {

/// Reason kDriverFault: the encoder read kFault or kDown outside BOOT.
inline constexpr std::int32_t kFaultDetailEncoder = 1;
/// Reason kDriverFault: the servo latched a fault; detail = this + the lowest faulted axis
/// (1…6), or this alone when the driver names no axis.
inline constexpr std::int32_t kFaultDetailServoAxisBase = 100;
/// Reason kNonFinite: the measured joint angles q are non-finite or absurd (beyond ±720°,
/// ControlStep's kFlagMeasurementInvalid).
inline constexpr std::int32_t kFaultDetailMeasurement = 1;
/// Reason kLimitViolation: detail = the joint (1…6) found beyond its hard stop by more
/// than hard_stops.margin_deg (control/hard_stop.hpp).

/// The servo fault's detail for a fault-axis mask (bit i: axis i+1). rt-safe.
[[nodiscard]] constexpr std::int32_t servo_fault_detail(std::uint32_t fault_axes) noexcept {
  for (std::int32_t i = 0; i < 32; ++i)
    if (fault_axes & (1u << i)) return kFaultDetailServoAxisBase + i + 1;
  return kFaultDetailServoAxisBase;
}

}  // namespace rtms::executive
