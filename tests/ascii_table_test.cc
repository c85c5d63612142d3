// The ASCII rate-table driver against the simulated table's ASCII front end
// over TCP on loopback: identification, moves, JOG with the STA resync,
// stop, limits, controller errors; and one physical table behind both the
// ASCII and the Modbus front ends.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ratebench/drivers/ascii_table.h"
#include "ratebench/drivers/modbus_table.h"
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
  Bench() {
    EXPECT_TRUE(ascii.start());
    AsciiTableConfig c;
    c.axes = 2;
    c.limits = {limits(), limits()};
    c.timeout_ms = 5000;  // wall time: a loaded machine may answer late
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
  EXPECT_THAT(b.driver->move_absolute(0, 10.0, 500.0, 10.0).error().message, HasSubstr("exceeds the bench limit"));
  EXPECT_THAT(b.driver->state(2).error().message, HasSubstr("axis 2 does not exist"));
  b.physics.set_interlock_open(true);
  auto s = b.driver->move_absolute(0, 10.0, 10.0, 10.0);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::kFault);
  EXPECT_THAT(s.error().message, HasSubstr("\"MOV 1 10.000000\" answered ERR 5 interlock open"));
  EXPECT_TRUE(b.driver->state(0)->flags.interlock_open);
  EXPECT_THAT(b.driver->transact("XYZ 1").error().message, HasSubstr("ERR 1 unknown command"));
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
  mc.limits = {limits(), limits()};
  mc.watchdog_timeout_ms = 0;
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
