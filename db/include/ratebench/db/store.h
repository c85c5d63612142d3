#pragma once
// The trial store: one SQLite file (WAL mode, synchronous FULL) holding
// benches, IMUs, runs, trials (one per IMU turn-on), steps, raw streams,
// measurements and events. docs/schema.md describes every table; the schema
// is versioned with PRAGMA user_version and migrated forward on open.
//
// Raw streams are chunked: a chunk holds about one second of sample time
// (at most kMaxChunkRows rows) as column-major little-endian doubles, with
// per-column sums and sums of squares beside it, so that per-trial means and
// windowed statistics for reports come from the chunk summaries without
// reading the samples.
//
// Durability: a StreamWriter commits each chunk in its own small transaction
// as it fills (live recording) or every commit_chunks chunks (bulk import).
// A process killed at any moment loses at most the chunk being filled; the
// next open marks runs and trials whose writer process is gone as aborted.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/log/csv_log.h"

namespace ratebench::db {

inline constexpr int kSchemaVersion = 7;
inline constexpr size_t kMaxChunkRows = 8192;

struct RunInfo {
  std::string procedure_name;
  std::string procedure_text;  // the full text, kept with the run
  std::string bench_file;      // the bench file's text
  std::string software_version;
  std::string operator_name;
  std::optional<int64_t> bench_id;
  std::optional<int64_t> imu_id;
};

struct TrialInfo {
  int64_t run_id = 0;
  int64_t imu_id = 0;
  int seq = 0;                         // turn-on number within the run
  std::string power_on_utc;            // ISO 8601; empty = now
  std::optional<double> off_before_s;  // power-off time before this turn-on
  std::optional<double> warmup_s;
  std::optional<double> temp_c;
  std::string source;       // "live", or the imported file
  std::string header_json;  // the CSV log's comments and metadata
  bool simulated = false;   // recorded on the simulated lab (its instruments said so)
};

struct Measurement {
  int64_t trial_id = 0;
  std::optional<int64_t> step_id;
  std::string name;
  double value = 0.0;
  std::string unit;
  std::optional<double> sigma;
  std::optional<double> lo, hi;  // limits
  std::string verdict;           // PASS, MARGINAL, FAIL, INFO or UNRESOLVED
  std::string reason;            // why a FAIL is one when the value cannot say (a non-finite value: NaN, stored NULL)
  // Undetermined by the data (value NaN, stored NULL) but bounded: the
  // quantity is at most this (schema 6). Its verdict is UNRESOLVED, or PASS
  // when the bound proves the limit, with the reason.
  std::optional<double> upper_bound;
  std::string estimator;  // e.g. "analyze align"
  std::string estimator_version;
};

struct TrialRow {
  int64_t id = 0, run_id = 0, imu_id = 0;
  std::string imu_serial;
  int seq = 0;
  std::string power_on_utc;
  std::string state;  // recording, complete, aborted
  std::string source;
  std::string procedure_name;
  int64_t samples = 0;
  double duration_s = 0.0;
  bool simulated = false;
  std::string uuid;        // globally unique (schema 7); id is the store's own, for display
  std::string bench_name;  // the bench the trial ran on ("" for an import)
  std::string lab_login;   // the lab store's: the login that delivered the run ("" in a bench's own store)
};

struct RunRow {
  int64_t id = 0;
  std::string procedure_name, started_utc, ended_utc, outcome, abort_reason, operator_name, imu_serial;
  int64_t trials = 0;
  std::string lab_login;  // the lab store's: the login that delivered it ("" in a bench's own store)
};

// Per-chunk summary: the chunk's time span and, per numeric column, n, sum
// and sum of squares.
// What a run was made with: the software, the bench, the instruments as
// they identified themselves (schema 4; older runs have none).
struct InstrumentRow {
  std::string role, model, serial, firmware;
  std::string source = "device";  // or "bench file": the instrument did not identify (schema 5)
};
struct RunProvenance {
  std::string software_version, bench_name, imu_model;
  std::string lab_login;  // the lab store's: the login that delivered the run ("" in a bench's own store)
  std::vector<InstrumentRow> instruments;
};

struct ChunkSummary {
  double t0_s = 0.0, t1_s = 0.0;
  int64_t n = 0;
  std::vector<double> sum, sum2;  // one per stream column (pos excluded: zeros)
};

class Backend;
class SqliteBackend;

// Appends samples of one stream; see the durability note above.
class StreamWriter {
 public:
  StreamWriter(StreamWriter&&) noexcept;
  StreamWriter& operator=(StreamWriter&&) noexcept;
  ~StreamWriter();

  // Rows of `data` must hold every column of the stream (as the header said).
  Status append(const log::LogData& data);
  // Writes the partial chunk and commits.
  Status flush();
  int64_t stream_id() const { return stream_id_; }
  int64_t committed_rows() const { return committed_rows_; }

 private:
  friend class SqliteBackend;
  StreamWriter() = default;
  Status write_chunk();
  Status commit();

  SqliteBackend* store_ = nullptr;
  int64_t stream_id_ = 0;
  std::vector<log::Column> columns_;
  log::LogData pending_;
  int64_t seq_ = 0;
  int64_t committed_rows_ = 0;
  int commit_chunks_ = 1;
  int uncommitted_chunks_ = 0;
  int64_t uncommitted_rows_ = 0;
  double chunk_s_ = 1.0;
  std::vector<std::string> labels_written_;
};

// The store a command works on: the embedded SQLite file (a path; the
// default, written live by the runner) or the lab's PostgreSQL store (a
// postgresql:// URI or service=NAME; written only by `db sync`, read by every
// command that reads). One interface, two backends (db/src/backend.h).
class Store {
 public:
  // Opens or creates the store, migrates it to kSchemaVersion and marks the
  // runs and trials whose writer is gone as aborted. `where` is a file path
  // or, for the lab store, a libpq connection string (is_lab_uri).
  static Result<Store> open(const std::string& where);
  Store(Store&&) noexcept;
  Store& operator=(Store&&) noexcept;
  ~Store();

  int schema_version();
  // The path, or the lab store's URI without its password.
  const std::string& path() const;
  bool is_lab_store() const;

  Result<int64_t> imu(const std::string& serial, const std::string& model = "");
  Result<int64_t> bench(const std::string& name, const std::string& bench_file);
  // An instrument as it identified itself, for the run that used it (schema 4).
  Result<int64_t> add_instrument(int64_t bench_id, const InstrumentRow& row,
                                 std::optional<int64_t> run_id = std::nullopt);
  // What an instrument said of itself later (an IMU at its first power-on).
  Status update_instrument(int64_t instrument_id, const InstrumentRow& row);
  Result<int64_t> begin_run(const RunInfo& info);
  Status end_run(int64_t run_id, const std::string& outcome, const std::string& reason = "");
  Result<int64_t> begin_trial(const TrialInfo& info);
  Status end_trial(int64_t trial_id, const std::string& state);
  // name: the step's plan line; kind: its name in the procedure file ("move", "for-each", ...).
  Result<int64_t> add_step(int64_t run_id, std::optional<int64_t> trial_id, int seq, const std::string& name,
                           const std::string& kind);
  Status end_step(int64_t step_id, const std::string& outcome, const std::string& detail_json = "");
  Result<int64_t> add_measurement(const Measurement& m);
  // All of `ms` in one transaction: every one is stored, or none is.
  // Returns their ids, in order.
  Result<std::vector<int64_t>> add_measurements(const std::vector<Measurement>& ms);
  Status add_event(std::optional<int64_t> run_id, std::optional<int64_t> trial_id, const std::string& kind,
                   const std::string& message);

  // A new stream of a trial. kind: "imu", "level", "table" or "log" (an
  // imported canonical log with all its columns).
  Result<StreamWriter> open_stream(int64_t trial_id, const std::string& kind, std::vector<log::Column> columns,
                                   double rate_hz, double chunk_s = 1.0, int commit_chunks = 1);

  // The trial's log stream read back as a canonical log (header from the trial).
  Result<log::Log> read_trial(int64_t trial_id);
  // The same, one chunk at a time (constant memory, for exports).
  Status for_each_chunk(int64_t trial_id, const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn);
  Result<std::vector<ChunkSummary>> chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns);

  Result<std::vector<TrialRow>> trials(const std::string& imu_serial = "", const std::string& from_utc = "",
                                       const std::string& to_utc = "");
  Result<std::vector<RunRow>> runs();
  Result<std::vector<std::pair<std::string, std::string>>> imus();  // serial, model
  Result<std::vector<std::pair<int64_t, std::string>>> benches();   // id, name
  Result<std::vector<Measurement>> measurements(int64_t trial_id);
  Result<RunProvenance> run_provenance(int64_t run_id);
  Result<std::string> integrity_check();

  // From now on trials() lists only the trials run on this bench (empty:
  // every bench), so reports over the lab store can keep to one bench.
  void restrict_to_bench(const std::string& bench_name);

 private:
  explicit Store(std::unique_ptr<Backend> b);
  std::unique_ptr<Backend> b_;
  std::string bench_;  // restrict_to_bench
};

// True when `where` names a PostgreSQL store (postgresql://, postgres://,
// or a libpq keyword string such as service=NAME or host=... dbname=...)
// rather than a SQLite file.
bool is_lab_uri(const std::string& where);

// `text` with every password a store location could carry masked: the
// user's of scheme://user:PASSWORD@host and any password=VALUE (a libpq
// keyword or a URI's query). Every message ratebench prints goes through it,
// so a mistyped location (a swapped --from, jdbc:postgresql://...) never
// prints the password it carries.
std::string redact_secrets(std::string text);

// UTC now as ISO 8601 (seconds).
std::string utc_now();

}  // namespace ratebench::db
