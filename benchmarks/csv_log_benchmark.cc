// CSV log throughput: parsing (MB/s on one core) and writing.

#include <benchmark/benchmark.h>

#include <random>

#include "ratebench/log/csv_log.h"

namespace {

using namespace ratebench::log;

// A realistic 400 Hz IMU log: t, three gyros, three accelerometers, temperature.
std::string make_text(size_t rows) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  std::string text = "# benchmark log\n# rate_hz=400\nt,gx,gy,gz,ax,ay,az,temp_c\n";
  char line[256];
  for (size_t i = 0; i < rows; ++i) {
    const int len =
        std::snprintf(line, sizeof line, "%.6f,%.9e,%.9e,%.9e,%.7f,%.7f,%.7f,%.3f\n", 0.0025 * static_cast<double>(i),
                      1e-5 * n(rng), 1e-5 * n(rng), -5.4e-5 + 1e-5 * n(rng), 0.01 * n(rng), 0.01 * n(rng),
                      -9.81 + 0.01 * n(rng), 25.0 + 0.1 * n(rng));
    text.append(line, static_cast<size_t>(len));
  }
  return text;
}

void BM_ParseCsvLog(benchmark::State& state) {
  const std::string text = make_text(static_cast<size_t>(state.range(0)));
  LogData data;
  for (auto _ : state) {
    auto reader = LogReader::from_string("bench.csv", text);
    data.clear();
    for (;;) {
      auto n = reader->read(data, 1 << 16);
      if (!n.ok() || *n == 0) break;
    }
    benchmark::DoNotOptimize(data.rows());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
  state.counters["rows/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * state.range(0)), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ParseCsvLog)->Arg(400000)->Unit(benchmark::kMillisecond);

}  // namespace
