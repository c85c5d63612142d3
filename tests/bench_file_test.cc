// The bench file: what a lab writes, and every kind of mistake, each named
// by file:line:column (exit status 2).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ratebench/drivers/bench_file.h"

namespace ratebench::drivers {
namespace {

using ::testing::HasSubstr;

const char* kGood = R"(bench: lab-2
site: {latitude: 47.92 deg, height_m: 250}
table:
  protocol: modbus
  link: {transport: tcp, host: 10.0.0.7, port: 502}
  unit_id: 3
  word_order: CDAB
  timeout: 300 ms
  retries: 1
  watchdog: 1.5 s
  axes:
    - {name: azimuth, max_rate: 2 rpm, max_accel: 10 deg/s^2}
    - {name: tilt, max_rate: 30 deg/s, max_accel: 5 deg/s^2, min: -90 deg, max: 90 deg}
level: {protocol: bei, link: {transport: serial, device: /dev/ttyUSB1, baud: 9600, parity: even}}
imu: {format: stim, rate_hz: 2000, link: {transport: serial, device: /dev/ttyUSB0, baud: 921600}}
power: {link: {transport: tcp, port: 503}, coil: 4}
)";

TEST(BenchFile, ALabsBenchFileIsReadWithUnitsConverted) {
  auto b = parse_bench(kGood, "lab.yaml");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_FALSE(b->simulated);
  EXPECT_NEAR(b->latitude_deg, 47.92, 1e-12);
  const TableSpec& t = *b->table;
  EXPECT_EQ(t.modbus.host, "10.0.0.7");
  EXPECT_EQ(t.modbus.unit_id, 3);
  EXPECT_EQ(t.modbus.word_order, WordOrder::kLowWordFirst);
  EXPECT_EQ(t.modbus.timeout_ms, 300);
  EXPECT_EQ(t.modbus.watchdog_timeout_ms, 1500);
  EXPECT_DOUBLE_EQ(t.limits[0].max_rate_degps, 12.0);  // 2 rpm
  EXPECT_DOUBLE_EQ(t.limits[1].min_position_deg, -90.0);
  EXPECT_EQ(b->level->link.serial.parity, Parity::kEven);
  EXPECT_EQ(b->level->link.describe(), "serial /dev/ttyUSB1 9600 8E1");
  EXPECT_EQ(b->imu->config.format, ImuFormat::kStim);
  EXPECT_EQ(b->power->relay.coil, 4);
}

struct Bad {
  const char* name;
  std::string text;
  const char* message;
};

class BadBenchFiles : public ::testing::TestWithParam<Bad> {};

std::string replaced(const std::string& from, const std::string& to) {
  std::string s = kGood;
  s.replace(s.find(from), from.size(), to);
  return s;
}

TEST_P(BadBenchFiles, AreRejectedNamingFileLineAndColumn) {
  auto b = parse_bench(GetParam().text, "lab.yaml");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().exit_code(), 2);
  EXPECT_THAT(b.error().message, HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, BadBenchFiles,
    ::testing::Values(
        Bad{"syntax", "table: [unclosed\n", "lab.yaml:"},
        Bad{"unknown_key", replaced("unit_id: 3", "unit: 3"), "lab.yaml:6:3: unknown key \"unit\""},
        Bad{"rate_unit", replaced("2 rpm", "2 furlongs"), "lab.yaml:12:33: unit \"furlongs\" is not a unit of a rate"},
        Bad{"no_unit", replaced("30 deg/s,", "30,"), "has no unit"},
        Bad{"port", replaced("port: 502", "port: 70000"), "lab.yaml:5:48: port must be 1 to 65535"},
        Bad{"transport", replaced("transport: tcp, host", "transport: usb, host"), "transport must be tcp or serial"},
        Bad{"travel", replaced("min: -90 deg, max: 90 deg", "min: 90 deg, max: -90 deg"), "min travel must be below"},
        Bad{"one_side", replaced(", max: 90 deg", ""), "give both min and max"},
        Bad{"negative_rate", replaced("30 deg/s", "-30 deg/s"), "max_rate must be positive"},
        Bad{"word_order", replaced("CDAB", "BADC"), "word_order must be ABCD or CDAB"},
        Bad{"imu_rate", replaced("rate_hz: 2000", "rate_hz: fast"), "\"rate_hz\" must be a number"},
        Bad{"latitude", replaced("47.92 deg", "97 deg"), "latitude must be within"},
        Bad{"speed_on_real_bench", std::string(kGood) + "clock: {speed: 10, origin_ns: 0}\n",
            "only a simulated bench runs faster"}),
    [](const ::testing::TestParamInfo<Bad>& i) { return std::string(i.param.name); });

TEST(BenchFile, AMissingFileIsBadInput) {
  auto b = load_bench_file("/nonexistent/bench.yaml");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().exit_code(), 2);
  EXPECT_THAT(b.error().message, HasSubstr("/nonexistent/bench.yaml"));
}

}  // namespace
}  // namespace ratebench::drivers
