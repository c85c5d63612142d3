// The ASCII rate-table driver against the simulated table's ASCII front end
// over TCP on loopback: identification, moves, JOG with the STA resync,
// stop, limits, controller errors; and one physical table behind both the
// ASCII and the Modbus front ends.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ratebench/drivers/ascii_table.h"
#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers/motion_supervisor.h"
#include "ratebench/drivers_sim/sim_ascii_table.h"
#include "ratebench/drivers_sim/sim_modbus_table.h"

namespace ratebench::drivers {
namespace {

using ::testing::HasSubstr;

AxisLimits limits() {
  AxisLimits l;
  l.max_rate_degps = 100.0;
  l.max_accel_degps2 = 200.0;
  return l;
}

struct Bench {
  ScaledClock clock{20.0};
  sim::TableKinematics physics{clock, 2};
  sim::SimAsciiTable ascii{physics};
  std::unique_ptr<AsciiRateTable> driver;
  explicit Bench(int timeout_ms = 5000) {
    EXPECT_TRUE(ascii.start());
    AsciiTableConfig c;
    c.axes = 2;
    c.timeout_ms = timeout_ms;  // wall time: a loaded machine may answer late
    auto link = open_tcp({"127.0.0.1", ascii.port()});
    EXPECT_TRUE(link) << link.error().message;
    auto d = AsciiRateTable::connect(std::move(*link), c);
    EXPECT_TRUE(d) << d.error().message;
    if (d) driver = std::move(*d);
  }
  // Polls until the axis is in position, then reads it once more: the
  // driver's reading is several requests, and one taken as the axis came to
  // rest may pair the final flags with a position read a moment before. The
  // bound is wall time and generous: the move is short, a loaded machine
  // may be slow.
  TableAxisState settle(int axis) {
    MonotonicClock wall;
    const double until = wall.now_s() + 120.0;
    TableAxisState st;
    while (wall.now_s() < until) {
      auto s = driver->state(axis);
      EXPECT_TRUE(s) << s.error().message;
      if (!s) break;
      st = *s;
      if (st.flags.in_position) {
        auto at_rest = driver->state(axis);
        EXPECT_TRUE(at_rest) << at_rest.error().message;
        return at_rest ? *at_rest : st;
      }
      clock.sleep_for_s(0.05);
    }
    return st;
  }
};

TEST(AsciiTable, IdentifiesAndMovesBothAxes) {
  Bench b;
  ASSERT_TRUE(b.driver);
  auto id = b.driver->identify();
  ASSERT_TRUE(id);
  EXPECT_EQ(id->model, "RB-SIM-1291");
  EXPECT_EQ(id->serial, "SIM0001");
  ASSERT_TRUE(b.driver->move_absolute(1, -45.0, 30.0, 60.0));
  const auto st = b.settle(1);
  EXPECT_TRUE(st.flags.in_position);
  EXPECT_NEAR(st.position_deg, -45.0, 1e-4);
  EXPECT_EQ(b.physics.state(0).position_deg, 0.0);  // the other axis stayed put
  EXPECT_EQ(*b.driver->transact("MCO 2 0.01"), "1");
  ASSERT_TRUE(b.driver->move_relative(1, 15.0, 30.0, 60.0));
  EXPECT_NEAR(b.settle(1).position_deg, -30.0, 1e-4);
}

TEST(AsciiTable, JogAnswersNoPromptAndStaResynchronises) {
  Bench b;
  ASSERT_TRUE(b.driver->constant_rate(0, 20.0, 40.0));
  // The conversation is back in step: the next exchanges get their own answers.
  b.clock.sleep_for_s(2.0);
  auto st = b.driver->state(0);
  ASSERT_TRUE(st) << st.error().message;
  EXPECT_NEAR(st->rate_degps, 20.0, 1e-4);
  EXPECT_TRUE(st->flags.at_rate);
  EXPECT_TRUE(b.driver->keep_alive());
  ASSERT_TRUE(b.driver->stop(0));
  b.clock.sleep_for_s(1.5);
  EXPECT_EQ(b.driver->state(0)->rate_degps, 0.0);
}

TEST(AsciiTable, RefusesOutsideTheLimitsAndReportsControllerErrors) {
  Bench b;
  EXPECT_THAT(b.driver->state(2).error().message, HasSubstr("axis 3 does not exist"));
  b.physics.set_interlock_open(true);
  auto s = b.driver->move_absolute(0, 10.0, 10.0, 10.0);  // the raw driver: the controller refuses
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::kFault);
  EXPECT_TRUE(s.error().motion_fault);
  EXPECT_THAT(s.error().message, HasSubstr("\"MOV 1 10.000000\" answered ERR 5 interlock open"));
  EXPECT_TRUE(b.driver->state(0)->flags.interlock_open);
  EXPECT_THAT(b.driver->transact("XYZ 1").error().message, HasSubstr("ERR 1 unknown command"));
  // Behind the supervisor the limits are checked, and the interlock is read
  // before anything is sent.
  SupervisorOptions o;
  o.limits = {limits(), limits()};
  auto t = MotionSupervisor::create(std::move(b.driver), b.clock, o);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_THAT((*t)->move_absolute(0, 10.0, 500.0, 10.0).error().message, HasSubstr("exceeds the bench limit"));
  s = (*t)->move_absolute(0, 10.0, 10.0, 10.0);
  ASSERT_FALSE(s);
  EXPECT_THAT(s.error().message, HasSubstr("table axis 1: the interlock is open"));
}

TEST(AsciiTable, TheWatchdogStopsATableWhoseHostWentQuietAndSaysSo) {
  Bench b;  // this controller counts its 1 s timeout in bench time
  ASSERT_TRUE(b.driver->arm_watchdog(1.0));
  ASSERT_TRUE(b.driver->constant_rate(0, 20.0, 40.0));
  ASSERT_TRUE(b.driver->keep_alive());
  // Status reads do not feed it: looking keeps nothing alive.
  const double until = b.clock.now_s() + 600.0;
  TableAxisState st = *b.driver->state(0);
  while (b.clock.now_s() < until && (st.flags.moving || !st.flags.watchdog_tripped)) {
    st = *b.driver->state(0);
    b.clock.sleep_for_s(0.5);
  }
  EXPECT_FALSE(st.flags.moving);
  EXPECT_TRUE(st.flags.watchdog_tripped);
  ASSERT_TRUE(b.driver->arm_watchdog(0.0));
}

TEST(AsciiTable, ATimeoutOrGarbageDoesNotShiftLaterAnswers) {
  Bench b(2000);
  // A command the controller answers late: the stale answer is drained, the
  // next exchange reads its own.
  b.ascii.delay_next_answer_ms(3000);  // after the driver's 2 s, within its 2 s drain
  EXPECT_FALSE(b.driver->transact("PPO 1"));
  auto id = b.driver->identify();
  ASSERT_TRUE(id) << id.error().message;
  EXPECT_EQ(id->model, "RB-SIM-1291");
  // Non-UTF-8 bytes from the device appear escaped in the message.
  b.ascii.answer_next_with("\xFF\xFE");
  auto st = b.driver->state(0);
  ASSERT_FALSE(st);
  EXPECT_THAT(st.error().message, HasSubstr("\\xFF\\xFE"));
  EXPECT_TRUE(b.driver->state(0));
}

TEST(AsciiTable, ARefusedConnectionIsAFaultNamingTheEndpoint) {
  auto link = open_tcp({"127.0.0.1", 1});
  ASSERT_FALSE(link);
  EXPECT_THAT(link.error().message, HasSubstr("127.0.0.1:1: cannot connect"));
  EXPECT_EQ(link.error().exit_code(), 3);
}

TEST(SimulatedTable, OneTableAnswersTheSameOverAsciiAndModbus) {
  Bench b;
  sim::SimModbusTable modbus(b.physics, {});
  ASSERT_TRUE(modbus.start());
  ModbusTableConfig mc;
  mc.port = modbus.port();
  auto m = ModbusRateTable::connect(mc);
  ASSERT_TRUE(m) << m.error().message;
  ASSERT_TRUE(b.driver->move_absolute(0, 33.0, 20.0, 40.0));  // commanded over ASCII
  b.settle(0);
  auto via_modbus = (*m)->state(0);
  ASSERT_TRUE(via_modbus);
  EXPECT_NEAR(via_modbus->position_deg, 33.0, 1e-4);  // seen over Modbus
  EXPECT_TRUE(via_modbus->flags.in_position);
}

}  // namespace
}  // namespace ratebench::drivers
