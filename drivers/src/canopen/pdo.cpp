#include "rtms/drivers/canopen/pdo.hpp"

#include <stdexcept>
#include <string>

namespace rtms::drivers::canopen {

PdoLayout::PdoLayout(std::initializer_list<PdoEntry> entries) {
  if (entries.size() > kMaxEntries)
    throw std::invalid_argument("PDO layout: " + std::to_string(entries.size()) +
                                " entries, at most 8");
  unsigned bits = 0;
  for (const PdoEntry& e : entries) {
    if (e.bits != 8 && e.bits != 16 && e.bits != 32)
      throw std::invalid_argument("PDO layout: object " + std::to_string(e.index) + " has " +
                                  std::to_string(e.bits) + " bits; 8, 16 or 32 are supported");
    offsets_[count_] = static_cast<std::uint8_t>(bits / 8);
    entries_[count_++] = e;
    bits += e.bits;
  }
  if (bits > 64)
    throw std::invalid_argument("PDO layout: " + std::to_string(bits) +
                                " bits do not fit a classic CAN frame (64)");
  bytes_ = static_cast<std::uint8_t>(bits / 8);
}

bool PdoLayout::append(const PdoEntry& e) noexcept {
  if (count_ == kMaxEntries || (e.bits != 8 && e.bits != 16 && e.bits != 32) ||
      bytes_ * 8U + e.bits > 64U)
    return false;
  offsets_[count_] = bytes_;
  entries_[count_++] = e;
  bytes_ = static_cast<std::uint8_t>(bytes_ + e.bits / 8U);
  return true;
}

std::optional<PdoLayout> PdoLayout::from_words(std::span<const std::uint32_t> words) noexcept {
  PdoLayout l;
  for (const std::uint32_t w : words)
    if (!l.append(from_mapping_word(w))) return std::nullopt;
  return l;
}

std::optional<std::size_t> PdoLayout::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  for (std::size_t i = 0; i < count_; ++i)
    if (entries_[i].index == index && entries_[i].sub == sub) return i;
  return std::nullopt;
}

std::uint32_t PdoLayout::mapping_word(std::size_t i) const noexcept {
  const PdoEntry& e = entries_[i];
  return (static_cast<std::uint32_t>(e.index) << 16) | (static_cast<std::uint32_t>(e.sub) << 8) |
         e.bits;
}

PdoEntry PdoLayout::from_mapping_word(std::uint32_t word) noexcept {
  return {static_cast<std::uint16_t>(word >> 16), static_cast<std::uint8_t>(word >> 8),
          static_cast<std::uint8_t>(word)};
}

void PdoLayout::put(CanFrame& f, std::size_t i, std::uint32_t raw) const noexcept {
  put_le(f, offsets_[i], raw, entries_[i].bits / 8U);
}

std::uint32_t PdoLayout::get(const CanFrame& f, std::size_t i) const noexcept {
  return static_cast<std::uint32_t>(get_le(f, offsets_[i], entries_[i].bits / 8U));
}

std::int32_t PdoLayout::get_signed(const CanFrame& f, std::size_t i) const noexcept {
  const std::uint32_t raw = get(f, i);
  switch (entries_[i].bits) {
    case 8:
      return static_cast<std::int8_t>(raw);
    case 16:
      return static_cast<std::int16_t>(raw);
    default:
      return static_cast<std::int32_t>(raw);
  }
}

CanFrame PdoLayout::frame(std::uint32_t cob_id) const noexcept {
  CanFrame f;
  f.id = cob_id & can::kStandardIdMask;
  f.len = bytes_;
  return f;
}

}  // namespace rtms::drivers::canopen
