#pragma once
// Construction, kept apart from configuration: from a parsed bench file
// (bench_file.h) to connected instruments behind their interfaces
// (instruments.h). This is the one place that names every concrete driver;
// the composition root (bench/) and the tests call it, the runner sees only
// the interfaces it returns. Each connect_* fails with kBadInput when the
// bench file has no such instrument, and with the driver's fault otherwise.

#include <memory>

#include "ratebench/core/clock.h"
#include "ratebench/core/result.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/instruments.h"
#include "ratebench/drivers/stream.h"

namespace ratebench::drivers {

// The bench's clock: the OS monotonic clock, or the simulated lab's scaled
// clock with its origin, so this process and the lab agree on bench time.
std::unique_ptr<Clock> make_clock(const BenchConfig& bench);

Result<std::unique_ptr<ByteStream>> open_link(const LinkSpec& link);
Result<std::unique_ptr<RateTable>> connect_table(const BenchConfig& bench);
// The level and the IMU time their samples with `clock`, which must outlive them.
Result<std::unique_ptr<Level>> connect_level(const BenchConfig& bench, Clock& clock);
Result<std::unique_ptr<Imu>> connect_imu(const BenchConfig& bench, Clock& clock);
Result<std::unique_ptr<PowerSwitch>> connect_power(const BenchConfig& bench);

}  // namespace ratebench::drivers
