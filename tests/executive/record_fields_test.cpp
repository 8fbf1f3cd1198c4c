// The records' one column list (record_fields.hpp): the CSV header, the JSON message and its schema
// name the same columns in the same order, with the types the values have.

#include "rtms/executive/json.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "rtms/executive/master_executive.hpp"
#include "rtms/executive/slave_executive.hpp"

namespace rtms::executive {
namespace {

template <typename Record>
std::vector<std::string> csv_names() {
  char* buf = nullptr;
  std::size_t len = 0;
  std::FILE* f = open_memstream(&buf, &len);
  Record::csv_header(f);
  std::fclose(f);
  std::string line(buf, len);
  std::free(buf);
  EXPECT_EQ(line.back(), '\n');
  line.pop_back();
  std::vector<std::string> names;
  std::stringstream ss(line);
  for (std::string n; std::getline(ss, n, ',');) names.push_back(n);
  return names;
}

template <typename Record>
void check(const Record& r, std::size_t columns) {
  const auto names = csv_names<Record>();
  ASSERT_EQ(names.size(), columns);
  const Json j = r.to_json();
  const Json schema = Record::json_schema();
  ASSERT_EQ(j.size(), names.size());
  std::size_t k = 0;
  for (const auto& [key, value] : j.items()) {
    EXPECT_EQ(key, names[k]) << k;
    EXPECT_EQ(schema["required"][k], names[k]) << k;
    const Json& type = schema["properties"][key]["type"];
    if (value.is_string())
      EXPECT_EQ(type, "string") << key;
    else if (value.is_number_unsigned())
      EXPECT_EQ(type, "integer") << key;
    else
      EXPECT_TRUE(type.is_array() && type[0] == "number") << key << " " << type.dump();
    ++k;
  }
  EXPECT_EQ(schema["additionalProperties"], false);
}

TEST(RecordFields, TheSlaveRecordsCsvJsonAndSchemaNameTheSameColumnsInOrder) {
  SlaveRecord r;
  r.state = static_cast<std::uint8_t>(rt::SupervisorState::kRunning);
  r.th_deg[2] = 12.5;
  r.rx_seq = 42;
  r.Fd[2] = std::numeric_limits<double>::quiet_NaN();
  check(r, 57);
  const Json j = r.to_json();
  EXPECT_EQ(j["state"], "RUNNING");
  EXPECT_EQ(j["th3_deg"], 12.5);
  EXPECT_EQ(j["rx_seq"], 42u);
  EXPECT_TRUE(Json::parse(j.dump())["Fd_z"].is_null())
      << "a non-finite value is null, never invalid JSON";
  EXPECT_EQ(Json::parse(j.dump())["th3_deg"], 12.5) << "what is written parses back";
}

TEST(RecordFields, TheMasterRecordsCsvJsonAndSchemaNameTheSameColumnsInOrder) {
  MasterRecord r;
  r.buttons = 3;
  check(r, 21);
  EXPECT_EQ(r.to_json()["slave_state"], "UNKNOWN");
  EXPECT_EQ(MasterRecord::json_schema()["title"], "rtms.MasterCycle");
}

}  // namespace
}  // namespace rtms::executive
