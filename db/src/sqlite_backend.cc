// The SQLite backend: the embedded store a bench records into (store.h
// describes its durability; docs/schema.md its tables).
#include <openssl/evp.h>
#include <signal.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cassert>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>

#include "backend.h"
#include "schema.h"
#include "sqlite_stmt.h"

namespace ratebench::db {

namespace {

std::string hostname() {
  char buf[256] = {0};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

}  // namespace

class SqliteBackend final : public Backend {
 public:
  ~SqliteBackend() override;
  const std::string& path() const override { return path_; }
  bool is_lab_store() const override { return false; }
  int schema_version() override;
  Result<int64_t> imu(const std::string& serial, const std::string& model) override;
  Result<int64_t> bench(const std::string& name, const std::string& bench_file) override;
  Result<int64_t> add_instrument(int64_t bench_id, const InstrumentRow& row, std::optional<int64_t> run_id) override;
  Status update_instrument(int64_t instrument_id, const InstrumentRow& row) override;
  Result<int64_t> begin_run(const RunInfo& info) override;
  Status end_run(int64_t run_id, const std::string& outcome, const std::string& reason) override;
  Result<int64_t> begin_trial(const TrialInfo& info) override;
  Status end_trial(int64_t trial_id, const std::string& state) override;
  Result<int64_t> add_step(int64_t run_id, std::optional<int64_t> trial_id, int seq, const std::string& name,
                           const std::string& kind) override;
  Status end_step(int64_t step_id, const std::string& outcome, const std::string& detail_json) override;
  Result<int64_t> add_measurement(const Measurement& m) override;
  Result<std::vector<int64_t>> add_measurements(const std::vector<Measurement>& ms) override;
  Status add_event(std::optional<int64_t> run_id, std::optional<int64_t> trial_id, const std::string& kind,
                   const std::string& message) override;
  Result<StreamWriter> open_stream(int64_t trial_id, const std::string& kind, std::vector<log::Column> columns,
                                   double rate_hz, double chunk_s, int commit_chunks) override;
  Result<log::LogHeader> trial_header(int64_t trial_id) override;
  Status for_each_chunk(int64_t trial_id,
                        const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) override;
  Result<std::vector<ChunkSummary>> chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) override;
  Result<std::vector<TrialRow>> trials(const std::string& imu_serial, const std::string& from_utc,
                                       const std::string& to_utc, const std::string& bench) override;
  Result<std::vector<RunRow>> runs() override;
  Result<std::vector<std::pair<std::string, std::string>>> imus() override;
  Result<std::vector<std::pair<int64_t, std::string>>> benches() override;
  Result<std::vector<Measurement>> measurements(int64_t trial_id) override;
  Result<RunProvenance> run_provenance(int64_t run_id) override;
  Result<std::string> integrity_check() override;

 private:
  friend class StreamWriter;
  friend Result<std::unique_ptr<Backend>> open_sqlite(const std::string& path);
  Status exec(const std::string& sql);
  Error sql_error(const std::string& what) const;
  Status migrate();
  Result<log::LogHeader> trial_header(int64_t trial_id, int64_t* stream, std::vector<log::Column>* cols);
  Status mark_interrupted();

  sqlite3* db_ = nullptr;
  std::string path_;
};

// ------------------------------------------------------------------ Store

SqliteBackend::~SqliteBackend() {
  if (db_) sqlite3_close(db_);
}

Error SqliteBackend::sql_error(const std::string& what) const {
  return Error::fault(path_ + ": " + what + ": " + (db_ ? sqlite3_errmsg(db_) : "no database"));
}

Status SqliteBackend::exec(const std::string& sql) {
  char* msg = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &msg) != SQLITE_OK) {
    std::string m = msg ? msg : "unknown error";
    sqlite3_free(msg);
    return Error::fault(path_ + ": " + m);
  }
  return Status::success();
}

Result<std::unique_ptr<Backend>> open_sqlite(const std::string& path) {
  auto b = std::make_unique<SqliteBackend>();
  SqliteBackend& s = *b;
  s.path_ = path;
  if (const int rc = sqlite3_open_v2(path.c_str(), &s.db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
      rc != SQLITE_OK) {
    // A path that cannot be opened or made (no such folder, no permission) is the user's to fix.
    if (rc == SQLITE_CANTOPEN || rc == SQLITE_PERM)
      return Error::bad_input(path + ": cannot open: " + sqlite3_errmsg(s.db_));
    return s.sql_error("cannot open");
  }
  sqlite3_busy_timeout(s.db_, 5000);
  // A file that is not a database is bad input, not a fault.
  if (Status st = s.exec("PRAGMA journal_mode=WAL"); !st) {
    return Error::bad_input(path + ": not a ratebench store (" + st.error().message + ")");
  }
  if (Status st = s.exec("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON"); !st) return st.error();
  if (Status st = s.migrate(); !st) return st.error();
  if (Status st = s.mark_interrupted(); !st) return st.error();
  return std::unique_ptr<Backend>(std::move(b));
}

int SqliteBackend::schema_version() {
  Stmt st(db_, "PRAGMA user_version");
  return st.step() == SQLITE_ROW ? static_cast<int>(st.i64(0)) : -1;
}

Status SqliteBackend::migrate() {
  const int v = schema_version();
  if (v > kSchemaVersion) {
    return Error::bad_input(path_ + ": schema version " + std::to_string(v) + " is newer than this ratebench (" +
                            std::to_string(kSchemaVersion) + "): upgrade ratebench");
  }
  for (int i = v; i < kSchemaVersion; ++i) {
    // The released SQLite steps to kBaseVersion, then the shared ones.
    const std::string step = i < kBaseVersion
                                 ? std::string(kSqliteSteps[static_cast<size_t>(i)])
                                 : render_step(kSteps[static_cast<size_t>(i - kBaseVersion)], Dialect::sqlite);
    const std::string sql =
        std::string("BEGIN IMMEDIATE;") + step + "PRAGMA user_version=" + std::to_string(i + 1) + "; COMMIT;";
    if (Status st = exec(sql); !st) {
      (void)exec("ROLLBACK");
      return Error::fault(path_ + ": migration to version " + std::to_string(i + 1) + " failed: " + st.error().message);
    }
  }
  return Status::success();
}

Status SqliteBackend::mark_interrupted() {
  // A run still 'running' whose writer process on this host is gone was
  // interrupted (kill -9, crash, power loss): close it as aborted.
  std::vector<int64_t> dead;
  {
    Stmt st(db_, "SELECT id, writer_pid, writer_host FROM runs WHERE outcome = 'running'");
    const std::string host = hostname();
    while (st.step() == SQLITE_ROW) {
      const auto pid = static_cast<pid_t>(st.i64(1));
      const bool gone = st.text(2) == host && pid != getpid() && kill(pid, 0) != 0 && errno == ESRCH;
      if (gone) dead.push_back(st.i64(0));
    }
  }
  for (int64_t id : dead) {
    const std::string now = utc_now();
    const std::string reason = "interrupted: the recording process ended without closing the run";
    Stmt a(db_, "UPDATE runs SET outcome = 'aborted', abort_reason = ?1, ended_utc = ?2 WHERE id = ?3");
    a.bind(1, reason).bind(2, now).bind(3, id);
    if (a.step() != SQLITE_DONE) return sql_error("marking run aborted");
    Stmt b(db_, "UPDATE trials SET state = 'aborted' WHERE run_id = ?1 AND state = 'recording'");
    b.bind(1, id);
    if (b.step() != SQLITE_DONE) return sql_error("marking trial aborted");
    if (Status s = add_event(id, std::nullopt, "abort", reason); !s) return s;
  }
  return Status::success();
}

Result<int64_t> SqliteBackend::imu(const std::string& serial, const std::string& model) {
  // A model learnt later (an IMU first seen through an import has none) is kept; a known one is not blanked.
  Stmt ins(db_,
           "INSERT INTO imus(serial, model) VALUES (?1, ?2) ON CONFLICT(serial) DO UPDATE SET model = excluded.model "
           "WHERE excluded.model <> ''");
  ins.bind(1, serial).bind(2, model);
  if (ins.step() != SQLITE_DONE) return sql_error("adding IMU " + serial);
  Stmt q(db_, "SELECT id FROM imus WHERE serial = ?1");
  q.bind(1, serial);
  if (q.step() != SQLITE_ROW) return sql_error("finding IMU " + serial);
  return q.i64(0);
}

Result<int64_t> SqliteBackend::bench(const std::string& name, const std::string& bench_file) {
  Stmt ins(db_,
           "INSERT INTO benches(name, bench_file, created_utc) VALUES (?1, ?2, ?3) "
           "ON CONFLICT(name) DO UPDATE SET bench_file = excluded.bench_file");
  ins.bind(1, name).bind(2, bench_file).bind(3, utc_now());
  if (ins.step() != SQLITE_DONE) return sql_error("adding bench " + name);
  Stmt q(db_, "SELECT id FROM benches WHERE name = ?1");
  q.bind(1, name);
  if (q.step() != SQLITE_ROW) return sql_error("finding bench " + name);
  return q.i64(0);
}

Result<int64_t> SqliteBackend::add_instrument(int64_t bench_id, const InstrumentRow& i, std::optional<int64_t> run_id) {
  Stmt st(db_,
          "INSERT INTO instruments(bench_id, role, model, serial, firmware, run_id, source) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
  st.bind(1, bench_id).bind(2, i.role).bind(3, i.model).bind(4, i.serial).bind(5, i.firmware).bind(6, run_id);
  st.bind(7, i.source);
  if (st.step() != SQLITE_DONE) return sql_error("adding instrument " + i.role);
  return sqlite3_last_insert_rowid(db_);
}

Status SqliteBackend::update_instrument(int64_t instrument_id, const InstrumentRow& i) {
  Stmt st(db_, "UPDATE instruments SET role = ?2, model = ?3, serial = ?4, firmware = ?5, source = ?6 WHERE id = ?1");
  st.bind(1, instrument_id).bind(2, i.role).bind(3, i.model).bind(4, i.serial).bind(5, i.firmware).bind(6, i.source);
  if (st.step() != SQLITE_DONE) return sql_error("updating instrument " + i.role);
  if (sqlite3_changes(db_) != 1) return Error::fault(path_ + ": no instrument " + std::to_string(instrument_id));
  return Status::success();
}

Result<int64_t> SqliteBackend::begin_run(const RunInfo& r) {
  Stmt st(db_,
          "INSERT INTO runs(bench_id, imu_id, procedure_name, procedure_text, procedure_sha256, bench_file, "
          "software_version, operator, started_utc, writer_pid, writer_host, uuid) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)");
  st.bind(1, r.bench_id).bind(2, r.imu_id).bind(3, r.procedure_name).bind(4, r.procedure_text);
  st.bind(5, sha256_hex(r.procedure_text)).bind(6, r.bench_file).bind(7, r.software_version).bind(8, r.operator_name);
  st.bind(9, utc_now()).bind(10, static_cast<int64_t>(getpid())).bind(11, hostname()).bind(12, new_uuid());
  if (st.step() != SQLITE_DONE) return sql_error("beginning run");
  return sqlite3_last_insert_rowid(db_);
}

Status SqliteBackend::end_run(int64_t run_id, const std::string& outcome, const std::string& reason) {
  Stmt st(db_, "UPDATE runs SET outcome = ?1, abort_reason = ?2, ended_utc = ?3 WHERE id = ?4");
  st.bind(1, outcome).bind(2, reason).bind(3, utc_now()).bind(4, run_id);
  if (st.step() != SQLITE_DONE) return sql_error("ending run " + std::to_string(run_id));
  return Status::success();
}

Result<int64_t> SqliteBackend::begin_trial(const TrialInfo& t) {
  Stmt st(db_,
          "INSERT INTO trials(run_id, imu_id, seq, power_on_utc, off_before_s, warmup_s, temp_c, source, header_json, "
          "simulated, uuid) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)");
  st.bind(1, t.run_id).bind(2, t.imu_id).bind(3, static_cast<int64_t>(t.seq));
  st.bind(4, t.power_on_utc.empty() ? utc_now() : t.power_on_utc);
  st.bind(5, t.off_before_s).bind(6, t.warmup_s).bind(7, t.temp_c).bind(8, t.source);
  st.bind(9, t.header_json.empty() ? std::string("{}") : t.header_json);
  st.bind(10, static_cast<int64_t>(t.simulated ? 1 : 0)).bind(11, new_uuid());
  if (st.step() != SQLITE_DONE) return sql_error("beginning trial");
  return sqlite3_last_insert_rowid(db_);
}

Status SqliteBackend::end_trial(int64_t trial_id, const std::string& state) {
  Stmt st(db_, "UPDATE trials SET state = ?1 WHERE id = ?2");
  st.bind(1, state).bind(2, trial_id);
  if (st.step() != SQLITE_DONE) return sql_error("ending trial " + std::to_string(trial_id));
  return Status::success();
}

Result<int64_t> SqliteBackend::add_step(int64_t run_id, std::optional<int64_t> trial_id, int seq,
                                        const std::string& name, const std::string& kind) {
  Stmt st(db_, "INSERT INTO steps(run_id, trial_id, seq, name, kind, started_utc) VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
  st.bind(1, run_id)
      .bind(2, trial_id)
      .bind(3, static_cast<int64_t>(seq))
      .bind(4, name)
      .bind(5, kind)
      .bind(6, utc_now());
  if (st.step() != SQLITE_DONE) return sql_error("adding step");
  return sqlite3_last_insert_rowid(db_);
}

Status SqliteBackend::end_step(int64_t step_id, const std::string& outcome, const std::string& detail_json) {
  Stmt st(db_, "UPDATE steps SET outcome = ?1, detail_json = ?2, ended_utc = ?3 WHERE id = ?4");
  st.bind(1, outcome).bind(2, detail_json).bind(3, utc_now()).bind(4, step_id);
  if (st.step() != SQLITE_DONE) return sql_error("ending step");
  return Status::success();
}

Result<int64_t> SqliteBackend::add_measurement(const Measurement& m) {
  Stmt st(db_,
          "INSERT INTO measurements(trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, "
          "estimator_version, created_utc, reason, upper_bound) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, "
          "?12, ?13, ?14)");
  // A non-finite value is stored as NULL (SQLite has no NaN), and only as a
  // FAIL with its reason, or as undetermined with its upper bound and reason.
  const bool finite = std::isfinite(m.value);
  const bool bounded = m.upper_bound && std::isfinite(*m.upper_bound);
  if (m.upper_bound && (!bounded || finite || m.reason.empty()))
    return Error::bad_input("measurement " + m.name +
                            ": an upper bound is stored only for an undetermined value (NaN), with its reason");
  if (m.verdict == "UNRESOLVED" && !bounded)
    return Error::bad_input("measurement " + m.name + ": UNRESOLVED needs the upper bound the data do give");
  if (!finite && !bounded && (m.verdict != "FAIL" || m.reason.empty()))
    return Error::bad_input("measurement " + m.name + ": a non-finite value is stored only as a FAIL with its reason");
  st.bind(1, m.trial_id).bind(2, m.step_id).bind(3, m.name).bind(5, m.unit).bind(6, m.sigma);
  st.bind(4, finite ? std::optional<double>(m.value) : std::nullopt);
  st.bind(7, m.lo).bind(8, m.hi).bind(9, m.verdict.empty() ? std::string("INFO") : m.verdict);
  st.bind(10, m.estimator).bind(11, m.estimator_version).bind(12, utc_now()).bind(13, m.reason);
  st.bind(14, bounded ? m.upper_bound : std::nullopt);
  if (st.step() != SQLITE_DONE) return sql_error("adding measurement " + m.name);
  return sqlite3_last_insert_rowid(db_);
}

Result<std::vector<int64_t>> SqliteBackend::add_measurements(const std::vector<Measurement>& ms) {
  if (Status s = exec("BEGIN IMMEDIATE"); !s) return s.error();
  std::vector<int64_t> ids;
  ids.reserve(ms.size());
  for (const Measurement& m : ms) {
    Result<int64_t> id = add_measurement(m);
    if (!id) {
      (void)exec("ROLLBACK");
      return id.error();
    }
    ids.push_back(*id);
  }
  if (Status s = exec("COMMIT"); !s) {
    (void)exec("ROLLBACK");
    return s.error();
  }
  return ids;
}

Status SqliteBackend::add_event(std::optional<int64_t> run_id, std::optional<int64_t> trial_id, const std::string& kind,
                                const std::string& message) {
  Stmt st(db_, "INSERT INTO events(run_id, trial_id, t_utc, kind, message) VALUES (?1, ?2, ?3, ?4, ?5)");
  st.bind(1, run_id).bind(2, trial_id).bind(3, utc_now()).bind(4, kind).bind(5, message);
  if (st.step() != SQLITE_DONE) return sql_error("adding event");
  return Status::success();
}

Result<StreamWriter> SqliteBackend::open_stream(int64_t trial_id, const std::string& kind,
                                                std::vector<log::Column> columns, double rate_hz, double chunk_s,
                                                int commit_chunks) {
  Stmt st(db_, "INSERT INTO streams(trial_id, kind, columns, rate_hz) VALUES (?1, ?2, ?3, ?4)");
  st.bind(1, trial_id).bind(2, kind).bind(3, columns_text(columns)).bind(4, rate_hz);
  if (st.step() != SQLITE_DONE) return sql_error("opening stream");
  StreamWriter w;
  w.store_ = this;
  w.stream_id_ = sqlite3_last_insert_rowid(db_);
  w.columns_ = std::move(columns);
  w.chunk_s_ = chunk_s;
  w.commit_chunks_ = std::max(1, commit_chunks);
  return w;
}

Result<log::LogHeader> SqliteBackend::trial_header(int64_t trial_id, int64_t* stream, std::vector<log::Column>* cols) {
  log::LogHeader h;
  Stmt t(db_, "SELECT header_json FROM trials WHERE id = ?1");
  t.bind(1, trial_id);
  if (t.step() != SQLITE_ROW) return Error::bad_input(path_ + ": no trial " + std::to_string(trial_id));
  parse_header_json(t.text(0), &h);
  h.source = path_ + " trial " + std::to_string(trial_id);
  Stmt s(db_, "SELECT id, columns FROM streams WHERE trial_id = ?1 AND kind IN ('log', 'imu') ORDER BY id LIMIT 1");
  s.bind(1, trial_id);
  if (s.step() != SQLITE_ROW)
    return Error::bad_input(path_ + ": trial " + std::to_string(trial_id) + " has no IMU samples");
  *stream = s.i64(0);
  *cols = parse_columns(s.text(1));
  for (auto c : *cols) h.present |= log::bit(c);
  return h;
}

Result<log::LogHeader> SqliteBackend::trial_header(int64_t trial_id) {
  int64_t stream = 0;
  std::vector<log::Column> cols;
  return trial_header(trial_id, &stream, &cols);
}

Status SqliteBackend::for_each_chunk(int64_t trial_id,
                                     const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) {
  int64_t stream = 0;
  std::vector<log::Column> cols;
  Result<log::LogHeader> h = trial_header(trial_id, &stream, &cols);
  if (!h) return h.error();
  log::LogData block;
  {
    Stmt l(db_, "SELECT label FROM stream_labels WHERE stream_id = ?1 ORDER BY idx");
    l.bind(1, stream);
    while (l.step() == SQLITE_ROW) block.pos_labels.push_back(l.text(0));
  }
  Stmt c(db_, "SELECT n, data FROM chunks WHERE stream_id = ?1 ORDER BY seq");
  c.bind(1, stream);
  int rc;
  while ((rc = c.step()) == SQLITE_ROW) {
    const auto n = static_cast<size_t>(c.i64(0));
    if (!decode_chunk(cols, n, static_cast<const unsigned char*>(c.blob(1)), c.bytes(1), &block))
      return Error::fault(path_ + ": chunk of stream " + std::to_string(stream) + " is corrupt");
    if (Status s = fn(*h, block); !s) return s;
  }
  if (rc != SQLITE_DONE) return sql_error("reading trial " + std::to_string(trial_id));
  return Status::success();
}

Result<std::vector<ChunkSummary>> SqliteBackend::chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) {
  Stmt s(db_, "SELECT id, columns FROM streams WHERE trial_id = ?1 AND kind IN ('log', 'imu') ORDER BY id LIMIT 1");
  s.bind(1, trial_id);
  if (s.step() != SQLITE_ROW)
    return Error::bad_input(path_ + ": trial " + std::to_string(trial_id) + " has no IMU samples");
  const int64_t stream = s.i64(0);
  *columns = parse_columns(s.text(1));
  std::vector<ChunkSummary> out;
  Stmt c(db_, "SELECT t0_s, t1_s, n, sums FROM chunks WHERE stream_id = ?1 ORDER BY seq");
  c.bind(1, stream);
  const size_t k = columns->size();
  while (c.step() == SQLITE_ROW) {
    ChunkSummary cs;
    cs.t0_s = c.f64(0);
    cs.t1_s = c.f64(1);
    cs.n = c.i64(2);
    if (c.bytes(3) != 2 * k * sizeof(double)) return Error::fault(path_ + ": chunk summary is corrupt");
    const auto* d = static_cast<const double*>(c.blob(3));
    cs.sum.assign(d, d + k);
    cs.sum2.assign(d + k, d + 2 * k);
    out.push_back(std::move(cs));
  }
  return out;
}

Result<std::vector<TrialRow>> SqliteBackend::trials(const std::string& imu_serial, const std::string& from_utc,
                                                    const std::string& to_utc, const std::string& bench) {
  Stmt st(
      db_,
      "SELECT t.id, t.run_id, t.imu_id, i.serial, t.seq, t.power_on_utc, t.state, t.source, r.procedure_name, "
      "(SELECT COALESCE(SUM(c.n), 0) FROM chunks c JOIN streams s ON c.stream_id = s.id "
      "  WHERE s.trial_id = t.id AND s.kind IN ('log', 'imu')), "
      "(SELECT COALESCE(MAX(c.t1_s) - MIN(c.t0_s), 0) FROM chunks c JOIN streams s ON c.stream_id = s.id "
      "  WHERE s.trial_id = t.id AND s.kind IN ('log', 'imu')), t.simulated, t.uuid, COALESCE(b.name, '') "
      "FROM trials t JOIN imus i ON t.imu_id = i.id JOIN runs r ON t.run_id = r.id "
      "LEFT JOIN benches b ON r.bench_id = b.id "
      "WHERE (?1 = '' OR i.serial = ?1) AND (?2 = '' OR t.power_on_utc >= ?2) AND (?3 = '' OR t.power_on_utc <= ?3) "
      "AND (?4 = '' OR b.name = ?4) ORDER BY t.power_on_utc, t.id");
  st.bind(1, imu_serial).bind(2, from_utc).bind(3, to_utc).bind(4, bench);
  std::vector<TrialRow> out;
  while (st.step() == SQLITE_ROW) {
    TrialRow r;
    r.id = st.i64(0);
    r.run_id = st.i64(1);
    r.imu_id = st.i64(2);
    r.imu_serial = st.text(3);
    r.seq = static_cast<int>(st.i64(4));
    r.power_on_utc = st.text(5);
    r.state = st.text(6);
    r.source = st.text(7);
    r.procedure_name = st.text(8);
    r.samples = st.i64(9);
    r.duration_s = st.f64(10);
    r.simulated = st.i64(11) != 0;
    r.uuid = st.text(12);
    r.bench_name = st.text(13);
    out.push_back(r);
  }
  return out;
}

Result<std::vector<RunRow>> SqliteBackend::runs() {
  Stmt st(db_,
          "SELECT r.id, r.procedure_name, r.started_utc, COALESCE(r.ended_utc, ''), r.outcome, r.abort_reason, "
          "r.operator, COALESCE(i.serial, ''), (SELECT COUNT(*) FROM trials t WHERE t.run_id = r.id) "
          "FROM runs r LEFT JOIN imus i ON r.imu_id = i.id ORDER BY r.id");
  std::vector<RunRow> out;
  while (st.step() == SQLITE_ROW) {
    out.push_back(
        {st.i64(0), st.text(1), st.text(2), st.text(3), st.text(4), st.text(5), st.text(6), st.text(7), st.i64(8), {}});
  }
  return out;
}

Result<RunProvenance> SqliteBackend::run_provenance(int64_t run_id) {
  RunProvenance p;
  Stmt r(db_,
         "SELECT r.software_version, COALESCE(b.name, ''), COALESCE(i.model, '') FROM runs r "
         "LEFT JOIN benches b ON r.bench_id = b.id LEFT JOIN imus i ON r.imu_id = i.id WHERE r.id = ?1");
  r.bind(1, run_id);
  if (r.step() != SQLITE_ROW) return Error::bad_input(path_ + ": no run " + std::to_string(run_id));
  p.software_version = r.text(0);
  p.bench_name = r.text(1);
  p.imu_model = r.text(2);
  Stmt in(db_, "SELECT role, model, serial, firmware, source FROM instruments WHERE run_id = ?1 ORDER BY id");
  in.bind(1, run_id);
  int rc;
  while ((rc = in.step()) == SQLITE_ROW) {
    p.instruments.push_back({in.text(0), in.text(1), in.text(2), in.text(3), in.text(4)});
  }
  if (rc != SQLITE_DONE) return sql_error("reading the instruments of run " + std::to_string(run_id));
  return p;
}

Result<std::vector<std::pair<std::string, std::string>>> SqliteBackend::imus() {
  Stmt st(db_, "SELECT serial, model FROM imus ORDER BY serial");
  std::vector<std::pair<std::string, std::string>> out;
  while (st.step() == SQLITE_ROW) out.emplace_back(st.text(0), st.text(1));
  return out;
}

Result<std::vector<std::pair<int64_t, std::string>>> SqliteBackend::benches() {
  Stmt st(db_, "SELECT id, name FROM benches ORDER BY id");
  std::vector<std::pair<int64_t, std::string>> out;
  while (st.step() == SQLITE_ROW) out.emplace_back(st.i64(0), st.text(1));
  return out;
}

Result<std::vector<Measurement>> SqliteBackend::measurements(int64_t trial_id) {
  Stmt st(db_,
          "SELECT trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, estimator_version, reason, "
          "upper_bound FROM measurements WHERE trial_id = ?1 ORDER BY id");
  st.bind(1, trial_id);
  std::vector<Measurement> out;
  while (st.step() == SQLITE_ROW) {
    Measurement m;
    m.trial_id = st.i64(0);
    if (!st.null(1)) m.step_id = st.i64(1);
    m.name = st.text(2);
    m.value = st.null(3) ? std::numeric_limits<double>::quiet_NaN() : st.f64(3);
    m.unit = st.text(4);
    if (!st.null(5)) m.sigma = st.f64(5);
    if (!st.null(6)) m.lo = st.f64(6);
    if (!st.null(7)) m.hi = st.f64(7);
    m.verdict = st.text(8);
    m.estimator = st.text(9);
    m.estimator_version = st.text(10);
    m.reason = st.text(11);
    if (!st.null(12)) m.upper_bound = st.f64(12);
    out.push_back(m);
  }
  return out;
}

Result<std::string> SqliteBackend::integrity_check() {
  Stmt st(db_, "PRAGMA integrity_check");
  std::string out;
  while (st.step() == SQLITE_ROW) out += st.text(0);
  return out;
}

// ------------------------------------------------------------ StreamWriter

StreamWriter::StreamWriter(StreamWriter&& o) noexcept { *this = std::move(o); }
StreamWriter& StreamWriter::operator=(StreamWriter&& o) noexcept {
  if (this != &o) {
    store_ = std::exchange(o.store_, nullptr);
    stream_id_ = o.stream_id_;
    columns_ = std::move(o.columns_);
    pending_ = std::move(o.pending_);
    seq_ = o.seq_;
    committed_rows_ = o.committed_rows_;
    commit_chunks_ = o.commit_chunks_;
    uncommitted_chunks_ = o.uncommitted_chunks_;
    uncommitted_rows_ = o.uncommitted_rows_;
    chunk_s_ = o.chunk_s_;
    labels_written_ = std::move(o.labels_written_);
  }
  return *this;
}
StreamWriter::~StreamWriter() {
  if (store_) (void)flush();
}

Status StreamWriter::append(const log::LogData& data) {
  const size_t n = data.rows();
  const auto& t = data[log::Column::t];
  for (size_t i = 0; i < n; ++i) {
    const size_t have = pending_.rows();
    if (have > 0 && (t[i] - pending_[log::Column::t].front() >= chunk_s_ || have >= kMaxChunkRows)) {
      if (Status s = write_chunk(); !s) return s;
    }
    for (auto c : columns_) {
      if (c == log::Column::pos) {
        pending_.pos.push_back(pending_.intern_label(data.pos_label(i)));
      } else {
        pending_[c].push_back(data[c][i]);
      }
    }
  }
  return Status::success();
}

Status StreamWriter::write_chunk() {
  const size_t n = pending_.rows();
  if (n == 0) return Status::success();
  sqlite3* db = store_->db_;
  if (uncommitted_chunks_ == 0) {
    if (Status s = store_->exec("BEGIN IMMEDIATE"); !s) return s;
  }
  // New labels first, so a committed chunk never refers to a missing label.
  for (size_t k = labels_written_.size(); k < pending_.pos_labels.size(); ++k) {
    Stmt l(db, "INSERT INTO stream_labels(stream_id, idx, label) VALUES (?1, ?2, ?3)");
    l.bind(1, stream_id_).bind(2, static_cast<int64_t>(k)).bind(3, pending_.pos_labels[k]);
    if (l.step() != SQLITE_DONE) return store_->sql_error("writing stream labels");
    labels_written_.push_back(pending_.pos_labels[k]);
  }
  std::vector<unsigned char> blob;
  std::vector<double> sums(2 * columns_.size(), 0.0);
  for (size_t k = 0; k < columns_.size(); ++k) {
    const auto c = columns_[k];
    if (c == log::Column::pos) {
      const auto* p = reinterpret_cast<const unsigned char*>(pending_.pos.data());
      blob.insert(blob.end(), p, p + n * sizeof(int32_t));
    } else {
      const auto& v = pending_[c];
      const auto* p = reinterpret_cast<const unsigned char*>(v.data());
      blob.insert(blob.end(), p, p + n * sizeof(double));
      double s = 0.0, s2 = 0.0;
      for (double x : v) {
        s += x;
        s2 += x * x;
      }
      sums[k] = s;
      sums[columns_.size() + k] = s2;
    }
  }
  const auto& t = pending_[log::Column::t];
  Stmt st(db, "INSERT INTO chunks(stream_id, seq, t0_s, t1_s, n, data, sums) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)");
  st.bind(1, stream_id_).bind(2, seq_).bind(3, t.front()).bind(4, t.back()).bind(5, static_cast<int64_t>(n));
  st.bind_blob(6, blob.data(), blob.size()).bind_blob(7, sums.data(), sums.size() * sizeof(double));
  if (st.step() != SQLITE_DONE) return store_->sql_error("writing chunk");
  ++seq_;
  pending_.clear();
  uncommitted_rows_ += static_cast<int64_t>(n);
  if (++uncommitted_chunks_ >= commit_chunks_) return commit();
  return Status::success();
}

Status StreamWriter::commit() {
  if (uncommitted_chunks_ == 0) return Status::success();
  if (Status s = store_->exec("COMMIT"); !s) return s;
  uncommitted_chunks_ = 0;
  committed_rows_ += uncommitted_rows_;
  uncommitted_rows_ = 0;
  return Status::success();
}

Status StreamWriter::flush() {
  if (!store_) return Status::success();
  if (Status s = write_chunk(); !s) return s;
  return commit();
}

}  // namespace ratebench::db
