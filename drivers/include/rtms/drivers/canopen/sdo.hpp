#pragma once
// SDO client (CiA 301 §7.2.4.3): expedited transfers of objects up to 4 bytes and
// segmented transfers of objects up to kMaxData bytes (the device name 0x1008, the
// versions 0x1009/0x100A, vendor strings, DOMAIN objects). One transfer at a time per
// node; the client builds each request, checks each answer and times out on the caller's
// clock. It never sends by itself: each call hands back the frame to send, so the same
// client serves the bus, the tests and the replay.
//
// A segmented transfer is one request and one answer per segment of up to 7 bytes: the
// answer to each request goes into on_frame(), which returns the next request (the next
// download segment, or the next upload-segment request) for the caller to send. A caller
// that sends it on its next 1 ms cycle reads a 20-byte device name in 4 cycles (the
// initiate and 3 segments). The timeout covers each answer on its own: an answer that
// continues the transfer restarts it at the next poll(), the call in which the caller
// sends the next request.
//
// How a transfer ends, in status():
//   kDone      confirmed; an upload's bytes are in data() (and value() for ≤ 4 bytes)
//   kAborted   the server aborted it (abort_code() is the server's code), or the client
//              did because the object is longer than kMaxData (0x05040005 out of memory,
//              returned by on_frame to send to the server)
//   kTimedOut  no answer within the timeout (poll() returns the abort 0x05040000)
//   kProtocol  an answer that breaks CiA 301. Mid-transfer, where the server would wait
//              for the next request, on_frame returns an abort for it: the toggle bit not
//              alternated (0x05030000), an unexpected command specifier or an answer not
//              8 bytes long (0x05040001), more bytes than the server indicated
//              (0x06070012, too high) or fewer once it said the last segment had come
//              (0x06070013, too low); abort_code() is the code sent. At the initiate, an
//              answer for another object, of the wrong kind or not 8 bytes long ends the
//              transfer with no abort and abort_code() 0, as before.
// A download of more than kMaxData bytes does not start: status() is kProtocol at once
// with abort_code() 0x05040005, and the frame returned is that abort (a server with no
// transfer open ignores it; there is no need to send it).
//
// Block transfer (CiA 301 §7.2.4.3.9 ff.) is not implemented; the client never asks for
// it, so no server uses it.
//
// Memory: the bytes live in a fixed buffer of kMaxData in the client; nothing here
// allocates except sdo_abort_message(), which is for set-up and logs.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "rtms/drivers/canopen/canopen.hpp"

namespace rtms::drivers::canopen {

namespace sdo {
// Command specifiers of byte 0 (bits 7…5), and its other fields.
inline constexpr std::uint8_t kDownloadSegment = 0x00;          ///< ccs 0
inline constexpr std::uint8_t kDownloadRequest = 0x20;          ///< ccs 1 (initiate)
inline constexpr std::uint8_t kUploadRequest = 0x40;            ///< ccs 2 (initiate)
inline constexpr std::uint8_t kUploadSegmentRequest = 0x60;     ///< ccs 3
inline constexpr std::uint8_t kUploadSegmentResponse = 0x00;    ///< scs 0
inline constexpr std::uint8_t kDownloadSegmentResponse = 0x20;  ///< scs 1
inline constexpr std::uint8_t kUploadResponse = 0x40;           ///< scs 2 (initiate)
inline constexpr std::uint8_t kDownloadResponse = 0x60;         ///< scs 3 (initiate)
inline constexpr std::uint8_t kAbort = 0x80;                    ///< cs 4, either way
inline constexpr std::uint8_t kSpecifierMask = 0xE0;
inline constexpr std::uint8_t kExpedited = 0x02;      ///< initiate: e
inline constexpr std::uint8_t kSizeIndicated = 0x01;  ///< initiate: s
inline constexpr std::uint8_t kToggle = 0x10;         ///< segments: t
inline constexpr std::uint8_t kLastSegment = 0x01;    ///< segments: c (no more segments)
/// Data bytes in one segment (bytes 1…7).
inline constexpr std::size_t kSegmentBytes = 7;

// Abort codes (CiA 301 Table 22) the client sends or commonly receives.
inline constexpr std::uint32_t kAbortToggle = 0x0503'0000;
inline constexpr std::uint32_t kAbortTimeout = 0x0504'0000;
inline constexpr std::uint32_t kAbortCommandSpecifier = 0x0504'0001;
inline constexpr std::uint32_t kAbortOutOfMemory = 0x0504'0005;
inline constexpr std::uint32_t kAbortUnsupportedAccess = 0x0601'0000;
inline constexpr std::uint32_t kAbortReadOnly = 0x0601'0002;
inline constexpr std::uint32_t kAbortNoObject = 0x0602'0000;
inline constexpr std::uint32_t kAbortCannotMap = 0x0604'0041;
inline constexpr std::uint32_t kAbortLengthMismatch = 0x0607'0010;
inline constexpr std::uint32_t kAbortLengthTooHigh = 0x0607'0012;
inline constexpr std::uint32_t kAbortLengthTooLow = 0x0607'0013;
inline constexpr std::uint32_t kAbortNoSubindex = 0x0609'0011;
inline constexpr std::uint32_t kAbortValueRange = 0x0609'0030;
inline constexpr std::uint32_t kAbortGeneral = 0x0800'0000;
inline constexpr std::uint32_t kAbortDeviceState = 0x0800'0022;
}  // namespace sdo

/// The CiA 301 name of an abort code, e.g. "object does not exist in the object
/// dictionary"; "unknown abort code" for a code not in CiA 301 Table 22. rt-safe.
[[nodiscard]] std::string_view sdo_abort_text(std::uint32_t code) noexcept;
/// The code and its name for messages: "0x06020000 (object does not exist in the object
/// dictionary)", "0x12345678 (unknown abort code)". Allocates: set-up and logs only.
[[nodiscard]] std::string sdo_abort_message(std::uint32_t code);

// Frame builders (used by the client, and by the test servers).
/// Expedited download initiate of `size` (1…4) bytes.
[[nodiscard]] CanFrame sdo_download_request(std::uint8_t node, std::uint16_t index,
                                            std::uint8_t sub, std::uint32_t value,
                                            std::uint8_t size) noexcept;
/// Segmented download initiate, the size indicated (ccs 1, e = 0, s = 1).
[[nodiscard]] CanFrame sdo_segmented_download_request(std::uint8_t node, std::uint16_t index,
                                                      std::uint8_t sub,
                                                      std::uint32_t size) noexcept;
[[nodiscard]] CanFrame sdo_upload_request(std::uint8_t node, std::uint16_t index,
                                          std::uint8_t sub) noexcept;
/// Upload-segment request (ccs 3) with toggle bit `toggle`.
[[nodiscard]] CanFrame sdo_upload_segment_request(std::uint8_t node, bool toggle) noexcept;
/// A segment of up to 7 bytes, download segment (client → server, COB-ID 0x600 + node) and
/// upload-segment response (server → client, 0x580 + node) alike: t, n = 7 − its length,
/// c = `last`. Bytes past 7 are not sent.
[[nodiscard]] CanFrame sdo_segment(std::uint32_t cob_id, bool toggle,
                                   std::span<const std::uint8_t> bytes, bool last) noexcept;
[[nodiscard]] CanFrame sdo_abort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t sub,
                                 std::uint32_t code) noexcept;

enum class SdoStatus : std::uint8_t {
  kIdle,
  kBusy,      ///< a request sent, its answer not yet in
  kDone,      ///< confirmed; an upload's bytes are in data(), ≤ 4 of them also in value()
  kAborted,   ///< aborted by the server, or by the client for lack of room: abort_code()
  kTimedOut,  ///< no answer within the timeout (the client aborted it)
  kProtocol,  ///< an answer the client cannot use (see the header comment)
};
std::string_view to_string(SdoStatus s) noexcept;

class SdoClient {
 public:
  /// The longest object the client reads or writes (its own fixed buffer).
  static constexpr std::size_t kMaxData = 256;

  SdoClient() noexcept = default;
  SdoClient(std::uint8_t node, std::int64_t timeout_ns) noexcept
      : node_(node), timeout_ns_(timeout_ns) {}

  /// Starts writing `size` (1…4) bytes of `value`, expedited; returns the request to
  /// send. rt-safe.
  CanFrame start_download(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                          std::uint8_t size, std::int64_t now_ns) noexcept;
  /// Starts writing `bytes` (copied): 1…4 expedited, 0 or 5…kMaxData segmented (the size
  /// indicated, then segments from on_frame). More than kMaxData: kProtocol at once (see
  /// the header comment). Returns the request to send. rt-safe.
  CanFrame start_download(std::uint16_t index, std::uint8_t sub,
                          std::span<const std::uint8_t> bytes, std::int64_t now_ns) noexcept;
  /// Starts reading an object, expedited or segmented as the server answers; returns the
  /// request to send. rt-safe.
  CanFrame start_upload(std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept;
  /// Feeds a frame from the server (COB-ID 0x580 + node; others are ignored). Returns the
  /// frame to send back, if any: the next segment or segment request of a segmented
  /// transfer, or the client's abort. rt-safe.
  std::optional<CanFrame> on_frame(const CanFrame& f) noexcept;
  /// Times the transfer out; returns the abort to send when it just did. rt-safe.
  std::optional<CanFrame> poll(std::int64_t now_ns) noexcept;
  /// Back to idle (a new transfer may start); value() and data() stay.
  void reset() noexcept { status_ = SdoStatus::kIdle; }

  [[nodiscard]] SdoStatus status() const noexcept { return status_; }
  /// The last upload as a number: the little-endian of its first 4 bytes at most (an
  /// expedited download: the value written).
  [[nodiscard]] std::uint32_t value() const noexcept { return value_; }
  /// How many bytes value() holds (1…4; a segmented upload: min(its length, 4)).
  [[nodiscard]] std::uint8_t value_size() const noexcept { return value_size_; }
  /// The bytes of the last completed upload, expedited (1…4) or segmented; empty from the
  /// start of a transfer until an upload completes (downloads leave it empty).
  [[nodiscard]] std::span<const std::uint8_t> data() const noexcept {
    return {buf_.data(), data_len_};
  }
  /// data() as text, up to its first NUL (a VISIBLE_STRING such as 0x1008 may or may not
  /// end in one).
  [[nodiscard]] std::string_view text() const noexcept;
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }
  [[nodiscard]] std::uint16_t index() const noexcept { return index_; }
  [[nodiscard]] std::uint8_t subindex() const noexcept { return sub_; }
  [[nodiscard]] std::uint8_t node() const noexcept { return node_; }

 private:
  void begin(bool upload, std::uint16_t index, std::uint8_t sub, std::int64_t now_ns) noexcept;
  std::optional<CanFrame> on_initiate_response(const CanFrame& f) noexcept;
  std::optional<CanFrame> on_upload_segment(const CanFrame& f) noexcept;
  std::optional<CanFrame> on_download_segment_response(const CanFrame& f) noexcept;
  CanFrame next_download_segment() noexcept;
  /// Ends the transfer with `status` and returns the abort carrying `code`.
  CanFrame abort_with(SdoStatus status, std::uint32_t code) noexcept;

  std::uint8_t node_ = 1;
  std::int64_t timeout_ns_ = 0;
  SdoStatus status_ = SdoStatus::kIdle;
  bool upload_ = false;
  bool segmented_ = false;    ///< the download goes, or the upload came, segmented
  bool in_segments_ = false;  ///< past the initiate
  bool toggle_ = false;       ///< of the segment request in flight
  bool last_sent_ = false;    ///< download: the segment in flight has c set
  bool size_indicated_ = false;
  bool restart_timeout_ = false;  ///< an answer came: the next poll() restarts the timeout
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  std::uint32_t value_ = 0;
  std::uint8_t value_size_ = 0;
  std::uint32_t abort_code_ = 0;
  std::int64_t deadline_ns_ = 0;
  std::size_t size_ = 0;  ///< download: bytes to send; upload: the size indicated
  std::size_t pos_ = 0;   ///< download: bytes sent; upload: bytes received
  std::size_t data_len_ = 0;
  std::array<std::uint8_t, kMaxData> buf_{};
};

}  // namespace rtms::drivers::canopen
