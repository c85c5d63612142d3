// `ratebench db import|export|list|sync`: canonical CSV logs in and out of
// the trial store, what it holds, and a bench's store into the lab store.

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "commands.h"
#include "ratebench/db/store.h"
#include "ratebench/db/sync.h"
#include "ratebench/db/transfer.h"

namespace ratebench::cli {

namespace {

int run_import(const std::string& db_path, const std::string& imu, const std::vector<std::string>& csvs, bool json) {
  Result<db::Store> store = db::Store::open(db_path);
  if (!store) return report(store.error());
  nlohmann::json out = nlohmann::json::array();
  for (const auto& csv : csvs) {
    Result<db::ImportResult> r = db::import_log(*store, csv, imu, version());
    if (!r) return report(r.error());
    for (const auto& w : r->warnings) std::cerr << "ratebench: warning: " << w << "\n";
    if (json) {
      out.push_back({{"csv", csv}, {"trial", r->trial_id}, {"run", r->run_id}, {"samples", r->samples}});
    } else {
      std::printf("%s -> trial %lld of %s (%lld samples)\n", csv.c_str(), static_cast<long long>(r->trial_id),
                  imu.c_str(), static_cast<long long>(r->samples));
    }
  }
  if (json) std::cout << out.dump(2) << "\n";
  return 0;
}

int run_export(const std::string& db_path, int64_t trial, const std::string& csv) {
  Result<db::Store> store = db::Store::open(db_path);
  if (!store) return report(store.error());
  if (Status s = db::export_trial(*store, trial, csv); !s) return report(s.error());
  return 0;
}

int run_sync(const std::string& from, const std::string& to, bool json) {
  Result<db::SyncResult> r = db::sync_to_lab(from, to);
  if (!r) return report(r.error());
  if (json) {
    std::cout << nlohmann::json{{"runs", r->runs},
                                {"trials", r->trials},
                                {"chunks_sent", r->chunks_sent},
                                {"samples_sent", r->samples_sent},
                                {"measurements_sent", r->measurements_sent},
                                {"events_sent", r->events_sent}}
                     .dump(2)
              << "\n";
  } else {
    std::printf(
        "%s: %lld run(s), %lld trial(s) in the lab store; sent %lld samples (%lld chunks), %lld "
        "measurement(s), %lld event(s)\n",
        from.c_str(), static_cast<long long>(r->runs), static_cast<long long>(r->trials),
        static_cast<long long>(r->samples_sent), static_cast<long long>(r->chunks_sent),
        static_cast<long long>(r->measurements_sent), static_cast<long long>(r->events_sent));
  }
  return 0;
}

int run_list(const std::string& db_path, const std::string& what, const std::string& imu, int64_t trial, bool json) {
  if (what == "measurements" && trial <= 0) return report(Error::bad_input("db list measurements needs --trial N"));
  Result<db::Store> store = db::Store::open(db_path);
  if (!store) return report(store.error());
  nlohmann::json j;
  if (what == "measurements") {
    auto r = store->measurements(trial);
    if (!r) return report(r.error());
    if (!json)
      std::printf("%-36s %14s %12s  %-10s %-10s  %s\n", "name", "value", "1-sigma", "unit", "verdict", "estimator");
    for (const db::Measurement& m : *r) {
      if (json) {
        nlohmann::json x = {{"name", m.name},           {"value", m.value},
                            {"unit", m.unit},           {"verdict", m.verdict},
                            {"estimator", m.estimator}, {"estimator_version", m.estimator_version}};
        x["sigma"] = m.sigma ? nlohmann::json(*m.sigma) : nlohmann::json();
        if (!std::isfinite(m.value)) x["value"] = nullptr;  // undetermined (a FAIL's reason, or a bound)
        if (m.upper_bound) x["upper_bound"] = *m.upper_bound;
        if (!m.reason.empty()) x["reason"] = m.reason;
        if (m.lo) x["lo"] = *m.lo;
        if (m.hi) x["hi"] = *m.hi;
        j.push_back(x);
      } else {
        char sigma[32] = "-", value[32];
        if (m.sigma) std::snprintf(sigma, sizeof sigma, "%.4g", *m.sigma);
        if (m.upper_bound) {
          std::snprintf(value, sizeof value, "< %.6g", *m.upper_bound);  // undetermined: at most this
        } else {
          std::snprintf(value, sizeof value, "%.8g", m.value);
        }
        std::printf("%-36s %14s %12s  %-10s %-10s  %s\n", m.name.c_str(), value, sigma, m.unit.c_str(),
                    m.verdict.c_str(), m.estimator.c_str());
      }
    }
  } else if (what == "benches") {
    auto r = store->benches();
    if (!r) return report(r.error());
    for (const auto& [id, name] : *r) {
      if (json)
        j.push_back({{"id", id}, {"name", name}});
      else
        std::printf("%6lld  %s\n", static_cast<long long>(id), name.c_str());
    }
  } else if (what == "imus") {
    auto r = store->imus();
    if (!r) return report(r.error());
    for (const auto& [serial, model] : *r) {
      if (json)
        j.push_back({{"serial", serial}, {"model", model}});
      else
        std::printf("%-20s %s\n", serial.c_str(), model.c_str());
    }
  } else if (what == "runs") {
    auto r = store->runs();
    if (!r) return report(r.error());
    // The lab store names the login that delivered each run.
    const bool lab = store->is_lab_store();
    if (!json)
      std::printf("%6s  %-24s %-20s %-21s %-9s %6s  %s%s\n", "run", "procedure", "imu", "started", "outcome", "trials",
                  lab ? "login            " : "", "reason");
    for (const auto& x : *r) {
      if (json) {
        j.push_back({{"id", x.id},
                     {"procedure", x.procedure_name},
                     {"imu", x.imu_serial},
                     {"started_utc", x.started_utc},
                     {"ended_utc", x.ended_utc},
                     {"outcome", x.outcome},
                     {"abort_reason", x.abort_reason},
                     {"trials", x.trials}});
        if (!x.lab_login.empty()) j.back()["lab_login"] = x.lab_login;  // the lab store's
      } else {
        char login[40] = "";
        if (lab) std::snprintf(login, sizeof login, "%-16s ", x.lab_login.empty() ? "-" : x.lab_login.c_str());
        std::printf("%6lld  %-24s %-20s %-21s %-9s %6lld  %s%s\n", static_cast<long long>(x.id),
                    x.procedure_name.c_str(), x.imu_serial.c_str(), x.started_utc.c_str(), x.outcome.c_str(),
                    static_cast<long long>(x.trials), login, x.abort_reason.c_str());
      }
    }
  } else {
    auto r = store->trials(imu);
    if (!r) return report(r.error());
    if (!json)
      std::printf("%6s %6s  %-20s %-21s %-9s %10s %10s  %-16s %s\n", "trial", "run", "imu", "power on", "state",
                  "samples", "seconds", "bench", "source");
    for (const auto& x : *r) {
      if (json) {
        j.push_back({{"id", x.id},
                     {"run", x.run_id},
                     {"imu", x.imu_serial},
                     {"seq", x.seq},
                     {"power_on_utc", x.power_on_utc},
                     {"state", x.state},
                     {"samples", x.samples},
                     {"duration_s", x.duration_s},
                     {"source", x.source},
                     {"bench", x.bench_name},
                     {"uuid", x.uuid}});
        if (!x.lab_login.empty()) j.back()["lab_login"] = x.lab_login;  // the lab store's
      } else {
        // The lab store's bench names what the login that delivered it said.
        const std::string bench = x.bench_name.empty()  ? "-"
                                  : x.lab_login.empty() ? x.bench_name
                                                        : x.bench_name + " (login " + x.lab_login + ")";
        std::printf("%6lld %6lld  %-20s %-21s %-9s %10lld %10.1f  %-16s %s\n", static_cast<long long>(x.id),
                    static_cast<long long>(x.run_id), x.imu_serial.c_str(), x.power_on_utc.c_str(), x.state.c_str(),
                    static_cast<long long>(x.samples), x.duration_s, bench.c_str(), x.source.c_str());
      }
    }
  }
  if (json) std::cout << (j.is_null() ? nlohmann::json::array() : j).dump(2) << "\n";
  return 0;
}

}  // namespace

// A store that is neither a file nor the lab store: the value is not
// repeated (a mistyped location may carry a password).
std::string no_such_store(const std::string& s) {
  std::error_code ec;
  if (db::is_lab_uri(s) || std::filesystem::is_regular_file(s, ec)) return "";
  return "no such file, and not a postgresql:// URI or service=NAME (the value is not repeated: it may hold a "
         "password)";
}

CLI::Validator store_location() { return CLI::Validator(no_such_store, "FILE|URI", "store"); }

void add_db_command(CLI::App& app, Action& action) {
  CLI::App* dbc =
      app.add_subcommand("db", "The trial store (SQLite, or the lab's PostgreSQL): import, export, list, sync");
  dbc->require_subcommand(1);
  {
    auto db = std::make_shared<std::string>();
    auto imu = std::make_shared<std::string>();
    auto csvs = std::make_shared<std::vector<std::string>>();
    auto json = std::make_shared<bool>(false);
    CLI::App* c = dbc->add_subcommand("import", "Import canonical CSV logs, each as one trial (one turn-on) of an IMU");
    c->add_option("--db", *db, "Store file (created if missing)")->required();
    c->add_option("--imu", *imu, "IMU serial number")->required();
    c->add_option("--csv", *csvs, "Canonical CSV log(s)")->required()->expected(1, -1);
    c->add_flag("--json", *json, "JSON on stdout");
    c->callback([&action, db, imu, csvs, json] {
      action = [db, imu, csvs, json] { return run_import(*db, *imu, *csvs, *json); };
    });
  }
  {
    auto db = std::make_shared<std::string>();
    auto trial = std::make_shared<int64_t>(0);
    auto csv = std::make_shared<std::string>();
    CLI::App* c = dbc->add_subcommand("export", "Export a trial as a canonical CSV log (every sample, exactly)");
    c->add_option("--db", *db, kStoreHelp)->required()->check(store_location());
    c->add_option("--trial", *trial, "Trial id (see db list trials)")->required();
    c->add_option("--csv", *csv, "Output CSV file")->required();
    c->callback([&action, db, trial, csv] { action = [db, trial, csv] { return run_export(*db, *trial, *csv); }; });
  }
  {
    auto db = std::make_shared<std::string>();
    auto what = std::make_shared<std::string>("trials");
    auto imu = std::make_shared<std::string>();
    auto trial = std::make_shared<int64_t>(0);
    auto json = std::make_shared<bool>(false);
    CLI::App* c = dbc->add_subcommand("list", "List benches, IMUs, runs, trials or a trial's measurements");
    c->add_option("what", *what, "benches, imus, runs, trials or measurements")
        ->check(CLI::IsMember({"benches", "imus", "runs", "trials", "measurements"}));
    c->add_option("--db", *db, kStoreHelp)->required()->check(store_location());
    c->add_option("--imu", *imu, "Only this IMU's trials");
    c->add_option("--trial", *trial, "The trial whose measurements to list (measurements)")->check(CLI::PositiveNumber);
    c->add_flag("--json", *json, "JSON on stdout");
    c->callback([&action, db, what, imu, trial, json] {
      action = [db, what, imu, trial, json] { return run_list(*db, *what, *imu, *trial, *json); };
    });
  }
  {
    auto from = std::make_shared<std::string>();
    auto to = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    CLI::App* c = dbc->add_subcommand(
        "sync",
        "Push a bench's store into the lab store: every committed run, trial, sample, measurement and event.\n"
        "Idempotent (a second sync adds nothing), resumable (an interrupted one picks up where it stopped),\n"
        "exact (every sample bit for bit). Credentials come from libpq: PGPASSFILE, service files, PG*.");
    c->add_option("--from", *from, "The bench's SQLite store")
        ->required()
        ->check(CLI::Validator(
            [](std::string& s) -> std::string {
              std::error_code ec;
              return std::filesystem::is_regular_file(s, ec) ? "" : "no such file (the value is not repeated)";
            },
            "FILE", "bench store"));
    c->add_option("--to", *to, "The lab store: postgresql://host/db?sslmode=verify-full or service=NAME")->required();
    c->add_flag("--json", *json, "JSON on stdout");
    c->callback([&action, from, to, json] { action = [from, to, json] { return run_sync(*from, *to, *json); }; });
  }
}

}  // namespace ratebench::cli
