#include "ratebench/drivers/factory.h"

#include "ratebench/drivers/ascii_table.h"
#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers/power_relay.h"
#include "ratebench/drivers/stream_instruments.h"

namespace ratebench::drivers {

std::unique_ptr<Clock> make_clock(const BenchConfig& b) {
  if (!b.simulated) return std::make_unique<MonotonicClock>();
  return std::make_unique<ScaledClock>(b.clock_speed, b.clock_origin_ns);
}

Result<std::unique_ptr<ByteStream>> open_link(const LinkSpec& link) {
  return link.kind == LinkSpec::Kind::kTcp ? open_tcp(link.tcp) : open_serial(link.serial);
}

Result<std::unique_ptr<RateTable>> connect_table(const BenchConfig& b) {
  if (!b.table) return Error::bad_input(b.file + ": the bench file has no table");
  if (b.table->protocol == TableSpec::Protocol::kModbus) {
    RB_TRY(t, ModbusRateTable::connect(b.table->modbus));
    return std::unique_ptr<RateTable>(std::move(t));
  }
  RB_TRY(link, open_link(b.table->link));
  RB_TRY(t, AsciiRateTable::connect(std::move(link), b.table->ascii));
  return std::unique_ptr<RateTable>(std::move(t));
}

Result<std::unique_ptr<Level>> connect_level(const BenchConfig& b, Clock& clock) {
  if (!b.level) return Error::bad_input(b.file + ": the bench file has no level");
  RB_TRY(link, open_link(b.level->link));
  if (b.level->protocol == LevelSpec::Protocol::kNivel) {
    return std::unique_ptr<Level>(new NivelLevel(std::move(link), b.level->config, clock));
  }
  return std::unique_ptr<Level>(new BeiLevel(std::move(link), b.level->config, clock));
}

Result<std::unique_ptr<Imu>> connect_imu(const BenchConfig& b, Clock& clock) {
  if (!b.imu) return Error::bad_input(b.file + ": the bench file has no imu");
  RB_TRY(link, open_link(b.imu->link));
  return std::unique_ptr<Imu>(new StreamImu(std::move(link), b.imu->config, clock));
}

Result<std::unique_ptr<PowerSwitch>> connect_power(const BenchConfig& b) {
  if (!b.power) return Error::bad_input(b.file + ": the bench file has no power relay");
  RB_TRY(r, ModbusRelay::connect(b.power->relay));
  return std::unique_ptr<PowerSwitch>(std::move(r));
}

}  // namespace ratebench::drivers
