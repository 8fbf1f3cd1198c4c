#include "rtms/drivers/can/error_frame.hpp"

#include <linux/can/error.h>

namespace rtms::drivers::can {

// The values are the kernel's ABI; the header spells them out so that code which never
// includes linux headers (and candump logs from other machines) can use them.
static_assert(err::kTxTimeout == CAN_ERR_TX_TIMEOUT && err::kLostArbitration == CAN_ERR_LOSTARB &&
              err::kController == CAN_ERR_CRTL && err::kProtocol == CAN_ERR_PROT &&
              err::kTransceiver == CAN_ERR_TRX && err::kNoAck == CAN_ERR_ACK &&
              err::kBusOff == CAN_ERR_BUSOFF && err::kBusError == CAN_ERR_BUSERROR &&
              err::kRestarted == CAN_ERR_RESTARTED && err::kCounters == CAN_ERR_CNT);
static_assert(err::kCtrlRxOverflow == CAN_ERR_CRTL_RX_OVERFLOW &&
              err::kCtrlTxOverflow == CAN_ERR_CRTL_TX_OVERFLOW &&
              err::kCtrlRxWarning == CAN_ERR_CRTL_RX_WARNING &&
              err::kCtrlTxWarning == CAN_ERR_CRTL_TX_WARNING &&
              err::kCtrlRxPassive == CAN_ERR_CRTL_RX_PASSIVE &&
              err::kCtrlTxPassive == CAN_ERR_CRTL_TX_PASSIVE &&
              err::kCtrlActive == CAN_ERR_CRTL_ACTIVE && err::kProtActive == CAN_ERR_PROT_ACTIVE &&
              err::kErrorFrameLen == CAN_ERR_DLC);

std::string_view to_string(BusState s) noexcept {
  switch (s) {
    case BusState::kErrorActive:
      return "error-active";
    case BusState::kErrorWarning:
      return "error-warning";
    case BusState::kErrorPassive:
      return "error-passive";
    case BusState::kBusOff:
      return "bus-off";
  }
  return "?";
}

BusErrorInfo decode_error_frame(const CanFrame& f) noexcept {
  BusErrorInfo i;
  if (!f.error()) return i;
  const std::uint32_t c = f.id;
  i.tx_timeout = (c & err::kTxTimeout) != 0;
  i.lost_arbitration = (c & err::kLostArbitration) != 0;
  i.controller = (c & err::kController) != 0;
  i.protocol = (c & err::kProtocol) != 0;
  i.transceiver = (c & err::kTransceiver) != 0;
  i.no_ack = (c & err::kNoAck) != 0;
  i.bus_off = (c & err::kBusOff) != 0;
  i.bus_error = (c & err::kBusError) != 0;
  i.restarted = (c & err::kRestarted) != 0;
  // Short error frames do not come from the kernel (it always sends 8 bytes), but a
  // hand-written log line may have them: read only the bytes that are there.
  const auto byte = [&f](std::size_t k) -> std::uint8_t { return k < f.len ? f.data[k] : 0; };
  if (i.controller) {
    const std::uint8_t d = byte(1);
    i.rx_overflow = (d & err::kCtrlRxOverflow) != 0;
    i.tx_overflow = (d & err::kCtrlTxOverflow) != 0;
    i.rx_warning = (d & err::kCtrlRxWarning) != 0;
    i.tx_warning = (d & err::kCtrlTxWarning) != 0;
    i.rx_passive = (d & err::kCtrlRxPassive) != 0;
    i.tx_passive = (d & err::kCtrlTxPassive) != 0;
    i.back_to_active = (d & err::kCtrlActive) != 0;
  }
  if (i.protocol && (byte(2) & err::kProtActive) != 0) i.back_to_active = true;
  if ((c & err::kCounters) != 0) {
    i.counters_valid = true;
    i.tx_error_count = byte(6);
    i.rx_error_count = byte(7);
  }
  return i;
}

CanFrame make_error_frame(const BusErrorInfo& i) noexcept {
  CanFrame f;
  f.flags = kError;
  f.len = err::kErrorFrameLen;
  std::uint32_t c = 0;
  if (i.tx_timeout) c |= err::kTxTimeout;
  if (i.lost_arbitration) c |= err::kLostArbitration;
  if (i.protocol) c |= err::kProtocol;
  if (i.transceiver) c |= err::kTransceiver;
  if (i.no_ack) c |= err::kNoAck;
  if (i.bus_off) c |= err::kBusOff;
  if (i.bus_error) c |= err::kBusError;
  if (i.restarted) c |= err::kRestarted;
  std::uint8_t ctrl = 0;
  if (i.rx_overflow) ctrl |= err::kCtrlRxOverflow;
  if (i.tx_overflow) ctrl |= err::kCtrlTxOverflow;
  if (i.rx_warning) ctrl |= err::kCtrlRxWarning;
  if (i.tx_warning) ctrl |= err::kCtrlTxWarning;
  if (i.rx_passive) ctrl |= err::kCtrlRxPassive;
  if (i.tx_passive) ctrl |= err::kCtrlTxPassive;
  if (i.back_to_active) ctrl |= err::kCtrlActive;
  if (i.controller || ctrl != 0) c |= err::kController;
  f.data[1] = ctrl;
  if (i.counters_valid) {
    c |= err::kCounters;
    f.data[6] = i.tx_error_count;
    f.data[7] = i.rx_error_count;
  }
  f.id = c;
  return f;
}

BusState next_bus_state(BusState s, const BusErrorInfo& i) noexcept {
  if (i.bus_off) return BusState::kBusOff;
  if (i.restarted || i.back_to_active) return BusState::kErrorActive;
  // Until the controller restarts, a bus-off controller does not leave bus-off on a
  // passive or warning report that was queued before it went off.
  if (s == BusState::kBusOff) return s;
  if (i.rx_passive || i.tx_passive) return BusState::kErrorPassive;
  if ((i.rx_warning || i.tx_warning) && s == BusState::kErrorActive) return BusState::kErrorWarning;
  return s;
}

}  // namespace rtms::drivers::can
