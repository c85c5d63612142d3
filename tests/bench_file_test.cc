// The bench file: what a lab writes, and every kind of mistake, each named
// by file:line:column (exit status 2).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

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
  EXPECT_DOUBLE_EQ(t.watchdog_s, 1.5);
  EXPECT_FALSE(t.allow_unguarded_motion);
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
            "only a simulated bench runs faster"},
        Bad{"watchdog_off_on_real_bench", replaced("watchdog: 1.5 s", "watchdog: 0 s"),
            "lab.yaml:10:13: watchdog: 0 would leave the table turning"},
        Bad{"duplicate_key", replaced("timeout: 300 ms", "timeout: 300 ms\n  timeout: 3 s"),
            "lab.yaml:9:3: key \"timeout\" appears twice (first at line 8)"},
        Bad{"non_scalar_key", replaced("unit_id: 3", "[unit_id]: 3"), "lab.yaml:6:3: a key must be a plain name"},
        Bad{"infinite_rate", replaced("2 rpm", "1e306 rpm"), "max_rate must be at most 10000 deg/s"},
        Bad{"huge_travel", replaced("min: -90 deg, max: 90 deg", "min: -1e9 deg, max: 90 deg"), "travel must lie"},
        Bad{"timeout_hours", replaced("timeout: 300 ms", "timeout: 3 h"), "lab.yaml:8:12: timeout must be above 0"},
        Bad{"stale_hours", replaced("rate_hz: 2000", "rate_hz: 2000, stale: 2 h"), "stale must be above 0"},
        Bad{"watchdog_too_long", replaced("watchdog: 1.5 s", "watchdog: 2 min"), "watchdog must be 0.1 to 60 s"},
        Bad{"unguarded_with_watchdog", replaced("watchdog: 1.5 s", "watchdog: 1.5 s\n  allow_unguarded_motion: true"),
            "allow_unguarded_motion is for a table without a host-loss stop"}),
    [](const ::testing::TestParamInfo<Bad>& i) { return std::string(i.param.name); });

TEST(BenchFile, ATableWithoutAHostLossStopSaysSoExplicitly) {
  auto b = parse_bench(replaced("watchdog: 1.5 s", "watchdog: none\n  allow_unguarded_motion: true"), "lab.yaml");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ(b->table->watchdog_s, 0.0);
  EXPECT_TRUE(b->table->allow_unguarded_motion);
  b = parse_bench(replaced("watchdog: 1.5 s", "watchdog: none"), "lab.yaml");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_FALSE(b->table->allow_unguarded_motion);  // then no constant rate (the supervisor refuses it)
}

TEST(BenchFile, ABenchFileLeftByASimulatedLabThatIsGoneIsStale) {
  const pid_t child = fork();
  if (child == 0) _exit(0);
  int status = 0;
  waitpid(child, &status, 0);  // that pid now names no process
  const std::string text =
      "bench: b\nsimulated: true\nclock: {speed: 10, origin_ns: 0, pid: " + std::to_string(child) + "}\n";
  auto b = parse_bench(text, "sim.yaml");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().exit_code(), 2);
  EXPECT_THAT(b.error().message, HasSubstr("sim.yaml:3:"));
  EXPECT_THAT(b.error().message, HasSubstr("is no longer running: the file is stale"));
  auto alive = parse_bench(
      "bench: b\nsimulated: true\nclock: {speed: 10, origin_ns: 0, pid: " + std::to_string(getpid()) + "}\n",
      "sim.yaml");
  EXPECT_TRUE(alive) << alive.error().message;
}

TEST(BenchFile, AMissingFileIsBadInput) {
  auto b = load_bench_file("/nonexistent/bench.yaml");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().exit_code(), 2);
  EXPECT_THAT(b.error().message, HasSubstr("/nonexistent/bench.yaml"));
}

}  // namespace
}  // namespace ratebench::drivers
