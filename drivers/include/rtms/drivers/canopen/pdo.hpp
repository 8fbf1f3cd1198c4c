#pragma once
// PDO mapping and packing (CiA 301 §7.4.7): a PDO's payload is its mapped objects laid
// end to end, little-endian, each 8, 16 or 32 bits. A PdoLayout is the list of mapped
// objects; it gives the mapping words written to 0x1600+/0x1A00+ at start-up and packs
// and unpacks the payload each cycle without allocation.

#include <array>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <span>

#include "rtms/drivers/canopen/canopen.hpp"

namespace rtms::drivers::canopen {

struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t bits = 0;  ///< 8, 16 or 32
};

class PdoLayout {
 public:
  static constexpr std::size_t kMaxEntries = 8;

  /// Throws std::invalid_argument if there are more than 8 entries, a width other than
  /// 8/16/32 bits, or more than 64 bits in total (a classic frame). Set-up.
  PdoLayout(std::initializer_list<PdoEntry> entries);
  /// An empty layout (no entries, 0 bytes).
  PdoLayout() noexcept = default;
  /// The layout a device's mapping words describe (what it reports in 0x1600+/0x1A00+),
  /// or nothing when they do not make a classic frame of 8/16/32-bit entries. rt-safe.
  [[nodiscard]] static std::optional<PdoLayout> from_words(
      std::span<const std::uint32_t> words) noexcept;
  /// The position of the first entry for (index, sub), or nothing. rt-safe.
  [[nodiscard]] std::optional<std::size_t> find(std::uint16_t index,
                                                std::uint8_t sub = 0) const noexcept;

  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  [[nodiscard]] const PdoEntry& entry(std::size_t i) const noexcept { return entries_[i]; }
  /// Payload bytes of the whole PDO.
  [[nodiscard]] std::uint8_t bytes() const noexcept { return bytes_; }
  /// The mapping word of entry i: index << 16 | sub << 8 | bits.
  [[nodiscard]] std::uint32_t mapping_word(std::size_t i) const noexcept;
  /// The entry a mapping word describes.
  [[nodiscard]] static PdoEntry from_mapping_word(std::uint32_t word) noexcept;

  /// Writes entry i's raw value (truncated to its width). rt-safe.
  void put(CanFrame& f, std::size_t i, std::uint32_t raw) const noexcept;
  /// Entry i's raw value, zero-extended. rt-safe.
  [[nodiscard]] std::uint32_t get(const CanFrame& f, std::size_t i) const noexcept;
  /// Entry i's value, sign-extended from its width. rt-safe.
  [[nodiscard]] std::int32_t get_signed(const CanFrame& f, std::size_t i) const noexcept;
  /// A frame with this PDO's id and length, payload zero. rt-safe.
  [[nodiscard]] CanFrame frame(std::uint32_t cob_id) const noexcept;

 private:
  [[nodiscard]] bool append(const PdoEntry& e) noexcept;

  std::array<PdoEntry, kMaxEntries> entries_{};
  std::array<std::uint8_t, kMaxEntries> offsets_{};
  std::size_t count_ = 0;
  std::uint8_t bytes_ = 0;
};

}  // namespace rtms::drivers::canopen
