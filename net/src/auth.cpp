#include "rtms/net/auth.hpp"

#include <fcntl.h>
#include <grp.h>
#include <pwd.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <vector>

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

KeyReader KeyReader::of(uid_t uid, gid_t gid, const std::string& name) {
  KeyReader r{uid, gid, false};
  std::vector<char> buf(16384);
  group gr{};
  group* found = nullptr;
  if (::getgrgid_r(gid, &gr, buf.data(), buf.size(), &found) == 0 && found != nullptr) {
    // Users whose primary group it is are not listed; anyone listed shares it.
    r.group_private = true;
    for (char** m = gr.gr_mem; m != nullptr && *m != nullptr; ++m)
      r.group_private = r.group_private && name == *m;
  }
  return r;
}

KeyReader KeyReader::this_process() {
  const uid_t uid = ::geteuid();
  std::vector<char> buf(16384);
  passwd pw{};
  passwd* found = nullptr;
  if (::getpwuid_r(uid, &pw, buf.data(), buf.size(), &found) == 0 && found != nullptr)
    return of(uid, pw.pw_gid, pw.pw_name);
  // No passwd entry (containers): the effective group stands in for the primary one.
  return of(uid, ::getegid(), "");
}

unsigned key_file_faults(const KeyFileMeta& f, const KeyReader* reader) noexcept {
  if (!S_ISREG(f.mode)) return kKeyNotRegular;
  unsigned faults = 0;
  if ((f.mode & S_IRWXO) != 0) faults |= kKeyOpenToOthers;
  if ((f.mode & S_IWGRP) != 0) faults |= kKeyGroupWritable;
  if (reader == nullptr) return faults;
  const bool by_reader = f.uid == reader->uid;
  if (!by_reader && f.uid != 0) faults |= kKeyForeignOwner;
  const bool own_group = f.gid == reader->gid && reader->group_private;
  if ((f.mode & S_IRGRP) != 0 && !own_group) faults |= kKeyGroupShared;
  const bool readable = reader->uid == 0 || (by_reader && (f.mode & S_IRUSR) != 0) ||
                        (own_group && (f.mode & S_IRGRP) != 0);
  // An owner that is not the reader's is the fault to fix first: chown makes it readable.
  if (!readable && (faults & kKeyForeignOwner) == 0) faults |= kKeyUnreadable;
  return faults;
}

KeyText parse_key_text(std::span<const std::uint8_t> text,
                       std::array<std::uint8_t, kKeyBytes>& key) noexcept {
  std::array<std::uint8_t, kKeyBytes> bytes{};
  KeyText kind = KeyText::kRaw;
  if (text.size() == kKeyBytes) {
    std::memcpy(bytes.data(), text.data(), kKeyBytes);
  } else {
    std::size_t len = text.size();
    if (len == 2 * kKeyBytes + 1 && text[len - 1] == '\n')
      len -= 1;
    else if (len == 2 * kKeyBytes + 2 && text[len - 2] == '\r' && text[len - 1] == '\n')
      len -= 2;
    if (len != 2 * kKeyBytes) return KeyText::kWrongLength;
    for (std::size_t i = 0; i < kKeyBytes; ++i) {
      const int hi = hex_value(text[2 * i]);
      const int lo = hex_value(text[2 * i + 1]);
      if (hi < 0 || lo < 0) {
        sodium_memzero(bytes.data(), bytes.size());
        return KeyText::kNotHex;
      }
      bytes[i] = static_cast<std::uint8_t>(hi * 16 + lo);
    }
    kind = KeyText::kHex;
  }
  if (sodium_is_zero(bytes.data(), bytes.size()) == 1) return KeyText::kAllZero;
  key = bytes;
  sodium_memzero(bytes.data(), bytes.size());
  return kind;
}

namespace {

// It opens: a first start usually has no key yet, so a missing one says which command
// makes it. The descriptor is returned so that the checks below examine the file read.
int open_key_file(const std::string& path, const std::string& where) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    const int err = errno;
    const std::string hint = err == ENOENT ? "; make one with: rtms-keygen " + path : "";
    throw std::runtime_error(where + " cannot be opened: " + std::strerror(err) + hint);
  }
  return fd;
}

// Its type, mode and owner by key_file_faults' rule: a key others can read lets them forge
// datagrams, one others can write lets them replace it. The first fault found is refused,
// with the command that fixes it.
void refuse_unsafe_key_file(const struct stat& st, const std::string& path,
                            const std::string& where) {
  const KeyReader me = KeyReader::this_process();
  const unsigned faults = key_file_faults({st.st_mode, st.st_uid, st.st_gid}, &me);
  const std::string mode = " (mode " + mode_string(st.st_mode) + ")";
  if ((faults & kKeyNotRegular) != 0) {
    throw std::runtime_error(where + " is not a regular file");
  }
  if ((faults & kKeyOpenToOthers) != 0) {
    const char* how = (st.st_mode & S_IROTH) != 0   ? "readable"
                      : (st.st_mode & S_IWOTH) != 0 ? "writable"
                                                    : "open";
    throw std::runtime_error(where + " is " + how + " by every user" + mode +
                             ": anyone on this machine could forge datagrams; run chmod 600 '" +
                             path + "'");
  }
  if ((faults & kKeyGroupWritable) != 0) {
    throw std::runtime_error(where + " is writable by its group (gid " + std::to_string(st.st_gid) +
                             ")" + mode + ": its members could replace the key; run chmod g-w '" +
                             path + "'");
  }
  if ((faults & kKeyForeignOwner) != 0) {
    throw std::runtime_error(where + " is owned by uid " + std::to_string(st.st_uid) +
                             ", neither by this process's user (uid " + std::to_string(me.uid) +
                             ") nor by root: that user could replace the key; run chown " +
                             std::to_string(me.uid) + " '" + path + "'");
  }
  if ((faults & kKeyGroupShared) != 0) {
    throw std::runtime_error(where + " is readable by group gid " + std::to_string(st.st_gid) +
                             ", not this user's own group" + mode +
                             ": its members could forge datagrams; run chmod g= '" + path + "'");
  }
  if ((faults & kKeyUnreadable) != 0) {
    throw std::runtime_error(where + " is not readable by its owner" + mode + "; run chmod 600 '" +
                             path + "'");
  }
}

// Its bytes, up to the buffer's size (more than the longest key file, to tell "too long");
// the buffer is wiped if the read fails part way.
std::size_t read_key_text(int fd, std::span<unsigned char> buf, const std::string& where) {
  std::size_t n = 0;
  while (n < buf.size()) {
    const ssize_t r = ::read(fd, buf.data() + n, buf.size() - n);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      sodium_memzero(buf.data(), buf.size());
      throw std::runtime_error(where + " cannot be read: " + std::strerror(errno));
    }
    if (r == 0) break;
    n += static_cast<std::size_t>(r);
  }
  return n;
}

// Its format and the key's entropy: 32 raw bytes or 64 hex digits, and not all zeros.
void refuse_bad_key_text(KeyText kind, std::size_t n, bool more, const std::string& path,
                         const std::string& where) {
  switch (kind) {
    case KeyText::kRaw:
    case KeyText::kHex:
      return;
    case KeyText::kNotHex:
      throw std::runtime_error(where + " has 64 characters but they are not all hex digits");
    case KeyText::kAllZero:
      throw std::runtime_error(where + " is all zeros: use a random key");
    case KeyText::kWrongLength:
      throw std::runtime_error(where + " holds " + (more ? "more than 70" : std::to_string(n)) +
                               " bytes: expected 32 raw bytes or 64 hex digits (make a new one "
                               "with: rm '" +
                               path + "' && rtms-keygen '" + path +
                               "', then copy it to the other PC)");
  }
}

}  // namespace

Key load_key_file(const std::string& path) {
  const std::string where = "key file '" + path + "'";
  const Fd fd(open_key_file(path, where));
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    throw std::runtime_error(where + " cannot be examined: " + std::strerror(errno));
  }
  refuse_unsafe_key_file(st, path, where);

  // Room for the longest key file and a few bytes more to tell "too long".
  unsigned char buf[72];
  static_assert(sizeof buf > kKeyFileMaxBytes);
  const std::size_t n = read_key_text(fd.get(), buf, where);
  std::array<std::uint8_t, kKeyBytes> bytes{};
  const KeyText kind = parse_key_text(std::span<const std::uint8_t>(buf, n), bytes);
  sodium_memzero(buf, sizeof buf);
  refuse_bad_key_text(kind, n, n >= sizeof buf, path, where);
  const Key key(bytes);
  sodium_memzero(bytes.data(), bytes.size());
  return key;
}

namespace {

/// mkdir -p of path's parent folders, each new one with mode 0700.
void create_parent_folders(const std::string& path) {
  for (std::size_t slash = path.find('/', 1); slash != std::string::npos;
       slash = path.find('/', slash + 1)) {
    const std::string folder = path.substr(0, slash);
    if (folder.empty() || folder.back() == '/') continue;
    if (::mkdir(folder.c_str(), 0700) == 0) {
      // The umask may have taken the owner's bits, which would leave the folder unusable.
      if (::chmod(folder.c_str(), 0700) != 0)
        throw std::runtime_error("folder '" + folder + "' for key file '" + path +
                                 "' cannot be given mode 0700: " + std::strerror(errno));
      continue;
    }
    const int err = errno;
    struct stat st {};
    if (err == EEXIST && ::stat(folder.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) continue;
    throw std::runtime_error(
        "folder '" + folder + "' for key file '" + path +
        "' cannot be created: " + std::strerror(err == EEXIST ? ENOTDIR : err));
  }
}

}  // namespace

namespace {

// A new file of `bytes` at `path`, mode 0600, never replacing one (create_key_file,
// create_token_file). `bytes` is wiped here.
void create_secret_file(const std::string& path, const char* what, std::uint8_t* bytes,
                        std::size_t size) {
  const std::string where = std::string(what) + " '" + path + "'";
  const auto wipe = [&] { sodium_memzero(bytes, size); };
  if (path.empty()) {
    wipe();
    throw std::runtime_error(std::string(what) + ": the path is empty");
  }
  try {
    create_parent_folders(path);
  } catch (...) {
    wipe();
    throw;
  }
  // O_EXCL also refuses a symbolic link at path, dangling or not.
  const Fd fd(::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOCTTY, 0600));
  if (fd.get() < 0) {
    const int err = errno;
    wipe();
    if (err == EEXIST) {
      throw KeyFileExists(where +
                          " already exists: it is left as it is (the other side holds a copy of "
                          "a secret in use); to make a new one, remove it first, then copy the "
                          "new one to where it is needed");
    }
    throw std::runtime_error(where + " cannot be created: " + std::strerror(err));
  }
  const auto fail = [&](const char* why, int err) {
    wipe();
    ::unlink(path.c_str());
    throw std::runtime_error(where + " " + why + ": " + std::strerror(err) +
                             " (the partial file was removed)");
  };
  // The umask may have taken bits off 0600; the loader needs the owner's read bit.
  if (::fchmod(fd.get(), 0600) != 0) fail("cannot be given mode 0600", errno);
  std::size_t n = 0;
  while (n < size) {
    const ssize_t w = ::write(fd.get(), bytes + n, size - n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) fail("cannot be written", w < 0 ? errno : EIO);
    n += static_cast<std::size_t>(w);
  }
  wipe();
  if (::fsync(fd.get()) != 0) fail("cannot be flushed to disk", errno);
}

}  // namespace

void create_key_file(const std::string& path) {
  ensure_sodium();
  std::array<std::uint8_t, kKeyBytes> bytes{};
  do {
    randombytes_buf(bytes.data(), bytes.size());
  } while (sodium_is_zero(bytes.data(), bytes.size()) == 1);
  create_secret_file(path, "key file", bytes.data(), bytes.size());
}

void create_token_file(const std::string& path) {
  ensure_sodium();
  std::array<std::uint8_t, kTokenRandomBytes> random{};
  randombytes_buf(random.data(), random.size());
  // Hex: it travels in a URL (?token=…) and a header unescaped.
  std::array<char, 2 * kTokenRandomBytes + 2> text{};
  sodium_bin2hex(text.data(), text.size() - 1, random.data(), random.size());
  sodium_memzero(random.data(), random.size());
  text[2 * kTokenRandomBytes] = '\n';
  create_secret_file(path, "token file", reinterpret_cast<std::uint8_t*>(text.data()),
                     2 * kTokenRandomBytes + 1);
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
