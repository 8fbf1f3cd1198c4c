#pragma once
// The value checks both decoders (binary wire and text codec) apply to a decoded
// message before it is accepted: every number finite, every number within its bound.

#include <array>
#include <cmath>
#include <cstddef>

namespace rtms::net::checks {

template <std::size_t N>
bool all_finite(const std::array<double, N>& v) noexcept {
  for (double x : v) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

/// |x| ≤ max_abs for every element; false for NaN as well.
template <std::size_t N>
bool all_within(const std::array<double, N>& v, double max_abs) noexcept {
  for (double x : v) {
    if (!(std::fabs(x) <= max_abs)) return false;
  }
  return true;
}

}  // namespace rtms::net::checks
