// The lab store on a real PostgreSQL server (tests/tools/pg_server.sh, started
// once for these tests by the ctest fixture lab_pg; one database per test).
// Bench stores are written through the SQLite store's own API with sample
// bit patterns drawn at random (NaNs with payloads, -0, subnormals), so
// "exact" means every byte, not every value to a tolerance.

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <libpq-fe.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>

#include "../db/src/schema.h"  // the released SQLite steps, for a store as benches have it today
#include "ratebench/db/store.h"
#include "ratebench/db/sync.h"
#include "ratebench/procedures/repeatability.h"
#include "ratebench/testutil/sim_trials.h"
#include "ratebench/testutil/testutil.h"

extern char** environ;

namespace ratebench {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  std::string out = s.str();
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// postgresql://postgres@127.0.0.1:PORT/postgres -> .../NAME
std::string with_db(const std::string& uri, const std::string& name) {
  return uri.substr(0, uri.rfind('/') + 1) + name;
}

// One statement over libpq; its single value as text ("" for none).
std::string scalar(const std::string& uri, const std::string& sql) {
  PGconn* c = PQconnectdb(uri.c_str());
  EXPECT_EQ(PQstatus(c), CONNECTION_OK) << PQerrorMessage(c);
  PGresult* r = PQexec(c, sql.c_str());
  EXPECT_TRUE(PQresultStatus(r) == PGRES_TUPLES_OK || PQresultStatus(r) == PGRES_COMMAND_OK)
      << sql << ": " << PQerrorMessage(c);
  std::string out = PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) > 0 ? PQgetvalue(r, 0, 0) : "";
  PQclear(r);
  PQfinish(c);
  return out;
}
int64_t count(const std::string& uri, const std::string& table) {
  return std::stoll(scalar(uri, "SELECT count(*) FROM " + table));
}

// A fresh database of its own for each test, on the shared server.
std::string fresh_db(const std::string& server, const std::string& name) {
  scalar(server, "DROP DATABASE IF EXISTS " + name + " WITH (FORCE)");
  scalar(server, "CREATE DATABASE " + name);
  return with_db(server, name);
}

std::string shared_server() { return read_file(std::string(RATEBENCH_PG_DIR) + "/uri"); }

// Runs `ratebench ARGS...` with its output in `out`; returns the pid.
pid_t spawn_ratebench(const std::vector<std::string>& args, const std::string& out) {
  std::vector<std::string> all = {RATEBENCH_BIN};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  EXPECT_EQ(posix_spawn(&pid, RATEBENCH_BIN, &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}
int wait_exit(pid_t pid) {
  int status = 0;
  EXPECT_EQ(waitpid(pid, &status, 0), pid);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}
int run_ratebench(const std::vector<std::string>& args, const std::string& out) {
  return wait_exit(spawn_ratebench(args, out));
}

struct BenchStoreOptions {
  std::string bench = "bench-A", serial = "SN1234";
  int trials = 3;
  double seconds = 20.0, rate_hz = 200.0;
  uint64_t seed = 1;
  std::string first_month = "2026-11";  // the first trial's power-on month (the others' 2026-12)
};

// A bench's store as the runner leaves it: a run per store, trials (one in
// another month, for the partitions), steps, IMU streams with record
// labels, measurements (one undetermined: NULL value) and events.
void make_bench_store(const std::string& path, const BenchStoreOptions& o) {
  auto s = db::Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  const int64_t bench = *s->bench(o.bench, "name: " + o.bench + "\n");
  const int64_t imu = *s->imu(o.serial, "model-X");
  db::RunInfo ri;
  ri.procedure_name = "turn-on";
  ri.procedure_text = "steps: []\n";
  ri.bench_id = bench;
  ri.imu_id = imu;
  const int64_t run = *s->begin_run(ri);
  ASSERT_TRUE(s->add_instrument(bench, {"table", "T-1", "42", "1.0", "device"}, run));
  std::mt19937_64 rng(o.seed);
  const std::vector<log::Column> cols = {log::Column::t,  log::Column::gx,     log::Column::gy,
                                         log::Column::gz, log::Column::ax,     log::Column::ay,
                                         log::Column::az, log::Column::temp_c, log::Column::pos};
  for (int k = 0; k < o.trials; ++k) {
    db::TrialInfo ti;
    ti.run_id = run;
    ti.imu_id = imu;
    ti.seq = k + 1;
    char when[48];
    std::snprintf(when, sizeof when, "%s-%02dT08:%02d:00Z", k == 0 ? o.first_month.c_str() : "2026-12", 1 + k,
                  static_cast<int>(o.seed));
    ti.power_on_utc = when;
    ti.source = "live";
    const int64_t trial = *s->begin_trial(ti);
    const int64_t step = *s->add_step(run, trial, k + 1, "record 20 s as \"before\"", "record");
    auto w = s->open_stream(trial, "imu", cols, o.rate_hz);
    ASSERT_TRUE(w) << w.error().message;
    log::LogData d;
    const auto n = static_cast<size_t>(o.seconds * o.rate_hz);
    for (size_t i = 0; i < n; ++i) {
      d[log::Column::t].push_back(static_cast<double>(i) / o.rate_hz);
      for (auto c : {log::Column::gx, log::Column::gy, log::Column::gz, log::Column::ax, log::Column::ay,
                     log::Column::az, log::Column::temp_c}) {
        d[c].push_back(std::bit_cast<double>(rng()));  // any bit pattern: NaN payloads, subnormals, -0
      }
      d.pos.push_back(d.intern_label(i < n / 2 ? "before" : "after"));
    }
    d[log::Column::gx][0] = -0.0;
    ASSERT_TRUE(w->append(d));
    ASSERT_TRUE(w->flush());
    db::Measurement m;
    m.trial_id = trial;
    m.step_id = step;
    m.name = "rotation.gyro_bias_x";
    m.value = 0.1 * (k + 1) + 1e-17;
    m.unit = "deg/h";
    m.sigma = 0.01;
    m.estimator = "rotation";
    ASSERT_TRUE(s->add_measurement(m));
    m.name = "allan.bias_instability_x";
    m.value = std::nan("");
    m.sigma.reset();
    m.verdict = "UNRESOLVED";
    m.upper_bound = 0.02;
    m.reason = "below its own uncertainty";
    ASSERT_TRUE(s->add_measurement(m));
    ASSERT_TRUE(s->add_event(run, trial, "operator", "trial " + std::to_string(k + 1)));
    ASSERT_TRUE(s->end_step(step, "done"));
    ASSERT_TRUE(s->end_trial(trial, "complete"));
  }
  ASSERT_TRUE(s->end_run(run, "pass"));
}

// The trial's samples as bytes: every column, in chunk order, and its labels.
std::string trial_bytes(db::Store& s, int64_t trial) {
  std::string out;
  Status st = s.for_each_chunk(trial, [&](const log::LogHeader&, const log::LogData& d) {
    for (const auto& v : d.values) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
    for (int32_t p : d.pos) out += d.pos_label(static_cast<size_t>(p == -1 ? 0 : p));
    return Status::success();
  });
  EXPECT_TRUE(st) << st.error().message;
  return out;
}

// Every trial of the bench store is in the lab store, by UUID, with the same
// bytes, measurements and bench.
void expect_in_lab(const std::string& local_path, db::Store& lab) {
  auto local = db::Store::open(local_path);
  ASSERT_TRUE(local);
  auto lt = local->trials();
  auto rt = lab.trials();
  ASSERT_TRUE(lt && rt);
  std::map<std::string, db::TrialRow> by_uuid;
  for (const auto& t : *rt) by_uuid[t.uuid] = t;
  for (const auto& t : *lt) {
    ASSERT_TRUE(by_uuid.count(t.uuid)) << "trial " << t.uuid << " missing";
    const db::TrialRow& r = by_uuid[t.uuid];
    EXPECT_EQ(r.bench_name, t.bench_name);
    EXPECT_EQ(r.samples, t.samples);
    EXPECT_EQ(r.duration_s, t.duration_s);
    EXPECT_EQ(r.state, t.state);
    const std::string a = trial_bytes(*local, t.id), b = trial_bytes(lab, r.id);
    EXPECT_EQ(a.size(), b.size());
    EXPECT_TRUE(a == b) << "trial " << t.uuid << ": samples differ";
    auto lm = local->measurements(t.id);
    auto rm = lab.measurements(r.id);
    ASSERT_TRUE(lm && rm);
    ASSERT_EQ(lm->size(), rm->size());
    for (size_t i = 0; i < lm->size(); ++i) {
      EXPECT_EQ((*lm)[i].name, (*rm)[i].name);
      EXPECT_EQ(std::isnan((*lm)[i].value), std::isnan((*rm)[i].value));
      if (!std::isnan((*lm)[i].value)) {
        EXPECT_EQ(std::bit_cast<uint64_t>((*lm)[i].value), std::bit_cast<uint64_t>((*rm)[i].value));
      }
      EXPECT_EQ((*lm)[i].sigma, (*rm)[i].sigma);
      EXPECT_EQ((*lm)[i].upper_bound, (*rm)[i].upper_bound);
      EXPECT_EQ((*lm)[i].verdict, (*rm)[i].verdict);
      EXPECT_EQ((*lm)[i].step_id.has_value(), (*rm)[i].step_id.has_value());
    }
  }
}

std::map<std::string, int64_t> row_counts(const std::string& uri) {
  std::map<std::string, int64_t> out;
  for (const char* t : {"benches", "imus", "runs", "instruments", "trials", "steps", "streams", "stream_labels",
                        "chunks", "measurements", "events"})
    out[t] = count(uri, t);
  return out;
}

TEST(LabStore, SyncIsExactAndASecondSyncAddsNothing) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  make_bench_store(local, {});
  const std::string uri = fresh_db(shared_server(), "lab_exact");
  auto r = db::sync_to_lab(local, uri);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->trials, 3);
  EXPECT_EQ(r->samples_sent, 3 * 4000);
  EXPECT_EQ(r->measurements_sent, 6);
  EXPECT_EQ(r->trials_synced.size(), 3u);
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab) << lab.error().message;
  EXPECT_TRUE(lab->is_lab_store());
  expect_in_lab(local, *lab);
  // Stored as it is locally: the chunk bytes are the samples' (about 1x).
  EXPECT_EQ(scalar(uri, "SELECT sum(length(data)) FROM chunks"), std::to_string(3 * 4000 * (8 * 8 + 4)));
  // The chunks went to their months' partitions, and queries prune to one.
  EXPECT_EQ(count(uri, "chunks_y2026m11"), 20);
  EXPECT_EQ(count(uri, "chunks_y2026m12"), 40);
  EXPECT_EQ(scalar(uri, "SELECT to_regclass('chunks_default') IS NULL"), "t");
  const auto before = row_counts(uri);
  auto again = db::sync_to_lab(local, uri);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again->chunks_sent, 0);
  EXPECT_EQ(again->measurements_sent, 0);
  EXPECT_EQ(again->events_sent, 0);
  EXPECT_EQ(row_counts(uri), before);
  // The lab store takes no live recording: a bench records locally first.
  db::RunInfo ri;
  ri.procedure_name = "x";
  auto run = lab->begin_run(ri);
  ASSERT_FALSE(run);
  EXPECT_NE(run.error().message.find("db sync"), std::string::npos);
}

TEST(LabStore, AStoreOfTheCurrentSchemaIsMigratedAndSynced) {
  testutil::TempDir dir;
  const std::string local = dir.file("v6.sqlite");
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(local.c_str(), &raw), SQLITE_OK);
    for (size_t i = 0; i < 6; ++i)
      ASSERT_EQ(sqlite3_exec(raw, db::kSqliteSteps[i], nullptr, nullptr, nullptr), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw,
                           "PRAGMA user_version=6;"
                           "INSERT INTO benches(name, created_utc) VALUES ('old-bench', 'x');"
                           "INSERT INTO imus(serial) VALUES ('SN9');"
                           "INSERT INTO runs(bench_id, imu_id, procedure_name, started_utc, outcome, writer_pid, "
                           "writer_host) VALUES (1, 1, 'p', '2025-01-01T00:00:00Z', 'pass', 1, 'h');"
                           "INSERT INTO trials(run_id, imu_id, seq, power_on_utc, state) VALUES "
                           "(1, 1, 1, '2025-01-01T00:00:00Z', 'complete');"
                           "INSERT INTO measurements(trial_id, name, value, verdict, created_utc) VALUES "
                           "(1, 'align.yaw_deg', 12.5, 'INFO', 'x');",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(raw);
  }
  const std::string uri = fresh_db(shared_server(), "lab_v6");
  auto r = db::sync_to_lab(local, uri);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->trials, 1);
  EXPECT_EQ(r->measurements_sent, 1);
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab);
  auto t = lab->trials("SN9");
  ASSERT_TRUE(t);
  ASSERT_EQ(t->size(), 1u);
  EXPECT_EQ((*t)[0].bench_name, "old-bench");
  EXPECT_EQ(lab->measurements((*t)[0].id)->at(0).value, 12.5);
}

// The lab store's version 1 as first released: written out by hand before
// the schema was described once (db/src/schema.h). Lab stores made then are
// in use; the schema rendered from the description must be the same one.
constexpr const char* kLabVersion1 = R"sql(
CREATE TABLE benches (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  bench_file TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL
);
CREATE TABLE imus (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  serial TEXT NOT NULL UNIQUE,
  model TEXT NOT NULL DEFAULT ''
);
CREATE TABLE runs (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  uuid UUID NOT NULL UNIQUE,
  local_id BIGINT NOT NULL,
  bench_id BIGINT REFERENCES benches(id),
  imu_id BIGINT REFERENCES imus(id),
  procedure_name TEXT NOT NULL,
  procedure_text TEXT NOT NULL DEFAULT '',
  procedure_sha256 TEXT NOT NULL DEFAULT '',
  bench_file TEXT NOT NULL DEFAULT '',
  software_version TEXT NOT NULL DEFAULT '',
  operator TEXT NOT NULL DEFAULT '',
  started_utc TEXT NOT NULL,
  ended_utc TEXT,
  outcome TEXT NOT NULL DEFAULT 'running'
    CHECK (outcome IN ('running', 'pass', 'fail', 'aborted', 'error', 'complete')),
  abort_reason TEXT NOT NULL DEFAULT '',
  writer_pid BIGINT NOT NULL,
  writer_host TEXT NOT NULL
);
CREATE TABLE instruments (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  run_id BIGINT NOT NULL REFERENCES runs(id),
  local_id BIGINT NOT NULL,
  bench_id BIGINT NOT NULL REFERENCES benches(id),
  role TEXT NOT NULL,
  model TEXT NOT NULL DEFAULT '',
  serial TEXT NOT NULL DEFAULT '',
  firmware TEXT NOT NULL DEFAULT '',
  source TEXT NOT NULL DEFAULT 'device' CHECK (source IN ('device', 'bench file')),
  UNIQUE (run_id, local_id)
);
CREATE TABLE trials (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  uuid UUID NOT NULL UNIQUE,
  local_id BIGINT NOT NULL,
  run_id BIGINT NOT NULL REFERENCES runs(id),
  imu_id BIGINT NOT NULL REFERENCES imus(id),
  seq INTEGER NOT NULL,
  power_on_utc TEXT NOT NULL,
  off_before_s DOUBLE PRECISION,
  warmup_s DOUBLE PRECISION,
  temp_c DOUBLE PRECISION,
  state TEXT NOT NULL DEFAULT 'recording' CHECK (state IN ('recording', 'complete', 'aborted')),
  source TEXT NOT NULL DEFAULT '',
  header_json TEXT NOT NULL DEFAULT '{}',
  simulated INTEGER NOT NULL DEFAULT 0,
  UNIQUE (run_id, local_id)
);
CREATE INDEX trials_imu ON trials(imu_id, power_on_utc);
CREATE TABLE steps (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  run_id BIGINT NOT NULL REFERENCES runs(id),
  local_id BIGINT NOT NULL,
  trial_id BIGINT REFERENCES trials(id),
  seq INTEGER NOT NULL,
  name TEXT NOT NULL,
  kind TEXT NOT NULL,
  started_utc TEXT NOT NULL,
  ended_utc TEXT,
  outcome TEXT NOT NULL DEFAULT 'running',
  detail_json TEXT NOT NULL DEFAULT '',
  UNIQUE (run_id, local_id)
);
CREATE TABLE streams (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  trial_id BIGINT NOT NULL REFERENCES trials(id),
  local_id BIGINT NOT NULL,
  kind TEXT NOT NULL CHECK (kind IN ('imu', 'level', 'table', 'log')),
  columns TEXT NOT NULL,
  rate_hz DOUBLE PRECISION NOT NULL,
  month DATE NOT NULL,  -- the trial's power-on month: its chunks' partition
  UNIQUE (trial_id, local_id)
);
CREATE TABLE stream_labels (
  stream_id BIGINT NOT NULL REFERENCES streams(id),
  idx INTEGER NOT NULL,
  label TEXT NOT NULL,
  PRIMARY KEY (stream_id, idx)
);
-- Billions of samples: one partition per month of power-on (created by
-- db sync as needed, chunks_yYYYYmMM), so old months can be detached,
-- archived or moved to other tablespaces without touching new ones.
CREATE TABLE chunks (
  stream_id BIGINT NOT NULL REFERENCES streams(id),
  seq BIGINT NOT NULL,
  month DATE NOT NULL,
  t0_s DOUBLE PRECISION NOT NULL,
  t1_s DOUBLE PRECISION NOT NULL,
  n BIGINT NOT NULL,
  data BYTEA NOT NULL,
  sums BYTEA NOT NULL,
  PRIMARY KEY (stream_id, seq, month)
) PARTITION BY RANGE (month);
ALTER TABLE chunks ALTER COLUMN data SET STORAGE EXTERNAL;
CREATE TABLE chunks_default PARTITION OF chunks DEFAULT;
CREATE TABLE measurements (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  trial_id BIGINT NOT NULL REFERENCES trials(id),
  local_id BIGINT NOT NULL,
  step_id BIGINT REFERENCES steps(id),
  name TEXT NOT NULL,
  value DOUBLE PRECISION CHECK (value IS NOT NULL OR verdict = 'FAIL' OR upper_bound IS NOT NULL),
  unit TEXT NOT NULL DEFAULT '',
  sigma DOUBLE PRECISION,
  lo DOUBLE PRECISION,
  hi DOUBLE PRECISION,
  verdict TEXT NOT NULL DEFAULT 'INFO' CHECK (verdict IN ('PASS', 'MARGINAL', 'FAIL', 'INFO', 'UNRESOLVED')),
  estimator TEXT NOT NULL DEFAULT '',
  estimator_version TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL,
  reason TEXT NOT NULL DEFAULT '',
  upper_bound DOUBLE PRECISION,
  UNIQUE (trial_id, local_id)
);
CREATE INDEX measurements_trial ON measurements(trial_id, name);
CREATE TABLE events (
  id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  run_id BIGINT NOT NULL REFERENCES runs(id),
  local_id BIGINT NOT NULL,
  trial_id BIGINT REFERENCES trials(id),
  t_utc TEXT NOT NULL,
  kind TEXT NOT NULL,
  message TEXT NOT NULL,
  UNIQUE (run_id, local_id)
);
)sql";

// A database's schema from the catalog: columns (type, nullability,
// default, identity; not their order, which no statement depends on),
// constraints, indexes (not their names), partitioning and column storage.
std::string schema_of(const std::string& uri) {
  return scalar(uri, R"sql(
SELECT string_agg(x, E'\n' ORDER BY x) FROM (
  SELECT 'column ' || table_name || '.' || column_name || ' ' || data_type || ' ' || is_nullable || ' ' ||
         COALESCE(column_default, '-') || ' ' || is_identity || ' ' || COALESCE(identity_generation, '-') AS x
  FROM information_schema.columns WHERE table_schema = 'public' AND table_name <> 'ratebench_schema'
  UNION ALL
  SELECT 'constraint ' || conrelid::regclass::text || ' ' || contype::text || ' ' || pg_get_constraintdef(oid)
  FROM pg_constraint WHERE connamespace = 'public'::regnamespace AND contype <> 'u'
  UNION ALL
  SELECT 'index ' || regexp_replace(indexdef, 'INDEX \S+ ON', 'INDEX ON') FROM pg_indexes
  WHERE schemaname = 'public' AND tablename <> 'ratebench_schema'
  UNION ALL
  SELECT 'partitioned ' || relname || ' ' || pg_get_partkeydef(oid) FROM pg_class WHERE relkind = 'p'
  UNION ALL
  SELECT 'partition ' || c.relname || ' ' || pg_get_expr(c.relpartbound, c.oid) FROM pg_class c WHERE c.relispartition
  UNION ALL
  SELECT 'storage ' || attrelid::regclass::text || '.' || attname || ' ' || attstorage::text FROM pg_attribute
  WHERE attrelid IN (SELECT oid FROM pg_class WHERE relnamespace = 'public'::regnamespace AND relkind IN ('r', 'p')
                     AND relname <> 'ratebench_schema') AND attnum > 0 AND NOT attisdropped) q)sql");
}

TEST(LabStore, TheSchemaRenderedFromTheDescriptionIsTheReleasedVersion1) {
  const std::string released = fresh_db(shared_server(), "lab_schema_v1");
  scalar(released, kLabVersion1);
  const std::string rendered = fresh_db(shared_server(), "lab_schema_now");
  {
    auto lab = db::Store::open(rendered);
    ASSERT_TRUE(lab) << lab.error().message;
    EXPECT_EQ(lab->schema_version(), db::kPgSchemaVersion);
  }
  // A lab store made at version 1 opens as it is (no step runs again; the
  // owner's machinery, not versioned, is added): then the two are the same.
  scalar(released, "CREATE TABLE ratebench_schema (version INTEGER NOT NULL); INSERT INTO ratebench_schema VALUES (1)");
  // Its default partition held a chunk of a month that had none of its own:
  // the machinery moves it to that month's and drops the default (a row
  // there would stop its month from ever being attached).
  scalar(released,
         "INSERT INTO runs(uuid, local_id, procedure_name, started_utc, writer_pid, writer_host) VALUES "
         "(gen_random_uuid(), 1, 'p', '2026-10-02', 1, 'h'); INSERT INTO imus(serial) VALUES ('SN'); "
         "INSERT INTO trials(uuid, local_id, run_id, imu_id, seq, power_on_utc) VALUES (gen_random_uuid(), 1, 1, 1, 1, "
         "'2026-10-02'); INSERT INTO streams(trial_id, local_id, kind, columns, rate_hz, month) VALUES (1, 1, 'imu', "
         "'t', 1, '2026-10-01'); INSERT INTO chunks VALUES (1, 0, '2026-10-01', 0, 1, 1, '\\x00', '\\x00')");
  EXPECT_EQ(count(released, "chunks_default"), 1);
  {
    auto old = db::Store::open(released);
    ASSERT_TRUE(old) << old.error().message;
    EXPECT_EQ(old->schema_version(), db::kPgSchemaVersion);
  }
  EXPECT_EQ(scalar(released, "SELECT to_regclass('chunks_default') IS NULL"), "t");
  EXPECT_EQ(count(released, "chunks_y2026m10"), 1);
  EXPECT_EQ(scalar(released,
                   "SELECT count(*) FROM pg_trigger WHERE tgrelid = 'chunks_y2026m10'::regclass AND "
                   "tgname LIKE 'ratebench_%' AND tgenabled = 'O'"),
            "1");
  scalar(released, "DROP TABLE chunks_y2026m10");
  const std::string want = schema_of(released), got = schema_of(rendered);
  EXPECT_NE(want.find("partitioned chunks RANGE (month)"), std::string::npos) << want;
  EXPECT_NE(want.find("storage chunks.data e"), std::string::npos) << want;
  EXPECT_NE(want.find("column runs.lab_login"), std::string::npos) << want;
  EXPECT_EQ(got, want);
}

TEST(LabStore, FourBenchesSyncAtOnceFromFourProcesses) {
  testutil::TempDir dir;
  const std::string uri = fresh_db(shared_server(), "lab_four");
  std::vector<std::string> stores;
  for (int b = 0; b < 4; ++b) {
    stores.push_back(dir.file("bench" + std::to_string(b) + ".sqlite"));
    BenchStoreOptions o;
    o.bench = "bench-" + std::to_string(b);
    o.serial = b % 2 ? "SN1" : "SN2";
    o.trials = 2;
    o.seconds = 10.0;
    o.seed = static_cast<uint64_t>(10 + b);
    make_bench_store(stores.back(), o);
  }
  // The four upgrade the empty lab store's schema and create its partitions at once.
  std::vector<pid_t> pids;
  for (int b = 0; b < 4; ++b)
    pids.push_back(
        spawn_ratebench({"db", "sync", "--from", stores[b], "--to", uri}, dir.file("out" + std::to_string(b))));
  for (int b = 0; b < 4; ++b) EXPECT_EQ(wait_exit(pids[b]), 0) << read_file(dir.file("out" + std::to_string(b)));
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab);
  EXPECT_EQ(lab->benches()->size(), 4u);
  EXPECT_EQ(lab->imus()->size(), 2u);
  EXPECT_EQ(lab->trials()->size(), 8u);
  EXPECT_EQ(lab->trials("SN1")->size(), 4u);
  for (const auto& s : stores) expect_in_lab(s, *lab);
  EXPECT_EQ(scalar(uri, "SELECT version FROM ratebench_schema"), "1");
  EXPECT_EQ(count(uri, "ratebench_schema"), 1);
}

// A server of its own, stopped while a sync is between two chunks of a
// stream, then restarted.
class PrivateServer {
 public:
  PrivateServer() : dir_(dir_holder_.file("pg")) {
    EXPECT_EQ(
        std::system(
            ("'" + std::string(RATEBENCH_PG_SCRIPT) + "' start '" + dir_ + "' " + std::to_string(getpid())).c_str()),
        0);
    uri_ = read_file(dir_ + "/uri");
  }
  ~PrivateServer() { (void)std::system(("'" + std::string(RATEBENCH_PG_SCRIPT) + "' stop '" + dir_ + "'").c_str()); }
  int ctl(const char* what) {
    return std::system(("'" + std::string(RATEBENCH_PG_SCRIPT) + "' " + what + " '" + dir_ + "'").c_str());
  }
  const std::string& uri() const { return uri_; }

 private:
  testutil::TempDir dir_holder_;
  std::string dir_, uri_;
};

TEST(LabStore, TheServerStoppedMidSyncThenRestartedResumesWithNothingLostOrTwice) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  BenchStoreOptions o;
  o.trials = 1;
  o.seconds = 600.0;
  o.rate_hz = 20.0;
  make_bench_store(local, o);  // 600 chunks of 20 samples
  PrivateServer pg;
  const std::string uri = pg.uri();
  ASSERT_TRUE(db::Store::open(uri));  // the schema
  // Chunk 300 of the stream waits on a lock the test holds: the sync has
  // committed chunks 0-255 (chunks_per_commit) and is inside the next COPY.
  scalar(uri,
         "CREATE FUNCTION hold() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN "
         "IF NEW.seq = 300 THEN PERFORM pg_advisory_lock_shared(4242); END IF; RETURN NEW; END $$;"
         "CREATE TABLE chunks_y2026m11 PARTITION OF chunks FOR VALUES FROM ('2026-11-01') TO ('2026-12-01');"
         "CREATE TRIGGER hold BEFORE INSERT ON chunks_y2026m11 FOR EACH ROW EXECUTE FUNCTION hold()");
  PGconn* holder = PQconnectdb(uri.c_str());
  ASSERT_EQ(PQstatus(holder), CONNECTION_OK);
  PQclear(PQexec(holder, "SELECT pg_advisory_lock(4242)"));
  const pid_t sync = spawn_ratebench({"db", "sync", "--from", local, "--to", uri}, dir.file("out1"));
  // Wait (on the server's own lock table, no timer) until the sync is blocked there.
  for (;;) {
    PGresult* r = PQexec(holder, "SELECT count(*) FROM pg_locks WHERE locktype = 'advisory' AND NOT granted");
    const bool waiting = std::string(PQgetvalue(r, 0, 0)) != "0";
    PQclear(r);
    if (waiting) break;
    int status = 0;
    ASSERT_EQ(waitpid(sync, &status, WNOHANG), 0) << "the sync ended before it reached chunk 300";
  }
  // Still holding the lock (letting go would let the sync run on): an
  // immediate shutdown, and the open COPY is lost.
  ASSERT_EQ(pg.ctl("pause"), 0);
  PQfinish(holder);
  EXPECT_EQ(wait_exit(sync), 3) << read_file(dir.file("out1"));
  EXPECT_NE(read_file(dir.file("out1")).find("ratebench: "), std::string::npos);
  ASSERT_EQ(pg.ctl("resume"), 0);
  EXPECT_EQ(count(uri, "chunks"), 256);  // what was committed survived
  EXPECT_EQ(count(uri, "measurements"), 0);
  // Cut short: the trial is not complete in the lab store, so no report uses it yet.
  EXPECT_EQ(scalar(uri, "SELECT string_agg(state, ',') FROM trials"), "recording");
  scalar(uri, "DROP TRIGGER hold ON chunks_y2026m11");
  EXPECT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", uri}, dir.file("out2")), 0)
      << read_file(dir.file("out2"));
  EXPECT_NE(read_file(dir.file("out2")).find("sent 6880 samples (344 chunks)"), std::string::npos)
      << read_file(dir.file("out2"));
  EXPECT_EQ(count(uri, "chunks"), 600);
  EXPECT_EQ(count(uri, "(SELECT DISTINCT stream_id, seq FROM chunks) c"), 600);
  EXPECT_EQ(count(uri, "measurements"), 2);
  EXPECT_EQ(scalar(uri, "SELECT string_agg(state, ',') FROM trials"), "complete");
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab);
  expect_in_lab(local, *lab);
}

TEST(LabStore, BadUrisAndRefusedLoginsExitWithAClearMessageAndNoPassword) {
  testutil::TempDir dir;
  const std::string server = shared_server();
  const std::string port = server.substr(server.rfind(':') + 1, server.rfind('/') - server.rfind(':') - 1);
  const std::string secret = "hunter2-secret";
  struct Case {
    std::string uri;
    int exit;
    std::string says;
  };
  const std::vector<Case> cases = {
      {"postgresql://bench@127.0.0.1:" + port + "/postgres", 2, "no password supplied"},
      {"postgresql://bench:wrong-" + secret + "@127.0.0.1:" + port + "/postgres", 2, "password authentication failed"},
      {"postgresql://bench:" + secret + "%zz@127.0.0.1:" + port + "/postgres", 2, "not a PostgreSQL connection"},
      {"postgresql://127.0.0.1:" + port + "/postgres?sslmode=bogus&password=" + secret, 2, "sslmode"},
      {"postgresql://postgres:" + secret + "@127.0.0.1:1/postgres", 3, "cannot connect"},
      {"service=no-such-service", 2, "no-such-service"},
      // Not taken for a file path (whose error would echo it): libpq's, in any case or as keywords.
      {"user=bench password=" + secret + " host=127.0.0.1 port=1 dbname=x", 3, "cannot connect"},
      {"PostgreSQL://bench:" + secret + "@127.0.0.1:1/x", 2, "not a PostgreSQL connection"},  // libpq: lowercase
      {"postgresql:/bench:" + secret + "@127.0.0.1/x", 2, "not a PostgreSQL connection"},
      // An unencoded / in the password: libpq would take what follows it for the port and the database.
      {"postgresql://bench:31337/" + secret + "@127.0.0.1:" + port + "/postgres", 2, "percent-encode"},
      {"postgresql://bench:31337@" + secret + "@127.0.0.1:" + port + "/postgres", 2, "percent-encode"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string out = dir.file("out" + std::to_string(i));
    const std::string& uri = cases[i].uri;
    const int code = run_ratebench({"db", "list", "trials", "--db", uri}, out);
    const std::string text = read_file(out);
    EXPECT_EQ(code, cases[i].exit) << uri << ": " << text;
    EXPECT_NE(text.find(cases[i].says), std::string::npos) << text;
    EXPECT_EQ(text.find(secret), std::string::npos) << "the password was printed: " << text;
    EXPECT_EQ(text.find("31337"), std::string::npos) << "a part of the password was printed: " << text;
  }
  // Locations that are not taken for the lab store (a SQLite path, then),
  // on every command that takes one: whatever the error, no password.
  const std::string url = "bench:" + secret + "@127.0.0.1:1/x";
  const std::vector<std::vector<std::string>> misplaced = {
      {"db", "sync", "--from", "postgresql://" + url, "--to", "service=no-such-service"},
      {"report", "repeatability", "--db", "jdbc:postgresql://" + url, "--imu", "SN1"},
      {"db", "list", "trials", "--db", "pgsql://" + url},
      {"db", "list", "trials", "--db", " postgresql://" + url},
      {"db", "export", "--db", "pgsql://" + url, "--trial", "1", "-o", dir.file("x.csv")},
      {"analyze", "allan", "--db", "pgsql://" + url, "--trial", "1"},
      // A URI CLI11 refuses (an extra argument), its password holding a space.
      {"db", "list", "runs", "--db", dir.file("b.sqlite"), "postgresql://bench:Zebra " + secret + "@h/p"},
      // The same password split by the shell: the second half alone says nothing of a password.
      {"db", "list", "runs", "--db", "postgresql://bench:Zebra", secret + "@127.0.0.1/postgres"},
      {"db", "list", "runs", "--db", "host=h", "password=Zebra", secret},
  };
  for (size_t i = 0; i < misplaced.size(); ++i) {
    const std::string out = dir.file("misplaced" + std::to_string(i));
    const int code = run_ratebench(misplaced[i], out);
    const std::string text = read_file(out);
    EXPECT_EQ(code, 2) << misplaced[i][0] << " " << misplaced[i][1] << ": " << text;
    EXPECT_EQ(text.find(secret), std::string::npos) << "the password was printed: " << text;
    EXPECT_TRUE(text.find("***") != std::string::npos || text.find("not repeated") != std::string::npos) << text;
  }
  // Every form of password libpq takes, masked (and a path with a colon and an @ left as it is).
  const std::vector<std::pair<std::string, std::string>> redacted = {
      {"host=h password = 'a b c' dbname=d", "host=h password = *** dbname=d"},
      {"x: postgresql://u:p@h:5/d?PassWord=q&sslmode=require y",
       "x: postgresql://u:***@h:5/d?PassWord=***&sslmode=require y"},
      {"postgresql://u@h/d and /tmp/a:b@c", "postgresql://u@h/d and /tmp/a:b@c"},
      {"jdbc:postgresql://u:pa/SeCrEt@h/db", "jdbc:postgresql://u:***@h/db"},
      {"Password=\"SeCrEt\" host=h", "Password=*** host=h"},
      {"Password='it\\'s SeCrEt' host=h", "Password=*** host=h"},
      {"password=\tSeCrEt host=h", "password=\t*** host=h"},
      // libpq percent-decodes a URI query's keys: an encoded one is a password too.
      {"postgresql://h/d?pass%77ord=SeCrEt&sslmode=require", "postgresql://h/d?pass%77ord=***&sslmode=require"},
      {"postgresql://h/d?%70%41SSWORD=SeCrEt", "postgresql://h/d?%70%41SSWORD=***"},
      {"postgresql://h/d?password=a&password=b", "postgresql://h/d?password=***&password=***"},
      // libpq takes a URI password with a space, a quote or an unencoded / or @, and a
      // keyword value with \ escapes: all masked whole.
      {"not expected: postgresql://bench:Zebra 99@h/p", "not expected: postgresql://bench:***@h/p"},
      {"postgresql://bench:Ze'b\"ra@h/p x", "postgresql://bench:***@h/p x"},
      {"postgresql://bench:Zebra99/q9x@127.0.0.1:5/d", "postgresql://bench:***@127.0.0.1:5/d"},
      {"host=h password=Zebra\\ 99 dbname=d", "host=h password=*** dbname=d"},
  };
  for (const auto& [in, want] : redacted) EXPECT_EQ(db::redact_secrets(in), want);
  // The right password, from PGPASSFILE, logs in: the role bench syncs
  // into a database of its own.
  scalar(server, "DROP DATABASE IF EXISTS lab_auth WITH (FORCE)");
  scalar(server, "CREATE DATABASE lab_auth OWNER bench");
  const std::string local = dir.file("bench.sqlite");
  BenchStoreOptions small;
  small.trials = 1;
  small.seconds = 2.0;
  make_bench_store(local, small);
  const std::string pass = dir.file("pgpass");
  {
    std::ofstream f(pass);
    f << "127.0.0.1:" << port << ":*:bench:" << secret << "\n";
  }
  ASSERT_EQ(chmod(pass.c_str(), 0600), 0);
  setenv("PGPASSFILE", pass.c_str(), 1);
  const int code = run_ratebench(
      {"db", "sync", "--from", local, "--to", "postgresql://bench@127.0.0.1:" + port + "/lab_auth"}, dir.file("ok"));
  unsetenv("PGPASSFILE");
  EXPECT_EQ(code, 0) << read_file(dir.file("ok"));
  EXPECT_EQ(read_file(dir.file("ok")).find(secret), std::string::npos);
}

TEST(LabStore, TheRepeatabilityReportOverTheLabStoreEqualsTheOneOverTheMergedBenchStores) {
  testutil::TempDir dir;
  // Two benches' trials of one IMU, and the same trials in one store.
  const std::string a = dir.file("a.sqlite"), b = dir.file("b.sqlite"), merged = dir.file("m.sqlite");
  auto fill = [](const std::string& path, const std::string& bench, uint64_t seed, int first_hour) {
    auto s = db::Store::open(path);
    ASSERT_TRUE(s);
    testutil::SimTrialsOptions o;
    o.serial = "SN1234";
    o.trials = 3;
    o.seconds = 60.0;
    o.seed = seed;
    ASSERT_TRUE(testutil::add_simulated_trials(*s, o));
    const int64_t bench_id = *s->bench(bench, "");
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
    // The runs of this call are this bench's, their turn-ons at their own hours.
    const std::string sql =
        "UPDATE runs SET bench_id = " + std::to_string(bench_id) +
        " WHERE bench_id IS NULL; UPDATE trials SET power_on_utc = printf("
        "'2026-12-01T%02d:00:00Z', " +
        std::to_string(first_hour) +
        " + seq) WHERE run_id IN (SELECT id FROM runs WHERE bench_id = " + std::to_string(bench_id) + ")";
    ASSERT_EQ(sqlite3_exec(raw, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(raw);
  };
  fill(a, "bench-A", 1, 0);
  fill(b, "bench-B", 2, 10);
  fill(merged, "bench-A", 1, 0);
  fill(merged, "bench-B", 2, 10);
  const std::string uri = fresh_db(shared_server(), "lab_report");
  ASSERT_TRUE(db::sync_to_lab(a, uri));
  ASSERT_TRUE(db::sync_to_lab(b, uri));
  auto lab = db::Store::open(uri);
  auto local = db::Store::open(merged);
  ASSERT_TRUE(lab && local);
  procedures::RepeatabilityOptions o;
  o.imu_serial = "SN1234";
  o.skip_s = 5.0;
  auto rl = procedures::build_repeatability(*lab, o);
  auto rm = procedures::build_repeatability(*local, o);
  ASSERT_TRUE(rl) << rl.error().message;
  ASSERT_TRUE(rm) << rm.error().message;
  ASSERT_EQ(rl->trials.size(), 6u);
  // Each trial names its bench.
  EXPECT_EQ(rl->provenance.front().bench_name, "bench-A");
  EXPECT_EQ(rl->provenance.back().bench_name, "bench-B");
  rl->generated_utc = rm->generated_utc;
  nlohmann::json jl = nlohmann::json::parse(procedures::render_json(*rl));
  nlohmann::json jm = nlohmann::json::parse(procedures::render_json(*rm));
  jl.erase("store");
  jm.erase("store");
  // The lab store names the login that delivered each trial's run; a bench's own store has none.
  for (auto& p : jl["trial_provenance"]) {
    EXPECT_FALSE(p.value("lab_login", "").empty()) << p.dump();
    p.erase("lab_login");
  }
  EXPECT_EQ(jl.dump(), jm.dump());
  // db export and analyze read the lab store as they read a bench's file.
  for (const auto& [db, name] : {std::pair{uri, "lab"}, std::pair{merged, "local"}}) {
    EXPECT_EQ(run_ratebench({"db", "export", "--db", db, "--trial", "4", "--csv", dir.file(std::string(name) + ".csv")},
                            dir.file("log")),
              0)
        << read_file(dir.file("log"));
    EXPECT_EQ(run_ratebench({"analyze", "allan", "--db", db, "--trial", "4", "--json"},
                            dir.file(std::string(name) + ".json")),
              0)
        << read_file(dir.file(std::string(name) + ".json"));
  }
  EXPECT_EQ(read_file(dir.file("lab.csv")), read_file(dir.file("local.csv")));
  EXPECT_GT(read_file(dir.file("lab.csv")).size(), 10000u);
  EXPECT_EQ(read_file(dir.file("lab.json")), read_file(dir.file("local.json")));
  // --bench keeps to one bench's trials.
  lab->restrict_to_bench("bench-B");
  auto only_b = procedures::build_repeatability(*lab, o);
  ASSERT_TRUE(only_b) << only_b.error().message;
  ASSERT_EQ(only_b->trials.size(), 3u);
  for (const auto& t : only_b->trials) EXPECT_EQ(t.bench_name, "bench-B");
  const std::string out = dir.file("r.json");
  EXPECT_EQ(run_ratebench({"report", "repeatability", "--db", uri, "--imu", "SN1234", "--bench", "bench-A", "--skip",
                           "5", "--format", "json", "-o", out},
                          dir.file("log")),
            0)
      << read_file(dir.file("log"));
  EXPECT_EQ(nlohmann::json::parse(read_file(out))["trial_ids"].size(), 3u);
}

TEST(LabStore, ARunWhoseLabServerIsDownCompletesAndSaysWhatIsUnsynced) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  const std::string procedure = std::string(RATEBENCH_SOURCE_DIR) + "/procedures/library/rotation-bias.yaml";
  const std::vector<std::string> run = {"run",   procedure,    "--sim",   "--imu", "SIM-S",
                                        "--db",  local,        "--yes",   "--set", "warmup=2s",
                                        "--set", "static=30s", "--speed", "50",    "--json"};
  // Nothing listens on port 1: every sync attempt is refused.
  auto down = run;
  down.insert(down.end(), {"--sync-to", "postgresql://postgres@127.0.0.1:1/lab"});
  ASSERT_EQ(run_ratebench(down, dir.file("out1")), 0) << read_file(dir.file("out1"));
  const std::string text = read_file(dir.file("out1"));
  const auto j = nlohmann::json::parse(text.substr(text.rfind("\n{") + 1));
  EXPECT_EQ(j["outcome"], "complete");
  EXPECT_EQ(j["sync"]["complete"], false);
  EXPECT_EQ(j["sync"]["unsynced_trials"], j["trials"]);
  EXPECT_GE(j["trials"].get<int>(), 1);
  EXPECT_NE(j["sync"]["error"].get<std::string>().find("cannot connect"), std::string::npos);
  // Later, with the server up, a sync delivers everything.
  const std::string uri = fresh_db(shared_server(), "lab_run");
  ASSERT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", uri}, dir.file("out2")), 0)
      << read_file(dir.file("out2"));
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab);
  expect_in_lab(local, *lab);
  // With the server up, the run's own sync leaves nothing behind.
  auto up = run;
  up.insert(up.end(), {"--sync-to", uri});
  ASSERT_EQ(run_ratebench(up, dir.file("out3")), 0) << read_file(dir.file("out3"));
  const std::string t3 = read_file(dir.file("out3"));
  const auto j3 = nlohmann::json::parse(t3.substr(t3.rfind("\n{") + 1));
  EXPECT_EQ(j3["sync"]["complete"], true) << t3;
  EXPECT_EQ(j3["sync"]["unsynced_trials"], 0);
  expect_in_lab(local, *lab);
  EXPECT_EQ(lab->runs()->size(), 2u);
  EXPECT_EQ(lab->runs()->back().outcome, "complete");
}

// A lab server that takes connections and never answers: a listening
// socket on loopback (the kernel completes the handshakes; nobody reads or
// writes), and the store URI that points at it.
struct HungListener {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  std::string uri;
  HungListener() {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(fd, 16) != 0 ||
        getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      if (fd >= 0) close(fd);
      fd = -1;
      return;
    }
    uri = "postgresql://postgres@127.0.0.1:" + std::to_string(ntohs(a.sin_port)) + "/lab";
  }
  ~HungListener() {
    if (fd >= 0) close(fd);
  }
  HungListener(const HungListener&) = delete;
  HungListener& operator=(const HungListener&) = delete;
};

// A lab server that takes the connection and never answers (hung, or a
// firewall that lets the handshake through): the run's end does not wait
// out libpq's connect timeout; the sync is stopped and says so.
TEST(LabStore, AHungLabServerIsLeftAtTheRunsEndNotWaitedFor) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  make_bench_store(local, {});
  const HungListener hung;
  ASSERT_GE(hung.fd, 0);
  const std::string& uri = hung.uri;
  db::BackgroundSync sync(local, uri, 0, std::chrono::milliseconds(1));
  const auto out = sync.finish();
  EXPECT_FALSE(out.complete);
  EXPECT_TRUE(out.trials_synced.empty());
  EXPECT_NE(out.last_error.find("did not answer"), std::string::npos) << out.last_error;
  EXPECT_NE(out.last_error.find("stopped"), std::string::npos) << out.last_error;
}

// A lab store that has not answered since the run began (its connection
// attempt is older than the grace) is not waited for at the run's end.
TEST(LabStore, ALabServerSilentSinceTheRunBeganIsNotWaitedForAtItsEnd) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  make_bench_store(local, {});
  const HungListener hung;
  ASSERT_GE(hung.fd, 0);
  const std::string& uri = hung.uri;
  // A grace of 0: the attempt the sync began with is past it at once.
  db::BackgroundSync sync(local, uri, 0, std::chrono::milliseconds(1), std::chrono::milliseconds(0));
  const auto out = sync.finish();
  EXPECT_FALSE(out.complete);
  EXPECT_TRUE(out.trials_synced.empty());
  EXPECT_NE(out.last_error.find("did not answer during the run"), std::string::npos) << out.last_error;
}

// The run's sync keeps one connection from the run's start: with a server
// up, the run's end finds it connected and the last pass delivers everything.
TEST(LabStore, TheRunsSyncConnectsAtItsStartAndDeliversAtItsEnd) {
  testutil::TempDir dir;
  const std::string local = dir.file("bench.sqlite");
  make_bench_store(local, {});
  const std::string uri = fresh_db(shared_server(), "lab_bg");
  // A grace no loaded machine runs out of: the pass is what is checked.
  db::BackgroundSync sync(local, uri, 0, std::chrono::milliseconds(1), std::chrono::seconds(60));
  const auto out = sync.finish();
  EXPECT_TRUE(out.complete) << out.last_error;
  EXPECT_TRUE(out.last_error.empty()) << out.last_error;
  auto lab = db::Store::open(uri);
  ASSERT_TRUE(lab);
  expect_in_lab(local, *lab);
  EXPECT_FALSE(out.trials_synced.empty());
}

// The SQL block of docs/schema.md's "Roles", as statements: those before
// its "-- after the first sync" line, and those after.
std::pair<std::vector<std::string>, std::vector<std::string>> documented_roles() {
  std::ifstream f(std::string(RATEBENCH_SOURCE_DIR) + "/docs/schema.md");
  std::string line;
  bool in_roles = false, in_sql = false, after = false;
  std::pair<std::vector<std::string>, std::vector<std::string>> out;
  while (std::getline(f, line)) {
    if (line.rfind("### ", 0) == 0) in_roles = line == "### Roles";
    if (!in_roles) continue;
    if (line.rfind("```", 0) == 0) {
      if (in_sql) break;
      in_sql = line == "```sql";
      continue;
    }
    if (!in_sql) continue;
    if (line.rfind("-- after the first sync", 0) == 0) after = true;
    const std::string sql = line.substr(0, line.find("--"));
    if (sql.find_first_not_of(' ') == std::string::npos) continue;
    (after ? out.second : out.first).push_back(sql);
  }
  return out;
}

// The roles docs/schema.md gives a lab, applied as written: the owner
// creates the schema, a bench role that may only insert syncs trials of
// months the store has no partition for yet and completes a run it synced
// while it recorded, and a reader role lists and reports but cannot write.
TEST(LabStore, TheDocumentedRolesLetABenchOpenNewMonthsAndAReaderReport) {
  const auto [before, after] = documented_roles();
  ASSERT_GE(before.size(), 2u);
  ASSERT_GE(after.size(), 10u);
  const std::string server = shared_server();
  scalar(server, "DROP DATABASE IF EXISTS ratebench WITH (FORCE)");
  for (const char* r : {"engineer", "bench_07", "bench_08", "ratebench_reader", "ratebench_bench", "ratebench_owner"})
    scalar(server, std::string("DROP ROLE IF EXISTS ") + r);
  for (const std::string& sql : before) scalar(server, sql);
  const std::string base = server.substr(0, server.find("://") + 3);
  const std::string host = server.substr(server.find('@') + 1, server.rfind('/') - server.find('@') - 1);
  const auto as = [&](const std::string& role) { return base + role + "@" + host + "/ratebench"; };
  testutil::TempDir dir;
  // The owner's first command creates the schema (no partition of a month yet).
  ASSERT_EQ(run_ratebench({"db", "list", "trials", "--db", as("ratebench_owner")}, dir.file("o")), 0)
      << read_file(dir.file("o"));
  for (const std::string& sql : after) scalar(with_db(server, "ratebench"), sql);
  const std::string local = dir.file("bench.sqlite");
  make_bench_store(local, {});  // trials in 2026-11 and 2026-12
  {
    auto s = db::Store::open(local);
    ASSERT_TRUE(s);
    testutil::SimTrialsOptions o;  // static trials of another IMU, for the report
    o.serial = "SN-STATIC";
    o.trials = 3;
    o.seconds = 60.0;
    ASSERT_TRUE(testutil::add_simulated_trials(*s, o));
  }
  ASSERT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("b")), 0)
      << read_file(dir.file("b"));
  ASSERT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("b2")), 0)
      << read_file(dir.file("b2"));
  {
    auto lab = db::Store::open(as("ratebench_owner"));
    ASSERT_TRUE(lab) << lab.error().message;
    expect_in_lab(local, *lab);
  }
  EXPECT_EQ(scalar(with_db(server, "ratebench"),
                   "SELECT count(*) FROM pg_inherits i JOIN pg_class c ON c.oid = i.inhrelid WHERE c.relkind = 'r' AND "
                   "c.relname LIKE 'chunks_y%'"),
            scalar(with_db(server, "ratebench"), "SELECT count(DISTINCT month) FROM streams"));
  // The reader lists and reports; it cannot sync, and the bench cannot delete.
  ASSERT_EQ(run_ratebench({"db", "list", "trials", "--db", as("engineer"), "--json"}, dir.file("r")), 0)
      << read_file(dir.file("r"));
  EXPECT_NE(read_file(dir.file("r")).find("SN1234"), std::string::npos);
  ASSERT_EQ(run_ratebench({"report", "repeatability", "--db", as("engineer"), "--imu", "SN-STATIC",
                           "--include-simulated", "--skip", "5", "-o", dir.file("report.html")},
                          dir.file("r2")),
            0)
      << read_file(dir.file("r2"));
  const int reader_sync = run_ratebench({"db", "sync", "--from", local, "--to", as("engineer")}, dir.file("r3"));
  EXPECT_NE(reader_sync, 0);
  EXPECT_NE(read_file(dir.file("r3")).find("permission denied"), std::string::npos) << read_file(dir.file("r3"));
  // A run synced while it records, then at its end, all as the bench: it
  // arrives running and recording, and the owner's functions complete it.
  const std::string live = dir.file("live.sqlite");
  {
    auto s = db::Store::open(live);
    ASSERT_TRUE(s) << s.error().message;
    const int64_t bench = *s->bench("bench-L", "name: bench-L\n");
    const int64_t imu = *s->imu("SN-LIVE", "");
    db::RunInfo ri;
    ri.procedure_name = "live";
    ri.bench_id = bench;
    ri.imu_id = imu;
    const int64_t run = *s->begin_run(ri);
    const int64_t instrument = *s->add_instrument(bench, {"imu", "from-bench-file", "SN-LIVE", "", "bench file"}, run);
    db::TrialInfo ti;
    ti.run_id = run;
    ti.imu_id = imu;
    ti.seq = 1;
    ti.power_on_utc = "2026-12-03T09:00:00Z";
    ti.source = "live";
    const int64_t trial = *s->begin_trial(ti);
    const int64_t step = *s->add_step(run, trial, 1, "record 1 s", "record");
    auto w = s->open_stream(trial, "imu", {log::Column::t, log::Column::gz}, 10.0);
    ASSERT_TRUE(w) << w.error().message;
    log::LogData d;
    for (int i = 0; i < 10; ++i) {
      d[log::Column::t].push_back(0.1 * i);
      d[log::Column::gz].push_back(1e-5 * i);
    }
    ASSERT_TRUE(w->append(d));
    ASSERT_TRUE(w->flush());
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", live, "--to", as("bench_07")}, dir.file("l1")), 0)
        << read_file(dir.file("l1"));
    const std::string lab_db = with_db(server, "ratebench");
    const std::string lab_run = "(SELECT id FROM runs WHERE procedure_name = 'live')";
    EXPECT_EQ(scalar(lab_db, "SELECT outcome FROM runs WHERE id = " + lab_run), "running");
    EXPECT_EQ(scalar(lab_db, "SELECT state FROM trials WHERE run_id = " + lab_run), "recording");
    EXPECT_EQ(scalar(lab_db, "SELECT outcome FROM steps WHERE run_id = " + lab_run), "running");
    // Another bench's login can neither end that run nor add to it, nor
    // sync the same store (its run is bench_07's).
    {
      scalar(server, "CREATE ROLE bench_08 LOGIN IN ROLE ratebench_bench");
      PGconn* other = PQconnectdb(as("bench_08").c_str());
      ASSERT_EQ(PQstatus(other), CONNECTION_OK) << PQerrorMessage(other);
      for (const std::string& sql :
           {"SELECT ratebench_end_run(" + lab_run + ", '2030-01-01T00:00:00Z', 'pass', 'not mine')",
            "SELECT ratebench_end_trial(id, 'complete') FROM trials WHERE run_id = " + lab_run,
            "SELECT ratebench_end_step(id, '2030-01-01T00:00:00Z', 'done', '') FROM steps WHERE run_id = " + lab_run,
            "SELECT ratebench_identify_instrument(id, 'not mine', 'x', 'x') FROM instruments WHERE run_id = " +
                lab_run}) {
        PGresult* r = PQexec(other, sql.c_str());
        EXPECT_EQ(PQresultStatus(r), PGRES_TUPLES_OK) << sql << ": " << PQerrorMessage(other);
        PQclear(r);
      }
      PGresult* add = PQexec(other, ("INSERT INTO events(run_id, local_id, t_utc, kind, message) VALUES (" + lab_run +
                                     ", 999, '2030-01-01T00:00:00Z', 'operator', 'not mine')")
                                        .c_str());
      EXPECT_EQ(PQresultStatus(add), PGRES_FATAL_ERROR);
      EXPECT_NE(std::string(PQerrorMessage(other)).find("only the login that delivered a run adds to it"),
                std::string::npos)
          << PQerrorMessage(other);
      PQclear(add);
      PQfinish(other);
      EXPECT_EQ(run_ratebench({"db", "sync", "--from", live, "--to", as("bench_08")}, dir.file("l8")), 2);
      EXPECT_NE(read_file(dir.file("l8")).find("delivered by login bench_07"), std::string::npos)
          << read_file(dir.file("l8"));
      EXPECT_EQ(scalar(lab_db, "SELECT outcome || ' ' || abort_reason FROM runs WHERE id = " + lab_run), "running ");
      EXPECT_EQ(scalar(lab_db, "SELECT state FROM trials WHERE run_id = " + lab_run), "recording");
      EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM instruments WHERE model = 'not mine'"), "0");
      EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM events WHERE message = 'not mine'"), "0");
    }
    ASSERT_TRUE(s->update_instrument(instrument, {"imu", "model-L", "SN-LIVE", "2.1", "device"}));
    ASSERT_TRUE(s->imu("SN-LIVE", "model-L"));
    ASSERT_TRUE(s->end_step(step, "done"));
    ASSERT_TRUE(s->end_trial(trial, "complete"));
    ASSERT_TRUE(s->end_run(run, "pass"));
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", live, "--to", as("bench_07")}, dir.file("l2")), 0)
        << read_file(dir.file("l2"));
    EXPECT_EQ(scalar(lab_db, "SELECT outcome || ' ' || (ended_utc IS NOT NULL) FROM runs WHERE id = " + lab_run),
              "pass true");
    EXPECT_EQ(scalar(lab_db, "SELECT state FROM trials WHERE run_id = " + lab_run), "complete");
    EXPECT_EQ(scalar(lab_db, "SELECT outcome || ' ' || (ended_utc IS NOT NULL) FROM steps WHERE run_id = " + lab_run),
              "done true");
    EXPECT_EQ(scalar(lab_db, "SELECT model || ' ' || firmware || ' ' || source FROM instruments WHERE run_id = " +
                                 lab_run + " AND role = 'imu'"),
              "model-L 2.1 device");
    EXPECT_EQ(scalar(lab_db, "SELECT model FROM imus WHERE serial = 'SN-LIVE'"), "model-L");
    // A result saved after the run (analyze --save) still reaches it.
    db::Measurement m;
    m.trial_id = trial;
    m.name = "allan.arw_z";
    m.value = 0.01;
    m.unit = "deg/sqrt(h)";
    m.estimator = "allan";
    ASSERT_TRUE(s->add_measurement(m));
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", live, "--to", as("bench_07")}, dir.file("l3")), 0)
        << read_file(dir.file("l3"));
    EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM measurements WHERE name = 'allan.arw_z'"), "1");
  }
  // A run the release before delivered (no login recorded; it ended the run
  // on its first sync, even one cut short: a stream's chunks are missing),
  // of a bench the upgrade finds the login of from its other runs: that
  // login claims it and completes it. A run whose bench's login is not known
  // is left for the owner to hand over.
  const std::string lab_db = with_db(server, "ratebench");
  {
    const std::string more = dir.file("more.sqlite");
    BenchStoreOptions m;
    m.serial = "SN-MORE";
    m.trials = 1;
    m.seconds = 1.0;
    make_bench_store(more, m);  // bench-A's second run
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", more, "--to", as("bench_07")}, dir.file("c0")), 0)
        << read_file(dir.file("c0"));
    const std::string run_a =
        "(SELECT t.run_id FROM trials t JOIN imus i ON i.id = t.imu_id WHERE i.serial = "
        "'SN1234' LIMIT 1)";
    scalar(lab_db, "UPDATE benches SET lab_login = NULL WHERE name = 'bench-A'");
    scalar(lab_db, "UPDATE runs SET lab_login = NULL WHERE id = " + run_a);
    scalar(lab_db,
           "DELETE FROM chunks WHERE stream_id = (SELECT min(s.id) FROM streams s JOIN trials t ON t.id = "
           "s.trial_id WHERE t.run_id = " +
               run_a + ")");
    // The upgrade: the owner's next command finds the machinery short (a trigger function missing).
    scalar(lab_db, "DROP FUNCTION ratebench_assign_id() CASCADE");
    ASSERT_EQ(run_ratebench({"db", "list", "runs", "--db", as("ratebench_owner")}, dir.file("c1")), 0)
        << read_file(dir.file("c1"));
    EXPECT_EQ(scalar(lab_db, "SELECT lab_login FROM benches WHERE name = 'bench-A'"), "bench_07");
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("c2")), 0)
        << read_file(dir.file("c2"));
    auto lab = db::Store::open(as("ratebench_owner"));
    ASSERT_TRUE(lab) << lab.error().message;
    expect_in_lab(local, *lab);
    EXPECT_EQ(
        scalar(lab_db,
               "SELECT outcome || ' ' || lab_login || ' ' || (ended_utc IS NOT NULL) FROM runs WHERE id = " + run_a),
        "pass bench_07 true");
    // A run of a bench whose login the store never had.
    scalar(lab_db, "UPDATE benches SET lab_login = NULL WHERE name = 'bench-A'");
    scalar(lab_db, "UPDATE runs SET lab_login = NULL WHERE id = " + run_a);
    EXPECT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("c3")), 2);
    EXPECT_NE(read_file(dir.file("c3")).find("its bench's login is not known"), std::string::npos)
        << read_file(dir.file("c3"));
    EXPECT_EQ(scalar(lab_db, "SELECT lab_login IS NULL FROM runs WHERE id = " + run_a), "t");
    scalar(lab_db, "UPDATE runs SET lab_login = 'bench_07' WHERE id = " + run_a);  // the owner hands it over
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("c4")), 0)
        << read_file(dir.file("c4"));
  }
  // One login cannot hinder another: the ids it picks are not taken, it
  // makes partitions only for its own open runs' months (1970 to next
  // month), a bench name of another login's is its own bench, and what a
  // row of its run points at is of that run.
  {
    PGconn* other = PQconnectdb(as("bench_08").c_str());
    ASSERT_EQ(PQstatus(other), CONNECTION_OK) << PQerrorMessage(other);
    const auto on_08 = [&](const std::string& sql) {
      PGresult* r = PQexec(other, sql.c_str());
      const ExecStatusType st = PQresultStatus(r);
      PQclear(r);
      return st;
    };
    for (const std::string& sql :
         {std::string("INSERT INTO imus(id, serial) SELECT (SELECT max(id) FROM imus) + g, 'SQUAT-' || g FROM "
                      "generate_series(1, 50) g"),
          std::string("INSERT INTO runs(id, uuid, local_id, procedure_name, started_utc, writer_pid, writer_host) "
                      "SELECT (SELECT max(id) FROM runs) + g, gen_random_uuid(), g, 'squat', '2026-12-01', 1, 'x' "
                      "FROM generate_series(1, 50) g"),
          std::string("INSERT INTO benches(name, created_utc) VALUES ('bench-10', 'x')")})
      EXPECT_EQ(on_08(sql), PGRES_COMMAND_OK) << sql << ": " << PQerrorMessage(other);
    // The months' partitions are the owner's alone: rows reach them through chunks and its triggers.
    EXPECT_EQ(on_08("INSERT INTO chunks_y2026m12 SELECT * FROM chunks_y2026m12 LIMIT 1"), PGRES_FATAL_ERROR);
    EXPECT_NE(std::string(PQerrorMessage(other)).find("permission denied"), std::string::npos) << PQerrorMessage(other);
    EXPECT_EQ(on_08("SELECT ratebench_month_partition(min(id)) FROM streams"), PGRES_FATAL_ERROR);
    EXPECT_NE(std::string(PQerrorMessage(other)).find("not of a run this login has open"), std::string::npos)
        << PQerrorMessage(other);
    const std::string squat = "(SELECT min(id) FROM runs WHERE procedure_name = 'squat')";
    for (const std::string& sql :
         {"INSERT INTO events(run_id, local_id, trial_id, t_utc, kind, message) SELECT " + squat +
              ", 1, min(id), 'x', 'operator', 'forged' FROM trials",
          "INSERT INTO steps(run_id, local_id, trial_id, seq, name, kind, started_utc) SELECT " + squat +
              ", 1, min(id), 1, 'forged', 'record', 'x' FROM trials",
          "INSERT INTO instruments(run_id, local_id, bench_id, role) SELECT " + squat +
              ", 1, id, 'imu' FROM benches WHERE lab_login = 'bench_07' LIMIT 1"}) {
      EXPECT_EQ(on_08(sql), PGRES_FATAL_ERROR) << sql;
      EXPECT_NE(std::string(PQerrorMessage(other)).find("refused"), std::string::npos) << PQerrorMessage(other);
    }
    // bench_08 makes a new month's partition in a transaction it leaves open (its locks held).
    EXPECT_EQ(on_08("INSERT INTO trials(uuid, local_id, run_id, imu_id, seq, power_on_utc) SELECT gen_random_uuid(), "
                    "1, " +
                    squat + ", min(id), 1, '2026-08-01T00:00:00Z' FROM imus"),
              PGRES_COMMAND_OK)
        << PQerrorMessage(other);
    EXPECT_EQ(on_08("INSERT INTO streams(trial_id, local_id, kind, columns, rate_hz, month) SELECT max(id), 1, 'imu', "
                    "'t', 1, '2026-08-01' FROM trials"),
              PGRES_COMMAND_OK)
        << PQerrorMessage(other);
    EXPECT_EQ(on_08("BEGIN"), PGRES_COMMAND_OK);
    EXPECT_EQ(on_08("SELECT ratebench_month_partition(max(id)) FROM streams"), PGRES_TUPLES_OK)
        << PQerrorMessage(other);
    // bench_07's next runs are held up neither by the ids bench_08 picked
    // nor by that open transaction (a trial of a month that has its partition).
    const std::string more = dir.file("more2.sqlite");
    BenchStoreOptions m;
    m.serial = "SN-MORE2";
    m.trials = 1;
    m.seconds = 1.0;
    m.first_month = "2026-12";
    make_bench_store(more, m);
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", more, "--to", as("bench_07")}, dir.file("m1")), 0)
        << read_file(dir.file("m1"));
    EXPECT_EQ(on_08("COMMIT"), PGRES_COMMAND_OK);
    PQfinish(other);
    m.first_month = "2026-11";
    // A month the owner detached (to archive it) takes no trial until it is attached again.
    scalar(lab_db, "ALTER TABLE chunks DETACH PARTITION chunks_y2026m11");
    const std::string late = dir.file("late.sqlite");
    m.serial = "SN-LATE";
    make_bench_store(late, m);  // its trial in 2026-11
    EXPECT_EQ(run_ratebench({"db", "sync", "--from", late, "--to", as("bench_07")}, dir.file("m2")), 2);
    EXPECT_NE(read_file(dir.file("m2")).find("month 2026-11 of the lab store is detached"), std::string::npos)
        << read_file(dir.file("m2"));
    scalar(lab_db,
           "ALTER TABLE chunks ATTACH PARTITION chunks_y2026m11 FOR VALUES FROM ('2026-11-01') TO ('2026-12-01')");
    ASSERT_EQ(run_ratebench({"db", "sync", "--from", late, "--to", as("bench_07")}, dir.file("m3")), 0)
        << read_file(dir.file("m3"));
    // bench_08's store: a run it names bench-A (bench_07's name) and one of
    // bench-8 whose first trial's clock said 2099. The first arrives under
    // bench_08's own bench-A; the second waits, with a clear refusal.
    const std::string mixed = dir.file("mixed.sqlite");
    BenchStoreOptions a, b;
    a.serial = "SN-8A";
    a.trials = 1;
    a.seconds = 1.0;
    b.bench = "bench-8";
    b.serial = "SN-8B";
    b.trials = 2;
    b.seconds = 1.0;
    b.first_month = "2099-01";
    make_bench_store(mixed, a);
    make_bench_store(mixed, b);
    b.first_month = "2010-01";  // more than ten years back: the owner's to make
    b.serial = "SN-8C";
    make_bench_store(mixed, b);
    EXPECT_EQ(run_ratebench({"db", "sync", "--from", mixed, "--to", as("bench_08")}, dir.file("x1")), 2);
    EXPECT_NE(read_file(dir.file("x1")).find("2 run(s) not synced"), std::string::npos) << read_file(dir.file("x1"));
    EXPECT_NE(read_file(dir.file("x1")).find("power-on month 2099-01"), std::string::npos) << read_file(dir.file("x1"));
    EXPECT_EQ(scalar(lab_db,
                     "SELECT count(*) FROM pg_inherits WHERE inhrelid::regclass::text LIKE 'chunks_y2010%' OR "
                     "inhrelid::regclass::text LIKE 'chunks_y2099%'"),
              "0");
    EXPECT_EQ(scalar(lab_db,
                     "SELECT count(*) || ' ' || min(r.lab_login) || ' ' || min(r.outcome) || ' ' || "
                     "min(b.lab_login) FROM trials t JOIN imus i ON i.id = t.imu_id JOIN runs r ON r.id = "
                     "t.run_id JOIN benches b ON b.id = r.bench_id WHERE i.serial = 'SN-8A'"),
              "1 bench_08 pass bench_08");
    EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM benches WHERE name = 'bench-A' AND lab_login = 'bench_08'"), "1");
    EXPECT_EQ(scalar(lab_db, "SELECT to_regclass('chunks_y2099m01') IS NULL AND to_regclass('chunks_default') IS NULL"),
              "t");
    EXPECT_EQ(scalar(lab_db,
                     "SELECT min(r.outcome) FROM trials t JOIN imus i ON i.id = t.imu_id JOIN runs r ON "
                     "r.id = t.run_id WHERE i.serial = 'SN-8B'"),
              "running");
    // The listings name the login beside the bench.
    ASSERT_EQ(
        run_ratebench({"db", "list", "trials", "--db", as("engineer"), "--imu", "SN-8A", "--json"}, dir.file("x2")), 0)
        << read_file(dir.file("x2"));
    const nlohmann::json listed = nlohmann::json::parse(read_file(dir.file("x2")));
    ASSERT_EQ(listed.size(), 1u);
    EXPECT_EQ(listed[0]["bench"], "bench-A");
    EXPECT_EQ(listed[0]["lab_login"], "bench_08");
    ASSERT_EQ(run_ratebench({"db", "list", "runs", "--db", as("engineer")}, dir.file("x3")), 0)
        << read_file(dir.file("x3"));
    EXPECT_NE(read_file(dir.file("x3")).find("bench_08"), std::string::npos) << read_file(dir.file("x3"));
  }
  // The bench role may only insert: no UPDATE or DELETE on any table, and
  // the functions do not move a finished row again.
  PGconn* c = PQconnectdb(as("bench_07").c_str());
  ASSERT_EQ(PQstatus(c), CONNECTION_OK) << PQerrorMessage(c);
  for (const db::TableDef& t : db::tables()) {
    const std::string col = t.columns.back().name;
    for (const std::string& sql : {"UPDATE " + std::string(t.name) + " SET " + col + " = " + col + " WHERE false",
                                   "DELETE FROM " + std::string(t.name) + " WHERE false"}) {
      PGresult* r = PQexec(c, sql.c_str());
      EXPECT_EQ(PQresultStatus(r), PGRES_FATAL_ERROR) << sql;
      EXPECT_NE(std::string(PQerrorMessage(c)).find("permission denied"), std::string::npos) << sql;
      PQclear(r);
    }
  }
  for (const char* sql :
       {"SELECT ratebench_end_run(id, '2030-01-01T00:00:00Z', 'fail', 'rewritten') FROM runs WHERE outcome <> "
        "'running'",
        "SELECT ratebench_end_trial(id, 'aborted') FROM trials WHERE state <> 'recording'",
        "SELECT ratebench_end_step(id, '2030-01-01T00:00:00Z', 'rewritten', '') FROM steps WHERE ended_utc IS NOT NULL",
        "SELECT ratebench_identify_instrument(id, 'rewritten', 'x', 'x') FROM instruments WHERE source = 'device'",
        "SELECT ratebench_name_imu(id, 'rewritten') FROM imus WHERE model <> ''"}) {
    PGresult* r = PQexec(c, sql);
    EXPECT_EQ(PQresultStatus(r), PGRES_TUPLES_OK) << sql << ": " << PQerrorMessage(c);
    PQclear(r);
  }
  // Nor can it add to its own run once that has ended, or stand a
  // temporary table in for one of the store's (the docs take TEMPORARY from
  // PUBLIC, and the functions search the store's schema before pg_temp).
  PGresult* late = PQexec(c,
                          "INSERT INTO steps(run_id, local_id, seq, name, kind, started_utc) SELECT id, 999, 9, "
                          "'rewritten', 'record', '2030-01-01T00:00:00Z' FROM runs WHERE procedure_name = 'live'");
  EXPECT_EQ(PQresultStatus(late), PGRES_FATAL_ERROR);
  PQclear(late);
  PGresult* temp = PQexec(c, "CREATE TEMP TABLE runs (LIKE public.runs)");
  EXPECT_EQ(PQresultStatus(temp), PGRES_FATAL_ERROR);
  EXPECT_NE(std::string(PQerrorMessage(c)).find("permission denied"), std::string::npos) << PQerrorMessage(c);
  PQclear(temp);
  PQfinish(c);
  EXPECT_EQ(scalar(lab_db,
                   "SELECT count(*) FROM pg_proc WHERE proname LIKE 'ratebench\\_%' AND NOT "
                   "('search_path=public, pg_temp' = ANY (COALESCE(proconfig, '{}')))"),
            "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM pg_proc WHERE proname LIKE 'ratebench\\_%'"),
            std::to_string(db::pg_owner_functions().size()));
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM steps WHERE name = 'rewritten'"), "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM runs WHERE outcome = 'fail' OR abort_reason = 'rewritten'"), "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM trials WHERE state = 'aborted'"), "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM steps WHERE outcome = 'rewritten'"), "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM instruments WHERE model = 'rewritten'"), "0");
  EXPECT_EQ(scalar(lab_db, "SELECT count(*) FROM imus WHERE model = 'rewritten'"), "0");
  // A store whose machinery is older than this ratebench (a function
  // missing): a bench's sync exits 2 and says the owner migrates it, once.
  scalar(lab_db, "DROP FUNCTION ratebench_name_imu(bigint, text)");
  EXPECT_EQ(run_ratebench({"db", "sync", "--from", local, "--to", as("bench_07")}, dir.file("u1")), 2);
  const std::string refused = read_file(dir.file("u1"));
  EXPECT_NE(refused.find("migrated by its owner"), std::string::npos) << refused;
  EXPECT_EQ(refused.find("which the owner grants"), std::string::npos) << refused;
  ASSERT_EQ(run_ratebench({"db", "list", "runs", "--db", as("ratebench_owner")}, dir.file("u2")), 0)
      << read_file(dir.file("u2"));
  EXPECT_EQ(scalar(lab_db, "SELECT to_regprocedure('ratebench_name_imu(bigint, text)') IS NOT NULL"), "t");
  scalar(server, "DROP DATABASE IF EXISTS ratebench WITH (FORCE)");
}

}  // namespace
}  // namespace ratebench
