// db sync: the local SQLite store into the lab store (sync.h).
#include "ratebench/db/sync.h"

#include <sys/socket.h>

#include <map>

#include "backend.h"
#include "pg_conn.h"
#include "sqlite_stmt.h"

namespace ratebench::db {

namespace {

using pg::p;

std::optional<std::string> opt_text(const Stmt& s, int c) {
  return s.null(c) ? std::nullopt : std::optional<std::string>(s.text(c));
}
std::optional<double> opt_f64(const Stmt& s, int c) {
  return s.null(c) ? std::nullopt : std::optional<double>(s.f64(c));
}
template <class K>
std::optional<std::string> mapped(const std::map<K, int64_t>& m, const Stmt& s, int c) {
  if (s.null(c)) return std::nullopt;
  auto it = m.find(s.i64(c));
  return it == m.end() ? std::nullopt : std::optional<std::string>(std::to_string(it->second));
}

// Days from 1970-01-01 to y-m-d (proleptic Gregorian; Howard Hinnant's
// days_from_civil), for the binary COPY of a DATE.
int64_t days_from_civil(int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<int64_t>(doe) - 719468;
}
int32_t pg_date(const std::string& month) {  // days since 2000-01-01
  int y = 1970, m = 1;
  std::sscanf(month.c_str(), "%4d-%2d", &y, &m);
  return static_cast<int32_t>(days_from_civil(y, static_cast<unsigned>(m), 1) - days_from_civil(2000, 1, 1));
}

class Syncer {
 public:
  Syncer(sqlite3* local, pg::Conn& lab, const std::string& local_path, const SyncOptions& o)
      : db_(local), lab_(lab), path_(local_path), o_(o) {}

  Status run(int64_t local_run, SyncResult* out) {
    // One read snapshot of the local store for the whole run: labels,
    // trials' states and chunks agree with each other.
    if (sqlite3_exec(db_, "BEGIN", nullptr, nullptr, nullptr) != SQLITE_OK) return local_error("reading");
    Status s = run_in_snapshot(local_run, out);
    (void)sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr);
    return s;
  }

 private:
  struct StreamToSend {
    int64_t local_id, lab_id;
    std::string month;
    int64_t trial_local;
  };

  Error local_error(const std::string& what) const {
    return Error::fault(path_ + ": " + what + ": " + sqlite3_errmsg(db_));
  }

  Result<int64_t> one_id(const std::string& sql, const std::vector<pg::Param>& params) {
    Result<pg::Res> r = lab_.query(sql, params);
    if (!r) return r.error();
    if (PQntuples(r->get()) != 1) return Error::fault(lab_.display() + ": no id returned");
    return pg::i64(r->get(), 0, 0);
  }

  // A row's lab id: inserted if new, else the one there by its merge key
  // (KEY: the columns of a unique constraint; any other conflict is an
  // error). Two statements, so that a row another bench committed meanwhile
  // is seen (READ COMMITTED); the bench role may only insert, so nothing is
  // updated on a conflict.
  Result<int64_t> insert_or_find(const std::string& insert, const char* key, const std::vector<pg::Param>& params,
                                 const std::string& find, const std::vector<pg::Param>& find_params) {
    Result<pg::Res> r = lab_.query(insert + " ON CONFLICT (" + key + ") DO NOTHING RETURNING id", params);
    if (!r) return r.error();
    if (PQntuples(r->get()) == 1) return pg::i64(r->get(), 0, 0);
    return one_id(find, find_params);
  }

  // One of the owner's forward-only completions (schema.h, pg_owner_functions).
  Status complete(const std::string& function, const std::vector<pg::Param>& params) {
    std::string sql = "SELECT " + function + "(";
    for (size_t i = 0; i < params.size(); ++i) sql += (i ? ", $" : "$") + std::to_string(i + 1);
    Result<pg::Res> r = lab_.query(sql + ")", params);
    if (!r) return r.error();
    return Status::success();
  }

  // The run in hand as the lab store has it: open to this login, ended
  // there (only new results to send), or another login's.
  enum class LabRun { open, ended, refused };

  // A bench's lab id: the row of this name and this login (another login's
  // bench of the same name is another row).
  Result<std::optional<int64_t>> bench_id(const Stmt& s, int name_col) {
    if (s.null(name_col)) return std::optional<int64_t>();
    const std::string name = s.text(name_col);
    if (auto it = benches_.find(name); it != benches_.end()) return std::optional<int64_t>(it->second);
    // The lab keeps a bench's first bench file; every run carries its own.
    Result<int64_t> id = insert_or_find("INSERT INTO benches(name, bench_file, created_utc) VALUES ($1, $2, $3)",
                                        "name, lab_login", {name, s.text(name_col + 1), s.text(name_col + 2)},
                                        "SELECT id FROM benches WHERE name = $1 AND lab_login = session_user", {name});
    if (!id) return id.error();
    benches_[name] = *id;
    return std::optional<int64_t>(*id);
  }

  Result<int64_t> imu_id(const std::string& serial, const std::string& model) {
    if (auto it = imus_.find(serial); it != imus_.end()) return it->second;
    Result<int64_t> id = insert_or_find("INSERT INTO imus(serial, model) VALUES ($1, $2)", "serial", {serial, model},
                                        "SELECT id FROM imus WHERE serial = $1", {serial});
    if (!id) return id.error();
    if (!model.empty()) {
      if (Status s = complete("ratebench_name_imu", {p(*id), model}); !s) return s.error();
    }
    imus_[serial] = *id;
    return *id;
  }

  Status run_in_snapshot(int64_t local_run, SyncResult* out) {
    std::map<int64_t, int64_t> trials, steps;  // local id -> lab id
    std::map<int64_t, std::string> trial_state, trial_uuid;
    std::vector<StreamToSend> streams;
    if (Status s = lab_.exec("BEGIN"); !s) return s;
    LabRun lab_run = LabRun::open;
    Status meta = metadata(local_run, &trials, &steps, &trial_state, &trial_uuid, &streams, &lab_run);
    if (!meta) {
      (void)lab_.exec("ROLLBACK");
      return meta;
    }
    if (Status s = lab_.exec("COMMIT"); !s) return s;
    if (lab_run == LabRun::refused) {
      out->runs_refused.push_back(refused_);
      return Status::success();
    }
    // Wholly there (it ends only once all of it is in): only results an
    // analysis saved since (analyze --save) are still to come.
    if (lab_run == LabRun::ended) return results(local_run, trials, steps, out);
    for (const StreamToSend& st : streams) {
      if (Status s = chunks(st, out); !s) return s;
    }
    // Measurements and events last: a trial's results arrive with (after) its samples.
    if (Status s = results(local_run, trials, steps, out); !s) return s;
    // A trial arrives as recording and takes its state (complete, aborted)
    // only now, with all its samples and results: a sync cut short never
    // leaves a complete trial with samples missing.
    for (const auto& [local, state] : trial_state) {
      if (state == "recording") continue;
      if (Status s = complete("ratebench_end_trial", {p(trials.at(local)), state}); !s) return s;
      out->trials_synced.push_back(trial_uuid[local]);
    }
    // The run ends last, and with it the lab store takes nothing more of it.
    if (run_end_.outcome != "running") {
      if (Status s = complete("ratebench_end_run", {p(run_), run_end_.ended_utc, run_end_.outcome, run_end_.reason});
          !s)
        return s;
    }
    out->trials += static_cast<int64_t>(trials.size());
    ++out->runs;
    return Status::success();
  }

  Status metadata(int64_t local_run, std::map<int64_t, int64_t>* trials, std::map<int64_t, int64_t>* steps,
                  std::map<int64_t, std::string>* trial_state, std::map<int64_t, std::string>* trial_uuid,
                  std::vector<StreamToSend>* streams, LabRun* lab_state) {
    Stmt r(db_,
           "SELECT r.uuid, r.procedure_name, r.procedure_text, r.procedure_sha256, r.bench_file, r.software_version, "
           "r.operator, r.started_utc, r.ended_utc, r.outcome, r.abort_reason, r.writer_pid, r.writer_host, "
           "i.serial, i.model, b.name, b.bench_file, b.created_utc FROM runs r LEFT JOIN imus i ON r.imu_id = i.id "
           "LEFT JOIN benches b ON r.bench_id = b.id WHERE r.id = ?1");
    r.bind(1, local_run);
    if (r.step() != SQLITE_ROW) return local_error("reading run " + std::to_string(local_run));
    Result<std::optional<int64_t>> bench = bench_id(r, 15);
    if (!bench) return bench.error();
    std::optional<int64_t> imu;
    if (!r.null(13)) {
      Result<int64_t> id = imu_id(r.text(13), r.text(14));
      if (!id) return id.error();
      imu = *id;
    }
    Result<int64_t> run = insert_or_find(
        "INSERT INTO runs(uuid, local_id, bench_id, imu_id, procedure_name, procedure_text, procedure_sha256, "
        "bench_file, software_version, operator, started_utc, ended_utc, outcome, abort_reason, writer_pid, "
        "writer_host) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16)",
        "uuid",
        {r.text(0), p(local_run), p(*bench), p(imu), r.text(1), r.text(2), r.text(3), r.text(4), r.text(5), r.text(6),
         r.text(7), std::nullopt, std::string("running"), std::string(), p(r.i64(11)), r.text(12)},
        "SELECT id FROM runs WHERE uuid = $1", {r.text(0)});
    if (!run) return run.error();
    run_ = *run;
    run_end_ = {opt_text(r, 8), r.text(9), r.text(10)};
    // A run arrives running and ends once all of it is in (run_in_snapshot);
    // only the login that delivered it adds to it (the lab store's triggers).
    Result<pg::Res> lab_run = lab_.query(
        "SELECT outcome, lab_login, lab_login = session_user, lab_login IS NULL FROM runs WHERE id = $1", {p(run_)});
    if (!lab_run) return lab_run.error();
    const bool legacy = std::string(PQgetvalue(lab_run->get(), 0, 3)) == "t";
    if (legacy) {  // from before logins were recorded: its bench's login's, and open again
      if (Status s = complete("ratebench_claim_run", {p(run_)}); !s) return s;
      Result<pg::Res> now = lab_.query("SELECT lab_login IS NOT NULL FROM runs WHERE id = $1", {p(run_)});
      if (!now) return now.error();
      if (std::string(PQgetvalue(now->get(), 0, 0)) != "t") {
        refused_ = "run " + r.text(0) +
                   " is from before the lab store recorded logins, and its bench's login is not known: the store's "
                   "owner hands it to one (docs/schema.md, Upgrading)";
        *lab_state = LabRun::refused;
        return Status::success();
      }
    } else if (std::string(PQgetvalue(lab_run->get(), 0, 2)) != "t") {
      refused_ = "run " + r.text(0) + " is the lab store's as delivered by login " + PQgetvalue(lab_run->get(), 0, 1) +
                 ", which alone adds to it (sync it as that login)";
      *lab_state = LabRun::refused;
      return Status::success();
    }
    if (!legacy && std::string(PQgetvalue(lab_run->get(), 0, 0)) != "running") {
      *lab_state = LabRun::ended;
      for (const auto& [table, ids] : {std::pair{"trials", trials}, std::pair{"steps", steps}}) {
        Result<pg::Res> m =
            lab_.query(std::string("SELECT local_id, id FROM ") + table + " WHERE run_id = $1", {p(run_)});
        if (!m) return m.error();
        for (int k = 0; k < PQntuples(m->get()); ++k) (*ids)[pg::i64(m->get(), k, 0)] = pg::i64(m->get(), k, 1);
      }
      return Status::success();
    }
    {
      Stmt in(db_,
              "SELECT n.id, n.role, n.model, n.serial, n.firmware, n.source, b.name, b.bench_file, b.created_utc "
              "FROM instruments n JOIN benches b ON n.bench_id = b.id WHERE n.run_id = ?1 ORDER BY n.id");
      in.bind(1, local_run);
      while (in.step() == SQLITE_ROW) {
        Result<std::optional<int64_t>> b = bench_id(in, 6);
        if (!b) return b.error();
        Result<int64_t> x = insert_or_find(
            "INSERT INTO instruments(run_id, local_id, bench_id, role, model, serial, firmware, source) "
            "VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            "run_id, local_id",
            {p(run_), p(in.i64(0)), p(*b), in.text(1), in.text(2), in.text(3), in.text(4), in.text(5)},
            "SELECT id FROM instruments WHERE run_id = $1 AND local_id = $2", {p(run_), p(in.i64(0))});
        if (!x) return x.error();
        if (in.text(5) == "device") {  // the unit said who it is after the lab store first had its row
          if (Status s = complete("ratebench_identify_instrument", {p(*x), in.text(2), in.text(3), in.text(4)}); !s)
            return s;
        }
      }
    }
    {
      Stmt t(db_,
             "SELECT t.id, t.uuid, i.serial, i.model, t.seq, t.power_on_utc, t.off_before_s, t.warmup_s, t.temp_c, "
             "t.state, t.source, t.header_json, t.simulated FROM trials t JOIN imus i ON t.imu_id = i.id "
             "WHERE t.run_id = ?1 ORDER BY t.id");
      t.bind(1, local_run);
      while (t.step() == SQLITE_ROW) {
        Result<int64_t> imu_lab = imu_id(t.text(2), t.text(3));
        if (!imu_lab) return imu_lab.error();
        Result<int64_t> id = insert_or_find(
            "INSERT INTO trials(uuid, local_id, run_id, imu_id, seq, power_on_utc, off_before_s, warmup_s, temp_c, "
            "state, source, header_json, simulated) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)",
            "uuid",
            {t.text(1), p(t.i64(0)), p(run_), p(*imu_lab), p(t.i64(4)), t.text(5), p(opt_f64(t, 6)), p(opt_f64(t, 7)),
             p(opt_f64(t, 8)), std::string("recording"), t.text(10), t.text(11), p(t.i64(12))},
            "SELECT id FROM trials WHERE uuid = $1", {t.text(1)});
        if (!id) return id.error();
        (*trials)[t.i64(0)] = *id;
        (*trial_state)[t.i64(0)] = t.text(9);
        (*trial_uuid)[t.i64(0)] = t.text(1);
        const std::string month = pg::month_of(t.text(5));
        Stmt s(db_, "SELECT id, kind, columns, rate_hz FROM streams WHERE trial_id = ?1 ORDER BY id");
        s.bind(1, t.i64(0));
        while (s.step() == SQLITE_ROW) {
          Result<int64_t> sid = insert_or_find(
              "INSERT INTO streams(trial_id, local_id, kind, columns, rate_hz, month) VALUES ($1, $2, $3, $4, $5, $6)",
              "trial_id, local_id", {p(*id), p(s.i64(0)), s.text(1), s.text(2), p(s.f64(3)), month},
              "SELECT id FROM streams WHERE trial_id = $1 AND local_id = $2", {p(*id), p(s.i64(0))});
          if (!sid) return sid.error();
          Stmt l(db_, "SELECT idx, label FROM stream_labels WHERE stream_id = ?1 ORDER BY idx");
          l.bind(1, s.i64(0));
          while (l.step() == SQLITE_ROW) {
            Result<pg::Res> x = lab_.query(
                "INSERT INTO stream_labels(stream_id, idx, label) VALUES ($1, $2, $3) ON CONFLICT (stream_id, idx) DO "
                "NOTHING",
                {p(*sid), p(l.i64(0)), l.text(1)});
            if (!x) return x.error();
          }
          streams->push_back({s.i64(0), *sid, month, t.i64(0)});
        }
      }
    }
    {
      Stmt s(db_,
             "SELECT id, trial_id, seq, name, kind, started_utc, ended_utc, outcome, detail_json FROM steps "
             "WHERE run_id = ?1 ORDER BY id");
      s.bind(1, local_run);
      while (s.step() == SQLITE_ROW) {
        Result<int64_t> id = insert_or_find(
            "INSERT INTO steps(run_id, local_id, trial_id, seq, name, kind, started_utc, ended_utc, outcome, "
            "detail_json) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
            "run_id, local_id",
            {p(run_), p(s.i64(0)), mapped(*trials, s, 1), p(s.i64(2)), s.text(3), s.text(4), s.text(5), opt_text(s, 6),
             s.text(7), s.text(8)},
            "SELECT id FROM steps WHERE run_id = $1 AND local_id = $2", {p(run_), p(s.i64(0))});
        if (!id) return id.error();
        if (!s.null(6)) {  // it ended after the lab store first had it
          if (Status st = complete("ratebench_end_step", {p(*id), s.text(6), s.text(7), s.text(8)}); !st) return st;
        }
        (*steps)[s.i64(0)] = *id;
      }
    }
    return Status::success();
  }

  // A stream's chunks after the last one the lab store holds, by binary
  // COPY, chunks_per_commit to a transaction.
  Status chunks(const StreamToSend& st, SyncResult* out) {
    if (Status s = pg::ensure_month_partition(lab_, st.lab_id, st.month); !s) return s;
    Result<pg::Res> last = lab_.query("SELECT COALESCE(MAX(seq), -1) FROM chunks WHERE stream_id = $1 AND month = $2",
                                      {p(st.lab_id), st.month});
    if (!last) return last.error();
    const int64_t after = pg::i64(last->get(), 0, 0);
    Stmt c(db_, "SELECT seq, t0_s, t1_s, n, data, sums FROM chunks WHERE stream_id = ?1 AND seq > ?2 ORDER BY seq");
    c.bind(1, st.local_id).bind(2, after);
    const int32_t month = pg_date(st.month);
    std::string buf;
    int in_batch = 0;
    int64_t batch_samples = 0;
    auto finish = [&]() -> Status {
      if (in_batch == 0) return Status::success();
      if (Status s = lab_.copy_put(buf); !s) return s;
      buf.clear();
      if (Status s = lab_.copy_end(); !s) return s;
      if (Status s = lab_.exec("COMMIT"); !s) return s;
      out->chunks_sent += in_batch;
      out->samples_sent += batch_samples;
      in_batch = 0;
      batch_samples = 0;
      return Status::success();
    };
    int rc;
    while ((rc = c.step()) == SQLITE_ROW) {
      if (in_batch == 0) {
        if (Status s = lab_.exec("BEGIN"); !s) return s;
        if (Status s = lab_.copy_begin(
                "COPY chunks (stream_id, seq, month, t0_s, t1_s, n, data, sums) FROM STDIN (FORMAT binary)");
            !s) {
          (void)lab_.exec("ROLLBACK");
          return s;
        }
      }
      pg::put_i16(buf, 8);
      pg::put_i32(buf, 8);
      pg::put_i64(buf, st.lab_id);
      pg::put_i32(buf, 8);
      pg::put_i64(buf, c.i64(0));
      pg::put_i32(buf, 4);
      pg::put_i32(buf, month);
      pg::put_i32(buf, 8);
      pg::put_f64(buf, c.f64(1));
      pg::put_i32(buf, 8);
      pg::put_f64(buf, c.f64(2));
      pg::put_i32(buf, 8);
      pg::put_i64(buf, c.i64(3));
      pg::put_bytes(buf, c.blob(4), c.bytes(4));
      pg::put_bytes(buf, c.blob(5), c.bytes(5));
      batch_samples += c.i64(3);
      if (buf.size() >= (1u << 20)) {  // bounded memory: hand libpq a megabyte at a time
        if (Status s = lab_.copy_put(buf); !s) return s;
        buf.clear();
      }
      if (++in_batch >= o_.chunks_per_commit) {
        if (Status s = finish(); !s) return s;
      }
    }
    if (rc != SQLITE_DONE) return local_error("reading chunks");
    return finish();
  }

  Status results(int64_t local_run, const std::map<int64_t, int64_t>& trials, const std::map<int64_t, int64_t>& steps,
                 SyncResult* out) {
    if (Status s = lab_.exec("BEGIN"); !s) return s;
    auto fail = [&](Error e) -> Status {
      (void)lab_.exec("ROLLBACK");
      return e;
    };
    Stmt m(db_,
           "SELECT m.id, m.trial_id, m.step_id, m.name, m.value, m.unit, m.sigma, m.lo, m.hi, m.verdict, m.estimator, "
           "m.estimator_version, m.created_utc, m.reason, m.upper_bound FROM measurements m "
           "JOIN trials t ON m.trial_id = t.id WHERE t.run_id = ?1 ORDER BY m.id");
    m.bind(1, local_run);
    while (m.step() == SQLITE_ROW) {
      Result<pg::Res> x = lab_.query(
          "INSERT INTO measurements(trial_id, local_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, "
          "estimator_version, created_utc, reason, upper_bound) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, "
          "$11, $12, $13, $14, $15) ON CONFLICT (trial_id, local_id) DO NOTHING",
          {mapped(trials, m, 1), p(m.i64(0)), mapped(steps, m, 2), m.text(3), p(opt_f64(m, 4)), m.text(5),
           p(opt_f64(m, 6)), p(opt_f64(m, 7)), p(opt_f64(m, 8)), m.text(9), m.text(10), m.text(11), m.text(12),
           m.text(13), p(opt_f64(m, 14))});
      if (!x) return fail(x.error());
      out->measurements_sent += std::strtoll(PQcmdTuples(x->get()), nullptr, 10);
    }
    Stmt e(db_, "SELECT id, trial_id, t_utc, kind, message FROM events WHERE run_id = ?1 ORDER BY id");
    e.bind(1, local_run);
    while (e.step() == SQLITE_ROW) {
      Result<pg::Res> x = lab_.query(
          "INSERT INTO events(run_id, local_id, trial_id, t_utc, kind, message) VALUES ($1, $2, $3, $4, $5, $6) "
          "ON CONFLICT (run_id, local_id) DO NOTHING",
          {p(run_), p(e.i64(0)), mapped(trials, e, 1), e.text(2), e.text(3), e.text(4)});
      if (!x) return fail(x.error());
      out->events_sent += std::strtoll(PQcmdTuples(x->get()), nullptr, 10);
    }
    return lab_.exec("COMMIT");
  }

  sqlite3* db_;
  pg::Conn& lab_;
  std::string path_;
  SyncOptions o_;
  int64_t run_ = 0;
  std::string refused_;  // why the run in hand is not this login's to add to (LabRun::refused)
  struct RunEnd {
    std::optional<std::string> ended_utc;
    std::string outcome, reason;
  } run_end_;
  std::map<std::string, int64_t> benches_, imus_;
};

}  // namespace

namespace {

using LocalDb = std::unique_ptr<sqlite3, int (*)(sqlite3*)>;

// The bench's store, migrated (UUIDs: schema 7) and opened read-only.
Result<LocalDb> open_local(const std::string& local_path) {
  if (is_lab_uri(local_path)) return Error::bad_input("--from takes a bench's SQLite store, not " + local_path);
  {
    Result<Store> s = Store::open(local_path);
    if (!s) return s.error();
  }
  sqlite3* raw = nullptr;
  if (sqlite3_open_v2(local_path.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(raw);
    return Error::bad_input(local_path + ": cannot open");
  }
  sqlite3_busy_timeout(raw, 5000);
  return LocalDb(raw, sqlite3_close);
}

// One pass over a connection the lab store's schema is current on.
Result<SyncResult> sync_over(sqlite3* local, pg::Conn& c, const std::string& local_path, const SyncOptions& o) {
  std::vector<int64_t> runs;
  {
    Stmt r(local, "SELECT id FROM runs WHERE id > ?1 ORDER BY id");
    r.bind(1, o.after_run_id);
    while (r.step() == SQLITE_ROW) runs.push_back(r.i64(0));
  }
  Syncer syncer(local, c, local_path, o);
  SyncResult out;
  for (int64_t run : runs) {
    Status s = syncer.run(run, &out);
    if (s) continue;
    // A run the lab store cannot take as it is (bad input: a power-on month
    // it does not take, a refusal by the roles) waits in the bench's store,
    // and the others go on; a fault (the server, the network) ends the pass.
    const PGTransactionStatusType tx = PQtransactionStatus(c.raw());
    if (s.error().kind != ErrorKind::kBadInput ||
        (tx != PQTRANS_IDLE && tx != PQTRANS_INTRANS && tx != PQTRANS_INERROR))
      return s.error();
    if (tx != PQTRANS_IDLE) (void)c.exec("ROLLBACK");
    out.runs_refused.push_back(s.error().message);
  }
  // Those runs are left; every other run went on.
  if (!out.runs_refused.empty()) {
    std::string why = local_path + ": " + std::to_string(out.runs_refused.size()) +
                      " run(s) not synced (every other run was): " + out.runs_refused.front();
    if (out.runs_refused.size() > 1) why += "; and " + std::to_string(out.runs_refused.size() - 1) + " more";
    return Error::bad_input(why);
  }
  return out;
}

}  // namespace

Result<SyncResult> sync_to_lab(const std::string& local_path, const std::string& lab, const SyncOptions& o) {
  Result<LocalDb> local = open_local(local_path);
  if (!local) return local.error();
  Result<pg::Conn> c = pg::Conn::connect(lab, o.abort);
  if (!c) return c.error();
  if (Status s = pg::migrate(*c); !s) return s.error();
  return sync_over(local->get(), *c, local_path, o);
}

Status check_lab_location(const std::string& lab) {
  if (!is_lab_uri(lab))
    return Error::bad_input(
        "--sync-to takes the lab store: a postgresql:// URI or a libpq string such as service=NAME");
  return pg::check_location(lab);
}

BackgroundSync::BackgroundSync(std::string local_path, std::string lab, int64_t after_run_id,
                               std::chrono::milliseconds period, std::chrono::milliseconds finish_grace)
    : local_(std::move(local_path)),
      lab_(std::move(lab)),
      after_(after_run_id),
      period_(period),
      grace_(finish_grace),
      connecting_since_(std::chrono::steady_clock::now()) {
  thread_ = std::thread([this] { loop(); });
}

BackgroundSync::~BackgroundSync() {
  if (thread_.joinable()) (void)finish();
}

void SyncAbort::abort() {
  std::lock_guard<std::mutex> lock(m_);
  aborted_ = true;
  for (int fd : fds_) ::shutdown(fd, SHUT_RDWR);  // the libpq call waiting on it fails at once
}
bool SyncAbort::aborted() const {
  std::lock_guard<std::mutex> lock(m_);
  return aborted_;
}
void SyncAbort::attach(int fd) {
  std::lock_guard<std::mutex> lock(m_);
  fds_.insert(fd);
  if (aborted_) ::shutdown(fd, SHUT_RDWR);
}
void SyncAbort::detach(int fd) {
  std::lock_guard<std::mutex> lock(m_);
  fds_.erase(fd);
}

// One connection for the whole run, opened when the run starts: a lab
// store that answers is connected long before the run ends, and one that
// has not answered by then is not waited for.
void BackgroundSync::loop() {
  std::optional<pg::Conn> conn;
  auto pause = period_;
  bool last = false;
  for (;;) {
    if (!conn) {
      {
        std::lock_guard<std::mutex> lock(m_);
        if (stop_ && failures_ > 0) break;  // a lab store that failed this run is not tried again at its end
        connecting_since_ = std::chrono::steady_clock::now();
        state_ = State::connecting;
      }
      Result<pg::Conn> c = pg::Conn::connect(lab_, &abort_);
      if (c) {
        std::lock_guard<std::mutex> lock(m_);
        state_ = State::connected;  // it answers: the run's end gives its last pass the grace
        done_.notify_all();
      }
      Status migrated = c ? pg::migrate(*c) : Status(c.error());
      std::lock_guard<std::mutex> lock(m_);
      if (migrated) {
        conn.emplace(std::move(*c));
      } else {
        out_.last_error = migrated.error().message;
        ++failures_;
        state_ = State::idle;
        done_.notify_all();
      }
    }
    if (conn) {
      {
        std::lock_guard<std::mutex> lock(m_);
        last = stop_;
      }
      Result<LocalDb> local = open_local(local_);
      SyncOptions o;
      o.after_run_id = after_;
      o.abort = &abort_;
      Result<SyncResult> r = local ? sync_over(local->get(), *conn, local_, o) : Result<SyncResult>(local.error());
      std::lock_guard<std::mutex> lock(m_);
      if (r) {
        out_.trials_synced.insert(r->trials_synced.begin(), r->trials_synced.end());
        out_.last_error.clear();
        out_.complete = last;
        pause = period_;
      } else {
        out_.last_error = r.error().message;
        out_.complete = false;
        ++failures_;
        if (PQstatus(conn->raw()) != CONNECTION_OK) {  // the server went: connect again after the pause
          conn.reset();
          state_ = State::idle;
          done_.notify_all();
        }
      }
      if (last) break;
    }
    std::unique_lock<std::mutex> lock(m_);
    if (state_ != State::connected || !out_.last_error.empty())
      pause = std::min(pause * 2, std::chrono::milliseconds(10000));  // a down server: try less often
    cv_.wait_for(lock, pause, [this] { return stop_; });
  }
  std::lock_guard<std::mutex> lock(m_);
  finished_ = true;
  done_.notify_all();
}

BackgroundSync::Outcome BackgroundSync::finish() {
  std::unique_lock<std::mutex> lock(m_);
  stop_ = true;
  cv_.notify_all();
  // Connecting for the first time: the attempt gets the grace from its
  // start (after a failure, none). Connected: the last pass gets the grace.
  // Waiting to try again after a failure: the loop ends without trying.
  const auto ended = [this] { return finished_; };
  if (state_ == State::connecting) {
    const auto deadline = failures_ == 0 ? connecting_since_ + grace_ : std::chrono::steady_clock::now();
    done_.wait_until(lock, deadline, [this] { return finished_ || state_ != State::connecting; });
  }
  bool answered = finished_;
  if (!finished_ && state_ == State::connected) answered = done_.wait_for(lock, grace_, ended);
  if (!finished_ && state_ == State::idle) {
    done_.wait(lock, ended);
    answered = true;
  }
  const bool connected = state_ == State::connected;
  lock.unlock();
  // The run does not wait on the network: what has not arrived is left for db sync.
  if (!answered) abort_.abort();
  if (thread_.joinable()) thread_.join();
  lock.lock();
  if (!answered) {
    out_.complete = false;
    out_.last_error = std::string(connected ? "the lab store did not finish within " + std::to_string(grace_.count()) +
                                                  " ms of the run's end"
                                            : "the lab store did not answer during the run") +
                      "; ratebench db sync sends the rest (" + out_.last_error + ")";
  } else if (!out_.complete && out_.last_error.empty()) {
    out_.last_error = "the lab store was not reached during the run";
  }
  return out_;
}

}  // namespace ratebench::db
