#include "rtms/drivers/canopen/sdo.hpp"

#include <algorithm>
#include <cinttypes>
#include <cstdio>

namespace rtms::drivers::canopen {

std::string_view sdo_abort_text(std::uint32_t code) noexcept {
  switch (code) {
    case sdo::kAbortToggle:
      return "toggle bit not alternated";
    case sdo::kAbortTimeout:
      return "SDO protocol timed out";
    case sdo::kAbortCommandSpecifier:
      return "client/server command specifier not valid or unknown";
    case 0x0504'0002:
      return "invalid block size (block mode only)";
    case 0x0504'0003:
      return "invalid sequence number (block mode only)";
    case 0x0504'0004:
      return "CRC error (block mode only)";
    case sdo::kAbortOutOfMemory:
      return "out of memory";
    case sdo::kAbortUnsupportedAccess:
      return "unsupported access to an object";
    case 0x0601'0001:
      return "attempt to read a write-only object";
    case sdo::kAbortReadOnly:
      return "attempt to write a read-only object";
    case sdo::kAbortNoObject:
      return "object does not exist in the object dictionary";
    case sdo::kAbortCannotMap:
      return "object cannot be mapped to the PDO";
    case 0x0604'0042:
      return "the number and length of the objects to be mapped would exceed the PDO length";
    case 0x0604'0043:
      return "general parameter incompatibility reason";
    case 0x0604'0047:
      return "general internal incompatibility in the device";
    case 0x0606'0000:
      return "access failed due to a hardware error";
    case sdo::kAbortLengthMismatch:
      return "data type does not match, length of service parameter does not match";
    case sdo::kAbortLengthTooHigh:
      return "data type does not match, length of service parameter too high";
    case sdo::kAbortLengthTooLow:
      return "data type does not match, length of service parameter too low";
    case sdo::kAbortNoSubindex:
      return "sub-index does not exist";
    case sdo::kAbortValueRange:
      return "invalid value for parameter";
    case 0x0609'0031:
      return "value of parameter written too high";
    case 0x0609'0032:
      return "value of parameter written too low";
    case 0x0609'0036:
      return "maximum value is less than minimum value";
    case 0x060A'0023:
      return "resource not available: SDO connection";
    case sdo::kAbortGeneral:
      return "general error";
    case 0x0800'0020:
      return "data cannot be transferred or stored to the application";
    case 0x0800'0021:
      return "data cannot be transferred or stored to the application because of local control";
    case sdo::kAbortDeviceState:
      return "data cannot be transferred or stored to the application because of the present "
             "device state";
    case 0x0800'0023:
      return "object dictionary dynamic generation fails or no object dictionary is present";
    case 0x0800'0024:
      return "no data available";
    default:
      return "unknown abort code";
  }
}

std::string sdo_abort_message(std::uint32_t code) {
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%08" PRIX32, code);
  std::string m(hex);
  m += " (";
  m += sdo_abort_text(code);
  m += ')';
  return m;
}

std::string_view to_string(SdoStatus s) noexcept {
  switch (s) {
    case SdoStatus::kIdle:
      return "idle";
    case SdoStatus::kBusy:
      return "busy";
    case SdoStatus::kDone:
      return "done";
    case SdoStatus::kAborted:
      return "aborted";
    case SdoStatus::kTimedOut:
      return "timed out";
    case SdoStatus::kProtocol:
      return "protocol error";
  }
  return "?";
}

namespace {
CanFrame sdo_frame(std::uint32_t cob_id, std::uint8_t cs, std::uint16_t index, std::uint8_t sub) {
  CanFrame f = can::standard_frame(cob_id, {cs, 0, 0, sub, 0, 0, 0, 0});
  put_le(f, 1, index, 2);
  return f;
}
std::uint8_t toggle_bit(bool toggle) { return toggle ? sdo::kToggle : 0; }
}  // namespace

CanFrame sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              std::uint32_t value, std::uint8_t size) noexcept {
  if (size < 1 || size > 4) size = 4;
  const auto n = static_cast<std::uint8_t>(4 - size);
  CanFrame f = sdo_frame(cob::kSdoRx + node,
                         static_cast<std::uint8_t>(sdo::kDownloadRequest | (n << 2) |
                                                   sdo::kExpedited | sdo::kSizeIndicated),
                         index, sub);
  put_le(f, 4, value, size);
  return f;
}

CanFrame sdo_segmented_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                        std::uint32_t size) noexcept {
  CanFrame f =
      sdo_frame(cob::kSdoRx + node,
                static_cast<std::uint8_t>(sdo::kDownloadRequest | sdo::kSizeIndicated), index, sub);
  put_le(f, 4, size, 4);
  return f;
}

CanFrame sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  return sdo_frame(cob::kSdoRx + node, sdo::kUploadRequest, index, sub);
}

CanFrame sdo_upload_segment_request(std::uint8_t node, bool toggle) noexcept {
  return can::standard_frame(
      cob::kSdoRx + node,
      {static_cast<std::uint8_t>(sdo::kUploadSegmentRequest | toggle_bit(toggle)), 0, 0, 0, 0, 0, 0,
       0});
}

CanFrame sdo_segment(std::uint32_t cob_id, bool toggle, std::span<const std::uint8_t> bytes,
                     bool last) noexcept {
  const std::size_t k = std::min(bytes.size(), sdo::kSegmentBytes);
  const auto n = static_cast<std::uint8_t>(sdo::kSegmentBytes - k);
  CanFrame f = can::standard_frame(cob_id, {0, 0, 0, 0, 0, 0, 0, 0});
  // Download segment (ccs 0) and upload-segment response (scs 0) share the layout.
  f.data[0] =
      static_cast<std::uint8_t>(toggle_bit(toggle) | (n << 1) | (last ? sdo::kLastSegment : 0));
  std::copy_n(bytes.begin(), k, f.data.begin() + 1);
  return f;
}

CanFrame sdo_abort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t sub,
                   std::uint32_t code) noexcept {
  CanFrame f = sdo_frame(cob_id, sdo::kAbort, index, sub);
  put_le(f, 4, code, 4);
  return f;
}

std::string_view SdoClient::text() const noexcept {
  const auto d = data();
  const auto end = std::find(d.begin(), d.end(), std::uint8_t{0});
  return {reinterpret_cast<const char*>(d.data()), static_cast<std::size_t>(end - d.begin())};
}

void SdoClient::begin(bool upload, std::uint16_t index, std::uint8_t sub,
                      std::int64_t now_ns) noexcept {
  status_ = SdoStatus::kBusy;
  upload_ = upload;
  segmented_ = false;
  in_segments_ = false;
  toggle_ = false;
  last_sent_ = false;
  size_indicated_ = false;
  restart_timeout_ = false;
  index_ = index;
  sub_ = sub;
  value_ = 0;
  value_size_ = 0;
  abort_code_ = 0;
  deadline_ns_ = now_ns + timeout_ns_;
  size_ = 0;
  pos_ = 0;
  data_len_ = 0;
}

CanFrame SdoClient::start_download(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                   std::uint8_t size, std::int64_t now_ns) noexcept {
  begin(false, index, sub, now_ns);
  value_ = value;
  value_size_ = size;
  return sdo_download_request(node_, index, sub, value, size);
}

CanFrame SdoClient::start_download(std::uint16_t index, std::uint8_t sub,
                                   std::span<const std::uint8_t> bytes,
                                   std::int64_t now_ns) noexcept {
  if (bytes.size() >= 1 && bytes.size() <= 4) {
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < bytes.size(); ++i)
      value |= static_cast<std::uint32_t>(bytes[i]) << (8 * i);
    return start_download(index, sub, value, static_cast<std::uint8_t>(bytes.size()), now_ns);
  }
  begin(false, index, sub, now_ns);
  if (bytes.size() > kMaxData) {
    // Never started: nothing on the bus to abort, so the abort returned is for form's sake.
    status_ = SdoStatus::kProtocol;
    abort_code_ = sdo::kAbortOutOfMemory;
    return sdo_abort(cob::kSdoRx + node_, index, sub, abort_code_);
  }
  segmented_ = true;
  size_ = bytes.size();
  std::copy(bytes.begin(), bytes.end(), buf_.begin());
  return sdo_segmented_download_request(node_, index, sub, static_cast<std::uint32_t>(size_));
}

CanFrame SdoClient::start_upload(std::uint16_t index, std::uint8_t sub,
                                 std::int64_t now_ns) noexcept {
  begin(true, index, sub, now_ns);
  return sdo_upload_request(node_, index, sub);
}

CanFrame SdoClient::abort_with(SdoStatus status, std::uint32_t code) noexcept {
  status_ = status;
  abort_code_ = code;
  return sdo_abort(cob::kSdoRx + node_, index_, sub_, code);
}

std::optional<CanFrame> SdoClient::on_frame(const CanFrame& f) noexcept {
  if (status_ != SdoStatus::kBusy || f.error() || f.extended() || f.rtr() ||
      f.id != cob::kSdoTx + node_)
    return std::nullopt;
  if (f.len != 8) {
    if (in_segments_) return abort_with(SdoStatus::kProtocol, sdo::kAbortCommandSpecifier);
    status_ = SdoStatus::kProtocol;
    return std::nullopt;
  }
  if (f.data[0] == sdo::kAbort) {
    // Some servers abort with the object zeroed, and a segment's abort may carry any
    // object; on this node's channel with one transfer outstanding, it can only be for it.
    status_ = SdoStatus::kAborted;
    abort_code_ = static_cast<std::uint32_t>(get_le(f, 4, 4));
    return std::nullopt;
  }
  if (!in_segments_) return on_initiate_response(f);
  return upload_ ? on_upload_segment(f) : on_download_segment_response(f);
}

std::optional<CanFrame> SdoClient::on_initiate_response(const CanFrame& f) noexcept {
  const std::uint8_t cs = f.data[0];
  const auto index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  const std::uint8_t sub = f.data[3];
  if (index != index_ || sub != sub_) {
    status_ = SdoStatus::kProtocol;
    return std::nullopt;
  }
  if (!upload_) {
    if (cs != sdo::kDownloadResponse) {
      status_ = SdoStatus::kProtocol;
      return std::nullopt;
    }
    if (!segmented_) {
      status_ = SdoStatus::kDone;
      return std::nullopt;
    }
    in_segments_ = true;
    restart_timeout_ = true;
    return next_download_segment();
  }
  if ((cs & sdo::kSpecifierMask) != sdo::kUploadResponse) {
    status_ = SdoStatus::kProtocol;
    return std::nullopt;
  }
  if ((cs & sdo::kExpedited) != 0) {
    value_size_ =
        (cs & sdo::kSizeIndicated) != 0 ? static_cast<std::uint8_t>(4 - ((cs >> 2) & 0x3)) : 4;
    value_ = static_cast<std::uint32_t>(get_le(f, 4, value_size_));
    std::copy_n(f.data.begin() + 4, value_size_, buf_.begin());
    data_len_ = value_size_;
    status_ = SdoStatus::kDone;
    return std::nullopt;
  }
  // Segmented: the size in bytes 4…7 when indicated, then segments on request.
  segmented_ = true;
  size_indicated_ = (cs & sdo::kSizeIndicated) != 0;
  size_ = size_indicated_ ? static_cast<std::size_t>(get_le(f, 4, 4)) : 0;
  if (size_indicated_ && size_ > kMaxData)
    return abort_with(SdoStatus::kAborted, sdo::kAbortOutOfMemory);
  in_segments_ = true;
  toggle_ = false;
  restart_timeout_ = true;
  return sdo_upload_segment_request(node_, toggle_);
}

std::optional<CanFrame> SdoClient::on_upload_segment(const CanFrame& f) noexcept {
  const std::uint8_t cs = f.data[0];
  if ((cs & sdo::kSpecifierMask) != sdo::kUploadSegmentResponse)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortCommandSpecifier);
  if (((cs & sdo::kToggle) != 0) != toggle_)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortToggle);
  const std::size_t k = sdo::kSegmentBytes - ((cs >> 1) & 0x7);
  const bool last = (cs & sdo::kLastSegment) != 0;
  if (size_indicated_ && pos_ + k > size_)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortLengthTooHigh);
  if (pos_ + k > kMaxData) return abort_with(SdoStatus::kAborted, sdo::kAbortOutOfMemory);
  std::copy_n(f.data.begin() + 1, k, buf_.begin() + static_cast<std::ptrdiff_t>(pos_));
  pos_ += k;
  if (!last) {
    toggle_ = !toggle_;
    restart_timeout_ = true;
    return sdo_upload_segment_request(node_, toggle_);
  }
  if (size_indicated_ && pos_ != size_)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortLengthTooLow);
  data_len_ = pos_;
  value_size_ = static_cast<std::uint8_t>(std::min<std::size_t>(pos_, 4));
  value_ = 0;
  for (std::size_t i = 0; i < value_size_; ++i)
    value_ |= static_cast<std::uint32_t>(buf_[i]) << (8 * i);
  status_ = SdoStatus::kDone;
  return std::nullopt;
}

std::optional<CanFrame> SdoClient::on_download_segment_response(const CanFrame& f) noexcept {
  const std::uint8_t cs = f.data[0];
  if ((cs & sdo::kSpecifierMask) != sdo::kDownloadSegmentResponse)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortCommandSpecifier);
  if (((cs & sdo::kToggle) != 0) != toggle_)
    return abort_with(SdoStatus::kProtocol, sdo::kAbortToggle);
  if (last_sent_) {
    status_ = SdoStatus::kDone;
    return std::nullopt;
  }
  toggle_ = !toggle_;
  restart_timeout_ = true;
  return next_download_segment();
}

CanFrame SdoClient::next_download_segment() noexcept {
  const std::size_t k = std::min(size_ - pos_, sdo::kSegmentBytes);
  last_sent_ = pos_ + k == size_;
  const CanFrame f = sdo_segment(cob::kSdoRx + node_, toggle_,
                                 std::span<const std::uint8_t>(buf_.data() + pos_, k), last_sent_);
  pos_ += k;
  return f;
}

std::optional<CanFrame> SdoClient::poll(std::int64_t now_ns) noexcept {
  if (status_ != SdoStatus::kBusy) return std::nullopt;
  if (restart_timeout_) {
    // The caller sends the request on_frame returned in this cycle: its answer is due
    // a timeout from now.
    restart_timeout_ = false;
    deadline_ns_ = now_ns + timeout_ns_;
  }
  if (now_ns < deadline_ns_) return std::nullopt;
  return abort_with(SdoStatus::kTimedOut, sdo::kAbortTimeout);
}

}  // namespace rtms::drivers::canopen
