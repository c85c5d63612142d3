#include "analysis_input.h"

#include "commands.h"

#include <cmath>
#include <iostream>

#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/db/store.h"

namespace ratebench::cli {

void add_analysis_args(CLI::App& cmd, AnalysisArgs& a) {
  cmd.add_option("--csv", a.csv, "Canonical CSV log (t, gx gy gz rad/s, ax ay az m/s^2, ...)");
  cmd.add_option("--db", a.db, "Trial store (with --trial): analyse a stored trial exactly as a CSV log");
  cmd.add_option("--trial", a.trial, "Trial id in the store (see ratebench db list trials)");
  cmd.add_flag("--save", a.save, "Store the result as measurements of the trial (with --db, --trial)");
  cmd.add_option("--lat", a.lat_deg, "Latitude, deg (default: the log's lat_deg metadata)")
      ->check(CLI::Range(-90.0, 90.0));
  cmd.add_option("--g", a.g_mps2, "Local gravity, m/s^2 (default: WGS-84 normal gravity at the latitude)")
      ->check(CLI::Range(9.7, 9.9));
  cmd.add_flag("--json", a.json, "One JSON object on stdout (SI units unless a key says otherwise)");
}

namespace {

std::optional<double> meta_number(const log::LogHeader& h, std::initializer_list<const char*> keys,
                                  std::string* bad_key) {
  for (const char* k : keys) {
    if (const auto v = h.meta(k)) {
      try {
        size_t used = 0;
        const double x = std::stod(*v, &used);
        if (used == v->size() && std::isfinite(x)) return x;
      } catch (const std::exception&) {
      }
      *bad_key = k;
      return std::nullopt;
    }
  }
  return std::nullopt;
}

}  // namespace

Result<double> AnalysisInput::require_lat(const std::string& method) const {
  if (lat_rad) return *lat_rad;
  return Error::bad_input(log.header.source + ": " + method +
                          " needs the latitude: pass --lat DEG, or record '# lat_deg=DEG' in the log's header");
}

Result<AnalysisInput> load_analysis_input(const AnalysisArgs& args, uint32_t needs, const std::string& method,
                                          bool with_samples) {
  if (args.csv.empty() == args.db.empty()) {
    return Error::bad_input(method + ": give either --csv FILE or --db FILE --trial ID");
  }
  if (args.save && args.db.empty())
    return Error::bad_input(method + ": --save stores into a trial: use --db FILE --trial ID");
  Result<log::Log> log = Error::bad_input("");
  if (!args.db.empty()) {
    Result<db::Store> store = db::Store::open(args.db);
    if (!store) return store.error();
    log = store->read_trial(args.trial);
  } else {
    log = log::read_log(args.csv);
  }
  if (!log) return log.error();
  for (const auto& w : log->header.warnings) std::cerr << "ratebench: warning: " << w << "\n";
  AnalysisInput in;
  in.log = std::move(*log);
  const log::LogHeader& h = in.log.header;
  for (int c = 0; c < log::kNumColumns; ++c) {
    const auto col = static_cast<log::Column>(c);
    if ((needs & log::bit(col)) && !h.has(col)) {
      return Error::bad_input(args.csv + ": " + method + " needs column " + std::string(log::column_name(col)) +
                              ", which the log does not have");
    }
  }
  const size_t n = in.log.data.rows();
  if (n < 2) return Error::bad_input(args.csv + ": " + std::to_string(n) + " samples: too short for " + method);
  if (with_samples) in.samples = log::imu_samples(in.log);
  const auto& t = in.log.data[log::Column::t];
  in.rate_hz = static_cast<double>(n - 1) / (t.back() - t.front());

  std::string bad;
  std::optional<double> lat_deg = args.lat_deg;
  if (!lat_deg) lat_deg = meta_number(h, {"lat_deg", "lat"}, &bad);
  if (!bad.empty()) return Error::bad_input(args.csv + ": metadata " + bad + " is not a number");
  if (lat_deg) {
    if (std::abs(*lat_deg) > 90.0)
      return Error::bad_input(args.csv + ": latitude " + std::to_string(*lat_deg) + " deg is outside -90..90");
    in.lat_rad = units::deg_to_rad(*lat_deg);
  }
  in.height_m = meta_number(h, {"height_m"}, &bad).value_or(0.0);
  if (!bad.empty()) return Error::bad_input(args.csv + ": metadata " + bad + " is not a number");
  if (args.g_mps2) {
    in.g_mps2 = *args.g_mps2;
  } else if (const auto g = meta_number(h, {"g_mps2"}, &bad)) {
    in.g_mps2 = *g;
  } else {
    in.g_mps2 = earth::normal_gravity_mps2(in.lat_rad.value_or(units::deg_to_rad(45.0)), in.height_m);
  }
  if (!bad.empty()) return Error::bad_input(args.csv + ": metadata " + bad + " is not a number");
  return in;
}

Status check_finite(const nlohmann::json& j, const std::string& path) {
  if (j.is_number_float() && !std::isfinite(j.get<double>())) {
    return Error::bad_input("the result " + path +
                            " is not finite: the data do not determine it (record longer or more positions)");
  }
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (Status s = check_finite(v, path + "." + k); !s) return s;
    }
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i) {
      if (Status s = check_finite(j[i], path + "[" + std::to_string(i) + "]"); !s) return s;
    }
  }
  return Status::success();
}

namespace {

std::string unit_of(const std::string& key) {
  static const std::pair<const char*, const char*> kSuffix[] = {
      {"_deg", "deg"}, {"_degph", "deg/h"}, {"_radps", "rad/s"}, {"_mps2", "m/s^2"}, {"_ug", "ug"}, {"_s", "s"}};
  for (const auto& [suffix, unit] : kSuffix) {
    const std::string sfx = suffix;
    if (key.size() > sfx.size() && key.compare(key.size() - sfx.size(), sfx.size(), sfx) == 0) return unit;
  }
  return "";
}

// Scalars, and vectors of three, become measurements; curves do not.
void collect(const nlohmann::json& j, const std::string& name, const std::string& unit,
             std::vector<db::Measurement>& out) {
  if (j.is_number()) {
    db::Measurement m;
    m.name = name;
    m.value = j.get<double>();
    m.unit = unit;
    out.push_back(m);
  } else if (j.is_boolean()) {
    db::Measurement m;
    m.name = name;
    m.value = j.get<bool>() ? 1.0 : 0.0;
    out.push_back(m);
  } else if (j.is_array() && j.size() <= 3) {
    for (size_t i = 0; i < j.size(); ++i) collect(j[i], name + "[" + std::to_string(i) + "]", unit, out);
  } else if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      const std::string u = unit_of(k);
      collect(v, name + "." + k, u.empty() ? unit : u, out);
    }
  }
}

}  // namespace

int finish(const AnalysisArgs& args, const AnalysisInput&, const nlohmann::json& j, const std::string& method) {
  if (Status s = check_finite(j); !s) return report(s.error());
  if (args.save) {
    Result<db::Store> store = db::Store::open(args.db);
    if (!store) return report(store.error());
    std::vector<db::Measurement> ms;
    collect(j, method, "", ms);
    for (auto& m : ms) {
      m.trial_id = args.trial;
      m.estimator = "analyze " + method;
      m.estimator_version = version();
    }
    if (Result<std::vector<int64_t>> ids = store->add_measurements(ms); !ids) return report(ids.error());
    std::cerr << "ratebench: stored " << ms.size() << " measurements in trial " << args.trial << " of " << args.db
              << "\n";
  }
  if (args.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  return -1;
}

}  // namespace ratebench::cli
