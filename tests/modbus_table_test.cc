// The Modbus rate-table driver against the simulated table over Modbus TCP
// on loopback: identification, moves, rates, stop, both word orders, the
// bench limits (refused, never clipped), the watchdog, interlock, and the
// faults a real controller produces (exceptions, timeouts, refused connections).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers/motion_supervisor.h"
#include "ratebench/drivers_sim/sim_modbus_table.h"

#include <modbus/modbus.h>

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
  ScaledClock clock;  // the table moves `speed` times faster than the wall clock
  sim::TableKinematics physics;
  sim::SimModbusTable table;
  std::unique_ptr<ModbusRateTable> driver;
  explicit Bench(WordOrder order = WordOrder::kHighWordFirst, int watchdog_ms = 0, double speed = 50.0)
      : clock(speed), physics(clock, 1), table(physics, {order, 1, "RB-SIM-1291", "SIM0001", "1.0"}) {
    EXPECT_TRUE(table.start());
    ModbusTableConfig c;
    c.port = table.port();
    c.word_order = order;
    c.timeout_ms = 1000;  // wall time: a loaded machine may answer late
    auto d = ModbusRateTable::connect(c);
    EXPECT_TRUE(d) << d.error().message;
    if (d) driver = std::move(*d);
    if (driver && watchdog_ms > 0) {
      EXPECT_TRUE(driver->arm_watchdog(watchdog_ms / 1000.0));
    }
  }
  // The driver behind the motion supervisor, as every command path has it.
  std::unique_ptr<MotionSupervisor> supervised(AxisLimits l = limits()) {
    SupervisorOptions o;
    o.limits = {l};
    o.watchdog_s = 0.0;
    o.allow_unguarded_motion = true;
    auto m = MotionSupervisor::create(std::move(driver), clock, o);
    EXPECT_TRUE(m) << m.error().message;
    return m ? std::move(*m) : nullptr;
  }
  // Polls until the axis is in position, then reads it once more: the
  // driver's reading is several requests, and one taken as the axis came to
  // rest may pair the final flags with a position read a moment before. The
  // bound is wall time and generous: the move is short, a loaded machine
  // may be slow.
  TableAxisState settle() {
    MonotonicClock wall;
    const double until = wall.now_s() + 120.0;
    TableAxisState st;
    while (wall.now_s() < until) {
      auto s = driver->state(0);
      EXPECT_TRUE(s) << s.error().message;
      if (!s) break;
      st = *s;
      if (st.flags.in_position) {
        auto at_rest = driver->state(0);
        EXPECT_TRUE(at_rest) << at_rest.error().message;
        return at_rest ? *at_rest : st;
      }
      clock.sleep_for_s(0.05);
    }
    return st;
  }
};

TEST(ModbusTable, IdentifiesItself) {
  Bench b;
  ASSERT_TRUE(b.driver);
  auto id = b.driver->identify();
  ASSERT_TRUE(id) << id.error().message;
  EXPECT_EQ(id->model, "RB-SIM-1291");
  EXPECT_EQ(id->serial, "SIM0001");
  EXPECT_EQ(id->firmware, "1.0");
  EXPECT_EQ(b.driver->axes(), 1);
}

class WordOrders : public ::testing::TestWithParam<WordOrder> {};

TEST_P(WordOrders, MovesToAnAbsolutePositionAndSettles) {
  Bench b(GetParam());
  ASSERT_TRUE(b.driver);
  ASSERT_TRUE(b.driver->move_absolute(0, 90.0, 20.0, 50.0));
  const TableAxisState st = b.settle();
  EXPECT_TRUE(st.flags.in_position);
  EXPECT_NEAR(st.position_deg, 90.0, 1e-3);
  EXPECT_NEAR(b.physics.state(0).position_deg, 90.0, 1e-3);
  ASSERT_TRUE(b.driver->move_relative(0, -30.0, 20.0, 50.0));
  EXPECT_NEAR(b.settle().position_deg, 60.0, 1e-3);
}

INSTANTIATE_TEST_SUITE_P(Orders, WordOrders, ::testing::Values(WordOrder::kHighWordFirst, WordOrder::kLowWordFirst));

TEST(ModbusTable, HoldsAConstantRateAndStops) {
  Bench b;
  ASSERT_TRUE(b.driver->constant_rate(0, -15.0, 30.0));
  b.clock.sleep_for_s(2.0);
  auto st = b.driver->state(0);
  ASSERT_TRUE(st);
  EXPECT_NEAR(st->rate_degps, -15.0, 1e-4);
  EXPECT_TRUE(st->flags.at_rate);
  EXPECT_TRUE(st->flags.moving);
  ASSERT_TRUE(b.driver->stop(0));
  b.clock.sleep_for_s(1.5);
  EXPECT_EQ(b.driver->state(0)->rate_degps, 0.0);
  EXPECT_FALSE(b.driver->state(0)->flags.moving);
}

TEST(ModbusTable, RefusesCommandsOutsideTheBenchLimitsAndDoesNotMove) {
  Bench b;
  auto t = b.supervised();
  ASSERT_TRUE(t);
  auto s = t->move_absolute(0, 45.0, 150.0, 50.0);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::kBadInput);
  EXPECT_THAT(s.error().message, HasSubstr("exceeds the bench limit of 100"));
  EXPECT_THAT(t->constant_rate(0, 10.0, 500.0).error().message, HasSubstr("acceleration"));
  EXPECT_THAT(t->move_relative(0, INFINITY, 10.0, 10.0).error().message, HasSubstr("refused"));
  EXPECT_THAT(t->move_absolute(0, NAN, 10.0, 10.0).error().message, HasSubstr("refused"));
  EXPECT_THAT(t->state(3).error().message, HasSubstr("axis 4 does not exist"));
  EXPECT_FALSE(t->may_be_moving());  // nothing was sent
  EXPECT_EQ(b.physics.state(0).position_deg, 0.0);
}

TEST(ModbusTable, RefusesMovesBeyondTravelLimits) {
  Bench b;
  AxisLimits l = limits();
  l.min_position_deg = -10.0;
  l.max_position_deg = 10.0;
  auto t = b.supervised(l);
  ASSERT_TRUE(t);
  EXPECT_THAT(t->move_absolute(0, 20.0, 10.0, 10.0).error().message, HasSubstr("outside the travel limits"));
  EXPECT_THAT(t->move_relative(0, 11.0, 10.0, 10.0).error().message, HasSubstr("outside the travel limits"));
  EXPECT_THAT(t->constant_rate(0, 10.0, 10.0).error().message, HasSubstr("travel is limited"));
  l.min_position_deg = 5.0;  // home (0 deg) outside the travel
  Bench b2;
  auto t2 = b2.supervised(l);
  ASSERT_TRUE(t2);
  EXPECT_THAT(t2->home(0).error().message, HasSubstr("outside the travel limits"));
}

TEST(ModbusTable, ALostReplyToARelativeMoveMovesOnce) {
  Bench b;
  ASSERT_TRUE(b.driver->move_absolute(0, 10.0, 50.0, 100.0));
  ASSERT_TRUE(b.settle().flags.in_position);
  // Every write is applied and its reply lost once: the driver retries.
  b.table.apply_then_drop_replies(2);
  ASSERT_TRUE(b.driver->move_relative(0, 30.0, 50.0, 100.0));
  const TableAxisState st = b.settle();
  EXPECT_NEAR(st.position_deg, 40.0, 1e-3);  // not 70
}

TEST(ModbusTable, WatchdogStopsTheTableWhenTheHostGoesQuiet) {
  // At 2 x speed the 1.8 s between the last keep-alive and the 2 s timeout
  // is 0.9 s of wall time: a loaded machine pausing this thread between
  // keep-alives does not trip it.
  Bench b(WordOrder::kHighWordFirst, 2000, 2.0);
  ASSERT_TRUE(b.driver->constant_rate(0, 10.0, 20.0));
  for (int i = 0; i < 20; ++i) {  // kept alive: keeps turning
    ASSERT_TRUE(b.driver->keep_alive());
    b.clock.sleep_for_s(0.2);
  }
  EXPECT_NEAR(b.physics.state(0).rate_degps, 10.0, 1e-6);
  b.clock.sleep_for_s(5.0);  // silence
  EXPECT_EQ(b.physics.state(0).rate_degps, 0.0);
  EXPECT_TRUE(b.driver->state(0)->flags.watchdog_tripped);  // the controller says why it stopped
}

TEST(ModbusTable, ConnectingAndLookingDoNotArmOrFeedTheWatchdog) {
  Bench b(WordOrder::kHighWordFirst, 0, 5.0);
  ASSERT_TRUE(b.driver->arm_watchdog(2.0));
  ASSERT_TRUE(b.driver->constant_rate(0, 10.0, 20.0));
  // A second client that only looks (as `table status` does) keeps nothing alive.
  ModbusTableConfig c;
  c.port = b.table.port();
  auto viewer = ModbusRateTable::connect(c);
  ASSERT_TRUE(viewer) << viewer.error().message;
  const double until = b.clock.now_s() + 30.0;
  while (b.clock.now_s() < until && b.physics.state(0).rate_degps != 0.0) {
    ASSERT_TRUE((*viewer)->state(0));
    b.clock.sleep_for_s(0.2);
  }
  EXPECT_EQ(b.physics.state(0).rate_degps, 0.0);
  EXPECT_TRUE((*viewer)->state(0)->flags.watchdog_tripped);
}

TEST(ModbusTable, InterlockEstopAndFaultRefuseMotionAndShow) {
  Bench b;
  auto t = b.supervised();
  ASSERT_TRUE(t);
  b.physics.set_interlock_open(true);
  auto s = t->move_absolute(0, 10.0, 10.0, 10.0);
  ASSERT_FALSE(s);
  EXPECT_TRUE(s.error().motion_fault);
  EXPECT_THAT(s.error().message, HasSubstr("interlock is open"));
  EXPECT_TRUE(t->state(0)->flags.interlock_open);
  b.physics.set_interlock_open(false);
  b.physics.set_estop(true);
  s = t->constant_rate(0, 10.0, 10.0);
  ASSERT_FALSE(s);
  EXPECT_THAT(s.error().message, HasSubstr("emergency stop"));
  EXPECT_TRUE(t->state(0)->flags.estop);
  b.physics.set_estop(false);
  b.physics.set_fault(7);
  EXPECT_TRUE(t->state(0)->flags.fault);
  EXPECT_TRUE(t->home(0).error().motion_fault);
  EXPECT_EQ(b.physics.state(0).position_deg, 0.0);
}

TEST(ModbusTable, ASimulatedBenchFileIsHonouredOnlyWhenTheTableIdentifiesAsSimulated) {
  ScaledClock clock(10.0);
  sim::TableKinematics physics(clock, 1);
  sim::SimModbusTable table(physics, {WordOrder::kHighWordFirst, 1, "ACME-RT-1", "A0042", "3.1"});
  ASSERT_TRUE(table.start());
  ModbusTableConfig c;
  c.port = table.port();
  SupervisorOptions o;
  o.limits = {limits()};
  o.expect_simulated = true;  // the bench file says simulated: true (a faster clock)
  auto d = ModbusRateTable::connect(c);
  ASSERT_TRUE(d) << d.error().message;
  auto m = MotionSupervisor::create(std::move(*d), clock, o);
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().exit_code(), 2);
  EXPECT_THAT(m.error().message, HasSubstr("identifies as ACME-RT-1 A0042"));
  Bench b;  // the simulated lab's own table identifies as such
  o.expect_simulated = true;
  EXPECT_TRUE(MotionSupervisor::create(std::move(b.driver), b.clock, o));
}

TEST(ModbusTable, ExceptionRepliesNameTheRegister) {
  Bench b;
  b.table.reply_exception_next(MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
  auto st = b.driver->state(0);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().kind, ErrorKind::kFault);
  EXPECT_THAT(st.error().message, HasSubstr("reading axis 1 position (register 0)"));
  EXPECT_THAT(st.error().message, HasSubstr("exception 2"));
  EXPECT_TRUE(b.driver->state(0));  // the next request works again
}

TEST(ModbusTable, TimeoutsAreRetriedThenReported) {
  Bench b;
  b.table.drop_replies(1);
  EXPECT_TRUE(b.driver->state(0));  // one lost reply: the retry gets through
  b.table.drop_replies(10);
  auto st = b.driver->state(0);
  ASSERT_FALSE(st);
  EXPECT_THAT(st.error().message, HasSubstr("timed out"));
}

TEST(ModbusTable, ARefusedConnectionIsAFaultNamingTheEndpoint) {
  ModbusTableConfig c;
  c.port = 1;  // nothing listens there
  auto d = ModbusRateTable::connect(c);
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().kind, ErrorKind::kFault);
  EXPECT_THAT(d.error().message, HasSubstr("modbus tcp 127.0.0.1:1 unit 1: cannot connect"));
}

}  // namespace
}  // namespace ratebench::drivers
