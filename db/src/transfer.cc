#include "ratebench/db/transfer.h"

#include <nlohmann/json.hpp>

namespace ratebench::db {

Result<ImportResult> import_log(Store& store, const std::string& csv_path, const std::string& imu_serial,
                                const std::string& software_version) {
  Result<log::LogReader> reader = log::LogReader::open_file(csv_path);
  if (!reader) return reader.error();
  const log::LogHeader& h = reader->header();
  ImportResult out;
  out.warnings = h.warnings;
  Result<int64_t> imu = store.imu(imu_serial);
  if (!imu) return imu.error();
  RunInfo run;
  run.procedure_name = "import";
  run.software_version = software_version;
  run.imu_id = *imu;
  Result<int64_t> run_id = store.begin_run(run);
  if (!run_id) return run_id.error();
  out.run_id = *run_id;
  nlohmann::json header;
  header["comments"] = h.comments;
  header["metadata"] = nlohmann::json::array();
  for (const auto& [k, v] : h.metadata) header["metadata"].push_back({k, v});
  TrialInfo trial;
  trial.run_id = *run_id;
  trial.imu_id = *imu;
  trial.seq = 1;
  trial.source = csv_path;
  trial.header_json = header.dump();
  Result<int64_t> trial_id = store.begin_trial(trial);
  if (!trial_id) return trial_id.error();
  out.trial_id = *trial_id;
  std::vector<log::Column> cols;
  for (int c = 0; c < log::kNumColumns; ++c) {
    if (h.has(static_cast<log::Column>(c))) cols.push_back(static_cast<log::Column>(c));
  }
  // Bulk: 64 chunks per transaction.
  Result<StreamWriter> w = store.open_stream(*trial_id, "log", cols, 0.0, 1.0, 64);
  if (!w) return w.error();
  log::LogData block;
  const auto fail = [&](const Error& e) -> Error {
    (void)w->flush();  // keep what was read before the bad line
    (void)store.end_trial(*trial_id, "aborted");
    (void)store.end_run(*run_id, "aborted", e.message);
    return e;
  };
  for (;;) {
    block.clear();
    Result<size_t> n = reader->read(block, 1 << 15);
    if (!n) {
      (void)w->append(block);  // the rows before the bad line
      return fail(n.error());
    }
    if (*n == 0) break;
    if (Status s = w->append(block); !s) return fail(s.error());
    out.samples += static_cast<int64_t>(*n);
  }
  if (Status s = w->flush(); !s) return fail(s.error());
  if (Status s = store.end_trial(*trial_id, "complete"); !s) return s.error();
  if (Status s = store.end_run(*run_id, "complete"); !s) return s.error();
  return out;
}

Status export_trial(Store& store, int64_t trial_id, const std::string& csv_path) {
  std::optional<log::LogWriter> writer;
  Status s = store.for_each_chunk(trial_id, [&](const log::LogHeader& h, const log::LogData& block) -> Status {
    if (!writer) {
      std::vector<log::Column> cols;
      for (int c = 0; c < log::kNumColumns; ++c) {
        if (h.has(static_cast<log::Column>(c))) cols.push_back(static_cast<log::Column>(c));
      }
      Result<log::LogWriter> w = log::LogWriter::create(csv_path, h, cols);
      if (!w) return w.error();
      writer = std::move(*w);
    }
    return writer->append(block);
  });
  if (!s) return s;
  if (!writer) return Error::bad_input(store.path() + ": trial " + std::to_string(trial_id) + " holds no samples");
  return writer->close();
}

}  // namespace ratebench::db
