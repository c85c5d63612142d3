#pragma once
// The store interface behind db::Store: one backend per database. The SQLite
// backend (sqlite_backend.cc) is the embedded store a bench records into;
// the PostgreSQL backend (pg_backend.cc) is the lab store, filled by
// `ratebench db sync` and read by every command that reads a store. Store
// forwards each call; a backend refuses what it cannot do with a clear error
// (the lab store takes no live recording).

#include <memory>
#include <string>

#include "ratebench/db/store.h"

namespace ratebench::db {

class Backend {
 public:
  virtual ~Backend() = default;

  virtual const std::string& path() const = 0;
  virtual bool is_lab_store() const = 0;
  virtual int schema_version() = 0;

  virtual Result<int64_t> imu(const std::string& serial, const std::string& model) = 0;
  virtual Result<int64_t> bench(const std::string& name, const std::string& bench_file) = 0;
  virtual Result<int64_t> add_instrument(int64_t bench_id, const InstrumentRow& row, std::optional<int64_t> run_id) = 0;
  virtual Status update_instrument(int64_t instrument_id, const InstrumentRow& row) = 0;
  virtual Result<int64_t> begin_run(const RunInfo& info) = 0;
  virtual Status end_run(int64_t run_id, const std::string& outcome, const std::string& reason) = 0;
  virtual Result<int64_t> begin_trial(const TrialInfo& info) = 0;
  virtual Status end_trial(int64_t trial_id, const std::string& state) = 0;
  virtual Result<int64_t> add_step(int64_t run_id, std::optional<int64_t> trial_id, int seq, const std::string& name,
                                   const std::string& kind) = 0;
  virtual Status end_step(int64_t step_id, const std::string& outcome, const std::string& detail_json) = 0;
  virtual Result<int64_t> add_measurement(const Measurement& m) = 0;
  virtual Result<std::vector<int64_t>> add_measurements(const std::vector<Measurement>& ms) = 0;
  virtual Status add_event(std::optional<int64_t> run_id, std::optional<int64_t> trial_id, const std::string& kind,
                           const std::string& message) = 0;
  virtual Result<StreamWriter> open_stream(int64_t trial_id, const std::string& kind, std::vector<log::Column> columns,
                                           double rate_hz, double chunk_s, int commit_chunks) = 0;

  // The trial's header (comments and metadata), with `present` set from its IMU stream.
  virtual Result<log::LogHeader> trial_header(int64_t trial_id) = 0;
  virtual Status for_each_chunk(int64_t trial_id,
                                const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) = 0;
  virtual Result<std::vector<ChunkSummary>> chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) = 0;
  virtual Result<std::vector<TrialRow>> trials(const std::string& imu_serial, const std::string& from_utc,
                                               const std::string& to_utc, const std::string& bench) = 0;
  virtual Result<std::vector<RunRow>> runs() = 0;
  virtual Result<std::vector<std::pair<std::string, std::string>>> imus() = 0;
  virtual Result<std::vector<std::pair<int64_t, std::string>>> benches() = 0;
  virtual Result<std::vector<Measurement>> measurements(int64_t trial_id) = 0;
  virtual Result<RunProvenance> run_provenance(int64_t run_id) = 0;
  virtual Result<std::string> integrity_check() = 0;
};

Result<std::unique_ptr<Backend>> open_sqlite(const std::string& path);
Result<std::unique_ptr<Backend>> open_postgres(const std::string& conninfo);

// Shared by both backends: the chunk encoding (docs/schema.md) and the
// trial header kept as JSON.
std::string columns_text(const std::vector<log::Column>& cols);
std::vector<log::Column> parse_columns(const std::string& text);
void parse_header_json(const std::string& text, log::LogHeader* h);
// Decodes one chunk's column-major data into `block` (cleared first);
// false when its size does not match n rows of `cols`.
bool decode_chunk(const std::vector<log::Column>& cols, size_t n, const unsigned char* p, size_t bytes,
                  log::LogData* block);
// A random (version 4) UUID, lowercase.
std::string new_uuid();
std::string sha256_hex(const std::string& data);

}  // namespace ratebench::db
