// Trial store throughput and size.
//   BM_StoreIngest:       samples/s through StreamWriter (2 kHz, 1 s chunks, one commit per chunk)
//   BM_StoreReadBack:     a one-hour 400 Hz trial read back
//   BM_Report1000Trials:  a repeatability report over 1,000 trials
//   BM_StoreSize2kHz:     stored size of a 2 kHz trial against its raw binary samples

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "ratebench/db/store.h"
#include "ratebench/procedures/repeatability.h"
#include "ratebench/testutil/sim_trials.h"

namespace {

using namespace ratebench;
using log::Column;
const std::vector<Column> kCols = {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az};

std::string temp_db(const char* name) {
  const auto p = std::filesystem::temp_directory_path() / (std::string(name) + std::to_string(getpid()) + ".sqlite");
  std::filesystem::remove(p);
  std::filesystem::remove(p.string() + "-wal");
  std::filesystem::remove(p.string() + "-shm");
  return p.string();
}

log::LogData block_of(size_t rows, double rate, double t0) {
  log::LogData d;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  for (size_t i = 0; i < rows; ++i) {
    d[Column::t].push_back(t0 + static_cast<double>(i + 1) / rate);
    for (size_t c = 1; c <= 6; ++c) d.values[c].push_back(n(rng));
  }
  return d;
}

int64_t record(db::Store& s, double seconds, double rate, int commit_chunks) {
  const int64_t imu = *s.imu("SN-BENCH");
  db::RunInfo r;
  r.procedure_name = "bench";
  r.imu_id = imu;
  db::TrialInfo t;
  t.run_id = *s.begin_run(r);
  t.imu_id = imu;
  const int64_t trial = *s.begin_trial(t);
  auto w = s.open_stream(trial, "imu", kCols, rate, 1.0, commit_chunks);
  const size_t total = static_cast<size_t>(seconds * rate);
  for (size_t done = 0; done < total; done += 8192) {
    (void)w->append(block_of(std::min<size_t>(8192, total - done), rate, static_cast<double>(done) / rate));
  }
  (void)w->flush();
  (void)s.end_trial(trial, "complete");
  return trial;
}

void BM_StoreIngest(benchmark::State& state) {
  const std::string path = temp_db("ingest");
  auto s = db::Store::open(path);
  const int64_t imu = *s->imu("SN-BENCH");
  db::RunInfo r;
  r.procedure_name = "bench";
  db::TrialInfo t;
  t.run_id = *s->begin_run(r);
  t.imu_id = imu;
  const int64_t trial = *s->begin_trial(t);
  auto w = s->open_stream(trial, "imu", kCols, 2000.0, 1.0, 1);
  const log::LogData block = block_of(8192, 2000.0, 0.0);
  double t0 = 0.0;
  for (auto _ : state) {
    log::LogData b = block;
    for (double& v : b[Column::t]) v += t0;
    t0 += 8192 / 2000.0;
    (void)w->append(b);
  }
  (void)w->flush();
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(state.iterations() * 8192), benchmark::Counter::kIsRate);
  std::filesystem::remove(path);
}
BENCHMARK(BM_StoreIngest)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_StoreReadBack(benchmark::State& state) {
  const std::string path = temp_db("readback");
  auto s = db::Store::open(path);
  const int64_t trial = record(*s, 3600.0, 400.0, 64);
  for (auto _ : state) {
    auto lg = s->read_trial(trial);
    benchmark::DoNotOptimize(lg->data.rows());
  }
  std::filesystem::remove(path);
}
BENCHMARK(BM_StoreReadBack)->Unit(benchmark::kMillisecond);

void BM_StoreSize2kHz(benchmark::State& state) {
  for (auto _ : state) {
    const std::string path = temp_db("size");
    {
      auto s = db::Store::open(path);
      record(*s, 600.0, 2000.0, 1);
    }  // closing the store folds its write-ahead log into the file
    const double raw = 600.0 * 2000.0 * 7 * sizeof(double);
    state.counters["stored/raw"] = static_cast<double>(std::filesystem::file_size(path)) / raw;
    std::filesystem::remove(path);
  }
}
BENCHMARK(BM_StoreSize2kHz)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_Report1000Trials(benchmark::State& state) {
  const std::string path = temp_db("report");
  auto s = db::Store::open(path);
  testutil::SimTrialsOptions o;
  o.serial = "SN-1000";
  o.trials = 1000;
  o.seconds = 180.0;
  o.rate_hz = 10.0;
  (void)testutil::add_simulated_trials(*s, o);
  procedures::RepeatabilityOptions ro;
  ro.imu_serial = "SN-1000";
  ro.convergence = false;
  for (auto _ : state) {
    auto r = procedures::build_repeatability(*s, ro);
    auto html = procedures::render_html(*r);
    benchmark::DoNotOptimize(html.size());
  }
  std::filesystem::remove(path);
}
BENCHMARK(BM_Report1000Trials)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
