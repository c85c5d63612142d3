// The procedure format and the runner: bad procedure files rejected with
// file:line:column before anything moves; the plan and its duration; runs on
// the in-process simulated lab through the real drivers, including every
// abort path (an injected interlock, a stop request, a prompt --yes cannot
// answer), each leaving the table stopped and the store consistent; every
// step kind stored by its name.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <thread>
#include <variant>

#include "ratebench/config/quantity.h"
#include "ratebench/db/store.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/factory.h"
#include "ratebench/drivers_sim/sim_lab.h"
#include "ratebench/procedures/method_outputs.h"
#include "ratebench/procedures/procedure.h"
#include "ratebench/procedures/runner.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::procedures {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

const char* kGood = R"(procedure: spin-and-look
version: 2
roles: [table, imu, power]
parameters:
  turn: {type: angle, default: 90 deg, min: 10 deg, max: 180 deg}
  hold: {type: time, default: 20 s, min: 5 s, max: 1 h}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - repeat:
      count: 2
      steps:
        - record: {duration: $hold, label: before}
        - move: {axis: 1, by: $turn, rate: 20 deg/s, accel: 20 deg/s^2}
        - settle: {time: 1 s, until: in-position}
        - record: {duration: $hold, label: after}
        - estimate:
            method: static
            outputs:
              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}
  - power: {action: off}
)";

BenchCapabilities two_axis() {
  BenchCapabilities b;
  drivers::AxisLimits inner, outer;
  inner.max_rate_degps = 200, inner.max_accel_degps2 = 100;
  outer.max_rate_degps = 60, outer.max_accel_degps2 = 30, outer.min_position_deg = -181, outer.max_position_deg = 181;
  b.limits = {inner, outer};
  b.has_imu = b.has_level = b.has_power = true;
  return b;
}

TEST(MethodOutputs, OneTableGivesEveryKeyItsUnitsAndItsBandsParse) {
  const std::vector<std::string_view> methods = method_names();
  EXPECT_EQ(methods,
            (std::vector<std::string_view>{"static", "leveling", "align", "rotation", "positions", "rate", "allan"}));
  for (const MethodOutput& o : method_outputs()) {
    SCOPED_TRACE(std::string(o.method) + "." + std::string(o.key));
    EXPECT_EQ(find_method_output(o.method, o.key), &o);
    EXPECT_GT(o.from_si, 0.0);
    // A band is written in the stored unit, so that unit must parse for the key's dimension.
    EXPECT_TRUE(config::parse_quantity("1 " + std::string(o.unit), o.dimension));
    EXPECT_NE(method_keys(o.method).find(std::string(o.key)), std::string::npos);
  }
  EXPECT_EQ(find_method_output("rotation", "azimuth")->from_si, 180.0 / M_PI);
  EXPECT_EQ(find_method_output("static", "gyro_x")->unit, "deg/h");
  EXPECT_EQ(find_method_output("rate", "gyro_x"), nullptr);
}

TEST(MethodOutputs, AzimuthAndYawAreAnglesOnTheCircleWhateverTheirStoredName) {
  EXPECT_TRUE(is_circular_measurement("rotation.azimuth", "deg"));
  EXPECT_TRUE(is_circular_measurement("azimuth@30", "deg"));
  EXPECT_TRUE(is_circular_measurement("align.yaw", "deg"));
  EXPECT_TRUE(is_circular_measurement("align.yaw_deg", "deg"));  // analyze --save
  EXPECT_TRUE(is_circular_measurement("rotation.checks.C_azimuth_x_deg", "deg"));
  EXPECT_FALSE(is_circular_measurement("rotation.sigma_azimuth", "deg"));
  EXPECT_FALSE(is_circular_measurement("rotation.check_azimuth", "deg"));
  EXPECT_FALSE(is_circular_measurement("rotation.azimuth", "rad"));
  EXPECT_FALSE(is_circular_measurement("leveling.roll", "deg"));
}

TEST(Procedure, AnAzimuthBandMayHoldNorth) {
  std::string text = kGood;
  const std::string from =
      "method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(
      text.find(from), from.size(),
      "method: rotation\n            outputs:\n              - {key: azimuth, pass: [355 deg, 5 deg], marginal: "
      "[350 deg, 10 deg]}\n              - {key: rotation, pass: [0 deg, 360 deg]}");
  auto p = parse_procedure(text, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto& g = std::get<GroupStep>(p->steps[2].body);
  const auto& est = std::get<EstimateStep>(g.bodies[0][4].body);
  const Output& az = est.outputs[0];
  EXPECT_TRUE(az.circular);
  for (double v : {355.0, 359.9, 0.0, 4.9}) EXPECT_TRUE(az.within(*az.pass, v)) << v;
  for (double v : {5.1, 354.9, 180.0}) EXPECT_FALSE(az.within(*az.pass, v)) << v;
  EXPECT_TRUE(az.within(*az.marginal, 7.0));
  EXPECT_FALSE(az.circular && az.within(*az.pass, 7.0));
  const Output& turn = est.outputs[1];  // a turn is not on the circle: its band stays a line
  EXPECT_FALSE(turn.circular);
  EXPECT_TRUE(turn.within(*turn.pass, 90.0));
  // A pass arc outside its marginal arc is refused.
  std::string bad = text;
  bad.replace(bad.find("marginal: [350 deg, 10 deg]"), 27, "marginal: [0 deg, 10 deg]");
  auto q = parse_procedure(bad, "p.yaml");
  ASSERT_FALSE(q);
  EXPECT_THAT(q.error().message, HasSubstr("must contain the pass band"));
}

TEST(Procedure, ParsesUnitsParametersAndGroups) {
  auto p = parse_procedure(kGood, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p->name, "spin-and-look");
  ASSERT_EQ(p->steps.size(), 4u);
  EXPECT_STREQ(step_kind_name(p->steps[2]), "repeat");
  const auto& g = std::get<GroupStep>(p->steps[2].body);
  ASSERT_EQ(g.bodies.size(), 2u);
  EXPECT_DOUBLE_EQ(*std::get<MoveStep>(g.bodies[0][1].body).by_deg, 90.0);
  EXPECT_DOUBLE_EQ(std::get<RecordStep>(g.bodies[0][0].body).duration_s, 20.0);
  EXPECT_DOUBLE_EQ(std::get<EstimateStep>(g.bodies[0][4].body).outputs[0].pass->hi, 100.0);  // stored in deg/h
  auto q = parse_procedure(kGood, "p.yaml", {{"turn", "0.5 rad"}, {"hold", "1 min"}});
  ASSERT_TRUE(q) << q.error().message;
  const auto& h = std::get<GroupStep>(q->steps[2].body);
  EXPECT_NEAR(*std::get<MoveStep>(h.bodies[1][1].body).by_deg, 28.6478897565, 1e-9);
  EXPECT_DOUBLE_EQ(std::get<RecordStep>(h.bodies[1][0].body).duration_s, 60.0);
}

TEST(Procedure, ThePlanFollowsTravelAndEstimatesTheDuration) {
  auto p = parse_procedure(kGood, "p.yaml");
  auto plan = validate(*p, two_axis());
  ASSERT_TRUE(plan) << plan.error().message;
  EXPECT_EQ(plan->trials, 1);
  // 4 records of 20 s, 2 settles of 1 s, 2 moves of 90 deg at 20 deg/s (5.5 s), boot, home.
  EXPECT_NEAR(plan->duration_s, 80.0 + 2.0 + 11.0 + 0.5 + 1.0, 0.5);
  EXPECT_GE(plan->lines.size(), 10u);
}

// A move with a label is a record of the motion (a turn of the positions
// method): it opens an estimate's window like a record; ${name} substitutes
// where letters or digits follow.
TEST(Procedure, AMoveWithALabelIsARecordedTurn) {
  const std::string text = R"(procedure: turns
roles: [table, imu, power]
parameters:
  axis: {type: text, default: x}
steps:
  - home: {axis: 1}
  - power: {action: on}
  - for-each:
      as: sign
      values: ["-", "+"]
      steps:
        - move: {axis: 1, by: 90 deg, rate: 20 deg/s, accel: 20 deg/s^2, label: "rot:${axis}:${sign}90"}
  - estimate:
      method: positions
      heading: 30 deg
      outputs:
        - {key: gyro_misalignment_xy}
        - {key: heading}
)";
  auto p = parse_procedure(text, "p.yaml", {{"axis", "z"}});
  ASSERT_TRUE(p) << p.error().message;
  const auto& g = std::get<GroupStep>(p->steps[2].body);
  ASSERT_EQ(g.bodies.size(), 2u);
  EXPECT_EQ(std::get<MoveStep>(g.bodies[0][0].body).label, "rot:z:-90");
  EXPECT_EQ(std::get<MoveStep>(g.bodies[1][0].body).label, "rot:z:+90");
  EXPECT_DOUBLE_EQ(*std::get<EstimateStep>(p->steps[3].body).heading_deg, 30.0);
  EXPECT_TRUE(validate(*p, two_axis())) << "a recorded move is a record before the estimate";
  std::string open = text;
  open.replace(open.find("${sign}90"), 9, "${sign90");
  auto q = parse_procedure(open, "p.yaml", {{"axis", "z"}});
  ASSERT_FALSE(q);
  EXPECT_THAT(q.error().message, HasSubstr("is not closed by }"));
}

struct Bad {
  const char* name;
  std::string text;
  const char* message;
};
TEST(Procedure, AnAlignStepChainsTheRotationBiases) {
  std::string text = kGood;
  const std::string from =
      "method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(),
               "method: align\n            gyro_bias: rotation\n            base: static\n            outputs:\n"
               "              - {key: yaw}");
  auto p = parse_procedure(text, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto& g = std::get<GroupStep>(p->steps[2].body);
  const auto& est = std::get<EstimateStep>(g.bodies[0][4].body);
  EXPECT_EQ(est.method, "align");
  EXPECT_EQ(est.gyro_bias, "rotation");
  EXPECT_EQ(est.base, "static");
}

TEST(Procedure, ARotationStepTakesTheGyroNoiseFiguresInTechnicianUnits) {
  std::string text = kGood;
  const std::string from =
      "method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(),
               "method: rotation\n            gyro_noise: {arw: 0.3 deg/sqrt(h), rrw: 2 deg/h/sqrt(h), "
               "gm_sigma: 3 deg/h, gm_tau: 5 min}\n            outputs:\n              - {key: azimuth}");
  auto p = parse_procedure(text, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto& g = std::get<GroupStep>(p->steps[2].body);
  const auto& est = std::get<EstimateStep>(g.bodies[0][4].body);
  EXPECT_DOUBLE_EQ(est.gyro_noise.arw_degpsqrth, 0.3);
  EXPECT_DOUBLE_EQ(est.gyro_noise.rrw_degphpsqrth, 2.0);
  EXPECT_NEAR(est.gyro_noise.gm_sigma_degph, 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(est.gyro_noise.gm_tau_s, 300.0);
  EXPECT_TRUE(std::isnan(est.gyro_noise.bias_instability_degph));  // not given
}

class BadProcedures : public ::testing::TestWithParam<Bad> {};

std::string with(const std::string& from, const std::string& to) {
  std::string s = kGood;
  s.replace(s.find(from), from.size(), to);
  return s;
}

TEST_P(BadProcedures, AreRejectedWithFileLineAndColumnBeforeAnyMotion) {
  Result<Procedure> p = parse_procedure(GetParam().text, "p.yaml");
  Result<Plan> plan = p ? validate(*p, two_axis()) : Result<Plan>(p.error());
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.error().exit_code(), 2);
  EXPECT_THAT(plan.error().message, HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, BadProcedures,
    ::testing::Values(
        Bad{"yaml", "steps: [unclosed\n", "p.yaml:"},
        Bad{"unknown_step", with("- home: {axis: 1}", "- teleport: {axis: 1}"),
            "p.yaml:8:5: unknown step \"teleport\""},
        Bad{"unknown_key", with("{axis: 1}", "{axle: 1}"), "p.yaml:8:12: unknown key \"axle\""},
        Bad{"bad_unit", with("rate: 20 deg/s", "rate: 20 mph"), "p.yaml:14:44: unit \"mph\" is not a unit of a rate"},
        Bad{"unknown_param", with("by: $turn", "by: $twist"), "unknown parameter \"$twist\""},
        Bad{"param_bounds", with("default: 90 deg", "default: 270 deg"), "outside its bounds"},
        Bad{"rate_limit", with("rate: 20 deg/s", "rate: 500 deg/s"), "above the bench's limit of 200 deg/s"},
        Bad{"accel_limit", with("accel: 20 deg/s^2", "accel: 20 rad/s^2"), "above the bench's limit"},
        Bad{"travel", with("{axis: 1, by: $turn", "{axis: 2, by: 120 deg"), "outside axis 2's travel"},
        Bad{"no_axis", with("{axis: 1, by: $turn", "{axis: 3, by: $turn"), "the bench's table has 2 axes"},
        Bad{"role", with("roles: [table, imu, power]", "roles: [table, imu]"), "needs the power role"},
        Bad{"record_unpowered", with("- power: {action: on}", "- settle: {time: 1 s}"), "power it on first"},
        Bad{"estimate_key", with("key: gyro_z", "key: gyro_w"), "method static has no result \"gyro_w\""},
        Bad{"band", with("pass: [-100 deg/h, 100 deg/h]", "pass: [100 deg/h, -100 deg/h]"), "low above high"},
        Bad{"count", with("count: 2", "count: two"), "not a whole number"},
        Bad{"gyro_bias_not_align", with("method: static", "method: static\n            gyro_bias: rotation"),
            "gyro_bias is an option of the align method"},
        Bad{"gyro_bias_source",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: align\n            gyro_bias: multipos\n            outputs:\n              - {key: yaw}"),
            "gyro_bias must be rotation"},
        Bad{"gyro_noise_not_rotation",
            with("method: static", "method: static\n            gyro_noise: {arw: 0.3 deg/sqrt(h)}"),
            "gyro_noise is an input of the rotation and rate methods only"},
        Bad{"gyro_noise_gm_alone",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: rotation\n            gyro_noise: {gm_sigma: 3 deg/h}\n            outputs:\n"
                 "              - {key: azimuth}"),
            "gm_sigma and gm_tau go together"},
        Bad{"gyro_noise_unit",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: rotation\n            gyro_noise: {rrw: 2 deg/h}\n            outputs:\n"
                 "              - {key: azimuth}"),
            "is not a unit of a rate random walk"},
        // The bench file's reader: the same bounds and the same "at least one".
        Bad{"gyro_noise_absurd",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: rotation\n            gyro_noise: {gm_sigma: 1 rad/s, gm_tau: 300 s}\n            outputs:\n"
                 "              - {key: azimuth}"),
            "gm_sigma must be at most 10000 deg/h"},
        Bad{"gyro_noise_empty",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: rotation\n            gyro_noise: {}\n            outputs:\n"
                 "              - {key: azimuth}"),
            "gyro_noise: give at least one figure"},
        Bad{"align_base",
            with("method: static\n            outputs:\n              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}",
                 "method: align\n            base: wobbly\n            outputs:\n              - {key: yaw}"),
            "base must be static, disturbed or auto"},
        Bad{"nested_repeats",
            with("        - record: {duration: $hold, label: before}",
                 "        - repeat: {count: 100000, steps: [{repeat: {count: 100000, steps: [{settle: {time: 1 "
                 "s}}]}}]}\n"
                 "        - record: {duration: $hold, label: before}"),
            "steps (nested repeat counts multiply); the limit is 1000000"}),
    [](const ::testing::TestParamInfo<Bad>& i) { return std::string(i.param.name); });

TEST(Procedure, AnEstimateWindowThatWouldNotFitInMemoryIsRejected) {
  auto p = parse_procedure(kGood, "p.yaml", {{"hold", "1 h"}});
  ASSERT_TRUE(p);
  BenchCapabilities b = two_axis();
  b.imu_rate_hz = 2000;  // 2 x 1 h of records and the turn: 14.4 M samples fit
  EXPECT_TRUE(validate(*p, b));
  b.imu_rate_hz = 5000;  // 36 M samples do not
  auto plan = validate(*p, b);
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message, HasSubstr("the limit is 16000000"));
  EXPECT_THAT(plan.error().message, HasSubstr("p.yaml:"));
}

TEST(Procedure, AnOverrideOutsideItsBoundsOrUnknownIsRejected) {
  EXPECT_THAT(parse_procedure(kGood, "p.yaml", {{"turn", "300 deg"}}).error().message, HasSubstr("--set turn"));
  EXPECT_THAT(parse_procedure(kGood, "p.yaml", {{"spin", "3"}}).error().message, HasSubstr("no such parameter"));
}

// The runner on the in-process simulated lab, through the bench file. The
// lab's IMU thread computes every frame from the truth model: at 400 Hz and
// 25 x that is 10,000 frames a second of wall time, which a loaded machine
// (or ThreadSanitizer's slower code) must keep up with, or the IMU falls
// silent. Faster speeds leave it no margin.
#ifdef __SANITIZE_THREAD__
constexpr double kRigSpeed = 10.0;
#else
constexpr double kRigSpeed = 25.0;
#endif

struct Rig {
  std::unique_ptr<sim::SimLab> lab;
  drivers::BenchConfig bench;
  std::unique_ptr<Clock> clock;
  std::unique_ptr<drivers::MotionSupervisor> table;
  std::unique_ptr<drivers::Imu> imu;
  std::unique_ptr<drivers::PowerSwitch> power;
  std::unique_ptr<drivers::Level> level;
  testutil::TempDir dir;
  std::optional<db::Store> store;
  explicit Rig(const std::string& faults = "", double speed = kRigSpeed,
               sim::BenchTable front_end = sim::BenchTable::kModbusTcp, const std::string& imu_says = "SN-T") {
    sim::SimLabOptions o;
    o.speed = speed;
    o.imu_identity.serial = imu_says;  // the run is for SN-T
    if (!faults.empty()) o.faults = *sim::parse_faults(faults);
    lab = std::move(sim::SimLab::start(o).value());
    bench = drivers::parse_bench(lab->bench_yaml(front_end), "sim").value();
    clock = drivers::make_clock(bench);
    drivers::SupervisorOptions so = drivers::supervisor_options(*bench.table);
    table = drivers::MotionSupervisor::create(drivers::connect_table(bench).value(), *clock, so).value();
    imu = drivers::connect_imu(bench, *clock).value();
    power = drivers::connect_power(bench).value();
    level = drivers::connect_level(bench, *clock).value();
    store.emplace(db::Store::open((dir.path() / "t.sqlite").string()).value());
  }
  // As `ratebench run` connects only the procedure's roles.
  void table_only() {
    imu.reset();
    power.reset();
    level.reset();
  }
  RunResult run(const Procedure& p, RunOptions o = {}) {
    o.imu_serial = "SN-T";
    o.lat_deg = 47.92;
    o.yes = true;
    return run_procedure(p, {clock.get(), table.get(), level.get(), imu.get(), power.get()}, *store, o);
  }
};

TEST(Runner, RecordsEveryTrialAndMeasurementAndPasses) {
  Rig r;
  auto p = parse_procedure(kGood, "p.yaml");
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  EXPECT_EQ(res.outcome, "complete");
  EXPECT_EQ(res.passed, 2);
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials);
  ASSERT_EQ(trials->size(), 1u);
  EXPECT_EQ((*trials)[0].state, "complete");
  // Every sample from power-on to power-off is kept: about 100 s at 400 Hz.
  EXPECT_GT((*trials)[0].samples, 35000);
  auto log = r.store->read_trial((*trials)[0].id);
  ASSERT_TRUE(log);
  EXPECT_TRUE(log->header.has(log::Column::table_deg));
  EXPECT_TRUE(log->header.has(log::Column::pos));
  EXPECT_NEAR(r.lab->table().state(0).position_deg, 180.0, 1e-3);
  EXPECT_FALSE(r.lab->power());
}

TEST(Runner, AnOpenInterlockAbortsStopsTheTableAndKeepsWhatWasRecorded) {
  // The door opens once the table is under way, after the first 30 s record
  // (as the lab's interlock fault does; a fault at a fixed simulated time
  // would land anywhere on a loaded machine). The runner polls this hook.
  Rig r;
  auto p = parse_procedure(kGood, "p.yaml", {{"hold", "30 s"}});
  RunOptions o;
  o.stop_requested = [&r] {
    if (r.lab->table().state(0).position_deg > 5.0) r.lab->table().set_interlock_open(true);
    return false;
  };
  RunResult res = r.run(*p, o);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_EQ(res.outcome, "aborted");
  EXPECT_THAT(res.reason, HasSubstr("interlock"));
  EXPECT_EQ(r.lab->table().state(0).rate_degps, 0.0);
  EXPECT_FALSE(r.lab->power());  // the teardown switched the IMU off
  auto trials = r.store->trials("SN-T");
  ASSERT_EQ(trials->size(), 1u);
  EXPECT_EQ((*trials)[0].state, "aborted");
  EXPECT_GT((*trials)[0].samples, 10000);  // nothing already recorded is lost
  auto runs = r.store->runs();
  EXPECT_EQ((*runs)[0].outcome, "aborted");
  EXPECT_THAT((*runs)[0].abort_reason, HasSubstr("interlock"));
}

TEST(Runner, AStopRequestMidMoveBringsTheTableToRest) {
  // The operator asks for the stop once the table is under way: at 2 deg/s
  // the 180 deg move lasts 90 s, seconds of wall time, so the stop comes
  // mid-move however loaded the machine is.
  Rig r;
  const std::string slow = with("rate: 20 deg/s", "rate: 2 deg/s");
  auto p = parse_procedure(slow, "p.yaml", {{"hold", "5 s"}, {"turn", "180 deg"}});
  ASSERT_TRUE(p) << p.error().message;
  RunOptions o;
  o.stop_requested = [&r] { return r.lab->table().state(0).position_deg > 5.0; };
  RunResult res = r.run(*p, o);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_THAT(res.reason, HasSubstr("stopped by the operator"));  // no signal: a stop request
  const TableAxisState s = r.lab->table().state(0);
  EXPECT_EQ(s.rate_degps, 0.0);
  EXPECT_GT(s.position_deg, 5.0);
  EXPECT_LT(s.position_deg, 179.0);
  EXPECT_EQ((*r.store->runs())[0].outcome, "aborted");
}

// An interlock, an e-stop or a tripped watchdog during a group with retry:
// the table comes to rest, and nothing moves again without an operator's
// acknowledgement (under --yes the run aborts).
const char* kRetriedTurn = R"(procedure: retried-turn
version: 1
roles: [table]
steps:
  - repeat:
      count: 1
      retry: 3
      steps:
        - move: {axis: 1, by: 900 deg, rate: 10 deg/s, accel: 20 deg/s^2, timeout: 1 h}
)";

class MotionFaults : public ::testing::TestWithParam<const char*> {};

// Raises the fault on the simulated table once the turn is under way (the
// runner polls its stop hook throughout), so it strikes mid-move however
// loaded the machine is; clears it again as a person would.
void strike(sim::SimLab& lab, const std::string& kind, bool on) {
  if (kind == "interlock") lab.table().set_interlock_open(on);
  if (kind == "estop") lab.table().set_estop(on);
  if (kind == "watchdog" && on) lab.table().trip_watchdog();
}

TEST_P(MotionFaults, AreNotRetriedWithoutAnAcknowledgement) {
  const std::string kind = GetParam();
  auto p = parse_procedure(kRetriedTurn, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  {
    Rig r;
    r.table_only();
    std::vector<std::string> lines;
    bool struck = false;
    RunOptions o;
    o.on_line = [&](const std::string& l) { lines.push_back(l); };
    o.stop_requested = [&] {
      if (!struck && r.lab->table().state(0).position_deg > 50.0) strike(*r.lab, kind, struck = true);
      return false;
    };
    RunResult res = r.run(*p, o);
    EXPECT_TRUE(struck);
    EXPECT_EQ(res.exit_code, 3);
    for (const std::string& l : lines) EXPECT_THAT(l, Not(HasSubstr("retry:")));
    const TableAxisState s = r.lab->table().state(0);
    EXPECT_EQ(s.rate_degps, 0.0);
    EXPECT_LT(s.position_deg, 899.0);  // nothing moved it on after the fault
    EXPECT_EQ((*r.store->runs())[0].outcome, "aborted");
  }
  {
    // An operator who clears the cause and acknowledges: the group runs again.
    Rig r;
    r.table_only();
    bool struck = false;
    int asked = 0;
    RunOptions o;
    o.stop_requested = [&] {
      if (!struck && r.lab->table().state(0).position_deg > 50.0) strike(*r.lab, kind, struck = true);
      return false;
    };
    o.ask = [&](const std::string& m, const std::string&) {
      ++asked;
      EXPECT_THAT(m, HasSubstr("acknowledge"));
      EXPECT_FALSE(r.lab->table().state(0).flags.moving);  // at rest before any retry
      strike(*r.lab, kind, false);
      return true;
    };
    RunResult res = r.run(*p, o);
    EXPECT_EQ(asked, 1);
    EXPECT_EQ(res.exit_code, 0) << res.reason;
  }
}

INSTANTIATE_TEST_SUITE_P(Runner, MotionFaults, ::testing::Values("interlock", "estop", "watchdog"),
                         [](const ::testing::TestParamInfo<const char*>& i) { return std::string(i.param); });

// A table that answers garbage (non-UTF-8 bytes) or nothing mid-move: the
// run is closed as aborted, and the table comes to rest: stopped by the
// supervisor once its answers are back, or by its own watchdog when the
// host cannot reach it at all.
class BadTableAnswers : public ::testing::TestWithParam<const char*> {};

TEST_P(BadTableAnswers, MidMoveStopTheTableAndCloseTheRun) {
  const std::string kind = GetParam();
  Rig r("", kRigSpeed, sim::BenchTable::kAscii);
  r.table_only();
  auto p = parse_procedure(R"(procedure: turn
version: 1
roles: [table]
steps:
  - move: {axis: 1, by: 900 deg, rate: 10 deg/s, accel: 20 deg/s^2, timeout: 1 h}
)",
                           "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  // Once the turn is under way the table's answers go bad for 1 s of wall
  // time (a window in wall time: the driver's timeouts are).
  const auto bad = [&](bool on) {
    if (kind == "garbage") r.lab->ascii_table().set_garbage(on);
    if (kind == "silence") r.lab->ascii_table().link().set_disconnected(on);
  };
  std::thread heal;
  RunOptions o;
  o.stop_requested = [&] {
    if (!heal.joinable() && r.lab->table().state(0).position_deg > 50.0) {
      bad(true);
      heal = std::thread([&] {
        r.clock->sleep_for_s(1.0 * kRigSpeed);
        bad(false);
      });
    }
    return false;
  };
  RunResult res = r.run(*p, o);
  if (heal.joinable()) heal.join();
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_EQ(res.outcome, "aborted");
  EXPECT_THAT(res.reason, Not(HasSubstr("\xFF")));  // device bytes arrive escaped
  auto runs = r.store->runs();
  ASSERT_TRUE(runs);
  EXPECT_EQ((*runs)[0].outcome, "aborted");
  EXPECT_EQ((*r.store->trials("SN-T"))[0].state, "aborted");
  // Stopped by the supervisor once answers are back, or else by the table's
  // own watchdog (2 s of wall time: 2 s times the lab's speed of bench time).
  const double until = r.clock->now_s() + 2.0 * kRigSpeed + 10.0;
  while (r.clock->now_s() < until && r.lab->table().state(0).flags.moving) r.clock->sleep_for_s(1.0);
  EXPECT_FALSE(r.lab->table().state(0).flags.moving);
  EXPECT_LT(r.lab->table().state(0).position_deg, 899.0);
}

INSTANTIATE_TEST_SUITE_P(Runner, BadTableAnswers, ::testing::Values("garbage", "silence"),
                         [](const ::testing::TestParamInfo<const char*>& i) { return std::string(i.param); });

TEST(Runner, APromptThatNeedsAnAnswerFailsUnderYes) {
  Rig r;
  const std::string text =
      with("  - power: {action: off}", "  - prompt: {message: Read the serial plate, answer: required}");
  auto p = parse_procedure(text, "p.yaml", {{"hold", "5 s"}});
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_THAT(res.reason, HasSubstr("--yes cannot answer it"));
}

TEST(Runner, ARelativeCalibrationFileLandsBesideTheStore) {
  Rig r;
  auto p = load_procedure(testutil::fixture_path("../procedures/library/six-position.yaml"),
                          {{"warmup", "5 s"}, {"static", "10 s"}});
  ASSERT_TRUE(p) << p.error().message;
  r.level.reset();  // not one of its roles: the plate turns the level beyond its range
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  // The default, six-position-calibration.yaml, is run output: never in the working directory.
  EXPECT_TRUE(std::filesystem::exists(r.dir.path() / "six-position-calibration.yaml"));
}

// Every kind of step, briefly, on the simulated lab.
const char* kEveryKind = R"(procedure: every-kind
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - repeat:
      count: 2
      steps:
        - power: {action: cycle, off: 1 s}
        - settle: {time: 1 s}
        - record: {duration: 5 s}
        - estimate: {method: static}
  - for-each:
      as: r
      values: [10, -10]
      steps:
        - rate: {axis: 1, rate: "$r deg/s", accel: 50 deg/s^2}
  - stop: {axis: 1}
  - move: {axis: 1, to: 0 deg, rate: 20 deg/s, accel: 20 deg/s^2}
  - prompt: {message: Check the cable}
  - power: {action: off}
  - report: {kind: repeatability}
)";

// steps.kind of every stored step, in order, as another SQLite client reads them.
std::vector<std::string> stored_kinds(const std::string& path) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, "SELECT kind FROM steps WHERE outcome = 'done' ORDER BY seq", -1, &st, nullptr),
            SQLITE_OK)
      << sqlite3_errmsg(db);
  std::vector<std::string> kinds;
  while (sqlite3_step(st) == SQLITE_ROW) kinds.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)));
  sqlite3_finalize(st);
  sqlite3_close(db);
  return kinds;
}

TEST(Runner, StoresEveryStepKindByItsName) {
  Rig r;
  auto p = parse_procedure(kEveryKind, "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  const std::vector<std::string> kinds = stored_kinds(r.store->path());
  EXPECT_EQ(kinds.size(), 18u);  // every step done, each group's steps once per pass
  EXPECT_EQ(std::set<std::string>(kinds.begin(), kinds.end()),
            (std::set<std::string>{"home", "move", "rate", "stop", "settle", "record", "power", "prompt", "repeat",
                                   "for-each", "estimate", "report"}));
}

// Runs `p` with `o`, keeps the output lines that contain `said_if` in
// `said`, and returns the stored 1-sigma of the last trial's measurement
// whose name ends with `name` ("rotation.gyro_bias_x"); NaN if none.
// The last trial of a run: the store lists trials by power-on time, which
// two runs of one rig can share, so the last listed need not be this run's.
int64_t trial_of_run(Rig& r, const RunResult& res) {
  auto trials = r.store->trials("SN-T");
  EXPECT_TRUE(trials);
  int64_t id = 0;
  if (trials)
    for (const auto& t : *trials)
      if (t.run_id == res.run_id) id = std::max(id, t.id);
  EXPECT_NE(id, 0) << "no trial of run " << res.run_id;
  return id;
}

double stored_sigma_of_run(Rig& r, const Procedure& p, RunOptions o, const std::string& said_if, std::string* said,
                           const std::string& name, int64_t* trial_out = nullptr) {
  o.on_line = [said, said_if](const std::string& l) {
    if (l.find(said_if) != std::string::npos) *said += l;
  };
  const RunResult res = r.run(p, o);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  const int64_t trial_id = trial_of_run(r, res);
  if (trial_out) *trial_out = trial_id;
  if (trial_id == 0) return std::numeric_limits<double>::quiet_NaN();
  auto ms = r.store->measurements(trial_id);
  EXPECT_TRUE(ms);
  if (!ms) return std::numeric_limits<double>::quiet_NaN();
  for (const db::Measurement& m : *ms)
    if (m.name.ends_with(name) && m.sigma) return *m.sigma;
  ADD_FAILURE() << "no " << name << " with a sigma";
  return std::numeric_limits<double>::quiet_NaN();
}

// The IMU's noise figures from the bench file reach the rotation estimate:
// a large Gauss-Markov drift stated there puts the drift between the two
// static periods into the sigmas (the bias's grows far above what the white
// noise alone gives), a step's own gyro_noise takes precedence over the
// bench file's, and the run's record says where the figures came from.
TEST(Runner, TheBenchFilesGyroNoiseFiguresReachTheRotationEstimate) {
  Rig r;
  // The simulated lab's bench file carries its unit's figures (tactical grade, drivers/sim truth.cc).
  ASSERT_TRUE(r.bench.imu);
  EXPECT_NEAR(r.bench.imu->gyro_noise.arw_degpsqrth, 0.05, 1e-9);
  EXPECT_NEAR(r.bench.imu->gyro_noise.gm_sigma_degph, 0.05, 1e-9);
  EXPECT_DOUBLE_EQ(r.bench.imu->gyro_noise.gm_tau_s, 750.0);
  EXPECT_NEAR(r.bench.imu->accel_noise.gm_sigma_ug, 20.0, 1e-6);
  EXPECT_DOUBLE_EQ(r.bench.imu->accel_noise.gm_tau_s, 300.0);
  EXPECT_THAT(r.bench.imu->gyro_noise.where, HasSubstr("sim:"));  // the bench file's place, for the run's record
  EXPECT_THAT(r.bench.imu->accel_noise.where, HasSubstr("sim:"));
  const auto rotation = [](const std::string& step_noise) {
    return parse_procedure(R"(procedure: rotation
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - record: {duration: 30 s, label: before}
  - move: {axis: 1, by: 90 deg, rate: 10 deg/s, accel: 10 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: 30 s, label: after}
  - estimate:
      method: rotation)" + step_noise +
                               R"(
      outputs:
        - {key: gyro_bias_x}
        - {key: gyro_bias_y}
  - power: {action: off}
)",
                           "rotation.yaml")
        .value();
  };
  // The stored 1-sigma of gyro_bias_x (deg/h) of a run with `bench_noise` as the bench file's figures.
  const auto sigma_bias_x = [&r](const Procedure& p, const drivers::GyroNoise& bench_noise, std::string* said) {
    RunOptions o;
    o.gyro_noise = bench_noise;
    o.gyro_noise.where = "bench.yaml:9:7";
    return stored_sigma_of_run(r, p, o, "gyro noise figures", said, "gyro_bias_x");
  };
  drivers::GyroNoise drifting;  // a MEMS unit's drift, far above the simulated tactical unit's
  drifting.gm_sigma_degph = 30.0;
  drifting.gm_tau_s = 300.0;
  std::string none_said, bench_said, step_said;
  const double none = sigma_bias_x(rotation(""), drivers::GyroNoise{}, &none_said);
  const double bench = sigma_bias_x(rotation(""), drifting, &bench_said);
  // The step's figures (white noise only) win over the bench file's drift.
  const double step = sigma_bias_x(rotation("\n      gyro_noise: {arw: 0.05 deg/sqrt(h)}"), drifting, &step_said);
  EXPECT_THAT(none_said, HasSubstr("not given"));
  EXPECT_THAT(bench_said, HasSubstr("from the bench file (bench.yaml:9:7)"));
  EXPECT_THAT(step_said, HasSubstr("from the procedure step (rotation.yaml:13:19)"));
  // White noise alone: 0.05 deg/sqrt(h) over 30 s periods is about 0.5 deg/h
  // per period mean; the stated drift changes the bias by several deg/h
  // between periods 40 s apart (sigma 30 deg/h, tau 300 s).
  std::printf("sigma gyro_bias_x: none %.3g deg/h, bench file's drift %.3g deg/h, step's figures %.3g deg/h\n", none,
              bench, step);
  EXPECT_GT(bench, 5.0 * none);
  EXPECT_LT(step, 2.0 * none);
  EXPECT_LT(none, 2.0);
}

// The gyro noise figures reach the rate estimate the same way: a large drift
// stated in the bench file widens the bias's and the asymmetry's sigmas (the
// drift between the records, whose |rate| ramps with time), and the run's
// record says where the figures came from and, without them, that the drift
// is left out.
TEST(Runner, TheGyroNoiseFiguresReachTheRateEstimate) {
  Rig r;
  const Procedure p = parse_procedure(R"(procedure: rate
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - for-each:
      as: v
      values: [10, -10, 30, -30]
      steps:
        - rate: {axis: 1, rate: "$v deg/s", accel: 50 deg/s^2}
        - settle: {time: 1 s}
        - record: {duration: 3 s, label: "rate:z:$v"}
  - stop: {axis: 1}
  - estimate:
      method: rate
      outputs:
        - {key: bias_z}
        - {key: asymmetry_z}
  - power: {action: off}
)",
                                      "rate.yaml")
                          .value();
  const auto sigma = [&r, &p](const drivers::GyroNoise& bench_noise, std::string* said, const std::string& key) {
    RunOptions o;
    o.gyro_noise = bench_noise;
    o.gyro_noise.where = "bench.yaml:9:7";
    return stored_sigma_of_run(r, p, o, "rate", said, key);
  };
  drivers::GyroNoise drifting;  // sigma 30 deg/h, tau 300 s: about 6 deg/h between records 5 s apart
  drifting.gm_sigma_degph = 30.0;
  drifting.gm_tau_s = 300.0;
  std::string none_said, bench_said, unused;
  const double none = sigma(drivers::GyroNoise{}, &none_said, "bias_z");
  const double bench = sigma(drifting, &bench_said, "bias_z");
  const double none_a = sigma(drivers::GyroNoise{}, &unused, "asymmetry_z");
  const double bench_a = sigma(drifting, &unused, "asymmetry_z");
  EXPECT_THAT(none_said, HasSubstr("rate: gyro noise figures not given"));
  EXPECT_THAT(none_said, HasSubstr("the drift between the records is not in the sigmas (none: no drift figures)"));
  EXPECT_THAT(bench_said, HasSubstr("rate: gyro noise figures from the bench file (bench.yaml:9:7)"));
  EXPECT_THAT(bench_said, Not(HasSubstr("is not in the sigmas")));
  // White noise alone: 0.05 deg/sqrt(h) over 3 s is about 1.7 deg/h per record's mean.
  std::printf("sigma bias_z: none %.3g deg/h, drift %.3g deg/h; asymmetry_z: none %.3g ppm, drift %.3g ppm\n", none,
              bench, none_a, bench_a);
  EXPECT_GT(bench, 1.5 * none);
  EXPECT_GT(bench_a, 1.5 * none_a);
}

// The bench file's Gauss-Markov drift figures reach the alignment filter's
// drift states (its white noise it measures from the record): a MEMS unit's
// drift stated there widens the gyro-bias sigma the filter reports, and the
// run's record says where each triad's figures came from.
TEST(Runner, TheBenchFilesDriftFiguresReachTheAlignFilter) {
  Rig r;
  const Procedure p = parse_procedure(R"(procedure: align
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - record: {duration: 60 s, label: align}
  - estimate:
      method: align
      base: static
      outputs:
        - {key: yaw}
        - {key: gyro_bias_y}
  - power: {action: off}
)",
                                      "align.yaml")
                          .value();
  // The stored 1-sigma of gyro_bias_y (deg/h) with `gyro`, `accel` as the bench file's figures.
  const auto sigma_bias_y = [&r, &p](const drivers::GyroNoise& gyro, const drivers::AccelNoise& accel,
                                     std::string* said) {
    RunOptions o;
    o.gyro_noise = gyro;
    o.accel_noise = accel;
    o.gyro_noise.where = "bench.yaml:9:7";
    o.accel_noise.where = "bench.yaml:10:7";
    return stored_sigma_of_run(r, p, o, "drift figures", said, "gyro_bias_y");
  };
  drivers::GyroNoise mems_gyro;  // the simulated MEMS unit's drift (drivers/sim truth.cc), 60x the tactical one's
  mems_gyro.gm_sigma_degph = 3.0;
  mems_gyro.gm_tau_s = 300.0;
  drivers::AccelNoise mems_accel;
  mems_accel.gm_sigma_ug = 100.0;
  mems_accel.gm_tau_s = 300.0;
  drivers::GyroNoise white_only;  // no drift figure: the filter keeps its defaults for the gyros
  white_only.arw_degpsqrth = 0.05;
  std::string none_said, bench_said, partial_said;
  const double none = sigma_bias_y({}, {}, &none_said);
  const double bench = sigma_bias_y(mems_gyro, mems_accel, &bench_said);
  const double partial = sigma_bias_y(white_only, {}, &partial_said);
  EXPECT_THAT(none_said, HasSubstr("gyro drift figures not given (the filter's defaults), accelerometer drift "
                                   "figures not given (the filter's defaults); used "));
  EXPECT_THAT(bench_said, HasSubstr("gyro drift figures from the bench file (bench.yaml:9:7), accelerometer drift "
                                    "figures from the bench file (bench.yaml:10:7); used 3 deg/h at 300 s, 100 ug at "
                                    "300 s"));
  EXPECT_THAT(partial_said, HasSubstr("gyro drift figures not given"));
  std::printf("align sigma gyro_bias_y: defaults %.3g deg/h, MEMS drift figures %.3g deg/h, white only %.3g deg/h\n",
              none, bench, partial);
  // The bias the filter reports is the turn-on bias plus the drift state: a
  // stationary 3 deg/h drift is barely told from it in a minute, so its
  // sigma comes near the drift's; with the defaults (0.05 deg/h of drift)
  // it stays under the 1 deg/h turn-on prior. An ARW alone leaves the
  // defaults (the filter measures white noise itself; each run is a new
  // record, so the adapted sigmas differ a little).
  EXPECT_GT(bench, 2.0);
  EXPECT_GT(bench, 2.0 * none);
  EXPECT_LT(none, 1.0);
  EXPECT_LT(partial, 1.0);
}

// align's gyro_bias: rotation runs the paper's chain (rotation method, then
// the filter with its biases): the biases reach the filter and narrow its
// yaw below the bias prior's 5.7 deg; a rotation whose calibrated test
// rejects the record (here: the step states a gyro 100 times quieter than
// the unit, so chi^2 is far past its limit) hands nothing on, and the
// filter keeps its prior, saying why.
TEST(Runner, TheRotationsBiasesReachTheAlignStepOnlyWhenItsTestPassesThem) {
  Rig r;
  const auto chain = [](const std::string& step_noise) {
    return parse_procedure(R"(procedure: rotation-then-align
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - record: {duration: 60 s, label: before}
  - move: {axis: 1, by: 90 deg, rate: 10 deg/s, accel: 10 deg/s^2}
  - settle: {time: 2 s, until: in-position}
  - record: {duration: 60 s, label: after}
  - estimate:
      method: rotation)" + step_noise +
                               R"(
      outputs:
        - {key: usable}
  - record: {duration: 60 s, label: align}
  - estimate:
      method: align
      base: static
      gyro_bias: rotation
      outputs:
        - {key: yaw}
        - {key: yaw_limited_by_data}
        - {key: gyrocompass_feasible}
  - power: {action: off}
)",
                           "chain.yaml")
        .value();
  };
  // The stored yaw's sigma; `flags` gets usable, yaw_limited_by_data and gyrocompass_feasible.
  const auto run = [&r](const Procedure& p, std::string* said, std::map<std::string, double>* flags) {
    RunOptions o;
    int64_t trial = 0;
    const double sigma = stored_sigma_of_run(r, p, o, "gyro biases", said, "yaw", &trial);
    if (trial != 0)
      if (auto ms = r.store->measurements(trial))
        for (const db::Measurement& m : *ms)
          for (const char* k : {"usable", "yaw_limited_by_data", "gyrocompass_feasible"})
            if (m.name.ends_with(k)) (*flags)[k] = m.value;
    return sigma;
  };
  std::string good_said, rejected_said;
  std::map<std::string, double> good_flags, rejected_flags;
  const double good = run(chain(""), &good_said, &good_flags);
  const double rejected = run(chain("\n      gyro_noise: {arw: 0.0005 deg/sqrt(h)}"), &rejected_said, &rejected_flags);
  std::printf("align yaw sigma: with the rotation's biases %.3g deg, after a rejected rotation %.3g deg\n", good,
              rejected);
  EXPECT_EQ(good_flags["usable"], 1.0);
  // 60 s of a 0.05 deg/sqrt(h) gyro: the data floor is about 2.2 deg at 48 deg, above what 0.3 deg/h of given bias
  // leaves.
  EXPECT_EQ(good_flags["yaw_limited_by_data"], 1.0);
  EXPECT_EQ(good_flags["gyrocompass_feasible"], 1.0);
  EXPECT_EQ(rejected_flags["yaw_limited_by_data"], 0.0);  // the 1 deg/h prior limits it
  EXPECT_THAT(good_said, HasSubstr("gyro biases from the rotation estimate earlier in this trial"));
  EXPECT_EQ(rejected_flags["usable"], 0.0);
  EXPECT_THAT(rejected_said, HasSubstr("gyro biases not taken from the rotation estimate (its test found the record "
                                       "not usable"));
  EXPECT_THAT(rejected_said, HasSubstr("the filter uses its prior"));
  // The simulated tactical unit: 0.05 deg/sqrt(h) over 60 s periods gives
  // biases to about 0.3 deg/h, against the 1 deg/h prior; the yaw sigma
  // scales with the east bias sigma (plus the 60 s record's own white noise).
  EXPECT_LT(good, 0.75 * rejected);
  EXPECT_GT(rejected, 5.0);
}

// An output the record cannot determine (the rate test's asymmetry from one
// direction of turn) has no value to store: the trial's event gives the
// reason, and a band on it is counted UNRESOLVED (no failure, exit 0),
// never passed or forgotten.
TEST(Runner, AnOutputTheRecordCannotDetermineIsCountedUnresolvedWithItsReason) {
  Rig r;
  const Procedure p = parse_procedure(R"(procedure: rate-one-way
version: 1
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - for-each:
      as: r
      values: [10, 30, 50]
      steps:
        - rate: {axis: 1, rate: "$r deg/s", accel: 50 deg/s^2}
        - settle: {time: 2 s}
        - record: {duration: 5 s, label: "rate:z:$r"}
  - stop: {axis: 1}
  - estimate:
      method: rate
      outputs:
        - {key: scale_factor_z, pass: [-1000 ppm, 1000 ppm]}
        - {key: asymmetry_z, pass: [-500 ppm, 500 ppm]}
        - {key: bias_z}
  - power: {action: off}
)",
                                      "rate.yaml")
                          .value();
  std::string said;
  RunOptions o;
  o.on_line = [&said](const std::string& l) {
    if (l.find("not determined") != std::string::npos) said += l;
  };
  const RunResult res = r.run(p, o);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  EXPECT_EQ(res.unresolved, 1);
  EXPECT_EQ(res.passed, 1);
  EXPECT_THAT(said, HasSubstr("asymmetry_z not determined by this record ("));
  EXPECT_THAT(said, HasSubstr("its limit is UNRESOLVED"));
  auto ms = r.store->measurements(trial_of_run(r, res));
  ASSERT_TRUE(ms);
  std::set<std::string> names;
  for (const db::Measurement& m : *ms) names.insert(m.name.substr(m.name.rfind('.') + 1));
  EXPECT_EQ(names.count("scale_factor_z"), 1u);
  EXPECT_EQ(names.count("asymmetry_z"), 0u);
  // bias_z: the inner axis is vertical, so the earth's rate along it is known without a heading.
  EXPECT_EQ(names.count("bias_z"), 1u);
}

TEST(Runner, AFailedLimitIsExitOne) {
  Rig r;
  auto p = parse_procedure(with("pass: [-100 deg/h, 100 deg/h]", "pass: [-0.001 deg/h, 0.001 deg/h]"), "p.yaml",
                           {{"hold", "5 s"}});
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 1);
  EXPECT_EQ(res.failed, 2);
  EXPECT_EQ(res.outcome, "fail");
  // Closed in the store as failed, not left running.
  EXPECT_EQ((*r.store->runs())[0].outcome, "fail");
}

// The allan method stores each noise term with its 1-sigma, or, when the
// record does not resolve it, as undetermined (no value) with its upper
// bound: never a 0. A limit on an unresolved term is PASS only when the
// bound proves it; otherwise UNRESOLVED, which is no failure (exit 0).
TEST(Runner, AllanTermsCarryTheirSigmaOrAnUpperBoundNeverAZero) {
  Rig r("", 100.0);
  auto p = parse_procedure(R"(procedure: noise
version: 1
roles: [imu, power]
steps:
  - power: {action: on}
  - record: {duration: 120 s, label: static}
  - estimate:
      method: allan
      outputs:
        - {key: arw_x, pass: [0 deg/sqrt(h), 0.5 deg/sqrt(h)]}
        - {key: arw_y}
        - {key: bias_instability_x, name: bi_wide, pass: [0 deg/h, 1000 deg/h]}
        - {key: bias_instability_x, name: bi_tight, pass: [0 deg/h, 0.000001 deg/h]}
        - {key: bias_instability_y}
        - {key: bias_instability_z}
  - power: {action: off}
)",
                           "noise.yaml");
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  EXPECT_EQ(res.failed, 0);
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials && trials->size() == 1u);
  auto ms = r.store->measurements((*trials)[0].id);
  ASSERT_TRUE(ms);
  ASSERT_EQ(ms->size(), 6u);
  int bounded = 0;
  for (const db::Measurement& m : *ms) {
    if (m.upper_bound) {
      ++bounded;
      EXPECT_TRUE(std::isnan(m.value)) << m.name;
      EXPECT_FALSE(m.sigma) << m.name;
      EXPECT_GT(*m.upper_bound, 0.0) << m.name;
      EXPECT_FALSE(m.reason.empty()) << m.name;
      EXPECT_TRUE(m.verdict == "UNRESOLVED" || m.verdict == "PASS") << m.name << " " << m.verdict;
      if (m.name == "bi_wide") {
        // The bound of a 120 s record is far below 1000 deg/h: proven.
        EXPECT_EQ(m.verdict, "PASS");
      } else if (m.name == "bi_tight") {
        EXPECT_EQ(m.verdict, "UNRESOLVED");
      } else {
        EXPECT_EQ(m.verdict, "UNRESOLVED") << m.name;  // no limit: still not a number
      }
    } else {
      ASSERT_TRUE(std::isfinite(m.value)) << m.name;
      ASSERT_TRUE(m.sigma) << m.name << ": a resolved term has its 1-sigma";
      EXPECT_GT(m.value, 0.0) << m.name;
      EXPECT_LT(*m.sigma, m.value) << m.name;  // resolved: above its own uncertainty
    }
  }
  // White noise dominates 120 s of a tactical gyro: the ARW is resolved and
  // within its band; the bias instability is not resolved by so short a record.
  EXPECT_FALSE((*ms)[0].upper_bound);
  EXPECT_EQ((*ms)[0].verdict, "PASS");
  EXPECT_TRUE((*ms)[2].upper_bound);
  EXPECT_GE(bounded, 2);
  EXPECT_EQ(res.unresolved, (*ms)[3].verdict == "UNRESOLVED" ? 1 : 0);
}

// A record and its estimate after a power-on, in a group with `retries` retries.
std::string lossy_procedure(int retries) {
  return R"(procedure: lossy
version: 1
roles: [imu, power]
steps:
  - repeat:
      count: 1
      retry: )" +
         std::to_string(retries) + R"(
      steps:
        - power: {action: on}
        - record: {duration: 15 s, label: still}
        - estimate:
            method: static
            outputs:
              - {key: gyro_z, pass: [-100 deg/h, 100 deg/h]}
  - power: {action: off}
)";
}

TEST(Runner, AFrameLostInsideAnEstimateWindowIsAFaultThatARetryRecordsAgain) {
  // Frames drop (a counter gap) from 2 s to 12 s of bench time: inside the
  // first attempt's record. The retry records after the fault has passed.
  Rig r("imu.drop=0.05@2s+10s");
  auto p = parse_procedure(lossy_procedure(1), "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  std::vector<std::string> lines;
  RunOptions o;
  o.on_line = [&](const std::string& l) { lines.push_back(l); };
  RunResult res = r.run(*p, o);
  EXPECT_EQ(res.exit_code, 0) << res.reason;
  EXPECT_EQ(res.passed, 1);
  bool lost = false, retried = false;
  for (const std::string& l : lines) {
    lost = lost || l.find("lost") != std::string::npos;
    retried = retried || l.find("(retry 1)") != std::string::npos;
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(retried);
  // Without a retry the same loss aborts the run.
  Rig r2("imu.drop=0.05@2s+10s");
  auto once = parse_procedure(lossy_procedure(0), "p.yaml");
  ASSERT_TRUE(once) << once.error().message;
  res = r2.run(*once);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_THAT(res.reason, HasSubstr("lost"));
}

// A serial adapter that hands over the IMU's samples `delay_s` of bench time
// after the instant they describe (USB latency timers, a loaded host).
class LateImu final : public drivers::Imu {
 public:
  LateImu(std::unique_ptr<drivers::Imu> inner, Clock& clock, double delay_s)
      : inner_(std::move(inner)), clock_(clock), delay_s_(delay_s) {}
  Result<drivers::Identity> identify() override { return inner_->identify(); }
  std::optional<drivers::Identity> identified_since_restart() const override {
    return inner_->identified_since_restart();
  }
  Result<size_t> poll(std::vector<ImuSample>& out, size_t max) override {
    RB_TRY(n, inner_->poll(held_, 1 << 16));
    (void)n;
    const double now = clock_.now_s();
    size_t k = 0;
    while (k < held_.size() && k < max && held_[k].t_s + delay_s_ <= now) out.push_back(held_[k++]);
    held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(k));
    return k;
  }
  drivers::ImuHealth health() const override { return inner_->health(); }
  void restart() override {
    held_.clear();
    inner_->restart();
  }

 private:
  std::unique_ptr<drivers::Imu> inner_;
  Clock& clock_;
  double delay_s_;
  std::vector<ImuSample> held_;
};

TEST(Runner, ARecordedMoveHoldsTheSamplesStampedInsideItThoughTheyArriveLate) {
  // Samples 1.5 s late: by arrival, the move's last 1.5 s (a fifth of its
  // 90 deg, the deceleration included) would fall outside its record.
  Rig r;
  r.imu = std::make_unique<LateImu>(std::move(r.imu), *r.clock, 1.5);
  auto p = parse_procedure(R"(procedure: late
roles: [table, imu, power]
steps:
  - home: {axis: 1}
  - power: {action: on}
  - settle: {time: 3 s}
  - move: {axis: 1, by: 90 deg, rate: 20 deg/s, accel: 20 deg/s^2, label: "rot:z:+90"}
  - record: {duration: 5 s, label: after}
  - power: {action: off}
)",
                           "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  ASSERT_EQ(res.exit_code, 0) << res.reason;
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials && trials->size() == 1u);
  auto log = r.store->read_trial((*trials)[0].id);
  ASSERT_TRUE(log);
  const log::LogData& d = log->data;
  double turn_rad = 0.0, after_sum_radps = 0.0;
  size_t turn_rows = 0, after_rows = 0;
  for (size_t i = 1; i < d.rows(); ++i) {
    const double dt = d[log::Column::t][i] - d[log::Column::t][i - 1];
    if (d.pos_label(i) == "rot:z:+90") turn_rad += d[log::Column::gz][i] * dt, ++turn_rows;
    if (d.pos_label(i) == "after") after_sum_radps += d[log::Column::gz][i], ++after_rows;
  }
  ASSERT_GT(turn_rows, 0u);
  // Whole: the simulated unit's scale and misalignment (a few hundred ppm of
  // 90 deg) and the earth's turn over 6 s are below 0.05 deg.
  EXPECT_NEAR(turn_rad * 180.0 / M_PI, 90.0, 0.1);
  // And nothing of the move in the static record after it: its mean is the
  // earth's vertical rate (0.003 deg/s), the bias (a few deg/h) and noise
  // (0.0004 deg/s); a tenth of a second of the move would add 0.2 deg/s.
  ASSERT_GT(after_rows, 0u);
  EXPECT_LT(std::abs(after_sum_radps / static_cast<double>(after_rows)) * 180.0 / M_PI, 0.01);
}

TEST(Runner, TrialTimesAreTheBenchsTime) {
  // 20 min of bench time between two turn-ons passes in 6 s of wall time;
  // each record lasts 0.3 s of wall time, far from a stall of the lab's loop.
  Rig r("", 200.0);
  auto p = parse_procedure(R"(procedure: two-turn-ons
version: 1
roles: [imu, power]
steps:
  - power: {action: on}
  - record: {duration: 60 s}
  - power: {action: off}
  - settle: {time: 20 min}
  - power: {action: on}
  - record: {duration: 60 s}
  - power: {action: off}
)",
                           "p.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const double bench_before_s = r.clock->now_s();
  RunResult res = r.run(*p);
  const double bench_run_s = r.clock->now_s() - bench_before_s;
  ASSERT_EQ(res.exit_code, 0) << res.reason;
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials);
  ASSERT_EQ(trials->size(), 2u);
  std::tm a{}, b{};
  ASSERT_TRUE(strptime((*trials)[0].power_on_utc.c_str(), "%Y-%m-%dT%H:%M:%SZ", &a));
  ASSERT_TRUE(strptime((*trials)[1].power_on_utc.c_str(), "%Y-%m-%dT%H:%M:%SZ", &b));
  const double apart_s = static_cast<double>(timegm(&b) - timegm(&a));
  // At least the settle and a record apart, at most the run's bench time (UTC seconds: +-1).
  EXPECT_GE(apart_s, 21 * 60.0 - 1.0);
  EXPECT_LE(apart_s, bench_run_s + 1.0);
}

TEST(Runner, TheInstrumentsAsTheyIdentifiedThemselvesAreKeptWithTheRun) {
  Rig r;
  auto p = parse_procedure(kGood, "p.yaml", {{"hold", "5 s"}});
  ASSERT_TRUE(p) << p.error().message;
  RunOptions o;
  o.instruments.push_back({"table", r.table->identify().value()});
  o.instruments.push_back({"level", r.level->identify().value()});
  // Unpowered, the IMU is what the bench file names; it identifies at power-on.
  const drivers::Identity before = r.imu->identify().value();
  EXPECT_EQ(before.source, "bench file");
  o.instruments.push_back({"imu", before});
  RunResult res = r.run(*p, o);
  ASSERT_EQ(res.exit_code, 0) << res.reason;
  auto prov = r.store->run_provenance(res.run_id);
  ASSERT_TRUE(prov) << prov.error().message;
  ASSERT_EQ(prov->instruments.size(), 3u);
  const sim::SimLabOptions lab = r.lab->options();
  EXPECT_EQ(prov->instruments[0].role, "table");
  EXPECT_THAT(prov->instruments[0].model, HasSubstr("RB-SIM"));
  EXPECT_FALSE(prov->instruments[0].serial.empty());
  EXPECT_EQ(prov->instruments[0].source, "device");
  EXPECT_EQ(prov->instruments[1].role, "level");
  EXPECT_EQ(prov->instruments[1].model, lab.level_identity.model);
  EXPECT_EQ(prov->instruments[1].serial, lab.level_identity.serial);
  EXPECT_EQ(prov->instruments[1].source, "device");
  EXPECT_EQ(prov->instruments[2].role, "imu");
  EXPECT_EQ(prov->instruments[2].model, lab.imu_identity.model);
  EXPECT_EQ(prov->instruments[2].serial, "SN-T");
  EXPECT_EQ(prov->instruments[2].firmware, lab.imu_identity.firmware);
  EXPECT_EQ(prov->instruments[2].source, "device");
  EXPECT_EQ(prov->imu_model, lab.imu_identity.model);  // the unit's own word for its model
}

TEST(Runner, AStoreWriteThatFailsIsAFaultThatStopsTheTableAndClosesTheRun) {
  Rig r;
  {  // Another client of the file makes every measurement insert fail, as a full disk would.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((r.dir.path() / "t.sqlite").string().c_str(), &db), SQLITE_OK);
    EXPECT_EQ(sqlite3_exec(db,
                           "CREATE TRIGGER no_room BEFORE INSERT ON measurements "
                           "BEGIN SELECT RAISE(ABORT, 'database or disk is full'); END",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  auto p = parse_procedure(kGood, "p.yaml", {{"hold", "5 s"}});
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_THAT(res.reason, HasSubstr("disk is full"));
  EXPECT_EQ(r.lab->table().state(0).rate_degps, 0.0);
  EXPECT_FALSE(r.lab->power());
  auto runs = r.store->runs();
  ASSERT_TRUE(runs);
  ASSERT_EQ(runs->size(), 1u);
  EXPECT_NE((*runs)[0].outcome, "running") << "the run is closed";
  EXPECT_THAT((*runs)[0].abort_reason, HasSubstr("disk is full"));
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials);
  ASSERT_EQ(trials->size(), 1u);
  EXPECT_GT((*trials)[0].samples, 0) << "what was recorded before the fault is kept";
}

TEST(Runner, AnotherUnitAtPowerOnIsAFaultBeforeAnythingOfItIsRecorded) {
  Rig r("", kRigSpeed, sim::BenchTable::kModbusTcp, "SN-OTHER");
  auto p = parse_procedure(kGood, "p.yaml", {{"hold", "5 s"}});
  ASSERT_TRUE(p) << p.error().message;
  RunResult res = r.run(*p);
  EXPECT_EQ(res.exit_code, 3);
  EXPECT_THAT(res.reason, HasSubstr("SN-OTHER"));
  EXPECT_THAT(res.reason, HasSubstr("--imu \"SN-T\""));
  EXPECT_FALSE(r.lab->power());
  EXPECT_EQ(r.lab->table().state(0).rate_degps, 0.0);
  auto trials = r.store->trials("SN-T");
  ASSERT_TRUE(trials);
  for (const auto& t : *trials) EXPECT_EQ(t.samples, 0) << "trial " << t.seq;
}

}  // namespace
}  // namespace ratebench::procedures
