#pragma once
// The bench file (YAML): which instruments are where, the site, the table's
// limits and, for a simulated lab, its clock. docs/bench-file.md describes it;
// `ratebench sim --bench-out` writes one. A procedure never names a port: the
// bench file maps its roles (table, level, imu, power) to instruments.
// Every error names file:line:column.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/clock.h"
#include "ratebench/drivers/ascii_table.h"
#include "ratebench/drivers/modbus_table.h"
#include "ratebench/drivers/noise_figures.h"
#include "ratebench/drivers/power_relay.h"
#include "ratebench/drivers/stream.h"
#include "ratebench/drivers/stream_instruments.h"

namespace ratebench::drivers {

struct LinkSpec {
  enum class Kind { kTcp, kSerial } kind = Kind::kTcp;
  TcpConfig tcp;
  SerialConfig serial;
  std::string describe() const;  // "tcp 127.0.0.1:4001" or "serial /dev/ttyUSB0 115200 8N1"
};

struct TableSpec {
  enum class Protocol { kModbus, kAscii } protocol = Protocol::kModbus;
  LinkSpec link;
  ModbusTableConfig modbus;  // limits and link fields filled from the file
  AsciiTableConfig ascii;
  std::vector<std::string> axis_names;
  std::vector<AxisLimits> limits;
  // The controller's host-loss stop, s of wall time; 0: the table has none
  // (`watchdog: none`, allowed on a real bench only with
  // allow_unguarded_motion for constant rate and slip-ring moves).
  double watchdog_s = 2.0;
  bool allow_unguarded_motion = false;
  bool simulated = false;  // the bench file says so: the table must identify as simulated
};

struct LevelSpec {
  enum class Protocol { kNivel, kBei } protocol = Protocol::kNivel;
  LinkSpec link;
  LevelConfig config;
};

struct ImuSpec {
  LinkSpec link;
  StreamImuConfig config;
  // The unit's noise figures (optional `gyro_noise:` and `accel_noise:`),
  // for the estimators that take them (the rotation method's drift between
  // its static periods, the alignment filter's drift states) unless a
  // procedure step gives its own. NaN: not given.
  GyroNoise gyro_noise;
  AccelNoise accel_noise;
};

struct PowerSpec {
  RelayConfig relay;
};

struct BenchConfig {
  std::string file;  // where it was read from, for messages
  std::string text;  // the whole file as read (kept with every run: the file may change later)
  std::string name;
  bool simulated = false;
  double clock_speed = 1.0;     // simulated benches: sim time per wall time
  int64_t clock_origin_ns = 0;  // simulated benches: CLOCK_MONOTONIC at sim t = 0
  double latitude_deg = 0.0;
  bool has_latitude = false;
  double height_m = 0.0;
  double g_mps2 = 0.0;  // 0: normal gravity at the latitude and height
  std::optional<TableSpec> table;
  std::optional<LevelSpec> level;
  std::optional<ImuSpec> imu;
  std::optional<PowerSpec> power;
};

Result<BenchConfig> load_bench_file(const std::string& path);
Result<BenchConfig> parse_bench(const std::string& text, const std::string& name);

// Connecting the instruments a bench file names is drivers/factory.h.

}  // namespace ratebench::drivers
