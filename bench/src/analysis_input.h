#pragma once
// What every `ratebench analyze` method reads: the samples of a canonical CSV
// log and the site (latitude, gravity) from the command line or the log's
// metadata.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"
#include "ratebench/log/csv_log.h"

namespace ratebench::cli {

struct AnalysisArgs {
  std::string csv;
  std::string db;  // or a stored trial: --db FILE --trial ID
  int64_t trial = 0;
  bool save = false;  // store the result as measurements of the trial
  std::optional<double> lat_deg;
  std::optional<double> g_mps2;
  bool json = false;
};

// Adds --csv | --db/--trial, --lat, --g, --json and --save to a method's subcommand.
void add_analysis_args(CLI::App& cmd, AnalysisArgs& args);

struct AnalysisInput {
  log::Log log;
  std::vector<ImuSample> samples;
  double rate_hz = 0.0;
  // Latitude and gravity: the command line wins, then the log's metadata
  // (lat_deg or lat, height_m, g_mps2); gravity defaults to WGS-84 normal
  // gravity at the latitude.
  std::optional<double> lat_rad;
  double height_m = 0.0;
  double g_mps2 = 0.0;

  // The latitude, or a bad-input error that says how to supply it.
  Result<double> require_lat(const std::string& method) const;
};

// Reads and checks the log; `needs` is a bitmask of log::bit(column)s that the
// method cannot do without. `with_samples` false leaves `samples` empty (a
// method that reads the log's columns alone is spared a copy of the record).
Result<AnalysisInput> load_analysis_input(const AnalysisArgs& args, uint32_t needs, const std::string& method,
                                          bool with_samples = true);

// Fails if any number in the JSON is not finite (the output never holds a NaN).
Status check_finite(const nlohmann::json& j, const std::string& path = "");

// Every method ends here: refuses a non-finite result, stores the result's
// scalars as measurements of the trial (--save, marked with the estimator
// and ratebench's version) and prints the JSON (--json). Returns the exit
// code when it is done, -1 when the method should print its human output.
int finish(const AnalysisArgs& args, const AnalysisInput& in, const nlohmann::json& j, const std::string& method);

}  // namespace ratebench::cli
