#pragma once
// A CANopen device's Electronic Data Sheet (CiA 306): the objects a real device has, read
// from the file its vendor publishes. The INI syntax is inih's (libinih, Debian's
// libinih-dev); what the sections and keys mean is CiA 306's, read here:
// - [DeviceInfo]: VendorName, VendorNumber, ProductName, ProductNumber, BaudRate_<kbit/s>,
//   NrOfRXPDO, NrOfTXPDO;
// - an object's section [XXXX] (hex index): ParameterName, ObjectType (7 VAR, 8 ARRAY,
//   9 RECORD; absent: VAR), and for a VAR its DataType, AccessType, DefaultValue, LowLimit,
//   HighLimit, PDOMapping; an ARRAY or RECORD has SubNumber and its entries in
//   [XXXXsubY] (Y hex) sections, each like a VAR;
// - numbers are decimal, 0x-hex or 0-octal, and a value may add $NODEID (any case):
//   "$NODEID+0x180" (kept as an offset from the node id, which the user applies).
// Names are case-insensitive, as CiA 306 has them and vendors write them (Copley's
// lower-case "[1a00]", ZeroErr's "$NodeId"). Set-up code only: it allocates and throws.

#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>

namespace rtms::drivers::canopen {

/// A file that cannot be read as an EDS. what() names the file, the line, the section and
/// the key: "dev.eds:212: [6071] DataType: 'INTEGER16' is not a number".
class EdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A value as the file gives it: a number, plus the node id when it says $NODEID.
struct EdsValue {
  std::int64_t number = 0;
  bool plus_node_id = false;
  [[nodiscard]] std::int64_t for_node(std::uint8_t node) const noexcept {
    return plus_node_id ? number + node : number;
  }
};

/// One entry of the dictionary: an object's sub-index (a VAR's is 0).
struct EdsEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::string name;
  std::uint16_t data_type = 0;  ///< CiA 301's data type index (0x0003 INTEGER16, …)
  std::string access;           ///< lower case: ro, wo, rw, rwr, rww, const
  std::optional<EdsValue> default_value;
  /// A DCF's (CiA 306 device configuration file: an EDS with the values one device was
  /// configured to) ParameterValue.
  std::optional<EdsValue> parameter_value;
  std::optional<EdsValue> low_limit, high_limit;
  bool pdo_mapping = false;
  int line = 0;  ///< its section's first key (inih reports no line for the header)

  /// What the device holds after boot: a DCF's ParameterValue, else the DefaultValue.
  [[nodiscard]] const std::optional<EdsValue>& value() const noexcept {
    return parameter_value ? parameter_value : default_value;
  }
  [[nodiscard]] bool readable() const noexcept { return access != "wo"; }
  [[nodiscard]] bool writable() const noexcept {
    return access == "wo" || access == "rw" || access == "rwr" || access == "rww";
  }
  /// Bytes of a fixed-size data type (1, 2, 4, 8; 3, 5, 6, 7 for the odd integers); 0 for
  /// strings, domains and types this reader does not size.
  [[nodiscard]] std::size_t size_bytes() const noexcept;
};

struct EdsDevice {
  std::string file;
  std::string vendor_name, product_name;
  std::optional<std::uint32_t> vendor_number, product_number;
  std::set<std::uint32_t> baud_rates_kbit_s;  ///< the BaudRate_<n>=1 of [DeviceInfo]
  std::uint16_t rx_pdos = 0, tx_pdos = 0;     ///< NrOfRXPDO, NrOfTXPDO
  std::map<std::uint32_t, EdsEntry> entries;  ///< by (index << 8) | sub

  [[nodiscard]] const EdsEntry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
  [[nodiscard]] bool has_object(std::uint16_t index) const noexcept;
};

/// Reads and checks an EDS. Throws EdsError (a missing file, a line inih cannot parse, a
/// number that is none, an entry without DataType or AccessType).
[[nodiscard]] EdsDevice read_eds(const std::string& path);
/// The same from text (tests); `name` stands for the file in errors.
[[nodiscard]] EdsDevice parse_eds(const std::string& text, const std::string& name);
/// A CiA 306 number: decimal, 0x-hex, 0-octal, optionally with $NODEID added. nullopt when
/// it is none.
[[nodiscard]] std::optional<EdsValue> parse_eds_value(const std::string& text);

}  // namespace rtms::drivers::canopen
