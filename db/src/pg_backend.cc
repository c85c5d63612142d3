// The PostgreSQL backend: the lab store (pg_schema.h), read by every command
// that reads a store. It is written only by `ratebench db sync` (sync.cc): a
// bench always records into its own SQLite file first, so a lost network
// never loses a sample.
#include <cstring>
#include <limits>

#include "backend.h"
#include "pg_conn.h"

namespace ratebench::db {

namespace {

class PgBackend final : public Backend {
 public:
  explicit PgBackend(pg::Conn c) : c_(std::move(c)) {}
  const std::string& path() const override { return c_.display(); }
  bool is_lab_store() const override { return true; }
  int schema_version() override {
    Result<pg::Res> r = c_.query("SELECT version FROM ratebench_schema");
    return r && PQntuples(r->get()) == 1 ? static_cast<int>(pg::i64(r->get(), 0, 0)) : -1;
  }

  // Writing goes through db sync only.
  Error read_only(const char* what) const {
    return Error::bad_input(c_.display() + ": " + what +
                            ": the lab store takes runs from a bench's own store, through ratebench db sync "
                            "(record into a SQLite store, then sync it)");
  }
  Result<int64_t> imu(const std::string&, const std::string&) override { return read_only("adding an IMU"); }
  Result<int64_t> bench(const std::string&, const std::string&) override { return read_only("adding a bench"); }
  Result<int64_t> add_instrument(int64_t, const InstrumentRow&, std::optional<int64_t>) override {
    return read_only("adding an instrument");
  }
  Status update_instrument(int64_t, const InstrumentRow&) override { return read_only("updating an instrument"); }
  Result<int64_t> begin_run(const RunInfo&) override { return read_only("recording a run"); }
  Status end_run(int64_t, const std::string&, const std::string&) override { return read_only("ending a run"); }
  Result<int64_t> begin_trial(const TrialInfo&) override { return read_only("recording a trial"); }
  Status end_trial(int64_t, const std::string&) override { return read_only("ending a trial"); }
  Result<int64_t> add_step(int64_t, std::optional<int64_t>, int, const std::string&, const std::string&) override {
    return read_only("adding a step");
  }
  Status end_step(int64_t, const std::string&, const std::string&) override { return read_only("ending a step"); }
  Result<int64_t> add_measurement(const Measurement&) override { return read_only("saving a measurement"); }
  Result<std::vector<int64_t>> add_measurements(const std::vector<Measurement>&) override {
    return read_only("saving measurements");
  }
  Status add_event(std::optional<int64_t>, std::optional<int64_t>, const std::string&, const std::string&) override {
    return read_only("adding an event");
  }
  Result<StreamWriter> open_stream(int64_t, const std::string&, std::vector<log::Column>, double, double,
                                   int) override {
    return read_only("recording samples");
  }

  Result<log::LogHeader> trial_header(int64_t trial_id) override {
    int64_t stream = 0;
    std::vector<log::Column> cols;
    return header(trial_id, &stream, &cols);
  }

  Status for_each_chunk(int64_t trial_id,
                        const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) override {
    int64_t stream = 0;
    std::vector<log::Column> cols;
    Result<log::LogHeader> h = header(trial_id, &stream, &cols);
    if (!h) return h.error();
    log::LogData block;
    {
      Result<pg::Res> l =
          c_.query("SELECT label FROM stream_labels WHERE stream_id = $1 ORDER BY idx", {pg::p(stream)});
      if (!l) return l.error();
      for (int i = 0; i < PQntuples(l->get()); ++i) block.pos_labels.push_back(pg::text(l->get(), i, 0));
    }
    // One row at a time (single-row mode): a trial of any size in constant memory.
    // The month names the one partition to read.
    const std::string sql = "SELECT n, data FROM chunks WHERE stream_id = $1 AND month = $2 ORDER BY seq";
    const std::string id = std::to_string(stream);
    const char* v[] = {id.c_str(), month_.c_str()};
    Result<std::string> name = c_.prepared(sql, 2);
    if (!name) return name.error();
    if (!PQsendQueryPrepared(c_.raw(), name->c_str(), 2, v, nullptr, nullptr, 1) || !PQsetSingleRowMode(c_.raw()))
      return c_.error("reading trial " + std::to_string(trial_id));
    Status out = Status::success();
    while (PGresult* raw = PQgetResult(c_.raw())) {
      pg::Res r(raw);
      const auto st = PQresultStatus(raw);
      if (st == PGRES_TUPLES_OK) continue;  // the end
      if (st != PGRES_SINGLE_TUPLE) {
        if (out) out = c_.error("reading trial " + std::to_string(trial_id));
        continue;
      }
      if (!out) continue;  // drain the rest after an error
      const auto n = static_cast<size_t>(pg::get_i64(PQgetvalue(raw, 0, 0)));
      if (!decode_chunk(cols, n, reinterpret_cast<const unsigned char*>(PQgetvalue(raw, 0, 1)),
                        static_cast<size_t>(PQgetlength(raw, 0, 1)), &block)) {
        out = Error::fault(c_.display() + ": chunk of stream " + id + " is corrupt");
        continue;
      }
      out = fn(*h, block);
    }
    return out;
  }

  Result<std::vector<ChunkSummary>> chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) override {
    int64_t stream = 0;
    Result<log::LogHeader> h = header(trial_id, &stream, columns);
    if (!h) return h.error();
    Result<pg::Res> r =
        c_.query("SELECT t0_s, t1_s, n, sums FROM chunks WHERE stream_id = $1 AND month = $2 ORDER BY seq",
                 {pg::p(stream), month_}, true);
    if (!r) return r.error();
    const size_t k = columns->size();
    std::vector<ChunkSummary> out;
    for (int i = 0; i < PQntuples(r->get()); ++i) {
      ChunkSummary cs;
      cs.t0_s = pg::get_f64(PQgetvalue(r->get(), i, 0));
      cs.t1_s = pg::get_f64(PQgetvalue(r->get(), i, 1));
      cs.n = pg::get_i64(PQgetvalue(r->get(), i, 2));
      if (static_cast<size_t>(PQgetlength(r->get(), i, 3)) != 2 * k * sizeof(double))
        return Error::fault(c_.display() + ": chunk summary is corrupt");
      std::vector<double> d(2 * k);
      std::memcpy(d.data(), PQgetvalue(r->get(), i, 3), d.size() * sizeof(double));
      cs.sum.assign(d.begin(), d.begin() + static_cast<ptrdiff_t>(k));
      cs.sum2.assign(d.begin() + static_cast<ptrdiff_t>(k), d.end());
      out.push_back(std::move(cs));
    }
    return out;
  }

  Result<std::vector<TrialRow>> trials(const std::string& imu_serial, const std::string& from_utc,
                                       const std::string& to_utc, const std::string& bench) override {
    // Sample counts and spans from the chunk rows' n, t0_s and t1_s (the
    // primary key's stream_id prefix finds them; no sample is read).
    Result<pg::Res> r = c_.query(
        "SELECT t.id, t.run_id, t.imu_id, i.serial, t.seq, t.power_on_utc, t.state, t.source, r.procedure_name, "
        "COALESCE(c.n, 0), COALESCE(c.span, 0), t.simulated, t.uuid, COALESCE(b.name, '') "
        "FROM trials t JOIN imus i ON t.imu_id = i.id JOIN runs r ON t.run_id = r.id "
        "LEFT JOIN benches b ON r.bench_id = b.id "
        "LEFT JOIN LATERAL (SELECT SUM(ch.n) AS n, MAX(ch.t1_s) - MIN(ch.t0_s) AS span FROM streams s "
        "  JOIN chunks ch ON ch.stream_id = s.id AND ch.month = s.month "
        "  WHERE s.trial_id = t.id AND s.kind IN ('log', 'imu')) c ON true "
        "WHERE ($1 = '' OR i.serial = $1) AND ($2 = '' OR t.power_on_utc >= $2) AND ($3 = '' OR t.power_on_utc <= $3) "
        "AND ($4 = '' OR b.name = $4) ORDER BY t.power_on_utc, t.id",
        {imu_serial, from_utc, to_utc, bench});
    if (!r) return r.error();
    std::vector<TrialRow> out;
    PGresult* x = r->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      TrialRow t;
      t.id = pg::i64(x, i, 0);
      t.run_id = pg::i64(x, i, 1);
      t.imu_id = pg::i64(x, i, 2);
      t.imu_serial = pg::text(x, i, 3);
      t.seq = static_cast<int>(pg::i64(x, i, 4));
      t.power_on_utc = pg::text(x, i, 5);
      t.state = pg::text(x, i, 6);
      t.source = pg::text(x, i, 7);
      t.procedure_name = pg::text(x, i, 8);
      t.samples = pg::i64(x, i, 9);
      t.duration_s = pg::f64(x, i, 10);
      t.simulated = pg::i64(x, i, 11) != 0;
      t.uuid = pg::text(x, i, 12);
      t.bench_name = pg::text(x, i, 13);
      out.push_back(std::move(t));
    }
    return out;
  }

  Result<std::vector<RunRow>> runs() override {
    Result<pg::Res> r = c_.query(
        "SELECT r.id, r.procedure_name, r.started_utc, COALESCE(r.ended_utc, ''), r.outcome, r.abort_reason, "
        "r.operator, COALESCE(i.serial, ''), (SELECT COUNT(*) FROM trials t WHERE t.run_id = r.id) "
        "FROM runs r LEFT JOIN imus i ON r.imu_id = i.id ORDER BY r.started_utc, r.id");
    if (!r) return r.error();
    std::vector<RunRow> out;
    PGresult* x = r->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      out.push_back({pg::i64(x, i, 0), pg::text(x, i, 1), pg::text(x, i, 2), pg::text(x, i, 3), pg::text(x, i, 4),
                     pg::text(x, i, 5), pg::text(x, i, 6), pg::text(x, i, 7), pg::i64(x, i, 8)});
    }
    return out;
  }

  Result<std::vector<std::pair<std::string, std::string>>> imus() override {
    Result<pg::Res> r = c_.query("SELECT serial, model FROM imus ORDER BY serial");
    if (!r) return r.error();
    std::vector<std::pair<std::string, std::string>> out;
    for (int i = 0; i < PQntuples(r->get()); ++i) out.emplace_back(pg::text(r->get(), i, 0), pg::text(r->get(), i, 1));
    return out;
  }

  Result<std::vector<std::pair<int64_t, std::string>>> benches() override {
    Result<pg::Res> r = c_.query("SELECT id, name FROM benches ORDER BY id");
    if (!r) return r.error();
    std::vector<std::pair<int64_t, std::string>> out;
    for (int i = 0; i < PQntuples(r->get()); ++i) out.emplace_back(pg::i64(r->get(), i, 0), pg::text(r->get(), i, 1));
    return out;
  }

  Result<std::vector<Measurement>> measurements(int64_t trial_id) override {
    Result<pg::Res> r = c_.query(
        "SELECT trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, estimator_version, reason, "
        "upper_bound FROM measurements WHERE trial_id = $1 ORDER BY local_id",
        {pg::p(trial_id)});
    if (!r) return r.error();
    std::vector<Measurement> out;
    PGresult* x = r->get();
    auto opt = [&](int i, int c) { return pg::null(x, i, c) ? std::nullopt : std::optional<double>(pg::f64(x, i, c)); };
    for (int i = 0; i < PQntuples(x); ++i) {
      Measurement m;
      m.trial_id = pg::i64(x, i, 0);
      if (!pg::null(x, i, 1)) m.step_id = pg::i64(x, i, 1);
      m.name = pg::text(x, i, 2);
      m.value = pg::null(x, i, 3) ? std::numeric_limits<double>::quiet_NaN() : pg::f64(x, i, 3);
      m.unit = pg::text(x, i, 4);
      m.sigma = opt(i, 5);
      m.lo = opt(i, 6);
      m.hi = opt(i, 7);
      m.verdict = pg::text(x, i, 8);
      m.estimator = pg::text(x, i, 9);
      m.estimator_version = pg::text(x, i, 10);
      m.reason = pg::text(x, i, 11);
      m.upper_bound = opt(i, 12);
      out.push_back(std::move(m));
    }
    return out;
  }

  Result<RunProvenance> run_provenance(int64_t run_id) override {
    Result<pg::Res> r = c_.query(
        "SELECT r.software_version, COALESCE(b.name, ''), COALESCE(i.model, '') FROM runs r "
        "LEFT JOIN benches b ON r.bench_id = b.id LEFT JOIN imus i ON r.imu_id = i.id WHERE r.id = $1",
        {pg::p(run_id)});
    if (!r) return r.error();
    if (PQntuples(r->get()) != 1) return Error::bad_input(c_.display() + ": no run " + std::to_string(run_id));
    RunProvenance p;
    p.software_version = pg::text(r->get(), 0, 0);
    p.bench_name = pg::text(r->get(), 0, 1);
    p.imu_model = pg::text(r->get(), 0, 2);
    Result<pg::Res> in =
        c_.query("SELECT role, model, serial, firmware, source FROM instruments WHERE run_id = $1 ORDER BY local_id",
                 {pg::p(run_id)});
    if (!in) return in.error();
    PGresult* x = in->get();
    for (int i = 0; i < PQntuples(x); ++i)
      p.instruments.push_back(
          {pg::text(x, i, 0), pg::text(x, i, 1), pg::text(x, i, 2), pg::text(x, i, 3), pg::text(x, i, 4)});
    return p;
  }

  Result<std::string> integrity_check() override {
    // Every chunk's data holds n rows of its stream's columns (the encoding's own check).
    Result<pg::Res> r = c_.query("SELECT count(*) FROM chunks WHERE n <= 0 OR length(sums) % 16 <> 0");
    if (!r) return r.error();
    return pg::i64(r->get(), 0, 0) == 0 ? std::string("ok") : std::string("malformed chunks");
  }

 private:
  Result<log::LogHeader> header(int64_t trial_id, int64_t* stream, std::vector<log::Column>* cols) {
    Result<pg::Res> t = c_.query("SELECT header_json FROM trials WHERE id = $1", {pg::p(trial_id)});
    if (!t) return t.error();
    if (PQntuples(t->get()) != 1) return Error::bad_input(c_.display() + ": no trial " + std::to_string(trial_id));
    log::LogHeader h;
    parse_header_json(pg::text(t->get(), 0, 0), &h);
    h.source = c_.display() + " trial " + std::to_string(trial_id);
    Result<pg::Res> s = c_.query(
        "SELECT id, columns, month FROM streams WHERE trial_id = $1 AND kind IN ('log', 'imu') ORDER BY local_id "
        "LIMIT 1",
        {pg::p(trial_id)});
    if (!s) return s.error();
    if (PQntuples(s->get()) != 1)
      return Error::bad_input(c_.display() + ": trial " + std::to_string(trial_id) + " has no IMU samples");
    *stream = pg::i64(s->get(), 0, 0);
    *cols = parse_columns(pg::text(s->get(), 0, 1));
    month_ = pg::text(s->get(), 0, 2);
    for (auto c : *cols) h.present |= log::bit(c);
    return h;
  }

  pg::Conn c_;
  std::string month_;  // of the stream header() found: its chunks' partition
};

}  // namespace

Result<std::unique_ptr<Backend>> open_postgres(const std::string& conninfo) {
  Result<pg::Conn> c = pg::Conn::connect(conninfo);
  if (!c) return c.error();
  if (Status s = pg::migrate(*c); !s) return s.error();
  return std::unique_ptr<Backend>(std::make_unique<PgBackend>(std::move(*c)));
}

}  // namespace ratebench::db
