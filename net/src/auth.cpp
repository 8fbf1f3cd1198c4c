#include "rtms/net/auth.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace rtms::net {

static_assert(kKeyBytes == crypto_auth_KEYBYTES && kTagBytes == crypto_auth_BYTES);
static_assert(kKeyBytes == crypto_auth_hmacsha512256_KEYBYTES &&
              kTagBytes == crypto_auth_hmacsha512256_BYTES);
// crypto_auth is HMAC-SHA-512-256 in every libsodium release; the link's tags must be
// exactly crypto_auth's, which the precomputed state below reproduces.
static_assert(sizeof(crypto_auth_hmacsha512256_state) == 416,
              "Authenticator::keyed_state_ must hold crypto_auth_hmacsha512256_state");
static_assert(alignof(crypto_auth_hmacsha512256_state) <= 16);

Key::Key(std::span<const std::uint8_t, kKeyBytes> bytes) noexcept {
  std::memcpy(bytes_.data(), bytes.data(), kKeyBytes);
}
Key::Key(const Key& other) noexcept : bytes_(other.bytes_) {}
Key& Key::operator=(const Key& other) noexcept {
  bytes_ = other.bytes_;
  return *this;
}
Key::~Key() { sodium_memzero(bytes_.data(), bytes_.size()); }

void ensure_sodium() {
  // 0: initialised now, 1: already, -1: failure (no entropy source).
  if (sodium_init() < 0) {
    throw std::runtime_error("net: libsodium cannot be initialised (no entropy source?)");
  }
}

std::uint64_t random_session_id() {
  ensure_sodium();
  std::uint64_t id = 0;
  while (id == 0) randombytes_buf(&id, sizeof id);
  return id;
}

namespace {

std::string mode_string(mode_t mode) {
  char s[8];
  std::snprintf(s, sizeof s, "%04o", static_cast<unsigned>(mode & 07777));
  return s;
}

int hex_value(unsigned char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

class Fd {
 public:
  explicit Fd(int fd) noexcept : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  [[nodiscard]] int get() const noexcept { return fd_; }

 private:
  int fd_;
};

}  // namespace

Key load_key_file(const std::string& path) {
  const std::string where = "key file '" + path + "'";
  // The mode is checked on the opened descriptor, so the file read is the file checked.
  const Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY));
  if (fd.get() < 0) {
    throw std::runtime_error(where + " cannot be opened: " + std::strerror(errno));
  }
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    throw std::runtime_error(where + " cannot be examined: " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) {
    throw std::runtime_error(where + " is not a regular file");
  }
  if ((st.st_mode & (S_IROTH | S_IWOTH)) != 0) {
    throw std::runtime_error(
        where + " is " + ((st.st_mode & S_IROTH) != 0 ? "readable" : "writable") +
        " by every user (mode " + mode_string(st.st_mode) +
        "): anyone on this machine could forge datagrams; run chmod 600 '" + path + "'");
  }

  // Room for 64 hex digits, a line end and one byte more to tell "too long".
  unsigned char buf[72];
  std::size_t n = 0;
  while (n < sizeof buf) {
    const ssize_t r = ::read(fd.get(), buf + n, sizeof buf - n);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      sodium_memzero(buf, sizeof buf);
      throw std::runtime_error(where + " cannot be read: " + std::strerror(errno));
    }
    if (r == 0) break;
    n += static_cast<std::size_t>(r);
  }

  std::array<std::uint8_t, kKeyBytes> bytes{};
  bool ok = false;
  if (n == kKeyBytes) {
    std::memcpy(bytes.data(), buf, kKeyBytes);
    ok = true;
  } else {
    std::size_t len = n;
    while (len > 0 && (buf[len - 1] == '\n' || buf[len - 1] == '\r')) --len;
    if (len == 2 * kKeyBytes) {
      ok = true;
      for (std::size_t i = 0; i < kKeyBytes && ok; ++i) {
        const int hi = hex_value(buf[2 * i]);
        const int lo = hex_value(buf[2 * i + 1]);
        ok = hi >= 0 && lo >= 0;
        bytes[i] = static_cast<std::uint8_t>(ok ? hi * 16 + lo : 0);
      }
      if (!ok) {
        sodium_memzero(buf, sizeof buf);
        sodium_memzero(bytes.data(), bytes.size());
        throw std::runtime_error(where + " has 64 characters but they are not all hex digits");
      }
    }
  }
  sodium_memzero(buf, sizeof buf);
  if (!ok) {
    throw std::runtime_error(where + " holds " +
                             (n >= sizeof buf ? "more than 70" : std::to_string(n)) +
                             " bytes: expected 32 raw bytes or 64 hex digits (make one with: "
                             "(umask 077; head -c 32 /dev/urandom > '" +
                             path + "'))");
  }
  if (sodium_is_zero(bytes.data(), bytes.size()) == 1) {
    throw std::runtime_error(where + " is all zeros: use a random key");
  }
  const Key key(bytes);
  sodium_memzero(bytes.data(), bytes.size());
  return key;
}

// The keyed state lives in opaque bytes (see auth.hpp) and moves in and out by memcpy,
// which is defined for a trivially copyable C struct without any aliasing question.
Authenticator::Authenticator(const Key& key) {
  ensure_sodium();
  crypto_auth_hmacsha512256_state st;
  crypto_auth_hmacsha512256_init(&st, key.bytes().data(), kKeyBytes);
  std::memcpy(keyed_state_, &st, sizeof st);
  sodium_memzero(&st, sizeof st);
}

Authenticator::~Authenticator() { sodium_memzero(keyed_state_, sizeof keyed_state_); }

void Authenticator::sign(std::span<const std::uint8_t> data,
                         std::span<std::uint8_t, kTagBytes> tag) const noexcept {
  // The keyed state is copied, so const calls from several threads never share one.
  crypto_auth_hmacsha512256_state st;
  std::memcpy(&st, keyed_state_, sizeof st);
  crypto_auth_hmacsha512256_update(&st, data.data(), data.size());
  crypto_auth_hmacsha512256_final(&st, tag.data());
  // The copy is as good as the key (it signs anything): leave none of it on the stack.
  sodium_memzero(&st, sizeof st);
}

bool Authenticator::verify(std::span<const std::uint8_t> data,
                           std::span<const std::uint8_t, kTagBytes> tag) const noexcept {
  std::uint8_t expected[kTagBytes];
  sign(data, expected);
  const bool ok = crypto_verify_32(expected, tag.data()) == 0;
  sodium_memzero(expected, sizeof expected);
  return ok;
}

}  // namespace rtms::net
