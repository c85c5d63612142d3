// The PostgreSQL backend: the lab store (schema.h, rendered for PostgreSQL), read by every command
// that reads a store. It is written only by `ratebench db sync` (sync.cc): a
// bench always records into its own SQLite file first, so a lost network
// never loses a sample.
#include <nlohmann/json.hpp>

#include <cstring>
#include <future>
#include <limits>
#include <map>
#include <set>
#include <type_traits>

#include "backend.h"
#include "pg_conn.h"

namespace ratebench::db {

namespace {

class PgBackend final : public Backend {
 public:
  PgBackend(pg::Conn c, std::string conninfo) : c_(std::move(c)), conninfo_(std::move(conninfo)) {}
  const std::string& path() const override { return c_.display(); }
  bool is_lab_store() const override { return true; }
  int schema_version() override {
    Result<pg::Res> r = c_.query("SELECT max(version) FROM ratebench_schema");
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
    Result<const TrialMeta*> m = meta(trial_id);
    if (!m) return m.error();
    return (*m)->header;
  }

  Status for_each_chunk(int64_t trial_id,
                        const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) override {
    Result<const TrialMeta*> mr = meta(trial_id);
    if (!mr) return mr.error();
    const TrialMeta m = **mr;  // a copy: reading ahead may refill the cache
    log::LogData block;
    block.pos_labels = m.labels;
    const std::string id = std::to_string(m.stream);
    if (Status s = read_ahead(trial_id); !s) return s;
    if (auto it = chunks_ahead_.find(m.stream); it != chunks_ahead_.end()) {
      // Read with its neighbours in one query (read_ahead); used once.
      const std::vector<ChunkBytes> chunks = std::move(it->second);
      chunks_ahead_.erase(it);
      for (const ChunkBytes& c : chunks) {
        if (!decode_chunk(m.cols, c.n, reinterpret_cast<const unsigned char*>(c.data.data()), c.data.size(), &block))
          return Error::fault(c_.display() + ": chunk of stream " + id + " is corrupt");
        if (Status s = fn(m.header, block); !s) return s;
      }
      return Status::success();
    }
    // One row at a time (single-row mode): a trial of any size in constant memory.
    // The month names the one partition to read.
    const std::string sql = "SELECT n, data FROM chunks WHERE stream_id = $1 AND month = $2 ORDER BY seq";
    const char* v[] = {id.c_str(), m.month.c_str()};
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
      if (!decode_chunk(m.cols, n, reinterpret_cast<const unsigned char*>(PQgetvalue(raw, 0, 1)),
                        static_cast<size_t>(PQgetlength(raw, 0, 1)), &block)) {
        out = Error::fault(c_.display() + ": chunk of stream " + id + " is corrupt");
        continue;
      }
      out = fn(m.header, block);
    }
    return out;
  }

  Result<std::vector<ChunkSummary>> chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) override {
    Result<const TrialMeta*> m = meta(trial_id);
    if (!m) return m.error();
    *columns = (*m)->cols;
    Result<pg::Res> r =
        c_.query("SELECT t0_s, t1_s, n, sums FROM chunks WHERE stream_id = $1 AND month = $2 ORDER BY seq",
                 {pg::p((*m)->stream), (*m)->month}, true);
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
        "COALESCE(c.n, 0), COALESCE(c.span, 0), t.simulated, t.uuid, COALESCE(b.name, ''), COALESCE(r.lab_login, '') "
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
    // A new listing: what was fetched for the last one is let go.
    listed_ = {};
    meta_.clear();
    measurements_.clear();
    provenance_.clear();
    drop_read_ahead();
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
      t.lab_login = pg::text(x, i, 14);
      listed_.at[t.id] = listed_.trials.size();
      listed_.runs_at.try_emplace(t.run_id, listed_.trials.size());
      listed_.trials.push_back({t.id, t.run_id, t.samples});
      out.push_back(std::move(t));
    }
    return out;
  }

  Result<std::vector<RunRow>> runs() override {
    Result<pg::Res> r = c_.query(
        "SELECT r.id, r.procedure_name, r.started_utc, COALESCE(r.ended_utc, ''), r.outcome, r.abort_reason, "
        "r.operator, COALESCE(i.serial, ''), (SELECT COUNT(*) FROM trials t WHERE t.run_id = r.id), "
        "COALESCE(r.lab_login, '') FROM runs r LEFT JOIN imus i ON r.imu_id = i.id ORDER BY r.started_utc, r.id");
    if (!r) return r.error();
    std::vector<RunRow> out;
    PGresult* x = r->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      out.push_back({pg::i64(x, i, 0), pg::text(x, i, 1), pg::text(x, i, 2), pg::text(x, i, 3), pg::text(x, i, 4),
                     pg::text(x, i, 5), pg::text(x, i, 6), pg::text(x, i, 7), pg::i64(x, i, 8), pg::text(x, i, 9)});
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
    if (Status s = fetch_listed(trial_id, &Listing::measurements_window, &PgBackend::fetch_measurements); !s)
      return s.error();
    if (auto it = measurements_.find(trial_id); it != measurements_.end()) {
      std::vector<Measurement> out = std::move(it->second);
      measurements_.erase(it);  // used once: a later call reads the store again
      return out;
    }
    std::map<int64_t, std::vector<Measurement>> one;
    if (Status s = fetch_measurements({trial_id}, &one); !s) return s.error();
    return std::move(one[trial_id]);
  }

  Result<RunProvenance> run_provenance(int64_t run_id) override {
    // The listed trials' runs, fetched together when one of them is asked for.
    if (auto it = listed_.runs_at.find(run_id); it != listed_.runs_at.end()) {
      const size_t w = it->second / kWindow;
      if (listed_.provenance_window.insert(w).second) {
        std::vector<int64_t> ids;
        for (const auto& [run, at] : listed_.runs_at)
          if (at / kWindow == w) ids.push_back(run);
        if (Status s = fetch_provenance(ids, &provenance_); !s) return s.error();
      }
    }
    if (auto it = provenance_.find(run_id); it != provenance_.end()) {
      RunProvenance out = std::move(it->second);
      provenance_.erase(it);
      return out;
    }
    std::map<int64_t, RunProvenance> one;
    if (Status s = fetch_provenance({run_id}, &one); !s) return s.error();
    if (!one.count(run_id)) return Error::bad_input(c_.display() + ": no run " + std::to_string(run_id));
    return std::move(one[run_id]);
  }

  Result<std::string> integrity_check() override {
    // Every chunk's data holds n rows of its stream's columns (the encoding's own check).
    Result<pg::Res> r = c_.query("SELECT count(*) FROM chunks WHERE n <= 0 OR length(sums) % 16 <> 0");
    if (!r) return r.error();
    return pg::i64(r->get(), 0, 0) == 0 ? std::string("ok") : std::string("malformed chunks");
  }

 private:
  // A report asks of every trial it lists the same questions (its header,
  // samples, measurements, run). Asked one trial at a time, each is a round
  // trip to the server, and the round trips, not the data, set the time
  // (1,000 trials: 5,000 of them). So the trials the last trials() listed
  // are fetched together, kWindow trials a query, when one of them is first
  // asked for; samples by read_ahead, a few MB at a time. What is fetched is
  // used once: asked again, a trial is read from the store again.
  static constexpr size_t kWindow = 1024;                      // trials a query
  static constexpr size_t kReadAheadBytes = size_t{16} << 20;  // samples held ahead, at most

  struct TrialMeta {
    log::LogHeader header;
    int64_t stream = 0;
    std::vector<log::Column> cols;
    std::string month;  // the stream's chunks' partition
    std::vector<std::string> labels;
  };
  struct ChunkBytes {
    size_t n = 0;
    std::string data;
  };
  struct Listed {
    int64_t id = 0, run_id = 0, samples = 0;
  };
  struct Listing {
    std::vector<Listed> trials;                                            // in the order trials() gave them
    std::map<int64_t, size_t> at;                                          // trial id -> its place
    std::map<int64_t, size_t> runs_at;                                     // run id -> its first trial's place
    std::set<size_t> meta_window, measurements_window, provenance_window;  // fetched already
  };

  // Fetches, once per listing, the window of listed trials around trial_id.
  template <class Cache>
  Status fetch_listed(int64_t trial_id, std::set<size_t> Listing::*done,
                      Status (PgBackend::*fetch)(const std::vector<int64_t>&, Cache*)) {
    auto it = listed_.at.find(trial_id);
    if (it == listed_.at.end()) return Status::success();
    const size_t w = it->second / kWindow;
    if (!(listed_.*done).insert(w).second) return Status::success();
    std::vector<int64_t> ids;
    for (size_t k = w * kWindow; k < std::min(listed_.trials.size(), (w + 1) * kWindow); ++k)
      ids.push_back(listed_.trials[k].id);
    Cache* cache = nullptr;
    if constexpr (std::is_same_v<Cache, decltype(meta_)>) cache = &meta_;
    if constexpr (std::is_same_v<Cache, decltype(measurements_)>) cache = &measurements_;
    return (this->*fetch)(ids, cache);
  }

  static std::string array_of(const std::vector<int64_t>& ids) {
    std::string a = "{";
    for (int64_t id : ids) a += (a.size() > 1 ? "," : "") + std::to_string(id);
    return a + "}";
  }

  Result<const TrialMeta*> meta(int64_t trial_id) {
    if (Status s = fetch_listed(trial_id, &Listing::meta_window, &PgBackend::fetch_meta); !s) return s.error();
    auto it = meta_.find(trial_id);
    if (it == meta_.end() || !listed_.at.count(trial_id)) {  // a trial not listed: read afresh
      meta_.erase(trial_id);
      if (Status s = fetch_meta({trial_id}, &meta_); !s) return s.error();
      it = meta_.find(trial_id);
    }
    if (it == meta_.end()) return Error::bad_input(c_.display() + ": no trial " + std::to_string(trial_id));
    if (it->second.stream == 0)
      return Error::bad_input(c_.display() + ": trial " + std::to_string(trial_id) + " has no IMU samples");
    return &it->second;
  }

  // Each trial's header and its first IMU stream (columns, month, labels).
  Status fetch_meta(const std::vector<int64_t>& ids, std::map<int64_t, TrialMeta>* out) {
    Result<pg::Res> r = c_.query(
        "SELECT t.id, t.header_json, COALESCE(s.id, 0), COALESCE(s.columns, ''), COALESCE(s.month::text, ''), "
        "COALESCE((SELECT json_agg(l.label ORDER BY l.idx) FROM stream_labels l WHERE l.stream_id = s.id)::text, "
        "'[]') FROM trials t LEFT JOIN LATERAL (SELECT id, columns, month FROM streams WHERE trial_id = t.id AND "
        "kind IN ('log', 'imu') ORDER BY local_id LIMIT 1) s ON true WHERE t.id = ANY($1::bigint[])",
        {array_of(ids)});
    if (!r) return r.error();
    PGresult* x = r->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      TrialMeta m;
      const int64_t id = pg::i64(x, i, 0);
      parse_header_json(pg::text(x, i, 1), &m.header);
      m.header.source = c_.display() + " trial " + std::to_string(id);
      m.stream = pg::i64(x, i, 2);
      m.cols = parse_columns(pg::text(x, i, 3));
      m.month = pg::text(x, i, 4);
      const auto labels = nlohmann::json::parse(pg::text(x, i, 5), nullptr, false);
      if (labels.is_array())
        for (const auto& l : labels)
          if (l.is_string()) m.labels.push_back(l.get<std::string>());
      for (auto c : m.cols) m.header.present |= log::bit(c);
      (*out)[id] = std::move(m);
    }
    return Status::success();
  }

  // The samples of the listed trials, kReadAheadBytes a query: the batch
  // that holds trial_id, and the next one fetched meanwhile on a second
  // connection, so that the server reads while the report computes. A trial
  // larger than a batch is streamed on its own.
  struct Batch {
    size_t from = 0, to = 0;  // places in the listing
    std::vector<int64_t> streams;
    std::string months;  // a date[] literal: the partitions to read
    std::map<int64_t, std::vector<ChunkBytes>> chunks;
  };

  Batch plan(size_t from) {
    Batch b;
    b.from = from;
    std::set<std::string> months;
    size_t bytes = 0, k = from;
    for (; k < listed_.trials.size(); ++k) {
      Result<const TrialMeta*> m = meta(listed_.trials[k].id);
      if (!m) break;  // read on its own (and its error said) when asked for
      const size_t t = static_cast<size_t>(std::max<int64_t>(0, listed_.trials[k].samples)) *
                       std::max<size_t>(1, (*m)->cols.size()) * sizeof(double);
      if (t > kReadAheadBytes) {  // too large: streamed, alone
        if (b.streams.empty()) ++k;
        break;
      }
      if (bytes + t > kReadAheadBytes) break;
      bytes += t;
      b.streams.push_back((*m)->stream);
      months.insert((*m)->month);
    }
    b.to = std::max(k, from + 1);
    b.months = "{";
    for (const std::string& m : months) b.months += (b.months.size() > 1 ? "," : "") + m;
    b.months += "}";
    return b;
  }

  static Result<Batch> fetch_batch(pg::Conn& c, Batch b) {
    if (b.streams.empty()) return b;
    Result<pg::Res> r = c.query(
        "SELECT stream_id, n, data FROM chunks WHERE stream_id = ANY($1::bigint[]) AND month = ANY($2::date[]) "
        "ORDER BY stream_id, seq",
        {array_of(b.streams), b.months}, true);
    if (!r) return r.error();
    for (int64_t s : b.streams) b.chunks[s];  // a stream without chunks is read as empty, not again
    PGresult* x = r->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      b.chunks[pg::get_i64(PQgetvalue(x, i, 0))].push_back(
          {static_cast<size_t>(pg::get_i64(PQgetvalue(x, i, 1))),
           std::string(PQgetvalue(x, i, 2), static_cast<size_t>(PQgetlength(x, i, 2)))});
    }
    return b;
  }

  Status read_ahead(int64_t trial_id) {
    auto it = listed_.at.find(trial_id);
    if (it == listed_.at.end()) return Status::success();
    const size_t p = it->second;
    if (ahead_from_ <= p && p < ahead_to_) return Status::success();  // in the batch at hand
    if (pending_.valid()) {
      Result<Batch> b = pending_.get();
      if (b && b->from <= p && p < b->to) take(std::move(*b));  // else read again below (and any error said)
    }
    if (!(ahead_from_ <= p && p < ahead_to_)) {
      Result<Batch> b = fetch_batch(c_, plan(p));
      if (!b) return b.error();
      take(std::move(*b));
    }
    if (ahead_to_ >= listed_.trials.size()) return Status::success();
    Batch next = plan(ahead_to_);
    if (next.streams.empty()) return Status::success();
    if (!ahead_conn_) {
      Result<pg::Conn> c = pg::Conn::connect(conninfo_);
      if (!c) return Status::success();  // no second connection: each batch when asked for
      ahead_conn_ = std::make_unique<pg::Conn>(std::move(*c));
    }
    pending_ = std::async(std::launch::async, [c = ahead_conn_.get(), b = std::move(next)]() mutable {
      return fetch_batch(*c, std::move(b));
    });
    return Status::success();
  }

  void take(Batch b) {
    chunks_ahead_ = std::move(b.chunks);
    ahead_from_ = b.from;
    ahead_to_ = b.to;
  }

  void drop_read_ahead() {
    if (pending_.valid()) (void)pending_.get();
    chunks_ahead_.clear();
    ahead_from_ = ahead_to_ = 0;
  }

  Status fetch_measurements(const std::vector<int64_t>& ids, std::map<int64_t, std::vector<Measurement>>* out) {
    Result<pg::Res> r = c_.query(
        "SELECT trial_id, step_id, name, value, unit, sigma, lo, hi, verdict, estimator, estimator_version, reason, "
        "upper_bound FROM measurements WHERE trial_id = ANY($1::bigint[]) ORDER BY trial_id, local_id",
        {array_of(ids)});
    if (!r) return r.error();
    for (int64_t id : ids) (*out)[id];  // a trial without measurements has none, not unknown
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
      (*out)[m.trial_id].push_back(std::move(m));
    }
    return Status::success();
  }

  Status fetch_provenance(const std::vector<int64_t>& ids, std::map<int64_t, RunProvenance>* out) {
    Result<pg::Res> r = c_.query(
        "SELECT r.id, r.software_version, COALESCE(b.name, ''), COALESCE(i.model, ''), COALESCE(r.lab_login, '') "
        "FROM runs r "
        "LEFT JOIN benches b ON r.bench_id = b.id LEFT JOIN imus i ON r.imu_id = i.id WHERE r.id = ANY($1::bigint[])",
        {array_of(ids)});
    if (!r) return r.error();
    for (int i = 0; i < PQntuples(r->get()); ++i) {
      RunProvenance& p = (*out)[pg::i64(r->get(), i, 0)];
      p.software_version = pg::text(r->get(), i, 1);
      p.bench_name = pg::text(r->get(), i, 2);
      p.imu_model = pg::text(r->get(), i, 3);
      p.lab_login = pg::text(r->get(), i, 4);
    }
    Result<pg::Res> in = c_.query(
        "SELECT run_id, role, model, serial, firmware, source FROM instruments WHERE run_id = ANY($1::bigint[]) "
        "ORDER BY run_id, local_id",
        {array_of(ids)});
    if (!in) return in.error();
    PGresult* x = in->get();
    for (int i = 0; i < PQntuples(x); ++i) {
      auto it = out->find(pg::i64(x, i, 0));
      if (it == out->end()) continue;
      it->second.instruments.push_back(
          {pg::text(x, i, 1), pg::text(x, i, 2), pg::text(x, i, 3), pg::text(x, i, 4), pg::text(x, i, 5)});
    }
    return Status::success();
  }

  pg::Conn c_;
  Listing listed_;
  std::map<int64_t, TrialMeta> meta_;
  std::map<int64_t, std::vector<Measurement>> measurements_;
  std::map<int64_t, RunProvenance> provenance_;
  // The batch at hand: stream id -> its chunks, of the places [ahead_from_, ahead_to_).
  std::map<int64_t, std::vector<ChunkBytes>> chunks_ahead_;
  size_t ahead_from_ = 0, ahead_to_ = 0;
  std::string conninfo_;
  std::unique_ptr<pg::Conn> ahead_conn_;  // the next batch's, while pending_ runs
  std::future<Result<Batch>> pending_;    // declared last: ends before the connection
};

}  // namespace

Result<std::unique_ptr<Backend>> open_postgres(const std::string& conninfo) {
  Result<pg::Conn> c = pg::Conn::connect(conninfo);
  if (!c) return c.error();
  if (Status s = pg::migrate(*c); !s) return s.error();
  return std::unique_ptr<Backend>(std::make_unique<PgBackend>(std::move(*c), conninfo));
}

}  // namespace ratebench::db
