// The simulated lab against the real drivers, through the bench file it
// writes: every table front end (Modbus TCP, Modbus RTU on a pty, ASCII), the
// IMU stream, the level and the power relay, and every injected fault. The
// serial instruments serve on TCP, or on pseudo-terminals opened through the
// real libserialport when RATEBENCH_SIM_LINK=pty (ctest preloads the test
// shim for that run: tests/pty_shim).
//
// The lab runs on a scaled wall clock, so a loaded machine delays its
// threads by seconds of bench time. The tests wait on conditions (samples
// received, an axis in position), bounded generously in wall time, and
// leave every fault window seconds of wall time around the checks made in it.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include <unistd.h>

#include "ratebench/core/attitude.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/factory.h"
#include "ratebench/drivers_sim/sim_lab.h"
#include "ratebench/drivers_sim/table_kinematics.h"

namespace ratebench::sim {
namespace {

using ::testing::AnyOf;
using ::testing::HasSubstr;

LinkKind link_under_test() {
  const char* v = std::getenv("RATEBENCH_SIM_LINK");
  return v && std::string(v) == "pty" ? LinkKind::kPty : LinkKind::kTcp;
}

// The bound on every wait for a condition: far beyond what any case needs.
constexpr double kWallDeadline_s = 120.0;
// The fastest lab a case runs: the lab's IMU thread computes every frame
// from the truth model (400 Hz x speed frames a second of wall time), which
// a loaded machine, or ThreadSanitizer's slower code, must keep up with.
#ifdef __SANITIZE_THREAD__
constexpr double kMaxSpeed = 10.0;
#else
constexpr double kMaxSpeed = 25.0;
#endif

struct Lab {
  std::unique_ptr<SimLab> lab;
  drivers::BenchConfig bench;
  std::unique_ptr<Clock> clock;
  explicit Lab(SimLabOptions o = {}, BenchTable table = BenchTable::kModbusTcp) {
    o.serial_link = link_under_test();
    o.speed = std::min(o.speed, kMaxSpeed);
    auto l = SimLab::start(o);
    EXPECT_TRUE(l) << l.error().message;
    lab = std::move(*l);
    auto b = drivers::parse_bench(lab->bench_yaml(table), "sim-bench.yaml");
    EXPECT_TRUE(b) << b.error().message;
    bench = *b;
    clock = drivers::make_clock(bench);
  }
  std::unique_ptr<drivers::RateTable> table() {
    auto t = drivers::connect_table(bench);
    EXPECT_TRUE(t) << t.error().message;
    return t ? std::move(*t) : nullptr;
  }
  std::unique_ptr<drivers::Imu> imu() {
    auto i = drivers::connect_imu(bench, *clock);
    EXPECT_TRUE(i) << i.error().message;
    return i ? std::move(*i) : nullptr;
  }
  std::unique_ptr<drivers::PowerSwitch> power() {
    auto p = drivers::connect_power(bench);
    EXPECT_TRUE(p) << p.error().message;
    return p ? std::move(*p) : nullptr;
  }
  // Streams until `seconds` of samples (at the IMU's rate) have arrived;
  // the first error ends it, and so does the wall deadline (with what came).
  // Feeds the table's watchdog meanwhile when given one.
  Result<std::vector<ImuSample>> stream(drivers::Imu& imu, double seconds, drivers::RateTable* table = nullptr) {
    std::vector<ImuSample> out;
    const auto want = static_cast<size_t>(seconds * bench.imu->config.rate_hz);
    MonotonicClock wall;
    const double until = wall.now_s() + kWallDeadline_s;
    while (out.size() < want && wall.now_s() < until) {
      Result<size_t> n = imu.poll(out, want - out.size());
      if (!n) return n.error();
      if (table) (void)table->keep_alive();
      clock->sleep_for_s(0.02);
    }
    return out;
  }
  // Reads the stream until it is caught up (a poll finds under 20 ms of
  // frames), so that what a restart flushes is all that was in flight: a
  // reader held up on a loaded machine finds seconds of frames queued.
  void drain(drivers::Imu& imu) {
    std::vector<ImuSample> discard;
    const auto caught_up = static_cast<size_t>(0.02 * bench.imu->config.rate_hz);
    MonotonicClock wall;
    const double until = wall.now_s() + kWallDeadline_s;
    do {
      discard.clear();
      clock->sleep_for_s(0.01);
      ASSERT_TRUE(imu.poll(discard, 1 << 20));
    } while (discard.size() > caught_up && wall.now_s() < until);
  }
  // Waits on the bench clock, feeding the table's watchdog as the runner does.
  void idle_until(double t_s, drivers::RateTable& t) {
    while (clock->now_s() < t_s) (void)t.keep_alive(), clock->sleep_for_s(0.2);
  }
  // Waits for in-position; an IMU, when given, is read and discarded meanwhile
  // (a stream nobody reads backs up, as a real one does).
  bool settle(drivers::RateTable& t, int axis, drivers::Imu* imu = nullptr) {
    MonotonicClock wall;
    const double until = wall.now_s() + kWallDeadline_s;
    clock->sleep_for_s(0.05);
    std::vector<ImuSample> discard;
    while (wall.now_s() < until) {
      if (imu) (void)imu->poll(discard, 1 << 20), discard.clear();
      auto s = t.state(axis);
      if (s && s->flags.in_position) return true;
      (void)t.keep_alive();  // the bench file arms the table's watchdog
      clock->sleep_for_s(0.05);
    }
    return false;
  }
};

SimLabOptions perfect_imu() {
  SimLabOptions o;
  o.imu_model = ImuErrorModel::perfect();
  o.speed = 20.0;
  return o;
}

Eigen::Vector3d mean_gyro(const std::vector<ImuSample>& s) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const ImuSample& x : s) m += x.omega_b_radps;
  return m / static_cast<double>(s.size());
}

// The table's history: asked late (as the IMU's loop is when starved of CPU),
// the model still gives where each axis was at each instant: a trapezoid of
// 1 s at 20 deg/s^2, cruise at 20 deg/s, 1 s down to 90 deg; a hold; a second move.
TEST(SimLab, TheTableSaysWhereItWasAtEachInstantHoweverLateItIsAsked) {
  ManualClock clock;
  sim::TableKinematics table(clock, 1);
  ASSERT_TRUE(table.move_absolute(0, 90.0, 20.0, 20.0));
  clock.advance_ns(20'000'000'000);  // 20 s on, nobody asked in between
  ASSERT_TRUE(table.move_absolute(0, 0.0, 20.0, 20.0));
  clock.advance_ns(10'000'000'000);
  std::vector<double> at;
  table.positions_at({0.5, 2.0, 4.0, 6.0, 12.0, 19.9, 20.5, 22.0, 29.0, 31.0}, at);
  const double want[] = {2.5, 30.0, 70.0, 90.0, 90.0, 90.0, 87.5, 60.0, 0.0, 0.0};
  ASSERT_EQ(at.size(), std::size(want));
  for (size_t i = 0; i < at.size(); ++i) EXPECT_NEAR(at[i], want[i], 0.05) << i;
}

TEST(SimLab, TheBenchFileItWritesParsesAndNamesEveryInstrument) {
  Lab l;
  EXPECT_TRUE(l.bench.simulated);
  EXPECT_DOUBLE_EQ(l.bench.clock_speed, std::min(SimLabOptions{}.speed, kMaxSpeed));
  ASSERT_TRUE(l.bench.table && l.bench.imu && l.bench.level && l.bench.power);
  EXPECT_EQ(l.bench.table->limits.size(), 2u);
  EXPECT_NEAR(l.bench.latitude_deg, 47.92, 1e-9);
  // This process's clock agrees with the lab's: one bench time, read
  // between two readings of the lab's.
  const double before = l.lab->clock().now_s();
  const double mine = l.clock->now_s();
  const double after = l.lab->clock().now_s();
  EXPECT_GE(mine, before - 1e-6);
  EXPECT_LE(mine, after + 1e-6);
}

TEST(SimLab, EveryTableFrontEndDrivesTheSameTable) {
  Lab l(perfect_imu());
  for (BenchTable front : {BenchTable::kModbusTcp, BenchTable::kModbusRtu, BenchTable::kAscii}) {
    auto b = drivers::parse_bench(l.lab->bench_yaml(front), "sim-bench.yaml");
    ASSERT_TRUE(b) << b.error().message;
    auto t = drivers::connect_table(*b);
    ASSERT_TRUE(t) << t.error().message;
    auto id = (*t)->identify();
    ASSERT_TRUE(id) << id.error().message;
    EXPECT_EQ(id->model, "RB-SIM-1291");
    const double target = front == BenchTable::kModbusTcp ? 30.0 : front == BenchTable::kModbusRtu ? -45.0 : 90.0;
    ASSERT_TRUE((*t)->move_absolute(0, target, 50.0, 50.0));
    ASSERT_TRUE(l.settle(**t, 0));
    EXPECT_NEAR(l.lab->table().state(0).position_deg, target, 1e-4);
  }
}

TEST(SimLab, TheImuStreamsWhilePoweredAndReadsTheEarthRateOfItsAttitude) {
  SimLabOptions o = perfect_imu();
  o.speed = 5.0;  // the stamps are compared with the clock: a second of bench time is 0.2 s of wall time
  Lab l(o);
  auto power = l.power();
  auto imu = l.imu();
  auto table = l.table();
  ASSERT_TRUE(power && imu && table);
  ASSERT_TRUE(power->set(true));
  imu->restart();
  for (double heading : {0.0, 90.0}) {
    ASSERT_TRUE(table->move_absolute(0, heading, 60.0, 60.0));
    ASSERT_TRUE(l.settle(*table, 0, imu.get()));
    l.drain(*imu);
    const double restarted_s = l.clock->now_s();
    imu->restart();                                 // what came during the move is not this record
    ASSERT_TRUE(l.stream(*imu, 1.0, table.get()));  // nor what was already on its way
    auto s = l.stream(*imu, 4.0, table.get());
    ASSERT_TRUE(s) << s.error().message;
    ASSERT_EQ(s->size(), 1600u);
    // Frames at the device's rate, stamped on the bench clock: after the
    // restart, and never ahead of the clock (by more than the driver's
    // half-second allowance). How far behind depends on the machine's load.
    const double span = s->back().t_s - s->front().t_s;
    const auto why = [&] {
      return "heading " + std::to_string(heading) + ", counter gaps " + std::to_string(imu->health().counter_gaps) +
             ", bytes the lab could not send " + std::to_string(l.lab->stats().imu_bytes_unsent);
    };
    EXPECT_NEAR(static_cast<double>(s->size() - 1) / span, 400.0, 1e-6) << why();
    EXPECT_GE(s->front().t_s, restarted_s) << why();
    EXPECT_LE(s->back().t_s, l.clock->now_s() + 0.5) << why();
    // A perfect IMU reads C_b_n times the earth's rate: physics and the
    // protocol end to end (float32 frames: 1e-7 relative).
    const Eigen::Vector3d truth =
        l.lab->C_n_b({heading, 0.0}).transpose() * earth::earth_rate_n_radps(units::deg_to_rad(47.92));
    EXPECT_LT((mean_gyro(*s) - truth).norm(), 1e-9) << "heading " << heading;
    EXPECT_NEAR(s->back().f_b_mps2.z(), -earth::normal_gravity_mps2(units::deg_to_rad(47.92), 250.0), 1e-3);
  }
  EXPECT_EQ(imu->health().checksum_errors, 0u);
  EXPECT_EQ(imu->health().counter_gaps, 0u);
}

TEST(SimLab, EachPowerUpDrawsANewTurnOnBiasAndSilenceWhileOffIsAFault) {
  SimLabOptions o;
  o.speed = 50.0;
  Lab l(o);
  auto power = l.power();
  auto imu = l.imu();
  ASSERT_TRUE(power && imu);
  std::vector<Eigen::Vector3d> truths;
  for (int trial = 0; trial < 2; ++trial) {
    ASSERT_TRUE(power->set(true));
    EXPECT_TRUE(*power->get());
    imu->restart();
    auto s = l.stream(*imu, 20.0);
    ASSERT_TRUE(s) << s.error().message;
    truths.push_back(l.lab->gyro_turn_on_bias());
    const Eigen::Vector3d earth_b =
        l.lab->C_n_b({0.0, 0.0}).transpose() * earth::earth_rate_n_radps(units::deg_to_rad(47.92));
    // 0.05 deg/sqrt(h) over 20 s is 0.7 deg/h per axis; the in-run drift adds 0.5.
    const Eigen::Vector3d err = mean_gyro(*s) - earth_b - truths.back();
    EXPECT_LT(units::radps_to_degph(err.cwiseAbs().maxCoeff()), 5.0);
    ASSERT_TRUE(power->set(false));
    auto off = l.stream(*imu, 30.0);  // stale after 2 s (and a second of wall time) without a frame
    ASSERT_FALSE(off);
    EXPECT_THAT(off.error().message, HasSubstr("no valid IMU frame"));
  }
  EXPECT_GT((truths[0] - truths[1]).norm(), 0.0);
  EXPECT_EQ(l.lab->stats().power_cycles, 2u);
}

// The truth file as a reader finds it; an empty object when it is not there.
nlohmann::json read_truth(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nlohmann::json::object();
  return nlohmann::json::parse(in, nullptr, false);
}

TEST(SimLab, TheTruthFileListsEveryPowerUpBeforeItsFirstFrame) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ratebench truth " + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  SimLabOptions o;
  o.speed = 20.0;
  o.table_heading_deg = 359.0;
  o.latitude_deg = -33.9;
  o.imu_model = ImuErrorModel::mems();
  o.imu_grade = "mems";
  o.truth_out = (dir / "truth.json").string();
  Lab l(o);
  nlohmann::json t = read_truth(o.truth_out);
  ASSERT_EQ(t.value("format", ""), "ratebench simulated-lab truth");
  EXPECT_FALSE(t["complete"].get<bool>());
  EXPECT_EQ(t["table"]["heading_deg"].get<double>(), 359.0);
  EXPECT_EQ(t["site"]["latitude_deg"].get<double>(), -33.9);
  EXPECT_EQ(t["imu"]["grade"], "mems");
  EXPECT_EQ(t["imu"]["gyro"]["bias_radps"][0].get<double>(), ImuErrorModel::mems().gyro.bias[0]);
  EXPECT_TRUE(t["power_ups"].empty());
  // Off and on again faster than the IMU thread looks is a power cycle too: a
  // new draw each time the relay's count moves.
  MonotonicClock wall;
  const double until = wall.now_s() + kWallDeadline_s;
  for (size_t n = 1; n <= 2; ++n) {
    l.lab->set_power(false);
    l.lab->set_power(true);
    if (n == 1) {
      // From off, every frame is of this turn-on: once one is out, the file tells it.
      while (l.lab->stats().imu_frames_sent == 0 && wall.now_s() < until) l.lab->clock().sleep_for_s(0.05);
      ASSERT_GT(l.lab->stats().imu_frames_sent, 0u);
    } else {
      while (read_truth(o.truth_out)["power_ups"].size() < n && wall.now_s() < until) l.lab->clock().sleep_for_s(0.05);
    }
    t = read_truth(o.truth_out);
    ASSERT_EQ(t["power_ups"].size(), n);
    const nlohmann::json& p = t["power_ups"][n - 1];
    const Eigen::Vector3d truth = l.lab->gyro_turn_on_bias();
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(p["gyro_bias_radps"][k].get<double>(), truth[k]);
      EXPECT_EQ(p["accel_bias_mps2"][k].get<double>(), l.lab->accel_turn_on_bias()[k]);
      EXPECT_DOUBLE_EQ(p["gyro_turn_on_radps"][k].get<double>() + ImuErrorModel::mems().gyro.bias[k], truth[k]);
    }
    EXPECT_GE(p["t_s"].get<double>(), 0.0);
    EXPECT_EQ(p["utc"].get<std::string>().size(), 24u);  // 2024-01-02T03:04:05.678Z
  }
  EXPECT_NE(t["power_ups"][0]["gyro_bias_radps"], t["power_ups"][1]["gyro_bias_radps"]);
  EXPECT_TRUE(l.lab->remount("+x"));
  EXPECT_EQ(read_truth(o.truth_out)["imu"]["face"], "+x");
  l.lab->stop();
  t = read_truth(o.truth_out);
  EXPECT_TRUE(t["complete"].get<bool>());
  EXPECT_EQ(t["power_ups"].size(), 2u);
  EXPECT_FALSE(std::filesystem::exists(o.truth_out + ".tmp"));
  std::filesystem::remove_all(dir);
}

TEST(SimLab, ATruthFileThatCannotBeWrittenIsBadInputAndAnImpossibleSiteToo) {
  SimLabOptions o;
  o.truth_out = "/nonexistent folder/truth.json";
  auto l = SimLab::start(o);
  ASSERT_FALSE(l);
  EXPECT_EQ(l.error().exit_code(), 2);
  EXPECT_THAT(l.error().message, HasSubstr("truth file"));
  SimLabOptions bad;
  bad.latitude_deg = 91.0;
  auto b = SimLab::start(bad);
  ASSERT_FALSE(b);
  EXPECT_THAT(b.error().message, HasSubstr("latitude"));
  bad.latitude_deg = 0.0;
  bad.table_heading_deg = std::nan("");
  ASSERT_FALSE(SimLab::start(bad));
}

TEST(SimLab, InjectedCrcErrorsAndDroppedFramesAreCountedExactly) {
  SimLabOptions o = perfect_imu();
  o.faults = *parse_faults("imu.drop=0.02,imu.crc=0.01,imu.garbage=0.02");
  Lab l(o);
  ASSERT_TRUE(l.power()->set(true));
  auto imu = l.imu();
  imu->restart();
  auto s = l.stream(*imu, 30.0);
  ASSERT_TRUE(s) << s.error().message;
  const drivers::ImuHealth h = imu->health();
  EXPECT_GT(h.checksum_errors, 10u);
  EXPECT_GT(h.bytes_discarded, 0u);
  EXPECT_GT(h.resyncs, 0u);
  // Every frame lost, dropped or corrupted, is a counter gap; none is
  // decoded from garbage, and time stamps keep their slots across gaps.
  EXPECT_GE(h.counter_gaps, h.checksum_errors);
  for (size_t i = 1; i < s->size(); ++i) ASSERT_GT((*s)[i].t_s, (*s)[i - 1].t_s);
  const Eigen::Vector3d truth =
      l.lab->C_n_b({0.0, 0.0}).transpose() * earth::earth_rate_n_radps(units::deg_to_rad(47.92));
  EXPECT_LT((mean_gyro(*s) - truth).norm(), 1e-9);
  EXPECT_GT(l.lab->stats().imu_frames_dropped, 0u);
}

TEST(SimLab, AnImuThatDisconnectsIsAFault) {
  SimLabOptions o = perfect_imu();
  o.faults = *parse_faults("imu.disconnect@4s");
  Lab l(o);
  ASSERT_TRUE(l.power()->set(true));
  auto imu = l.imu();
  imu->restart();
  auto s = l.stream(*imu, 20.0);
  ASSERT_FALSE(s);
  EXPECT_THAT(s.error().message, AnyOf(HasSubstr("closed the connection"), HasSubstr("no valid IMU frame")));
  EXPECT_EQ(s.error().exit_code(), 3);
}

class LevelProtocols : public ::testing::TestWithParam<bool> {};

TEST_P(LevelProtocols, TheLevelReadsThePlateTiltAndItsFaultsAreReported) {
  {
    const bool bei = GetParam();
    SimLabOptions o = perfect_imu();
    o.level_bei = bei;
    // At 10 x: a second of wall time before the garbage, two inside it.
    o.speed = 10.0;
    o.faults = *parse_faults("level.garbage=1@10s+20s,level.disconnect@34s");
    Lab l(o);
    auto level = drivers::connect_level(l.bench, *l.clock);
    ASSERT_TRUE(level) << level.error().message;
    auto s = (*level)->read();
    ASSERT_TRUE(s) << s.error().message << " bei " << bei;
    // Base tilt plus the level's bias, within its noise (and BEI's 0.001 deg).
    EXPECT_NEAR(s->tilt_x_deg, 0.012 + 0.002, 0.004);
    EXPECT_NEAR(s->tilt_y_deg, -0.008 - 0.003, 0.004);
    l.clock->sleep_until_ns(11'000'000'000);
    if (bei) {  // a stream's malformed lines are dropped and counted
      l.clock->sleep_until_ns(13'000'000'000);
      (void)(*level)->read();
      EXPECT_GT(static_cast<drivers::BeiLevel&>(**level).health().bad_lines, 5u);
    } else {  // a malformed answer is a fault
      auto garbled = (*level)->read();
      ASSERT_FALSE(garbled);
      EXPECT_EQ(garbled.error().exit_code(), 3);
    }
    l.clock->sleep_until_ns(35'000'000'000);
    (void)(*level)->read();  // a stream may still hold lines sent before the cable was pulled
    auto gone = (*level)->read();
    ASSERT_FALSE(gone);
    EXPECT_EQ(gone.error().exit_code(), 3);
  }
}

INSTANTIATE_TEST_SUITE_P(Sim, LevelProtocols, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "bei" : "nivel"; });

TEST(SimLab, ModbusTimeoutsAreReportedWithTheRegisterAndTheTableRecovers) {
  // Protocol timeouts are wall time (500 ms, two retries: 1.5 s, 3 s of
  // bench time at 2x). The window of lost replies outlasts them by seconds
  // of wall time, and each fault is checked a second of wall time after it.
  SimLabOptions o = perfect_imu();
  o.speed = 2.0;
  o.faults = *parse_faults("modbus.timeout@3s+12s,modbus.exception=2@18s,modbus.drop@21s");
  Lab l(o);
  auto t = l.table();
  ASSERT_TRUE(t && t->state(0));
  l.clock->sleep_until_ns(5'000'000'000);
  auto lost = t->state(0);
  ASSERT_FALSE(lost);
  EXPECT_THAT(lost.error().message, HasSubstr("register"));
  EXPECT_THAT(lost.error().message, HasSubstr("attempts"));
  l.clock->sleep_until_ns(16'000'000'000);
  EXPECT_TRUE(t->state(0));  // the window has passed
  l.clock->sleep_until_ns(20'000'000'000);
  auto exc = t->state(0);
  ASSERT_FALSE(exc);
  EXPECT_THAT(exc.error().message, HasSubstr("exception 2"));
  EXPECT_THAT(exc.error().message, HasSubstr("axis 1 position (register 0)"));
  l.clock->sleep_until_ns(23'000'000'000);
  auto after_drop = t->state(0);  // reconnects by itself
  EXPECT_TRUE(after_drop) << after_drop.error().message;
}

TEST(SimLab, ATableThatStopsAnsweringIsAFaultOnEveryProtocol) {
  SimLabOptions o = perfect_imu();
  o.speed = 2.0;                                    // protocol timeouts are wall time
  o.faults = *parse_faults("table.disconnect@4s");  // two seconds of wall time to connect first
  Lab l(o);
  auto modbus = l.table();
  auto ascii_bench = drivers::parse_bench(l.lab->bench_yaml(BenchTable::kAscii), "sim-bench.yaml");
  auto ascii = drivers::connect_table(*ascii_bench);
  ASSERT_TRUE(modbus && ascii);
  l.clock->sleep_until_ns(6'000'000'000);
  auto m = modbus->state(0);
  ASSERT_FALSE(m);
  EXPECT_THAT(m.error().message, HasSubstr("attempts"));
  auto a = (*ascii)->state(0);
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().exit_code(), 3);
}

TEST(SimLab, AnOpenInterlockAndATableFaultStopTheTable) {
  // At 5 x, with every check at least 0.6 s of wall time inside its window.
  SimLabOptions o = perfect_imu();
  o.speed = 5.0;
  o.faults = *parse_faults("interlock@4s+10s,table.fault=12@20s");
  Lab l(o);
  auto t = l.table();
  ASSERT_TRUE(t->constant_rate(0, 20.0, 20.0));
  l.idle_until(5.0, *t);
  auto s = l.lab->table().state(0);
  EXPECT_TRUE(s.flags.interlock_open);
  l.idle_until(l.clock->now_s() + 3.0, *t);
  EXPECT_EQ(l.lab->table().state(0).rate_degps, 0.0);
  auto seen = t->state(0);
  ASSERT_TRUE(seen);
  EXPECT_TRUE(seen->flags.interlock_open);
  // Refused while open: the axis stays at rest.
  ASSERT_TRUE(t->constant_rate(0, 10.0, 10.0));
  l.idle_until(l.clock->now_s() + 1.0, *t);
  EXPECT_EQ(l.lab->table().state(0).rate_degps, 0.0);
  l.idle_until(15.0, *t);
  ASSERT_TRUE(t->constant_rate(0, 10.0, 10.0));
  l.idle_until(l.clock->now_s() + 2.0, *t);
  EXPECT_NEAR(l.lab->table().state(0).rate_degps, 10.0, 1e-6);
  l.idle_until(21.0, *t);
  l.idle_until(l.clock->now_s() + 2.0, *t);
  auto fault = t->state(0);
  ASSERT_TRUE(fault);
  EXPECT_TRUE(fault->flags.fault);
  EXPECT_EQ(l.lab->table().state(0).rate_degps, 0.0);
}

TEST(SimLab, ARelayModuleThatStopsAnsweringIsAFault) {
  SimLabOptions o = perfect_imu();
  o.speed = 5.0;  // two seconds of wall time to switch on before the relay goes quiet
  o.faults = *parse_faults("power.disconnect@10s");
  Lab l(o);
  auto p = l.power();
  ASSERT_TRUE(p->set(true));
  EXPECT_TRUE(l.lab->power());
  l.clock->sleep_until_ns(11'000'000'000);
  Status s = p->set(false);
  ASSERT_FALSE(s);
  EXPECT_THAT(s.error().message, HasSubstr("power coil 0"));
  EXPECT_TRUE(l.lab->power());
}

TEST(SimLab, StimFramesCarryTheSameTruthAndTheSeedReproducesTheTurnOnBias) {
  SimLabOptions o = perfect_imu();
  o.imu_format = drivers::ImuFormat::kStim;
  Lab l(o);
  EXPECT_EQ(l.bench.imu->config.format, drivers::ImuFormat::kStim);
  ASSERT_TRUE(l.power()->set(true));
  auto imu = l.imu();
  imu->restart();
  auto s = l.stream(*imu, 4.0);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_GT(s->size(), 1000u);
  const Eigen::Vector3d truth =
      l.lab->C_n_b({0.0, 0.0}).transpose() * earth::earth_rate_n_radps(units::deg_to_rad(47.92));
  // 24-bit words of 2^-14 deg/s: the mean is good to well under one LSB.
  EXPECT_LT((mean_gyro(*s) - truth).cwiseAbs().maxCoeff(), 1e-6);
  // Two labs with one seed draw the same turn-on biases; another seed does not.
  SimLabOptions a;
  a.seed = 42;
  auto l1 = SimLab::start(a), l2 = SimLab::start(a);
  a.seed = 43;
  auto l3 = SimLab::start(a);
  ASSERT_TRUE(l1 && l2 && l3);
  for (auto* lab : {&*l1, &*l2, &*l3}) (*lab)->set_power(true);
  // Each lab draws its turn-on biases when its IMU thread sees the power,
  // before the first frame it sends.
  MonotonicClock wall;
  const double until = wall.now_s() + kWallDeadline_s;
  for (auto* lab : {&*l1, &*l2, &*l3}) {
    while ((*lab)->stats().imu_frames_sent == 0 && wall.now_s() < until) (*lab)->clock().sleep_for_s(0.05);
    ASSERT_GT((*lab)->stats().imu_frames_sent, 0u);
  }
  EXPECT_EQ((*l1)->gyro_turn_on_bias(), (*l2)->gyro_turn_on_bias());
  EXPECT_EQ((*l1)->accel_turn_on_bias(), (*l2)->accel_turn_on_bias());
  EXPECT_NE((*l1)->gyro_turn_on_bias(), (*l3)->gyro_turn_on_bias());
}

TEST(SimLab, BadFaultSpecsAreRejectedWithTheItem) {
  auto r = parse_faults("imu.crc=0.01,imu.teleport@3s");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("item 2 \"imu.teleport@3s\": unknown fault"));
  EXPECT_THAT(parse_faults("imu.crc=2").error().message, HasSubstr("probability"));
  EXPECT_THAT(parse_faults("interlock@3 parsecs").error().message, HasSubstr("unit"));
  EXPECT_EQ(parse_faults("interlock@x").error().exit_code(), 2);
}

}  // namespace
}  // namespace ratebench::sim
