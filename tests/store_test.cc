// The trial store: schema and migrations, exact round trips, bad input,
// durability against a writer killed with SIGKILL mid-trial.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <random>

#include "../db/src/schema.h"  // the earlier versions' SQL, to build an old store
#include "ratebench/db/store.h"
#include "ratebench/db/transfer.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::db {
namespace {

using log::Column;
using ::testing::HasSubstr;

// A connection of the test's own, as another SQLite client would open, for
// what the store's API rightly does not show (pragmas, stored columns).
class RawDb {
 public:
  explicit RawDb(const std::string& path) { EXPECT_EQ(sqlite3_open(path.c_str(), &db_), SQLITE_OK); }
  RawDb(const RawDb&) = delete;
  RawDb& operator=(const RawDb&) = delete;
  ~RawDb() { sqlite3_close(db_); }
  void exec(const std::string& sql) {
    EXPECT_EQ(sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db_);
  }
  // The first column of the first row, as text ("" when there is none).
  std::string text(const std::string& sql) {
    sqlite3_stmt* st = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sqlite3_errmsg(db_);
    std::string out;
    if (sqlite3_step(st) == SQLITE_ROW && sqlite3_column_text(st, 0)) {
      out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
    }
    sqlite3_finalize(st);
    return out;
  }

 private:
  sqlite3* db_ = nullptr;
};

// The schema as SQLite keeps it: each table's and index's CREATE statement by
// name, spacing and identifier quotes evened out (a step's ALTER TABLE
// appends ", col ..." and a RENAME quotes the name; neither changes the schema).
std::map<std::string, std::string> schema_of(sqlite3* db) {
  std::map<std::string, std::string> out;
  sqlite3_stmt* st = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, "SELECT type, name, sql FROM sqlite_master WHERE sql IS NOT NULL", -1, &st, nullptr),
            SQLITE_OK);
  while (sqlite3_step(st) == SQLITE_ROW) {
    std::string sql, in = reinterpret_cast<const char*>(sqlite3_column_text(st, 2));
    for (char c : in) {
      if (c == '"') continue;
      const bool space = c == ' ' || c == '\n' || c == '\t';
      if (space && (sql.empty() || sql.back() == ' ' || sql.back() == '(' || sql.back() == ',')) continue;
      if ((c == ')' || c == ',' || c == '(') && !sql.empty() && sql.back() == ' ') sql.pop_back();
      sql += space ? ' ' : c;
    }
    out[std::string(reinterpret_cast<const char*>(sqlite3_column_text(st, 0))) + " " +
        reinterpret_cast<const char*>(sqlite3_column_text(st, 1))] = sql;
  }
  sqlite3_finalize(st);
  return out;
}

// The schema is described once (schema.h); the released SQLite steps, from
// a store at any version, lead exactly to what the description renders.
TEST(Store, ReleasedStepsLeadToTheDescribedSchema) {
  sqlite3* described = nullptr;
  ASSERT_EQ(sqlite3_open(":memory:", &described), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(described, render_schema(Dialect::sqlite).c_str(), nullptr, nullptr, nullptr), SQLITE_OK)
      << sqlite3_errmsg(described);
  const auto expected = schema_of(described);
  sqlite3_close(described);
  ASSERT_EQ(expected.size(), tables().size() + indexes().size());
  EXPECT_EQ(expected.at("table trials"),
            "CREATE TABLE trials(id INTEGER PRIMARY KEY,run_id INTEGER NOT NULL REFERENCES runs(id),imu_id INTEGER "
            "NOT NULL REFERENCES imus(id),seq INTEGER NOT NULL,power_on_utc TEXT NOT NULL,off_before_s REAL,warmup_s "
            "REAL,temp_c REAL,state TEXT NOT NULL DEFAULT 'recording' CHECK(state IN('recording','complete','aborted'"
            ")),source TEXT NOT NULL DEFAULT '',header_json TEXT NOT NULL DEFAULT '{}',simulated INTEGER NOT NULL "
            "DEFAULT 0,uuid TEXT NOT NULL DEFAULT '')");
  for (int from = 0; from <= kSchemaVersion; ++from) {
    testutil::TempDir dir;
    const std::string path = dir.file("s.sqlite");
    {
      RawDb raw(path);  // a store as version `from` left it, by its own SQL
      for (int i = 0; i < from; ++i) raw.exec(kSqliteSteps[static_cast<size_t>(i)]);
      raw.exec("PRAGMA user_version=" + std::to_string(from));
    }
    {
      auto s = Store::open(path);
      ASSERT_TRUE(s) << s.error().message;
      EXPECT_EQ(s->schema_version(), kSchemaVersion);
    }
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    EXPECT_EQ(schema_of(db), expected) << "from version " << from;
    sqlite3_close(db);
  }
}

// A shared step's tokens, per dialect.
TEST(Store, StepTokensRenderPerDialect) {
  const std::string step = "ALTER TABLE trials ADD COLUMN x {real}; CREATE TABLE t (id {id}, b {blob}, r {ref});";
  EXPECT_EQ(render_step(step, Dialect::sqlite),
            "ALTER TABLE trials ADD COLUMN x REAL; CREATE TABLE t (id INTEGER PRIMARY KEY, b BLOB, r INTEGER);");
  EXPECT_EQ(render_step(step, Dialect::postgres),
            "ALTER TABLE trials ADD COLUMN x DOUBLE PRECISION; CREATE TABLE t (id BIGINT GENERATED BY DEFAULT AS "
            "IDENTITY PRIMARY KEY, b BYTEA, r BIGINT);");
  EXPECT_EQ(render_step("no {tokens} here", Dialect::postgres), "no {tokens} here");
}

TEST(Store, CreatesTheSchemaAndReopens) {
  testutil::TempDir dir;
  const std::string path = dir.file("s.sqlite");
  {
    auto s = Store::open(path);
    ASSERT_TRUE(s) << s.error().message;
    EXPECT_EQ(s->schema_version(), kSchemaVersion);
    EXPECT_EQ(*s->integrity_check(), "ok");
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  // WAL mode, readable by the sqlite3 tool (here, a connection of its own).
  RawDb raw(path);
  EXPECT_EQ(raw.text("PRAGMA journal_mode"), "wal");
}

TEST(Store, AnIMUsModelLearntLaterIsKeptAndNeverBlanked) {
  testutil::TempDir dir;
  const std::string path = dir.file("s.sqlite");
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  auto first = s->imu("SN1234", "");  // first seen through an import: no model
  ASSERT_TRUE(first);
  auto again = s->imu("SN1234", "KVH-1750");
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *first);
  ASSERT_TRUE(s->imu("SN1234", ""));
  RawDb raw(path);
  EXPECT_EQ(raw.text("SELECT model FROM imus WHERE serial = 'SN1234'"), "KVH-1750");
}

TEST(Store, RefusesANewerSchemaAndNonDatabases) {
  testutil::TempDir dir;
  {
    auto s = Store::open(dir.file("new.sqlite"));
    ASSERT_TRUE(s);
  }
  {
    RawDb raw(dir.file("new.sqlite"));  // a newer ratebench's store
    raw.exec("PRAGMA user_version=99");
  }
  auto s = Store::open(dir.file("new.sqlite"));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::kBadInput);
  EXPECT_THAT(s.error().message, HasSubstr("newer than this ratebench"));
  testutil::write_file(dir.file("junk.sqlite"),
                       "this is not a database, just text that is long enough to matter......");
  auto j = Store::open(dir.file("junk.sqlite"));
  ASSERT_FALSE(j);
  EXPECT_EQ(j.error().kind, ErrorKind::kBadInput);
}

TEST(Store, Version3NamesTheStepKindsStoredAsOrdinals) {
  testutil::TempDir dir;
  const std::string path = dir.file("old.sqlite");
  // Steps as a version-2 store holds them: the ordinal of the runner's old
  // step enum, with the plan line as the name.
  const std::vector<std::pair<std::string, std::string>> old = {
      {"home axis 1", "0"},
      {"move axis 1 by 90 deg at 20 deg/s", "1"},
      {"turn axis 1 at 10 deg/s", "2"},
      {"stop axis 1", "3"},
      {"settle 2 s until in position", "4"},
      {"record 180 s as before", "5"},
      {"power cycle (off 10 s)", "6"},
      {"prompt: Mount the fixture", "7"},
      {"repeat 10x (retry 1)", "8"},
      {"for each face in 6 values", "8"},
      {"estimate rotation (8 outputs)", "9"},
      {"report repeatability", "10"},
  };
  {
    RawDb raw(path);  // a version-2 store, by that version's own SQL
    for (size_t i = 0; i < 2; ++i) raw.exec(kSqliteSteps[i]);
    raw.exec("PRAGMA user_version=2");
    raw.exec("INSERT INTO runs(procedure_name, started_utc, writer_pid, writer_host) VALUES ('old', 'x', 1, 'h')");
    for (size_t i = 0; i < old.size(); ++i) {
      raw.exec("INSERT INTO steps(run_id, seq, name, kind, started_utc) VALUES (1, " + std::to_string(i + 1) + ", '" +
               old[i].first + "', '" + old[i].second + "', 'x')");
    }
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  RawDb raw(path);
  EXPECT_EQ(raw.text("SELECT group_concat(kind, ' ') FROM (SELECT kind FROM steps ORDER BY seq)"),
            "home move rate stop settle record power prompt repeat for-each estimate report");
}

log::Log random_log(size_t rows, uint64_t seed) {
  log::Log g;
  g.header.comments = {"round trip"};
  g.header.set_meta("lat_deg", "47.92");
  for (int c = 0; c < log::kNumColumns; ++c) g.header.present |= log::bit(static_cast<Column>(c));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const char* labels[] = {"+x", "", "rot:z:-360", "-y@90"};
  double t = 0.0;
  for (size_t i = 0; i < rows; ++i) {
    t += 0.0005 * (1.0 + 1e-3 * std::abs(n(rng)));  // about 2 kHz, uneven on purpose
    g.data[Column::t].push_back(t);
    for (int c = 1; c < log::kNumNumericColumns; ++c)
      g.data.values[static_cast<size_t>(c)].push_back(n(rng) * std::pow(10.0, -c));
    g.data.pos.push_back(g.data.intern_label(labels[(i / 3000) % 4]));
  }
  return g;
}

TEST(Store, ExportThenImportRoundTripsEverySampleExactly) {
  testutil::TempDir dir;
  const log::Log g = random_log(50000, 3);
  ASSERT_TRUE(log::write_log(dir.file("in.csv"), g));
  auto s = Store::open(dir.file("s.sqlite"));
  ASSERT_TRUE(s);
  auto imp = import_log(*s, dir.file("in.csv"), "SN1", "test");
  ASSERT_TRUE(imp) << imp.error().message;
  EXPECT_EQ(imp->samples, 50000);
  ASSERT_TRUE(export_trial(*s, imp->trial_id, dir.file("out.csv")));
  auto back = log::read_log(dir.file("out.csv"));
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->header.metadata, g.header.metadata);
  EXPECT_EQ(back->header.comments, g.header.comments);
  ASSERT_EQ(back->data.rows(), g.data.rows());
  for (int c = 0; c < log::kNumNumericColumns; ++c) {
    ASSERT_EQ(std::memcmp(back->data.values[static_cast<size_t>(c)].data(),
                          g.data.values[static_cast<size_t>(c)].data(), g.data.rows() * sizeof(double)),
              0)
        << log::column_name(static_cast<Column>(c));
  }
  for (size_t i = 0; i < g.data.rows(); i += 997) ASSERT_EQ(back->data.pos_label(i), g.data.pos_label(i));
  // And import of the export gives the same samples again.
  auto imp2 = import_log(*s, dir.file("out.csv"), "SN1", "test");
  ASSERT_TRUE(imp2);
  auto again = s->read_trial(imp2->trial_id);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->data[Column::gz], g.data[Column::gz]);
}

TEST(Store, ChunksHoldAboutOneSecondAndTheirSums) {
  testutil::TempDir dir;
  const log::Log g = random_log(20000, 4);  // about 10 s at 2 kHz
  ASSERT_TRUE(log::write_log(dir.file("in.csv"), g));
  auto s = Store::open(dir.file("s.sqlite"));
  auto imp = import_log(*s, dir.file("in.csv"), "SN1", "test");
  ASSERT_TRUE(imp);
  std::vector<Column> cols;
  auto sums = s->chunk_summaries(imp->trial_id, &cols);
  ASSERT_TRUE(sums);
  EXPECT_GE(sums->size(), 9u);
  EXPECT_LE(sums->size(), 12u);
  double total = 0.0, n = 0;
  const size_t gz = static_cast<size_t>(std::find(cols.begin(), cols.end(), Column::gz) - cols.begin());
  for (const auto& c : *sums) {
    EXPECT_LT(c.t1_s - c.t0_s, 1.0);
    total += c.sum[gz];
    n += static_cast<double>(c.n);
  }
  double ref = 0.0;
  for (double v : g.data[Column::gz]) ref += v;
  EXPECT_EQ(n, 20000);
  EXPECT_NEAR(total, ref, 1e-9);
}

TEST(Store, ImportOfABadLogKeepsWhatCameBeforeAndSaysWhere) {
  testutil::TempDir dir;
  std::string text = "t,gx\n";
  for (int i = 1; i <= 5000; ++i) text += std::to_string(i * 0.01) + ",0.5\n";
  text += "50.01,abc\n";
  testutil::write_file(dir.file("bad.csv"), text);
  auto s = Store::open(dir.file("s.sqlite"));
  auto imp = import_log(*s, dir.file("bad.csv"), "SN1", "test");
  ASSERT_FALSE(imp);
  EXPECT_EQ(imp.error().kind, ErrorKind::kBadInput);
  EXPECT_THAT(imp.error().message, HasSubstr("bad.csv:5002:2 (gx): non-numeric value"));
  auto trials = s->trials();
  ASSERT_TRUE(trials);
  ASSERT_EQ(trials->size(), 1u);
  EXPECT_EQ((*trials)[0].state, "aborted");
  EXPECT_EQ((*trials)[0].samples, 5000);
  auto runs = s->runs();
  EXPECT_EQ((*runs)[0].outcome, "aborted");
  EXPECT_THAT((*runs)[0].abort_reason, HasSubstr("non-numeric"));
}

TEST(Store, RunsKeepTheProcedureTextAndItsSha256) {
  testutil::TempDir dir;
  auto s = Store::open(dir.file("s.sqlite"));
  RunInfo r;
  r.procedure_name = "p";
  r.procedure_text = "abc";
  const int64_t run = *s->begin_run(r);
  RawDb raw(s->path());
  const std::string id = std::to_string(run);
  EXPECT_EQ(raw.text("SELECT procedure_text FROM runs WHERE id = " + id), "abc");
  // FIPS 180-4's example digest of "abc".
  EXPECT_EQ(raw.text("SELECT procedure_sha256 FROM runs WHERE id = " + id),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Store, MeasurementsAndEventsAreKept) {
  testutil::TempDir dir;
  auto s = Store::open(dir.file("s.sqlite"));
  const int64_t imu = *s->imu("SN7", "KVH 1750");
  EXPECT_EQ(*s->imu("SN7"), imu);
  RunInfo r;
  r.procedure_name = "gyrocompass";
  r.imu_id = imu;
  const int64_t run = *s->begin_run(r);
  TrialInfo t;
  t.run_id = run;
  t.imu_id = imu;
  t.seq = 1;
  const int64_t trial = *s->begin_trial(t);
  Measurement m;
  m.trial_id = trial;
  m.name = "yaw";
  m.value = 123.4;
  m.unit = "deg";
  m.sigma = 0.5;
  m.lo = 0;
  m.hi = 360;
  m.verdict = "PASS";
  ASSERT_TRUE(s->add_measurement(m));
  ASSERT_TRUE(s->add_event(run, trial, "operator", "remounted"));
  auto ms = s->measurements(trial);
  ASSERT_EQ(ms->size(), 1u);
  EXPECT_EQ((*ms)[0].verdict, "PASS");
  EXPECT_EQ(*(*ms)[0].sigma, 0.5);
  m.verdict = "MAYBE";
  EXPECT_FALSE(s->add_measurement(m));  // the schema checks verdicts

  // A batch is stored whole or not at all.
  Measurement a = m, b = m;
  a.name = "roll";
  a.verdict = "INFO";
  b.name = "pitch";
  b.verdict = "INFO";
  auto ids = s->add_measurements({a, b});
  ASSERT_TRUE(ids) << ids.error().message;
  EXPECT_EQ(ids->size(), 2u);
  EXPECT_EQ(s->measurements(trial)->size(), 3u);
  b.verdict = "MAYBE";
  EXPECT_FALSE(s->add_measurements({a, b}));
  EXPECT_EQ(s->measurements(trial)->size(), 3u);
  EXPECT_TRUE(s->add_measurements({a}));  // no transaction was left open
  EXPECT_EQ(s->measurements(trial)->size(), 4u);

  // A non-finite estimate is kept, as a FAIL with its reason (value NULL),
  // and refused as anything else.
  Measurement bad = m;
  bad.name = "azimuth";
  bad.value = std::nan("");
  bad.verdict = "PASS";
  EXPECT_FALSE(s->add_measurement(bad));
  bad.verdict = "FAIL";
  EXPECT_FALSE(s->add_measurement(bad));  // no reason
  bad.reason = "the estimator gave NaN";
  ASSERT_TRUE(s->add_measurement(bad));
  auto all = s->measurements(trial);
  ASSERT_EQ(all->size(), 5u);
  EXPECT_TRUE(std::isnan(all->back().value));
  EXPECT_EQ(all->back().verdict, "FAIL");
  EXPECT_EQ(all->back().reason, "the estimator gave NaN");

  // A term the record cannot resolve: undetermined (NULL value) with its
  // upper bound and verdict UNRESOLVED; a bound never rides on a number.
  Measurement term = m;
  term.name = "bias_instability_x";
  term.value = std::nan("");
  term.sigma.reset();
  term.verdict = "UNRESOLVED";
  term.upper_bound = 0.02;
  EXPECT_FALSE(s->add_measurement(term));  // no reason
  term.reason = "not resolved by this record";
  ASSERT_TRUE(s->add_measurement(term));
  Measurement no_bound = term;
  no_bound.upper_bound.reset();
  EXPECT_FALSE(s->add_measurement(no_bound));  // UNRESOLVED needs its bound
  Measurement bound_on_number = term;
  bound_on_number.value = 0.01;
  EXPECT_FALSE(s->add_measurement(bound_on_number));
  all = s->measurements(trial);
  ASSERT_EQ(all->size(), 6u);
  EXPECT_TRUE(std::isnan(all->back().value));
  EXPECT_EQ(all->back().verdict, "UNRESOLVED");
  ASSERT_TRUE(all->back().upper_bound);
  EXPECT_EQ(*all->back().upper_bound, 0.02);
  EXPECT_FALSE(all->back().sigma);
  EXPECT_FALSE((*all)[4].upper_bound);  // the FAIL above has none
}

TEST(Store, AVersion4StoreIsMigratedAndTakesUnresolvedTerms) {
  testutil::TempDir dir;
  const std::string path = dir.file("v4.sqlite");
  {
    RawDb raw(path);  // the schema as version 4 left it, by its own SQL
    for (size_t i = 0; i < 4; ++i) raw.exec(kSqliteSteps[i]);
    raw.exec("PRAGMA user_version=4");
    raw.exec("INSERT INTO imus(serial) VALUES ('SN1')");
    raw.exec("INSERT INTO runs(procedure_name, started_utc, writer_pid, writer_host) VALUES ('p', 'x', 1, 'h')");
    raw.exec("INSERT INTO trials(run_id, imu_id, seq, power_on_utc, state) VALUES (1, 1, 1, 'x', 'complete')");
    raw.exec(
        "INSERT INTO measurements(trial_id, name, value, unit, verdict, created_utc, reason) "
        "VALUES (1, 'allan.arw_x', 0.05, 'deg/sqrt(h)', 'PASS', 'x', ''), "
        "(1, 'rotation.azimuth', NULL, 'deg', 'FAIL', 'x', 'NaN')");
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto ms = s->measurements(1);
  ASSERT_TRUE(ms);
  ASSERT_EQ(ms->size(), 2u);
  EXPECT_EQ((*ms)[0].value, 0.05);
  EXPECT_EQ((*ms)[0].verdict, "PASS");
  EXPECT_TRUE(std::isnan((*ms)[1].value));
  EXPECT_EQ((*ms)[1].reason, "NaN");
  EXPECT_FALSE((*ms)[1].upper_bound);
  Measurement term;
  term.trial_id = 1;
  term.name = "allan.bias_instability_x";
  term.value = std::nan("");
  term.unit = "deg/h";
  term.verdict = "UNRESOLVED";
  term.upper_bound = 0.1;
  term.reason = "not resolved by this record";
  ASSERT_TRUE(s->add_measurement(term)) << "the migrated CHECK takes UNRESOLVED";
  EXPECT_EQ(*s->integrity_check(), "ok");
}

TEST(Store, AVersion6StoreGivesItsRunsAndTrialsUuids) {
  testutil::TempDir dir;
  const std::string path = dir.file("v6.sqlite");
  {
    RawDb raw(path);  // the schema as version 6 left it, by its own SQL
    for (size_t i = 0; i < 6; ++i) raw.exec(kSqliteSteps[i]);
    raw.exec("PRAGMA user_version=6");
    raw.exec("INSERT INTO imus(serial) VALUES ('SN1')");
    raw.exec("INSERT INTO runs(procedure_name, started_utc, writer_pid, writer_host) VALUES ('p', 'x', 1, 'h')");
    raw.exec(
        "INSERT INTO trials(run_id, imu_id, seq, power_on_utc, state) VALUES (1, 1, 1, 'a', 'complete'), "
        "(1, 1, 2, 'b', 'complete')");
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto t = s->trials();
  ASSERT_TRUE(t);
  ASSERT_EQ(t->size(), 2u);
  // xxxxxxxx-xxxx-4xxx-[89ab]xxx-xxxxxxxxxxxx, lowercase hex (RFC 4122 version 4).
  const auto is_v4 = [](const std::string& u) {
    if (u.size() != 36 || u[14] != '4' || std::string("89ab").find(u[19]) == std::string::npos) return false;
    for (size_t i = 0; i < u.size(); ++i) {
      const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
      if (dash != (u[i] == '-')) return false;
      if (!dash && std::string("0123456789abcdef").find(u[i]) == std::string::npos) return false;
    }
    return true;
  };
  EXPECT_TRUE(is_v4((*t)[0].uuid)) << (*t)[0].uuid;
  EXPECT_TRUE(is_v4((*t)[1].uuid)) << (*t)[1].uuid;
  EXPECT_NE((*t)[0].uuid, (*t)[1].uuid);
  EXPECT_EQ((*t)[0].id, 1);  // the local ids stay, for display
  // New rows get theirs from the program, in the same form.
  RunInfo ri;
  ri.procedure_name = "q";
  auto run = s->begin_run(ri);
  ASSERT_TRUE(run);
  TrialInfo ti;
  ti.run_id = *run;
  ti.imu_id = 1;
  ti.seq = 1;
  auto trial = s->begin_trial(ti);
  ASSERT_TRUE(trial);
  t = s->trials();
  ASSERT_EQ(t->size(), 3u);
  EXPECT_TRUE(is_v4(t->back().uuid)) << t->back().uuid;
  EXPECT_EQ(*s->integrity_check(), "ok");
}

TEST(Store, AVersion2StoreIsMigratedAndKeepsItsMeasurements) {
  testutil::TempDir dir;
  const std::string path = dir.file("v2.sqlite");
  {
    RawDb raw(path);  // the schema as version 2 left it, by its own SQL
    for (size_t i = 0; i < 2; ++i) raw.exec(kSqliteSteps[i]);
    raw.exec("PRAGMA user_version=2");
    raw.exec("INSERT INTO imus(serial) VALUES ('SN1')");
    raw.exec("INSERT INTO runs(procedure_name, started_utc, writer_pid, writer_host) VALUES ('p', 'x', 1, 'h')");
    raw.exec("INSERT INTO trials(run_id, imu_id, seq, power_on_utc, state) VALUES (1, 1, 1, 'x', 'complete')");
    raw.exec(
        "INSERT INTO measurements(trial_id, name, value, unit, verdict, created_utc) "
        "VALUES (1, 'rotation.azimuth', 41.5, 'deg', 'INFO', 'x')");
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto ms = s->measurements(1);
  ASSERT_TRUE(ms);
  ASSERT_EQ(ms->size(), 1u);
  EXPECT_EQ((*ms)[0].value, 41.5);
  EXPECT_EQ((*ms)[0].reason, "");
  EXPECT_EQ(*s->integrity_check(), "ok");
}

TEST(Store, AVersion4StoreLearnsWhereEachInstrumentsIdentityCameFrom) {
  testutil::TempDir dir;
  const std::string path = dir.file("v4.sqlite");
  {
    RawDb raw(path);  // version 4: the table identified itself, the IMU and level rows were the bench file's
    for (size_t i = 0; i < 4; ++i) raw.exec(kSqliteSteps[i]);
    raw.exec("PRAGMA user_version=4");
    raw.exec("INSERT INTO benches(name, created_utc) VALUES ('b', 'x')");
    raw.exec(
        "INSERT INTO runs(procedure_name, started_utc, writer_pid, writer_host, bench_id) VALUES ('p', 'x', 1, 'h', "
        "1)");
    raw.exec("INSERT INTO instruments(bench_id, role, model, serial, run_id) VALUES (1, 'table', 'T1', 'S1', 1)");
    raw.exec("INSERT INTO instruments(bench_id, role, model, serial, run_id) VALUES (1, 'imu', 'KVH', 'SN1', 1)");
  }
  auto s = Store::open(path);
  ASSERT_TRUE(s) << s.error().message;
  auto p = s->run_provenance(1);
  ASSERT_TRUE(p) << p.error().message;
  ASSERT_EQ(p->instruments.size(), 2u);
  EXPECT_EQ(p->instruments[0].source, "device");
  EXPECT_EQ(p->instruments[1].source, "bench file");
  // What a unit says later replaces the bench file's row.
  auto id = s->add_instrument(1, {"level", "Nivel210", "", "", "bench file"}, 1);
  ASSERT_TRUE(id);
  ASSERT_TRUE(s->update_instrument(*id, {"level", "Nivel220", "L7", "2.1", "device"}));
  p = s->run_provenance(1);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->instruments[2].model, "Nivel220");
  EXPECT_EQ(p->instruments[2].source, "device");
  EXPECT_FALSE(s->update_instrument(*id + 100, {"level", "x", "", "", "device"}));
  EXPECT_FALSE(s->add_instrument(1, {"imu", "x", "", "", "a guess"}, 1)) << "the source is checked";
}

TEST(Store, AWriterKilledWithSigkillLosesAtMostTheOpenChunk) {
  testutil::TempDir dir;
  const std::string path = dir.file("kill.sqlite");
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(out[1], 1);
    close(out[0]);
    execl(RATEBENCH_STORE_WRITER, RATEBENCH_STORE_WRITER, path.c_str(), "400", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  FILE* f = fdopen(out[0], "r");
  char line[128];
  long long committed = 0;
  int reports = 0;
  while (fgets(line, sizeof line, f)) {
    if (std::sscanf(line, "committed %lld", &committed) == 1 && ++reports >= 15) break;
  }
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  int status = 0;
  waitpid(pid, &status, 0);
  // The writer ran on until the signal came (however late a loaded machine
  // delivers it): the last commit it reported is the one to compare with.
  while (fgets(line, sizeof line, f)) {
    long long later = 0;
    if (std::sscanf(line, "committed %lld", &later) == 1) committed = std::max(committed, later);
  }
  fclose(f);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_GE(committed, 15 * 400);

  auto s = Store::open(path);  // marks the interrupted run and trial
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(*s->integrity_check(), "ok");
  auto runs = s->runs();
  ASSERT_EQ(runs->size(), 1u);
  EXPECT_EQ((*runs)[0].outcome, "aborted");
  EXPECT_THAT((*runs)[0].abort_reason, HasSubstr("interrupted"));
  auto trials = s->trials();
  ASSERT_EQ(trials->size(), 1u);
  EXPECT_EQ((*trials)[0].state, "aborted");
  // Nothing committed is lost; what was not committed is at most one chunk (1 s).
  auto log = s->read_trial((*trials)[0].id);
  ASSERT_TRUE(log) << log.error().message;
  const auto rows = static_cast<long long>(log->data.rows());
  EXPECT_GE(rows, committed);
  EXPECT_LE(rows, committed + 400 * 2);
  const auto& t = log->data[Column::t];
  const auto& gx = log->data[Column::gx];
  for (size_t i = 0; i < t.size(); ++i) {
    ASSERT_DOUBLE_EQ(t[i], static_cast<double>(i + 1) / 400.0) << i;
    ASSERT_DOUBLE_EQ(gx[i], static_cast<double>(i) * 1e-3 + 1.0) << i;
  }
}

}  // namespace
}  // namespace ratebench::db
