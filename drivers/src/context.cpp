#include "rtms/drivers/context.hpp"

#include <filesystem>

#include "rtms/drivers/interfaces.hpp"

namespace rtms::drivers {

std::string_view to_string(IoStatus s) noexcept {
  switch (s) {
    case IoStatus::kOk:
      return "ok";
    case IoStatus::kStale:
      return "stale";
    case IoStatus::kFault:
      return "fault";
    case IoStatus::kDown:
      return "down";
    case IoStatus::kNotReady:
      return "not ready";
  }
  return "?";
}

std::string_view to_string(DriverKind k) noexcept {
  switch (k) {
    case DriverKind::kEncoder:
      return "encoder";
    case DriverKind::kServo:
      return "servo";
    case DriverKind::kHaptic:
      return "haptic";
  }
  return "?";
}

std::string DriverContext::resolve(const std::string& path) const {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return path;
  return (std::filesystem::path(config_dir) / p).lexically_normal().string();
}

}  // namespace rtms::drivers
