// The EDS reader (CiA 306) on a dictionary written for these tests in the shapes vendors'
// files take: lower-case hex sections, a RECORD with sub sections, a compact ARRAY,
// $NODEID in either order and case, decimal, hex and octal numbers; and malformed files,
// whose errors must name the line.
#include "rtms/drivers/canopen/eds.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

namespace rtms::drivers::canopen {
namespace {

const char* const kDevice = R"([FileInfo]
FileName=test.eds
FileVersion=1

[DeviceInfo]
VendorName=Test Motion
VendorNumber=0x0000ABCD
ProductName=Servo 1
ProductNumber=402
BaudRate_125=1
BaudRate_500=0
BaudRate_1000=1
NrOfRXPDO=4
NrOfTXPDO=4

[1000]
ParameterName=Device type
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00020192
PDOMapping=0

[1400]
ParameterName=RPDO1 communication
ObjectType=0x9
SubNumber=3

[1400sub0]
ParameterName=Highest sub-index
DataType=0x0005
AccessType=ro
DefaultValue=2

[1400sub1]
ParameterName=COB-ID
DataType=0x0007
AccessType=rw
DefaultValue=$NODEID+0x200

[1401sub1]
ParameterName=COB-ID
DataType=0x0007
AccessType=RW
DefaultValue=0x300+$NodeId

[1a00]
ParameterName=TPDO1 mapping
ObjectType=8
DataType=0x0007
AccessType=rw
CompactSubObj=2

[1A00Value]
NrOfEntries=2
1=0x60410010
2=0x60640020

[60c2sub2]
ParameterName=Interpolation time index
DataType=0x0002
AccessType=rw
DefaultValue=-3
LowLimit=-3
HighLimit=-3

[6071]
ParameterName=Target torque
DataType=0x0003
AccessType=rww
DefaultValue=0
LowLimit=-32768
HighLimit=32767
PDOMapping=1

[6076]
ParameterName=Motor rated torque
DataType=0x0007
AccessType=rw
DefaultValue=010

[1008]
ParameterName=Device name
DataType=0x0009
AccessType=const
DefaultValue=Servo 1
)";

TEST(Eds, ReadsTheDeviceInfoAndEveryEntryWithItsTypeAccessAndLimits) {
  const EdsDevice d = parse_eds(kDevice, "test.eds");
  EXPECT_EQ(d.vendor_name, "Test Motion");
  EXPECT_EQ(d.vendor_number, 0xABCDU);
  EXPECT_EQ(d.product_number, 402U);
  EXPECT_EQ(d.baud_rates_kbit_s, (std::set<std::uint32_t>{125, 1000}));
  EXPECT_EQ(d.rx_pdos, 4);
  const EdsEntry* type = d.find(0x1000, 0);
  ASSERT_NE(type, nullptr);
  EXPECT_EQ(type->default_value->number, 0x00020192);
  EXPECT_FALSE(type->writable());
  const EdsEntry* torque = d.find(0x6071, 0);
  ASSERT_NE(torque, nullptr);
  EXPECT_EQ(torque->size_bytes(), 2U);
  EXPECT_TRUE(torque->pdo_mapping);
  EXPECT_TRUE(torque->writable());
  EXPECT_EQ(torque->low_limit->number, -32768);
  EXPECT_EQ(torque->line, 68) << "its section's first key";
  const EdsEntry* index = d.find(0x60C2, 2);
  ASSERT_NE(index, nullptr);
  EXPECT_EQ(index->low_limit->number, -3);
  EXPECT_EQ(index->high_limit->number, -3) << "whole milliseconds only";
  EXPECT_EQ(d.find(0x6076, 0)->default_value->number, 8) << "a leading 0 is octal";
  EXPECT_FALSE(d.find(0x1008, 0)->default_value.has_value()) << "a string is no number";
  ASSERT_NE(d.find(0x1400, 0), nullptr);
  EXPECT_EQ(d.find(0x1400, 0)->name, "Highest sub-index") << "[1400sub0], not the RECORD's [1400]";
  EXPECT_TRUE(d.has_object(0x1400));
  EXPECT_FALSE(d.has_object(0x6072));
}

TEST(Eds, NodeIdInEitherOrderAndCaseIsAnOffset) {
  const EdsDevice d = parse_eds(kDevice, "test.eds");
  const EdsEntry* rpdo1 = d.find(0x1400, 1);
  ASSERT_NE(rpdo1, nullptr);
  EXPECT_TRUE(rpdo1->default_value->plus_node_id);
  EXPECT_EQ(rpdo1->default_value->for_node(5), 0x205);
  EXPECT_EQ(d.find(0x1401, 1)->default_value->for_node(5), 0x305);
  EXPECT_EQ(d.find(0x1401, 1)->access, "rw") << "access in any case";
}

TEST(Eds, ACompactArrayHasItsCountAndEachEntryWithItsDefault) {
  const EdsDevice d = parse_eds(kDevice, "test.eds");
  ASSERT_NE(d.find(0x1A00, 0), nullptr);
  EXPECT_EQ(d.find(0x1A00, 0)->default_value->number, 2);
  EXPECT_EQ(d.find(0x1A00, 1)->default_value->number, 0x60410010);
  EXPECT_EQ(d.find(0x1A00, 2)->default_value->number, 0x60640020);
  EXPECT_EQ(d.find(0x1A00, 3), nullptr);
}

TEST(Eds, NumbersInCia306Forms) {
  EXPECT_EQ(parse_eds_value("0x7F")->number, 127);
  EXPECT_EQ(parse_eds_value("017")->number, 15);
  EXPECT_EQ(parse_eds_value("-6")->number, -6);
  EXPECT_EQ(parse_eds_value("0")->number, 0);
  EXPECT_TRUE(parse_eds_value("$NODEID")->plus_node_id);
  EXPECT_FALSE(parse_eds_value("0x").has_value());
  EXPECT_FALSE(parse_eds_value("12a").has_value());
  EXPECT_FALSE(parse_eds_value("08").has_value()) << "8 is no octal digit";
  EXPECT_FALSE(parse_eds_value("").has_value());
}

std::string error_of(const std::string& text) {
  try {
    (void)parse_eds(text, "bad.eds");
  } catch (const EdsError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Eds, ADcfsParameterValueIsTheValueTheDeviceHolds) {
  const EdsDevice d = parse_eds(R"([1017]
ParameterName=Producer heartbeat time
DataType=0x6
AccessType=rw
DefaultValue=0
ParameterValue=100

[1018sub1]
ParameterName=Vendor-ID
DataType=0x0007
AccessType=ro
DefaultValue=0xFB
)",
                                "dev.dcf");
  const EdsEntry* hb = d.find(0x1017, 0);
  ASSERT_NE(hb, nullptr);
  EXPECT_EQ(hb->default_value->number, 0);
  ASSERT_TRUE(hb->value());
  EXPECT_EQ(hb->value()->number, 100);
  EXPECT_EQ(d.find(0x1018, 1)->value()->number, 0xFB);
}

TEST(Eds, AMalformedFilesErrorNamesItsLineSectionAndKey) {
  EXPECT_EQ(error_of("[1000]\nDataType=0x0007\nAccessType=ro\nthis is no key\n"),
            "bad.eds:4: not an INI line (CiA 306: [section] or key=value)");
  EXPECT_EQ(error_of("[DeviceInfo]\nVendorName=x\n\n[6071]\nParameterName=t\nDataType=INTEGER16\n"
                     "AccessType=rw\n"),
            "bad.eds:6: [6071] DataType: 'INTEGER16' is not a number");
  EXPECT_EQ(error_of("[6071]\nParameterName=t\nDataType=0x0003\n"),
            "bad.eds:2: [6071] AccessType: missing");
  EXPECT_EQ(error_of("[6071]\nDataType=0x0003\nAccessType=readwrite\n"),
            "bad.eds:3: [6071] AccessType: 'readwrite' is not ro, wo, rw, rwr, rww or const");
  EXPECT_EQ(error_of("[1018subZ]\nDataType=0x0007\nAccessType=ro\n"),
            "bad.eds:2: [1018subZ]: the sub-index 'Z' is not a hex byte");
  EXPECT_EQ(error_of("[1008]\nParameterName=" + std::string(250, 'x') + "\n"),
            "bad.eds:2: the line is longer than 199 characters");
  try {
    (void)read_eds("/nonexistent/dir/x.eds");
    ADD_FAILURE() << "a missing file was read";
  } catch (const EdsError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/dir/x.eds: cannot open the EDS file");
  }
}

// --- The real files in tests/data/eds (their README gives each one's source) -----------
// Each value below was read off the file by hand (line numbers as of the files' sha256 in
// tests/data/eds/SHA256SUMS).

std::string data_file(const std::string& name) {
  return std::string(RTMS_SOURCE_DIR) + "/tests/data/eds/" + name;
}

std::string text_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(EdsRealFiles, CopleysAccelnetAsItsVendorWroteIt) {
  // Decimal numbers, lower-case hex sections ([1a00]), upper-case access types, CRLF.
  const EdsDevice d = read_eds(data_file("copley-accelnet.eds"));
  EXPECT_EQ(d.vendor_name, "Copley Controls Corp.");
  EXPECT_EQ(d.vendor_number, 0xABU);
  EXPECT_EQ(d.rx_pdos, 8);
  EXPECT_EQ(d.tx_pdos, 8);
  EXPECT_EQ(d.baud_rates_kbit_s, (std::set<std::uint32_t>{20, 50, 125, 250, 500, 800, 1000}));
  const EdsEntry* t = d.find(0x6071, 0);  // [6071] on line 2509, its first key on 2510
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->data_type, 0x0003);
  EXPECT_EQ(t->access, "rww");
  EXPECT_TRUE(t->pdo_mapping);
  EXPECT_FALSE(t->default_value);
  EXPECT_EQ(t->line, 2510);
  const EdsEntry* modes = d.find(0x6502, 0);
  ASSERT_NE(modes, nullptr);
  EXPECT_EQ(modes->default_value->number, 1005);  // 0x3ED: bit 9, cyclic synchronous torque
  EXPECT_EQ(modes->low_limit->number, 1005);
  const EdsEntry* cob = d.find(0x1801, 1);  // "$NODEID+640", line 1479
  ASSERT_NE(cob, nullptr);
  EXPECT_TRUE(cob->default_value->plus_node_id);
  EXPECT_EQ(cob->default_value->for_node(3), 643);
  EXPECT_EQ(d.find(0x1400, 5), nullptr) << "no RPDO event timer in Copley's file";
  EXPECT_FALSE(d.has_object(0x60FE));
  EXPECT_EQ(d.entries.size(), 993U);
}

TEST(EdsRealFiles, MaxonsEpos4DcfZeroErrsAndElmosAndEpos2sQuirks) {
  const EdsDevice epos4 = read_eds(data_file("maxon-epos4-50-15.dcf"));
  const EdsEntry* type = epos4.find(0x1000, 0);  // a DCF: ParameterValue only, line 248
  ASSERT_NE(type, nullptr);
  EXPECT_FALSE(type->default_value);
  EXPECT_EQ(type->value()->number, 0x0002'0192);
  const EdsEntry* target = epos4.find(0x6071, 0);  // "DataType=0x3", limits ±2000
  EXPECT_EQ(target->data_type, 0x0003);
  EXPECT_EQ(target->low_limit->number, -2000);
  EXPECT_EQ(target->high_limit->number, 2000);

  const EdsDevice zeroerr = read_eds(data_file("zeroerr-edriver-v1.5.eds"));
  const EdsEntry* rpdo2 = zeroerr.find(0x1401, 1);  // "$NodeID+0x80000300": invalid
  ASSERT_NE(rpdo2, nullptr);
  EXPECT_TRUE(rpdo2->default_value->plus_node_id);
  EXPECT_EQ(rpdo2->default_value->number, 0x8000'0300);
  ASSERT_NE(zeroerr.find(0x1400, 5), nullptr) << "ZeroErr's file has the RPDO event timer";
  EXPECT_EQ(zeroerr.find(0x1400, 5)->data_type, 0x0006);
  EXPECT_EQ(zeroerr.baud_rates_kbit_s, (std::set<std::uint32_t>{1000}));

  const EdsDevice elmo = read_eds(data_file("elmo-gold.eds"));
  const EdsEntry* index = elmo.find(0x60C2, 2);  // INTEGER8, −6…−2, line 2510
  ASSERT_NE(index, nullptr);
  EXPECT_EQ(index->data_type, 0x0002);
  EXPECT_EQ(index->low_limit->number, -6);
  EXPECT_EQ(index->high_limit->number, -2);
  EXPECT_EQ(index->default_value->number, -3);
  EXPECT_FALSE(elmo.find(0x6502, 0)->default_value) << "Elmo leaves 0x6502 to the device";

  // EPOS2 writes INTEGER8 −3 as the byte 0xFD: the reader keeps the number as written, the
  // user of a limit reads it as its type (cia402's accepted_periods).
  const EdsDevice epos2 = read_eds(data_file("maxon-epos2-347717.eds"));
  EXPECT_EQ(epos2.find(0x60C2, 2)->low_limit->number, 0xFD);
  EXPECT_FALSE(epos2.has_object(0x6071));
}

TEST(EdsRealFiles, AMalformedRealFileIsNamedWithItsLine) {
  // Elmo's file with one DataType spelt out as a name, as a hand edit might leave it.
  std::string text = text_of(data_file("elmo-gold.eds"));
  const std::size_t section = text.find("[60C2sub2]");
  ASSERT_NE(section, std::string::npos);
  const std::size_t key = text.find("DataType=0x0002", section);
  ASSERT_NE(key, std::string::npos);
  text.replace(key, 15, "DataType=INTEGER8");
  const auto line =
      1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(key), '\n');
  try {
    (void)parse_eds(text, "elmo-gold.eds");
    FAIL() << "parsed";
  } catch (const EdsError& e) {
    EXPECT_EQ(std::string(e.what()), "elmo-gold.eds:" + std::to_string(line) +
                                         ": [60C2sub2] DataType: 'INTEGER8' is not a number");
  }
}

}  // namespace
}  // namespace rtms::drivers::canopen
