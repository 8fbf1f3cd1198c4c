#pragma once
// Datagram authentication: HMAC-SHA-512-256 (libsodium's crypto_auth) with a 32-byte
// shared key read from a file.
//
// The key file holds exactly 32 raw bytes, or 64 hex digits (optionally followed by a
// newline); it must be a regular file that other users can neither read nor write:
//
//   (umask 077; head -c 32 /dev/urandom > /etc/rtms/link.key)
//
// Authenticator precomputes the HMAC's inner and outer key blocks once, so each tag
// costs two SHA-512 compressions for a packet of rtms's size instead of four; the tags
// are exactly crypto_auth's (a test checks). verify() compares in constant time.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace rtms::net {

inline constexpr std::size_t kKeyBytes = 32;  ///< crypto_auth_KEYBYTES
inline constexpr std::size_t kTagBytes = 32;  ///< crypto_auth_BYTES

/// A secret key; its bytes are wiped when it goes out of scope.
class Key {
 public:
  Key() noexcept = default;
  explicit Key(std::span<const std::uint8_t, kKeyBytes> bytes) noexcept;
  Key(const Key& other) noexcept;
  Key& operator=(const Key& other) noexcept;
  ~Key();
  [[nodiscard]] const std::array<std::uint8_t, kKeyBytes>& bytes() const noexcept { return bytes_; }

 private:
  std::array<std::uint8_t, kKeyBytes> bytes_{};
};

/// Reads a key file (format above). Throws std::runtime_error with a message that names
/// the file and says what to do: missing or unreadable, not a regular file, readable or
/// writable by other users, wrong length, not hex, all zeros. Set-up code.
[[nodiscard]] Key load_key_file(const std::string& path);

/// Initialises libsodium (idempotent, thread-safe). Throws std::runtime_error if it
/// cannot. Every entry point of net that needs libsodium calls it.
void ensure_sodium();

/// A random non-zero 64-bit number from libsodium's CSPRNG (session ids).
[[nodiscard]] std::uint64_t random_session_id();

class Authenticator {
 public:
  /// Throws std::runtime_error if libsodium cannot be initialised (set-up code).
  explicit Authenticator(const Key& key);
  Authenticator(const Authenticator&) = delete;
  Authenticator& operator=(const Authenticator&) = delete;
  ~Authenticator();

  /// tag = HMAC-SHA-512-256(key, data). rt-safe; const, so one Authenticator may serve
  /// several threads.
  void sign(std::span<const std::uint8_t> data,
            std::span<std::uint8_t, kTagBytes> tag) const noexcept;
  /// Whether tag is the tag of data, compared in constant time. rt-safe.
  [[nodiscard]] bool verify(std::span<const std::uint8_t> data,
                            std::span<const std::uint8_t, kTagBytes> tag) const noexcept;

 private:
  // crypto_auth_hmacsha512256_state (two SHA-512 states, 416 bytes), kept opaque so the
  // public header does not need sodium.h; auth.cpp checks the size and alignment.
  alignas(16) unsigned char keyed_state_[416];
};

}  // namespace rtms::net
