#pragma once
// Canonical CSV logs in and out of the store, streaming both ways: a log of
// any size moves in constant memory, and export then import round-trips
// every sample exactly (the CSV writer prints the shortest exact decimal).

#include <string>

#include "ratebench/core/result.h"
#include "ratebench/db/store.h"

namespace ratebench::db {

struct ImportResult {
  int64_t run_id = 0;
  int64_t trial_id = 0;
  int64_t samples = 0;
  std::vector<std::string> warnings;
};

// One log becomes one trial of IMU `serial`, in a run of procedure "import".
// On bad input the trial is marked aborted and keeps what was read before the
// bad line; the error names file, line and column.
Result<ImportResult> import_log(Store& store, const std::string& csv_path, const std::string& imu_serial,
                                const std::string& software_version);

Status export_trial(Store& store, int64_t trial_id, const std::string& csv_path);

}  // namespace ratebench::db
