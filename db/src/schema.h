#pragma once
// The store's schema, written once for both dialects (docs/schema.md):
//
// - tables(): every table and index of the current schema, as a list of
//   columns in dialect-free terms (Type, and the SQL both dialects share:
//   NOT NULL, DEFAULT, CHECK, REFERENCES). render_schema() writes it out as
//   SQLite or as PostgreSQL; schema.cc's dialect functions hold every
//   difference between the two, and nothing else does.
// - kSqliteSteps: how a bench's SQLite store came to version kBaseVersion,
//   one released step per user_version. Files in the field sit at every
//   one of them, so they are history: never edit a step. A test checks that
//   they lead exactly to render_schema(sqlite).
// - kSteps: every step after kBaseVersion, written once in shared SQL with
//   dialect tokens ({id}, {ref}, {int64}, {real}, {blob}, {uuid}) that
//   render_step() fills in, and run by both stores: a bench's SQLite store
//   at user_version kBaseVersion + i, the lab store at its version 1 + i.
// The lab store (PostgreSQL) started at kBaseVersion: its version 1 is
// render_schema(postgres), created in one step under an advisory lock.

#include <array>
#include <string>
#include <vector>

#include "ratebench/db/store.h"

namespace ratebench::db {

enum class Dialect { sqlite, postgres };

// Column types in dialect-free terms; type_sql() names them per dialect.
enum class Type {
  id,     // the row's own id (primary key)
  ref,    // another row's id
  int32,  // a small integer (a sequence number, a flag)
  int64,  // an integer that may pass 2^31 (a process id, a sample count)
  real,   // an 8-byte IEEE double
  text,
  blob,  // bytes: a chunk's column-major doubles
  uuid,  // a globally unique id (runs, trials), lowercase text on SQLite
};

struct ColumnDef {
  const char* name;
  Type type;
  const char* constraints = "";  // shared SQL: NOT NULL, DEFAULT, CHECK, REFERENCES
  bool incompressible = false;   // doubles: kept out of line uncompressed where the dialect can
};

// How the lab store, which merges many benches' stores, keys a table's rows
// besides its own id: by uuid (a column of Type::uuid), or by the parent
// row and the row's id in the bench's store (local_id; the parent is
// NOT NULL on the lab store), or by the natural key alone.
struct TableDef {
  const char* name;
  std::vector<ColumnDef> columns;
  const char* merge_parent = nullptr;  // the column naming the parent row: (parent, local_id) is unique
  bool local_id = false;               // the lab store keeps the bench's id (for display and merging)
  const char* natural_key = nullptr;   // unique columns besides the id ("stream_id, seq")
  const char* primary_key = nullptr;   // a table without an id: its key ("stream_id, idx")
  // streams: the month of the trial's power-on (the partition of its chunks);
  // chunks: partitioned by it, on a dialect that partitions.
  enum class Month { none, column, partitioned } month = Month::none;
};

struct IndexDef {
  const char* name;
  const char* table;
  const char* columns;
  bool unique = false;
};

inline constexpr int kBaseVersion = 7;  // where kSqliteSteps end and the lab store begins

const std::vector<TableDef>& tables();
const std::vector<IndexDef>& indexes();

// A type's name in a dialect (an id with its primary key, a uuid with NOT NULL).
std::string type_sql(Type t, Dialect d);
// Every CREATE of tables() and indexes(), in dependency order.
std::string render_schema(Dialect d);
// A shared step's SQL with its dialect tokens filled in.
std::string render_step(const std::string& sql, Dialect d);
// PostgreSQL: the partition of chunks for a month ("2026-12-01"): its name,
// and the owner's functions. A bench role may only insert; what reaches the
// lab store after its row (a new month's partition, a run's end, a trial's
// final state, a step's outcome, a unit's own identity, an IMU's model)
// goes through SECURITY DEFINER functions that run as the owner and only
// move a row forward, once. They are the lab store's machinery, like the
// partitions, not a versioned step: migrate() creates any that is missing.
inline constexpr const char* kPgMonthPartitionFunction = "ratebench_month_partition";
struct PgFunction {
  const char* name;
  const char* args;     // argument types, as to_regprocedure and GRANT name them
  const char* params;   // as declared (a released function keeps its names)
  std::string body;     // CREATE OR REPLACE FUNCTION name(params) <body>
  bool granted = true;  // EXECUTE for benches (docs/schema.md); else a trigger's
};
const std::vector<PgFunction>& pg_owner_functions();
std::string month_partition_name(const std::string& month);
// The owner's machinery in the schema schema_ident (quoted): lab_login on
// runs and benches (the login that delivered it), every function, created or
// replaced and taken from PUBLIC, and the triggers: the login stamped on
// insert, every id the sequence's, a run refused unless its bench is this
// login's, and a row under runs unless its run is running and this login's.
std::string owner_functions_sql(const std::string& schema_ident);

// The SQLSTATE of a row the lab store cannot take as it is (bad input, exit
// 2): ratebench's own code, raised by the owner's functions.
inline constexpr const char* kPgBadDataState = "RB001";
// The pg_advisory_lock key of migrations.
inline constexpr long long kPgMigrationLock = 0x7261746562656e31LL;  // "ratebenc" "1"

// The steps after kBaseVersion, shared by both dialects (none yet: the
// next schema change goes here, not into kSqliteSteps).
inline constexpr std::array<const char*, 0> kSteps = {};
static_assert(kSchemaVersion == kBaseVersion + static_cast<int>(kSteps.size()), "one step per schema version");
// The lab store's version: 1 is kBaseVersion.
inline constexpr int kPgSchemaVersion = 1 + static_cast<int>(kSteps.size());

// Released SQLite steps: kSqliteSteps[i] takes user_version i to i + 1.
inline constexpr std::array<const char*, kBaseVersion> kSqliteSteps = {
    R"sql(
CREATE TABLE benches (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  bench_file TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL
);
CREATE TABLE instruments (
  id INTEGER PRIMARY KEY,
  bench_id INTEGER NOT NULL REFERENCES benches(id),
  role TEXT NOT NULL,
  model TEXT NOT NULL DEFAULT '',
  serial TEXT NOT NULL DEFAULT '',
  firmware TEXT NOT NULL DEFAULT ''
);
CREATE TABLE imus (
  id INTEGER PRIMARY KEY,
  serial TEXT NOT NULL UNIQUE,
  model TEXT NOT NULL DEFAULT ''
);
CREATE TABLE runs (
  id INTEGER PRIMARY KEY,
  bench_id INTEGER REFERENCES benches(id),
  imu_id INTEGER REFERENCES imus(id),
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
  writer_pid INTEGER NOT NULL,
  writer_host TEXT NOT NULL
);
CREATE TABLE trials (
  id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  imu_id INTEGER NOT NULL REFERENCES imus(id),
  seq INTEGER NOT NULL,
  power_on_utc TEXT NOT NULL,
  off_before_s REAL,
  warmup_s REAL,
  temp_c REAL,
  state TEXT NOT NULL DEFAULT 'recording' CHECK (state IN ('recording', 'complete', 'aborted')),
  source TEXT NOT NULL DEFAULT '',
  header_json TEXT NOT NULL DEFAULT '{}'
);
CREATE INDEX trials_imu ON trials(imu_id, power_on_utc);
CREATE TABLE steps (
  id INTEGER PRIMARY KEY,
  run_id INTEGER NOT NULL REFERENCES runs(id),
  trial_id INTEGER REFERENCES trials(id),
  seq INTEGER NOT NULL,
  name TEXT NOT NULL,
  kind TEXT NOT NULL,
  started_utc TEXT NOT NULL,
  ended_utc TEXT,
  outcome TEXT NOT NULL DEFAULT 'running',
  detail_json TEXT NOT NULL DEFAULT ''
);
CREATE TABLE streams (
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id),
  kind TEXT NOT NULL CHECK (kind IN ('imu', 'level', 'table', 'log')),
  columns TEXT NOT NULL,
  rate_hz REAL NOT NULL
);
CREATE TABLE stream_labels (
  stream_id INTEGER NOT NULL REFERENCES streams(id),
  idx INTEGER NOT NULL,
  label TEXT NOT NULL,
  PRIMARY KEY (stream_id, idx)
);
CREATE TABLE chunks (
  id INTEGER PRIMARY KEY,
  stream_id INTEGER NOT NULL REFERENCES streams(id),
  seq INTEGER NOT NULL,
  t0_s REAL NOT NULL,
  t1_s REAL NOT NULL,
  n INTEGER NOT NULL,
  data BLOB NOT NULL,
  sums BLOB NOT NULL,
  UNIQUE (stream_id, seq)
);
CREATE TABLE measurements (
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id),
  step_id INTEGER REFERENCES steps(id),
  name TEXT NOT NULL,
  value REAL NOT NULL,
  unit TEXT NOT NULL DEFAULT '',
  sigma REAL,
  lo REAL,
  hi REAL,
  verdict TEXT NOT NULL DEFAULT 'INFO' CHECK (verdict IN ('PASS', 'MARGINAL', 'FAIL', 'INFO')),
  estimator TEXT NOT NULL DEFAULT '',
  estimator_version TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL
);
CREATE INDEX measurements_trial ON measurements(trial_id, name);
CREATE TABLE events (
  id INTEGER PRIMARY KEY,
  run_id INTEGER REFERENCES runs(id),
  trial_id INTEGER REFERENCES trials(id),
  t_utc TEXT NOT NULL,
  kind TEXT NOT NULL,
  message TEXT NOT NULL
);
)sql",
    // 2: trials recorded on a simulated lab say so; reports leave them out
    // unless asked (ratebench report --include-simulated).
    R"sql(
ALTER TABLE trials ADD COLUMN simulated INTEGER NOT NULL DEFAULT 0;
)sql",
    // 3: steps.kind is the step's name as the procedure file writes it, no
    // longer the ordinal of the runner's enum (home, move, rate, stop,
    // settle, record, power, prompt, group, estimate, report). The group's
    // ordinal covered repeat and for-each; its plan line tells them apart.
    R"sql(
UPDATE steps SET kind = CASE kind
  WHEN '0' THEN 'home'
  WHEN '1' THEN 'move'
  WHEN '2' THEN 'rate'
  WHEN '3' THEN 'stop'
  WHEN '4' THEN 'settle'
  WHEN '5' THEN 'record'
  WHEN '6' THEN 'power'
  WHEN '7' THEN 'prompt'
  WHEN '8' THEN CASE WHEN name LIKE 'for each %' THEN 'for-each' ELSE 'repeat' END
  WHEN '9' THEN 'estimate'
  WHEN '10' THEN 'report'
END
WHERE kind IN ('0', '1', '2', '3', '4', '5', '6', '7', '8', '9', '10');
)sql",
    // 4: a measurement the estimator could not give (NaN) is kept as a FAIL
    // with its reason and a NULL value; instruments are recorded per run, as
    // they identified themselves.
    R"sql(
CREATE TABLE measurements_v4 (
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id),
  step_id INTEGER REFERENCES steps(id),
  name TEXT NOT NULL,
  value REAL CHECK (value IS NOT NULL OR verdict = 'FAIL'),
  unit TEXT NOT NULL DEFAULT '',
  sigma REAL,
  lo REAL,
  hi REAL,
  verdict TEXT NOT NULL DEFAULT 'INFO' CHECK (verdict IN ('PASS', 'MARGINAL', 'FAIL', 'INFO')),
  estimator TEXT NOT NULL DEFAULT '',
  estimator_version TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL,
  reason TEXT NOT NULL DEFAULT ''
);
INSERT INTO measurements_v4(id, trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator,
                            estimator_version, created_utc)
  SELECT id, trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, estimator_version, created_utc
  FROM measurements;
DROP TABLE measurements;
ALTER TABLE measurements_v4 RENAME TO measurements;
CREATE INDEX measurements_trial ON measurements(trial_id, name);
ALTER TABLE instruments ADD COLUMN run_id INTEGER REFERENCES runs(id);
)sql",
    // 4 -> 5: where an instrument's identity came from. Until now only the
    // table identified itself; the IMU and the level rows were the bench file's.
    R"sql(
ALTER TABLE instruments ADD COLUMN source TEXT NOT NULL DEFAULT 'device'
  CHECK (source IN ('device', 'bench file'));
UPDATE instruments SET source = 'bench file' WHERE role <> 'table';
)sql",
    // 5 -> 6: a quantity the record cannot resolve (an IEEE 952 noise term below
    // its own uncertainty) is kept as undetermined: a NULL value with its
    // upper bound, and the verdict UNRESOLVED (neither PASS nor FAIL) unless
    // the bound proves the limit held.
    R"sql(
CREATE TABLE measurements_v5 (
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id),
  step_id INTEGER REFERENCES steps(id),
  name TEXT NOT NULL,
  value REAL CHECK (value IS NOT NULL OR verdict = 'FAIL' OR upper_bound IS NOT NULL),
  unit TEXT NOT NULL DEFAULT '',
  sigma REAL,
  lo REAL,
  hi REAL,
  verdict TEXT NOT NULL DEFAULT 'INFO' CHECK (verdict IN ('PASS', 'MARGINAL', 'FAIL', 'INFO', 'UNRESOLVED')),
  estimator TEXT NOT NULL DEFAULT '',
  estimator_version TEXT NOT NULL DEFAULT '',
  created_utc TEXT NOT NULL,
  reason TEXT NOT NULL DEFAULT '',
  upper_bound REAL
);
INSERT INTO measurements_v5(id, trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator,
                            estimator_version, created_utc, reason)
  SELECT id, trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, estimator_version, created_utc,
         reason
  FROM measurements;
DROP TABLE measurements;
ALTER TABLE measurements_v5 RENAME TO measurements;
CREATE INDEX measurements_trial ON measurements(trial_id, name);
)sql",
    // 6 -> 7: runs and trials get globally unique ids (random UUIDs), so
    // that `db sync` can merge many benches' stores into the lab store and
    // recognise what it already holds; the integer ids stay, for display.
    R"sql(
ALTER TABLE runs ADD COLUMN uuid TEXT NOT NULL DEFAULT '';
ALTER TABLE trials ADD COLUMN uuid TEXT NOT NULL DEFAULT '';
UPDATE runs SET uuid = lower(hex(randomblob(4))) || '-' || lower(hex(randomblob(2))) || '-4' ||
  substr(lower(hex(randomblob(2))), 2) || '-' || substr('89ab', 1 + (abs(random()) % 4), 1) ||
  substr(lower(hex(randomblob(2))), 2) || '-' || lower(hex(randomblob(6)));
UPDATE trials SET uuid = lower(hex(randomblob(4))) || '-' || lower(hex(randomblob(2))) || '-4' ||
  substr(lower(hex(randomblob(2))), 2) || '-' || substr('89ab', 1 + (abs(random()) % 4), 1) ||
  substr(lower(hex(randomblob(2))), 2) || '-' || lower(hex(randomblob(6)));
CREATE UNIQUE INDEX runs_uuid ON runs(uuid);
CREATE UNIQUE INDEX trials_uuid ON trials(uuid);
)sql",
};

}  // namespace ratebench::db
