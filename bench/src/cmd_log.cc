// `ratebench log check`: validates a canonical CSV log and summarises it in
// a technician's units. Streams the file, so any size is checked in constant
// memory.

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "ratebench/core/units.h"
#include "ratebench/estimation/statistics.h"
#include "ratebench/log/csv_log.h"

namespace ratebench::cli {

namespace {

using Running = estimation::RunningMeanStd;

// What a technician reads: gyros in deg/h, accelerometers in micro-g.
struct Display {
  const char* unit;
  double scale;
};
Display display_of(log::Column c) {
  using log::Column;
  switch (c) {
    case Column::gx:
    case Column::gy:
    case Column::gz:
      return {"deg/h", units::radps_to_degph(1.0)};
    case Column::ax:
    case Column::ay:
    case Column::az:
      return {"ug", units::mps2_to_ug(1.0)};
    case Column::t:
      return {"s", 1.0};
    case Column::temp_c:
      return {"C", 1.0};
    default:
      return {"deg", 1.0};
  }
}

int run_check(const std::string& path, bool json) {
  Result<log::LogReader> reader = log::LogReader::open_file(path);
  if (!reader) return report(reader.error());
  const log::LogHeader& h = reader->header();
  for (const auto& w : h.warnings) std::cerr << "ratebench: warning: " << w << "\n";

  std::array<Running, log::kNumNumericColumns> stats;
  Running dt;
  double first_t = 0, last_t = 0;
  size_t rows = 0;
  log::LogData block;
  for (;;) {
    block.clear();
    Result<size_t> n = reader->read(block, 1 << 16);
    if (!n) return report(n.error());
    if (*n == 0) break;
    for (int c = 0; c < log::kNumNumericColumns; ++c) {
      if (!h.has(static_cast<log::Column>(c))) continue;
      for (double v : block.values[static_cast<size_t>(c)]) stats[static_cast<size_t>(c)].add(v);
    }
    const auto& t = block[log::Column::t];
    if (rows == 0) first_t = t.front();
    for (size_t i = 0; i < t.size(); ++i) {
      const double prev = (i == 0) ? last_t : t[i - 1];
      if (rows + i > 0) dt.add(t[i] - prev);
    }
    last_t = t.back();
    rows += *n;
  }
  if (rows == 0) return report(Error::bad_input(path + ": the log has a header but no samples"));

  const double duration = last_t - first_t;
  const double rate_hz = dt.n > 0 ? 1.0 / dt.mean : 0.0;
  if (json) {
    nlohmann::json j;
    j["file"] = path;
    j["rows"] = rows;
    j["duration_s"] = duration;
    j["rate_hz"] = rate_hz;
    j["dt_jitter_s"] = dt.std();
    j["metadata"] = nlohmann::json::object();
    for (const auto& [k, v] : h.metadata) j["metadata"][k] = v;
    j["warnings"] = h.warnings;
    for (int c = 0; c < log::kNumNumericColumns; ++c) {
      const auto col = static_cast<log::Column>(c);
      if (!h.has(col) || col == log::Column::t) continue;
      const Running& s = stats[static_cast<size_t>(c)];
      j["channels"][std::string(log::column_name(col))] = {
          {"mean", s.mean}, {"std", s.std()}, {"min", s.min}, {"max", s.max}};
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%s: OK, %zu samples, %.3f s at %.2f Hz (dt jitter %.3g s)\n", path.c_str(), rows, duration, rate_hz,
              dt.std());
  for (const auto& [k, v] : h.metadata) std::printf("  %s = %s\n", k.c_str(), v.c_str());
  std::printf("  %-12s %16s %16s %16s %16s  %s\n", "channel", "mean", "std", "min", "max", "unit");
  for (int c = 1; c < log::kNumNumericColumns; ++c) {
    const auto col = static_cast<log::Column>(c);
    if (!h.has(col)) continue;
    const Running& s = stats[static_cast<size_t>(c)];
    const Display d = display_of(col);
    std::printf("  %-12s %16.6g %16.6g %16.6g %16.6g  %s\n", std::string(log::column_name(col)).c_str(),
                s.mean * d.scale, s.std() * d.scale, s.min * d.scale, s.max * d.scale, d.unit);
  }
  return 0;
}

}  // namespace

void add_log_command(CLI::App& app, Action& action) {
  CLI::App* log_cmd = app.add_subcommand("log", "Inspect canonical CSV logs");
  log_cmd->require_subcommand(1);
  CLI::App* check = log_cmd->add_subcommand(
      "check",
      "Validate a canonical CSV log (strict: any bad line is an error naming file:line:column)\n"
      "and print its length, rate and per-channel statistics (deg/h, micro-g).");
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  check->add_option("--csv", *path, "Canonical CSV log")->required();
  check->add_flag("--json", *json, "One JSON object on stdout");
  check->callback([&action, path, json] { action = [path, json] { return run_check(*path, *json); }; });
}

}  // namespace ratebench::cli
