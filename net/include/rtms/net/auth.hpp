#pragma once
// Datagram authentication: HMAC-SHA-512-256 (libsodium's crypto_auth) with a 32-byte
// shared key read from a file.
//
// The key file holds exactly 32 raw bytes, or 64 hex digits (optionally followed by one
// line end), not all zeros. It is a secret that signs commands to the arm, so only the
// account that loads it may read it and nobody but that account or root may be able to
// replace it (key_file_faults() below has the rule; the loader and rtms-check both
// apply it). rtms-keygen makes one (create_key_file() below):
//
//   rtms-keygen /etc/rtms/rtms.key
//
// Authenticator precomputes the HMAC's inner and outer key blocks once, so each tag
// costs two SHA-512 compressions for a packet of rtms's size instead of four; the tags
// are exactly crypto_auth's (a test checks). verify() compares in constant time.

#include <sys/types.h>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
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

/// The longest key file: 64 hex digits and a "\r\n".
inline constexpr std::size_t kKeyFileMaxBytes = 2 * kKeyBytes + 2;

/// What the key-file rule reads of a file (from stat()).
struct KeyFileMeta {
  mode_t mode = 0;
  uid_t uid = 0;
  gid_t gid = 0;
};

/// The account that loads the key (the slave's service user).
struct KeyReader {
  uid_t uid = 0;
  gid_t gid = 0;               ///< its primary group
  bool group_private = false;  ///< that group lists no member but this account
  /// The account `name` (uid, primary gid) with its group looked up in the system's
  /// group database. Set-up code.
  [[nodiscard]] static KeyReader of(uid_t uid, gid_t gid, const std::string& name);
  /// This process's effective user, as load_key_file() judges for itself. Set-up code.
  [[nodiscard]] static KeyReader this_process();
};

/// Bits of key_file_faults().
enum KeyFileFault : unsigned {
  kKeyNotRegular = 1u << 0,     ///< not a regular file (nothing else is judged)
  kKeyOpenToOthers = 1u << 1,   ///< any permission bit for other users
  kKeyGroupWritable = 1u << 2,  ///< its group's members could replace it
  kKeyForeignOwner = 1u << 3,   ///< owned neither by the reader nor by root
  kKeyGroupShared = 1u << 4,    ///< group-readable, and the group is not the reader's own
  kKeyUnreadable = 1u << 5,     ///< the reader cannot read it (owner and group rules kept)
};

/// The one rule for where a key may live, for the loader and rtms-check: a regular file,
/// nothing for other users, not writable by its group, owned by the reader or by root,
/// readable by its group only when that is the reader's private group (root:rtms 0640,
/// docs/deployment.md), and readable by the reader. Without a reader (rtms-check with
/// no such user) only the first three are judged. 0 when the file passes.
[[nodiscard]] unsigned key_file_faults(const KeyFileMeta& file, const KeyReader* reader) noexcept;

/// How a key file's content reads.
enum class KeyText : std::uint8_t { kRaw, kHex, kWrongLength, kNotHex, kAllZero };

/// The one rule for a key file's content: exactly 32 bytes are the key; 64 hex digits
/// (either case) optionally followed by "\n" or "\r\n" are its hex form; anything else
/// is kWrongLength, or kNotHex when the length fits the hex form. A key of 32 zero bytes
/// is kAllZero. `key` is written only for kRaw and kHex.
[[nodiscard]] KeyText parse_key_text(std::span<const std::uint8_t> text,
                                     std::array<std::uint8_t, kKeyBytes>& key) noexcept;

/// Reads a key file (format above), judged by key_file_faults() for this process and by
/// parse_key_text(). Throws std::runtime_error with a message that names the file and
/// says what to do: missing or unreadable, not a regular file, open to other users,
/// writable by its group, owned by another user, readable by a shared group, wrong
/// length, not hex, all zeros. A missing file's message names the command that makes
/// one (rtms-keygen PATH). Set-up code.
[[nodiscard]] Key load_key_file(const std::string& path);

/// Makes a new key file at `path`: 32 bytes from libsodium's CSPRNG (never all zeros),
/// mode 0600 whatever the umask, owned by this process's user. The file is created with
/// O_CREAT|O_EXCL, so an existing file (or a symbolic link) is never replaced: a key in
/// use has a copy on the other PC, and replacing one side's would silently cut the link.
/// Missing parent folders are created with mode 0700 (they hold a secret; an admin who
/// wants a group to read the key sets the folder's group and mode, as
/// docs/deployment.md shows for /etc/rtms). A partly written file is removed. Throws
/// std::runtime_error naming the file (or folder) and the reason; KeyFileExists when
/// the file is already there. Set-up code.
void create_key_file(const std::string& path);

/// Random bytes in a live-view token (telemetry.live.token_file): 32, written as 64 hex
/// digits and a newline.
inline constexpr std::size_t kTokenRandomBytes = 32;
/// A new token file for the live view at `path`, as create_key_file() makes a key (mode
/// 0600, never replacing a file, folders 0700): 64 hex digits and a newline. Throws as
/// create_key_file() does.
void create_token_file(const std::string& path);

/// create_key_file()'s error when the file already exists (the one a caller may tell).
struct KeyFileExists : std::runtime_error {
  using std::runtime_error::runtime_error;
};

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
