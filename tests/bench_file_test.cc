// The bench file: what a lab writes, and every kind of mistake, each named
// by file:line:column (exit status 2).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>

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
            "allow_unguarded_motion is for a table without a host-loss stop"},
        // The IMU's noise figures: each named by file, line, column and field.
        Bad{"noise_unknown_field", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {vrw: 1 deg/sqrt(h)}"),
            "lab.yaml:15:112: unknown key \"vrw\""},
        Bad{"noise_wrong_unit", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {rrw: 2 deg/h}"),
            "lab.yaml:15:117: unit \"deg/h\" is not a unit of a rate random walk"},
        Bad{"noise_arw_in_rate_units", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {arw: 0.05 deg/h}"),
            "is not a unit of an angle random walk"},
        Bad{"noise_negative", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {arw: -0.05 deg/sqrt(h)}"),
            "lab.yaml:15:117: arw must be positive"},
        Bad{"noise_absurd", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {gm_sigma: 1 rad/s, gm_tau: 300 s}"),
            "gm_sigma must be at most 10000 deg/h"},
        Bad{"noise_gm_alone", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {gm_sigma: 3 deg/h}"),
            "lab.yaml:15:111: gyro_noise: gm_sigma and gm_tau go together"},
        Bad{"noise_empty", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {}"),
            "gyro_noise: give at least one figure"},
        Bad{"noise_not_a_map", replaced("baud: 921600}", "baud: 921600}, gyro_noise: 0.05 deg/sqrt(h)"),
            "lab.yaml:15:"},
        Bad{"accel_noise_no_tau", replaced("baud: 921600}", "baud: 921600}, accel_noise: {gm_sigma: 20 ug}"),
            "accel_noise: give gm_sigma and gm_tau"},
        Bad{"accel_noise_unit",
            replaced("baud: 921600}", "baud: 921600}, accel_noise: {gm_sigma: 20 deg/h, gm_tau: 1 s}"),
            "is not a unit of an accelerometer bias"},
        Bad{"noise_nan", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {arw: nan deg/sqrt(h)}"),
            "lab.yaml:15:117: \"nan deg/sqrt(h)\" is not an angle random walk (write a number and one of: "
            "deg/sqrt(h)) (in \"arw\")"},
        Bad{"noise_infinite", replaced("baud: 921600}", "baud: 921600}, gyro_noise: {bias_instability: inf deg/h}"),
            "is not a gyro bias"},
        Bad{"noise_zero_tau", replaced("baud: 921600}", "baud: 921600}, accel_noise: {gm_sigma: 20 ug, gm_tau: 0 s}"),
            "gm_tau must be positive"},
        Bad{"noise_tau_absurd",
            replaced("baud: 921600}", "baud: 921600}, gyro_noise: {gm_sigma: 0.05 deg/h, gm_tau: 10000 h}"),
            "gm_tau must be at most 10^7 s"},
        Bad{"accel_noise_vrw", replaced("baud: 921600}", "baud: 921600}, accel_noise: {vrw: 0.03 deg/sqrt(h)}"),
            "lab.yaml:15:118: accel_noise: vrw is not a figure here (fine alignment measures the accelerometers' "
            "white noise from its record)"}),
    [](const ::testing::TestParamInfo<Bad>& i) { return std::string(i.param.name); });

// The IMU's noise figures in the units a technician reads off an Allan
// plot or a data sheet, kept in those units (the runner converts).
TEST(BenchFile, TheImusNoiseFiguresAreReadInTechnicianUnits) {
  auto b = parse_bench(replaced("baud: 921600}}", R"(baud: 921600},
      gyro_noise: {arw: 0.05 deg/sqrt(h), rrw: 0.02 deg/h/sqrt(h), bias_instability: 0.03 deg/h,
                   gm_sigma: 0.05 deg/h, gm_tau: 12.5 min},
      accel_noise: {gm_sigma: 0.02 mg, gm_tau: 300 s}})"),
                       "lab.yaml");
  ASSERT_TRUE(b) << b.error().message;
  const ImuSpec& imu = *b->imu;
  EXPECT_NEAR(imu.gyro_noise.arw_degpsqrth, 0.05, 1e-15);
  EXPECT_NEAR(imu.gyro_noise.rrw_degphpsqrth, 0.02, 1e-15);
  EXPECT_NEAR(imu.gyro_noise.bias_instability_degph, 0.03, 1e-12);
  EXPECT_NEAR(imu.gyro_noise.gm_sigma_degph, 0.05, 1e-12);
  EXPECT_DOUBLE_EQ(imu.gyro_noise.gm_tau_s, 750.0);
  EXPECT_NEAR(imu.accel_noise.gm_sigma_ug, 20.0, 1e-9);
  EXPECT_DOUBLE_EQ(imu.accel_noise.gm_tau_s, 300.0);
  // Where the run's record says they came from: each block's own place.
  EXPECT_EQ(imu.gyro_noise.where, "lab.yaml:16:19");
  EXPECT_EQ(imu.accel_noise.where, "lab.yaml:18:20");
  // Without the blocks nothing is given (the estimators resolve what the data can).
  auto plain = parse_bench(kGood, "lab.yaml");
  ASSERT_TRUE(plain) << plain.error().message;
  EXPECT_FALSE(plain->imu->gyro_noise.given());
  EXPECT_FALSE(plain->imu->accel_noise.given());
  EXPECT_TRUE(plain->imu->gyro_noise.where.empty());
  EXPECT_TRUE(plain->imu->accel_noise.where.empty());
  // One figure alone is enough (the white noise, say).
  auto arw = parse_bench(replaced("baud: 921600}", "baud: 921600}, gyro_noise: {arw: 0.3 deg/sqrt(h)}"), "lab.yaml");
  ASSERT_TRUE(arw) << arw.error().message;
  EXPECT_TRUE(arw->imu->gyro_noise.given());
  EXPECT_TRUE(std::isnan(arw->imu->gyro_noise.gm_sigma_degph));
}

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
