// The Modbus rate-table driver against the simulated table over Modbus TCP
// on loopback: identification, moves, rates, stop, both word orders, the
// bench limits (refused, never clipped), the watchdog, interlock, and the
// faults a real controller produces (exceptions, timeouts, refused connections).

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "ratebench/drivers/modbus_table.h"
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
    c.limits = {limits()};
    c.watchdog_timeout_ms = watchdog_ms;
    c.timeout_ms = 1000;  // wall time: a loaded machine may answer late
    auto d = ModbusRateTable::connect(c);
    EXPECT_TRUE(d) << d.error().message;
    if (d) driver = std::move(*d);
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
  auto s = b.driver->move_absolute(0, 45.0, 150.0, 50.0);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::kBadInput);
  EXPECT_THAT(s.error().message, HasSubstr("exceeds the bench limit of 100"));
  EXPECT_THAT(b.driver->constant_rate(0, 10.0, 500.0).error().message, HasSubstr("acceleration"));
  EXPECT_THAT(b.driver->state(3).error().message, HasSubstr("axis 3 does not exist"));
  b.clock.sleep_for_s(1.0);
  EXPECT_EQ(b.physics.state(0).position_deg, 0.0);
}

TEST(ModbusTable, RefusesMovesBeyondTravelLimits) {
  ScaledClock clock(50.0);
  sim::TableKinematics physics(clock, 1);
  sim::SimModbusTable table(physics, {});
  ASSERT_TRUE(table.start());
  ModbusTableConfig c;
  c.port = table.port();
  AxisLimits l = limits();
  l.min_position_deg = -10.0;
  l.max_position_deg = 10.0;
  c.limits = {l};
  c.watchdog_timeout_ms = 0;
  auto d = ModbusRateTable::connect(c);
  ASSERT_TRUE(d);
  EXPECT_THAT((*d)->move_absolute(0, 20.0, 10.0, 10.0).error().message, HasSubstr("outside the travel limits"));
  EXPECT_THAT((*d)->move_relative(0, 11.0, 10.0, 10.0).error().message, HasSubstr("outside the travel limits"));
  EXPECT_THAT((*d)->constant_rate(0, 10.0, 10.0).error().message, HasSubstr("travel is limited"));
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
}

TEST(ModbusTable, InterlockAndFaultBlockMotionAndShow) {
  Bench b;
  b.physics.set_interlock_open(true);
  ASSERT_TRUE(b.driver->move_absolute(0, 10.0, 10.0, 10.0));  // accepted by the wire, refused by the controller
  b.clock.sleep_for_s(2.0);
  auto st = b.driver->state(0);
  EXPECT_TRUE(st->flags.interlock_open);
  EXPECT_EQ(b.physics.state(0).position_deg, 0.0);
  b.physics.set_interlock_open(false);
  b.physics.set_fault(7);
  EXPECT_TRUE(b.driver->state(0)->flags.fault);
}

TEST(ModbusTable, ExceptionRepliesNameTheRegister) {
  Bench b;
  b.table.reply_exception_next(MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
  auto st = b.driver->state(0);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().kind, ErrorKind::kFault);
  EXPECT_THAT(st.error().message, HasSubstr("reading axis 0 position (register 0)"));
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
  c.limits = {limits()};
  auto d = ModbusRateTable::connect(c);
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().kind, ErrorKind::kFault);
  EXPECT_THAT(d.error().message, HasSubstr("modbus tcp 127.0.0.1:1 unit 1: cannot connect"));
}

}  // namespace
}  // namespace ratebench::drivers
