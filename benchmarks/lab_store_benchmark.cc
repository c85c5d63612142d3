// The lab store (PostgreSQL) against a server given by RATEBENCH_PG_URI
// (a maintenance database such as postgresql://postgres@127.0.0.1:PORT/postgres;
// tests/tools/pg_server.sh start DIR starts one). Skipped without it.
//   BM_LabSyncIngest:        samples/s through db sync (2 kHz, 7 columns, binary COPY)
//   BM_LabReport1000Trials:  a repeatability report over 1,000 trials read from the lab store
//   BM_LabListTrials100k:    db list trials --imu SN on a lab store of 100,000 trials
//   BM_LabSyncMemory:        peak resident size of `ratebench db sync` of one large trial

#include <benchmark/benchmark.h>
#include <libpq-fe.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include "ratebench/db/store.h"
#include "ratebench/db/sync.h"
#include "ratebench/procedures/repeatability.h"
#include "ratebench/testutil/sim_trials.h"

extern char** environ;

namespace {

using namespace ratebench;
using log::Column;

const char* server() { return std::getenv("RATEBENCH_PG_URI"); }

bool sql(const std::string& uri, const std::string& statement) {
  PGconn* c = PQconnectdb(uri.c_str());
  PGresult* r = PQexec(c, statement.c_str());
  const bool ok = PQresultStatus(r) == PGRES_COMMAND_OK || PQresultStatus(r) == PGRES_TUPLES_OK;
  PQclear(r);
  PQfinish(c);
  return ok;
}

// A fresh database on the server; its URI.
std::string fresh_db(const std::string& name) {
  const std::string s = server();
  sql(s, "DROP DATABASE IF EXISTS " + name + " WITH (FORCE)");
  sql(s, "CREATE DATABASE " + name);
  return s.substr(0, s.rfind('/') + 1) + name;
}

std::string temp_db(const char* name) {
  const auto p = std::filesystem::temp_directory_path() / (std::string(name) + std::to_string(getpid()) + ".sqlite");
  std::filesystem::remove(p);
  return p.string();
}
void remove_db(const std::string& path) {
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path + suffix);
}

// One trial of `seconds` at 2 kHz, 7 columns, in a bench store.
void record(const std::string& path, double seconds) {
  auto s = db::Store::open(path);
  const int64_t imu = *s->imu("SN-BENCH");
  db::RunInfo r;
  r.procedure_name = "bench";
  r.imu_id = imu;
  db::TrialInfo t;
  t.run_id = *s->begin_run(r);
  t.imu_id = imu;
  const int64_t trial = *s->begin_trial(t);
  const std::vector<Column> cols = {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az};
  auto w = s->open_stream(trial, "imu", cols, 2000.0, 1.0, 64);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  const auto total = static_cast<size_t>(seconds * 2000.0);
  for (size_t done = 0; done < total; done += 8192) {
    log::LogData d;
    for (size_t i = done; i < std::min(total, done + 8192); ++i) {
      d[Column::t].push_back(static_cast<double>(i) / 2000.0);
      for (size_t c = 1; c <= 6; ++c) d.values[c].push_back(n(rng));
    }
    (void)w->append(d);
  }
  (void)w->flush();
  (void)s->end_trial(trial, "complete");
}

void BM_LabSyncIngest(benchmark::State& state) {
  if (!server()) return state.SkipWithError("RATEBENCH_PG_URI not set");
  const std::string local = temp_db("labsync");
  record(local, 600.0);  // 1.2 M samples
  int64_t samples = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const std::string uri = fresh_db("bench_ingest");
    (void)db::Store::open(uri);  // the schema, outside the timing
    state.ResumeTiming();
    auto r = db::sync_to_lab(local, uri);
    if (!r) return state.SkipWithError(r.error().message.c_str());
    samples += r->samples_sent;
  }
  state.counters["samples/s"] = benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kIsRate);
  remove_db(local);
}
BENCHMARK(BM_LabSyncIngest)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void BM_LabReport1000Trials(benchmark::State& state) {
  if (!server()) return state.SkipWithError("RATEBENCH_PG_URI not set");
  const std::string local = temp_db("labreport");
  {
    auto s = db::Store::open(local);
    testutil::SimTrialsOptions o;
    o.serial = "SN-1000";
    o.trials = 1000;
    o.seconds = 180.0;
    o.rate_hz = 10.0;
    (void)testutil::add_simulated_trials(*s, o);
  }
  const std::string uri = fresh_db("bench_report");
  (void)db::sync_to_lab(local, uri);
  auto lab = db::Store::open(uri);
  procedures::RepeatabilityOptions ro;
  ro.imu_serial = "SN-1000";
  ro.convergence = false;
  for (auto _ : state) {
    auto r = procedures::build_repeatability(*lab, ro);
    if (!r) return state.SkipWithError(r.error().message.c_str());
    auto html = procedures::render_html(*r);
    benchmark::DoNotOptimize(html.size());
  }
  remove_db(local);
}
BENCHMARK(BM_LabReport1000Trials)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void BM_LabListTrials100k(benchmark::State& state) {
  if (!server()) return state.SkipWithError("RATEBENCH_PG_URI not set");
  const std::string uri = fresh_db("bench_list");
  (void)db::Store::open(uri);
  // 100,000 trials of 1,000 IMUs on 10 benches, each with a stream of 60
  // one-second chunks (summaries only matter here: 8-byte data).
  const bool ok = sql(uri,
                      "INSERT INTO benches(name, created_utc) SELECT 'bench-' || b, 'x' FROM generate_series(1, 10) b;"
                      "INSERT INTO imus(serial) SELECT 'SN' || lpad(i::text, 4, '0') FROM generate_series(1, 1000) i;"
                      "INSERT INTO runs(uuid, local_id, bench_id, imu_id, procedure_name, started_utc, writer_pid, "
                      "writer_host) SELECT gen_random_uuid(), r, 1 + r % 10, 1 + r % 1000, 'turn-on', 'x', 1, 'h' "
                      "FROM generate_series(1, 100000) r;"
                      "INSERT INTO trials(uuid, local_id, run_id, imu_id, seq, power_on_utc, state) "
                      "SELECT gen_random_uuid(), r, r, 1 + r % 1000, 1, to_char(timestamp '2026-01-01' + r * "
                      "interval '5 minutes', 'YYYY-MM-DD\"T\"HH24:MI:SS\"Z\"'), 'complete' FROM generate_series(1, "
                      "100000) r;"
                      "INSERT INTO streams(trial_id, local_id, kind, columns, rate_hz, month) "
                      "SELECT id, 1, 'imu', 't', 1, '2026-01-01' FROM trials;"
                      "SELECT ratebench_month_partition(min(id)) FROM streams;"
                      "INSERT INTO chunks(stream_id, seq, month, t0_s, t1_s, n, data, sums) "
                      "SELECT s.id, k, '2026-01-01', k, k + 0.999, 1, '\\x0000000000000000', "
                      "'\\x00000000000000000000000000000000' FROM streams s, generate_series(0, 59) k;"
                      "ANALYZE");
  if (!ok) return state.SkipWithError("populating the lab store failed");
  auto lab = db::Store::open(uri);
  for (auto _ : state) {
    auto t = lab->trials("SN0042");
    if (!t || t->size() != 100) return state.SkipWithError("expected 100 trials of SN0042");
    benchmark::DoNotOptimize(t->size());
  }
}
BENCHMARK(BM_LabListTrials100k)->Unit(benchmark::kMillisecond)->Iterations(20)->UseRealTime();

// RATEBENCH_SYNC_MEMORY_S: the trial's length in seconds at 2 kHz (7
// columns: 112 kB/s stored; 3 GB is 7.5 h). Default 1 h (400 MB).
void BM_LabSyncMemory(benchmark::State& state) {
  if (!server()) return state.SkipWithError("RATEBENCH_PG_URI not set");
  const char* env = std::getenv("RATEBENCH_SYNC_MEMORY_S");
  const double seconds = env ? std::atof(env) : 3600.0;
  const std::string local = temp_db("labmem");
  record(local, seconds);
  for (auto _ : state) {
    const std::string uri = fresh_db("bench_memory");
    std::vector<std::string> args = {RATEBENCH_BIN, "db", "sync", "--from", local, "--to", uri};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    posix_spawn(&pid, RATEBENCH_BIN, nullptr, nullptr, argv.data(), environ);
    int status = 0;
    rusage ru{};
    wait4(pid, &status, 0, &ru);
    state.counters["peak_rss_MB"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
    state.counters["stored_MB"] = static_cast<double>(std::filesystem::file_size(local)) / 1e6;
  }
  remove_db(local);
}
BENCHMARK(BM_LabSyncMemory)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace
