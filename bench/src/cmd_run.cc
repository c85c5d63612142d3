// `ratebench validate` and `ratebench run`: a procedure checked against a
// bench (dry-run plan, duration, every motion within the limits), then run
// on it — a bench file's instruments, or the simulated lab embedded in this
// process (--sim). run validates first and moves nothing if that fails.

#include <unistd.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <map>

#include "commands.h"
#include "ratebench/db/store.h"
#include "ratebench/db/sync.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/imu_frames.h"
#include "ratebench/drivers/motion_supervisor.h"
#include "ratebench/drivers_sim/sim_lab.h"
#include "ratebench/procedures/procedure.h"
#include "ratebench/procedures/runner.h"
#include "signals.h"

namespace ratebench::cli {

namespace {

using nlohmann::json;

struct RunArgs {
  std::string procedure, bench, db = "ratebench.sqlite", imu, report, operator_name, sync_to;
  std::vector<std::string> set;
  bool sim = false, yes = false, json = false;
  double speed = 200.0;
  double imu_rate_hz = sim::SimLabOptions{}.imu_rate_hz;
  uint64_t seed = 1;
  SimScenarioArgs scenario;
};

Result<std::map<std::string, std::string>> overrides(const std::vector<std::string>& set) {
  std::map<std::string, std::string> m;
  for (const std::string& kv : set) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) return Error::bad_input("--set " + kv + ": write NAME=VALUE");
    m[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  return m;
}

procedures::BenchCapabilities capabilities(const drivers::BenchConfig& b) {
  procedures::BenchCapabilities c;
  if (b.table) c.limits = b.table->limits;
  c.has_level = b.level.has_value();
  c.has_imu = b.imu.has_value();
  if (b.imu) c.imu_rate_hz = b.imu->config.rate_hz;
  c.has_power = b.power.has_value();
  return c;
}

std::string hms(double s) {
  char b[32];
  const int t = static_cast<int>(s + 0.5);
  std::snprintf(b, sizeof b, "%d:%02d:%02d", t / 3600, t / 60 % 60, t % 60);
  return b;
}

int run_validate(const RunArgs& a) {
  RB_TRY_EXIT(set, overrides(a.set));
  RB_TRY_EXIT(proc, procedures::load_procedure(a.procedure, set));
  RB_TRY_EXIT(bench, drivers::load_bench_file(a.bench));
  RB_TRY_EXIT(plan, procedures::validate(proc, capabilities(bench)));
  if (a.json) {
    std::cout << json{{"procedure", proc.name}, {"version", proc.version},
                      {"valid", true},          {"duration_s", plan.duration_s},
                      {"trials", plan.trials},  {"prompts", plan.prompts},
                      {"plan", plan.lines}}
                     .dump()
              << "\n";
    return 0;
  }
  std::cout << proc.name << " (version " << proc.version << "): valid on " << a.bench << "\n";
  for (const std::string& l : plan.lines) std::cout << l << "\n";
  std::cout << "estimated duration " << hms(plan.duration_s) << " of bench time, " << plan.trials << " trial(s), "
            << plan.prompts << " prompt(s)\n";
  return 0;
}

int run_run(const RunArgs& a) {
  if (a.sim == !a.bench.empty()) return report(Error::bad_input("give one of --bench FILE or --sim"));
  if (!a.sim && sim_scenario_given(a.scenario))
    return report(Error::bad_input(
        "--heading, --latitude, --grade, --imu-rate and --truth-out set the simulated lab: add --sim"));
  RB_TRY_EXIT(set, overrides(a.set));
  RB_TRY_EXIT(proc, procedures::load_procedure(a.procedure, set));
  install_stop_signals();
  std::unique_ptr<sim::SimLab> lab;
  drivers::BenchConfig bench;
  if (a.sim) {
    sim::SimLabOptions o;
    o.speed = a.speed;
    o.paced = true;
    o.seed = a.seed;
    o.imu_rate_hz = a.imu_rate_hz;
    if (a.imu.size() > drivers::kIdentitySerialBytes) {
      return report(Error::bad_input("--imu \"" + a.imu + "\": the simulated IMU says a serial of at most " +
                                     std::to_string(drivers::kIdentitySerialBytes) + " characters"));
    }
    o.imu_identity.serial = a.imu;  // the simulated unit is the one the run is for
    if (Status s = apply_sim_scenario(a.scenario, o); !s) return report(s.error());
    RB_TRY_EXIT(l, sim::SimLab::start(o));
    lab = std::move(l);
    RB_TRY_EXIT(b, drivers::parse_bench(lab->bench_yaml(), "embedded simulated lab"));
    bench = std::move(b);
  } else {
    RB_TRY_EXIT(b, drivers::load_bench_file(a.bench));
    bench = std::move(b);
  }
  // Validation first: nothing moves when it fails.
  RB_TRY_EXIT(plan, procedures::validate(proc, capabilities(bench)));
  // The embedded lab's own clock: paced, it slows down when this machine
  // cannot keep up, and every driver must see the same time.
  std::unique_ptr<Clock> own_clock;
  Clock* clock = lab ? &lab->clock() : (own_clock = drivers::make_clock(bench)).get();
  std::unique_ptr<drivers::MotionSupervisor> table;
  std::unique_ptr<drivers::Level> level;
  std::unique_ptr<drivers::Imu> imu;
  std::unique_ptr<drivers::PowerSwitch> power;
  for (const std::string& role : proc.roles) {
    if (role == "table") {
      // The lock first: nothing reaches a table another process commands.
      RB_TRY_EXIT(lock,
                  drivers::BenchLock::acquire(drivers::table_lock_name(*bench.table), "ratebench run " + a.procedure));
      RB_TRY_EXIT(raw, drivers::connect_table(bench));
      drivers::SupervisorOptions so = drivers::supervisor_options(*bench.table);
      so.stop_requested = [] { return stop_requested(); };
      so.stop_reason = [] { return stop_reason(); };
      so.lock = lock;
      RB_TRY_EXIT(t, drivers::MotionSupervisor::create(std::move(raw), *clock, std::move(so)));
      table = std::move(t);
    } else if (role == "level") {
      RB_TRY_EXIT(l, drivers::connect_level(bench, *clock));
      level = std::move(l);
    } else if (role == "imu") {
      RB_TRY_EXIT(i, drivers::connect_imu(bench, *clock));
      imu = std::move(i);
    } else if (role == "power") {
      RB_TRY_EXIT(p, drivers::connect_power(bench));
      power = std::move(p);
    }
  }
  RB_TRY_EXIT(store, db::Store::open(a.db));
  if (store.is_lab_store())
    return report(Error::bad_input("--db " + store.path() +
                                   ": a bench records into its own SQLite store; give the lab store as --sync-to"));
  // --sync-to: this run's trials go to the lab store in the background as
  // they end; the run never waits for it (the summary says what is left).
  std::unique_ptr<db::BackgroundSync> sync;
  if (!a.sync_to.empty()) {
    if (Status s = db::check_lab_location(a.sync_to); !s) return report(s.error());
    RB_TRY_EXIT(runs, store.runs());
    sync = std::make_unique<db::BackgroundSync>(a.db, a.sync_to, runs.empty() ? 0 : runs.back().id);
  }
  procedures::RunOptions o;
  o.imu_serial = a.imu;
  // Provenance: each instrument as it identifies itself, or as the bench file
  // names it when it does not (the power relay does not identify). An IMU
  // behind the power relay identifies at its first power-on: the runner
  // records it then, and checks every power-on's against --imu.
  const auto identify = [&o](const char* role, Result<drivers::Identity> id) {
    o.instruments.push_back(
        {role, id ? *id : drivers::Identity{"(did not identify: " + id.error().message + ")", "", ""}});
  };
  if (table) identify("table", table->identify());
  if (level) identify("level", level->identify());
  if (imu) {
    identify("imu", imu->identify());
    o.imu_model = o.instruments.back().identity.model;
  }
  o.operator_name = a.operator_name.empty() ? (getenv("USER") ? getenv("USER") : "") : a.operator_name;
  o.bench_name = bench.name;
  o.bench_text = bench.text;
  o.software_version = version();
  o.lat_deg = bench.latitude_deg;
  o.height_m = bench.height_m;
  o.g_mps2 = bench.g_mps2;
  if (bench.imu) {
    o.gyro_noise = bench.imu->gyro_noise;
    o.accel_noise = bench.imu->accel_noise;
  }
  o.yes = a.yes;
  // Marked simulated only when the bench says so and the table identified as
  // the simulated lab's (checked by the motion supervisor).
  o.simulated = bench.simulated;
  o.report_path = a.report;
  o.stop_requested = [] { return stop_requested(); };
  o.stop_reason = [] { return stop_reason(); };
  if (lab) o.remount = [&lab](const std::string& face) { return lab->remount(face); };
  const bool tty = isatty(STDERR_FILENO) != 0;
  if (!a.yes && isatty(STDIN_FILENO)) {
    o.ask = [](const std::string& message, const std::string& image) {
      std::cerr << "\n>>> " << message << (image.empty() ? "" : " (see " + image + ")")
                << "\n>>> type y to go on, n to abort: " << std::flush;
      std::string answer;
      std::getline(std::cin, answer);
      return !answer.empty() && (answer[0] == 'y' || answer[0] == 'Y');
    };
  }
  o.on_line = [tty](const std::string& l) { std::cerr << (tty ? "\r\033[K" : "") << l << "\n"; };
  if (tty) {
    o.on_progress = [](const procedures::Progress& p) {
      std::fprintf(
          stderr, "\r\033[K%s | trial %d | %s left | table %.3f deg | IMU %llu frames, %llu crc, %llu gaps",
          p.step.c_str(), p.trial, hms(p.left_s).c_str(), p.table_deg, static_cast<unsigned long long>(p.imu.frames),
          static_cast<unsigned long long>(p.imu.checksum_errors), static_cast<unsigned long long>(p.imu.counter_gaps));
      if (p.have_level) std::fprintf(stderr, " | level %+.4f %+.4f deg", p.level_x_deg, p.level_y_deg);
      std::fflush(stderr);
    };
  }
  std::cerr << proc.name << ": " << plan.lines.size() << " steps, about " << hms(plan.duration_s) << " of bench time";
  if (a.sim) std::cerr << " (" << hms(plan.duration_s / a.speed) << " at " << a.speed << "x)";
  std::cerr << "\n";
  procedures::Instruments in{clock, table.get(), level.get(), imu.get(), power.get()};
  const procedures::RunResult r = procedures::run_procedure(proc, in, store, o);
  table.reset();  // at rest (the runner stopped it); releases the bench lock
  if (lab) lab->stop();
  json summary{{"run_id", r.run_id}, {"outcome", r.outcome},       {"reason", r.reason},
               {"trials", r.trials}, {"passed", r.passed},         {"marginal", r.marginal},
               {"failed", r.failed}, {"unresolved", r.unresolved}, {"reports", r.reports},
               {"db", a.db},         {"exit_code", r.exit_code}};
  if (lab && lab->stats().imu_bytes_unsent > 0) {
    std::fprintf(stderr, "simulated lab: %llu bytes of IMU output were never read (the run fell behind by %d s)\n",
                 static_cast<unsigned long long>(lab->stats().imu_bytes_unsent),
                 sim::SimEndpoint::kSlowClientWait_ms / 1000);
  }
  if (lab && lab->clock().slowdowns() > 0) {
    const ScaledClock& c = lab->clock();
    summary["sim_clock"] = {
        {"max_speed", c.max_speed()}, {"lowest_speed", c.lowest_speed()}, {"slowdowns", c.slowdowns()}};
    std::fprintf(
        stderr,
        "simulated lab: this machine could not keep up with %gx; the lab slowed %d time(s), to %.3gx at the lowest\n",
        c.max_speed(), c.slowdowns(), c.lowest_speed());
  }
  std::string sync_line;
  if (sync) {
    const db::BackgroundSync::Outcome so = sync->finish();
    int64_t unsynced = 0, of = 0;
    if (auto trials = store.trials()) {
      for (const db::TrialRow& t : *trials) {
        if (t.run_id != r.run_id) continue;
        ++of;
        if (!so.trials_synced.count(t.uuid)) ++unsynced;
      }
    }
    const std::string sync_error = db::redact_secrets(so.last_error);
    summary["sync"] = {{"complete", so.complete}, {"unsynced_trials", unsynced}, {"error", sync_error}};
    sync_line = so.complete ? "sync: the run and its " + std::to_string(of) + " trial(s) are in the lab store"
                            : "sync: " + std::to_string(unsynced) + " of " + std::to_string(of) +
                                  " trial(s) and the run's end not yet in the lab store (" + sync_error +
                                  "); ratebench db sync --from " + a.db + " --to URI delivers them";
  }
  if (a.json) {
    std::cout << summary.dump() << "\n";
  } else {
    std::cout << proc.name << ": run " << r.run_id << " " << r.outcome << ", " << r.trials << " trial(s), " << r.passed
              << " pass, " << r.marginal << " marginal, " << r.failed << " fail";
    if (r.unresolved) std::cout << ", " << r.unresolved << " unresolved";
    if (!r.reason.empty()) std::cout << " (" << r.reason << ")";
    std::cout << "\n";
    for (const std::string& f : r.reports) std::cout << "report: " << f << "\n";
    if (!sync_line.empty()) std::cout << sync_line << "\n";
  }
  return r.exit_code;
}

void add_procedure_options(CLI::App* cmd, RunArgs& a) {
  cmd->add_option("procedure", a.procedure, "Procedure file (YAML; see procedures/library/)")->required();
  cmd->add_option("--set", a.set,
                  "Override a parameter: NAME=VALUE with its unit, e.g. --set trials=3 --set warmup=30s");
  cmd->add_flag("--json", a.json, "Print one JSON object for programs");
}

}  // namespace

void add_run_commands(CLI::App& app, Action& action) {
  auto v = std::make_shared<RunArgs>();
  CLI::App* validate = app.add_subcommand(
      "validate",
      "Check a procedure against a bench: types, units, roles, every motion within the limits; print the "
      "dry-run plan and its duration. Errors read file:line:column (exit 2).");
  add_procedure_options(validate, *v);
  validate->add_option("--bench", v->bench, "Bench file (YAML)")->required();
  validate->callback([&action, v] { action = [v] { return run_validate(*v); }; });

  auto r = std::make_shared<RunArgs>();
  CLI::App* run = app.add_subcommand(
      "run",
      "Run a procedure on a bench (--bench FILE) or on the embedded simulated lab (--sim), recording every run, "
      "trial, step, stream and measurement in the store. Exit 0 pass, 1 a limit failed, 2 invalid, 3 fault or "
      "abort. Ctrl-C stops the table and marks the run aborted.");
  add_procedure_options(run, *r);
  run->add_option("--bench", r->bench, "Bench file (YAML)");
  run->add_flag("--sim", r->sim, "Run on the simulated lab embedded in this process");
  run->add_option("--imu", r->imu, "Serial number of the IMU under test")->required();
  run->add_option("--db", r->db, "The trial store (SQLite), created if missing");
  run->add_option("--sync-to", r->sync_to,
                  "Also sync the run to the lab store (postgresql://... or service=NAME) in the background, after "
                  "every trial; a server that is down never stops or slows the run");
  run->add_flag("--yes", r->yes, "Answer confirmation prompts (unattended runs, CI); prompts needing an answer fail");
  run->add_option("--report", r->report, "Where a report step writes its HTML report");
  run->add_option("--operator", r->operator_name, "Operator name kept with the run");
  run->add_option("--speed", r->speed, "--sim: simulated seconds per wall second")->check(CLI::Range(0.1, 1000.0));
  run->add_option("--seed", r->seed, "--sim: seed of the simulated lab");
  add_sim_scenario_options(run, r->scenario, "--sim: ");
  // Frames to compute and decode per wall second are the rate times --speed: a lower rate lets a busy machine
  // keep up with a fast simulated lab.
  r->scenario.options.push_back(run->add_option("--imu-rate", r->imu_rate_hz, "--sim: the IMU's data rate, Hz")
                                    ->check(CLI::Range(1.0, 5000.0))
                                    ->capture_default_str());
  run->callback([&action, r] { action = [r] { return run_run(*r); }; });
}

}  // namespace ratebench::cli
