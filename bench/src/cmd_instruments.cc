// Inspection commands a technician uses at the bench, each on the instruments
// of a bench file: `table status|home|move|rate|stop`, `level read`,
// `imu stream`, `power on|off|status`. Waiting takes its time from the
// bench's clock, so these run at the simulated lab's speed too. The motion
// commands go through the motion supervisor (drivers/motion_supervisor.h):
// every way out stops the table before anything is reported.

#include <nlohmann/json.hpp>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "commands.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers/bench_file.h"
#include "ratebench/drivers/motion_supervisor.h"
#include "ratebench/log/csv_log.h"
#include "signals.h"

namespace ratebench::cli {

namespace {

using nlohmann::json;

struct Common {
  std::string bench;
  bool json = false;
};

const char* mode_name(AxisMode m) {
  switch (m) {
    case AxisMode::kIdle:
      return "idle";
    case AxisMode::kPosition:
      return "position";
    case AxisMode::kRate:
      return "rate";
    case AxisMode::kHoming:
      return "homing";
  }
  return "?";
}

json state_json(int axis, const TableAxisState& s) {
  const AxisFlags& f = s.flags;
  return {{"axis", axis + 1},
          {"position_deg", s.position_deg},
          {"rate_degps", s.rate_degps},
          {"mode", mode_name(s.mode)},
          {"in_position", f.in_position},
          {"at_rate", f.at_rate},
          {"moving", f.moving},
          {"homed", f.homed},
          {"fault", f.fault},
          {"interlock_open", f.interlock_open},
          {"estop", f.estop},
          {"watchdog_tripped", f.watchdog_tripped}};
}

std::string state_line(int axis, const TableAxisState& s) {
  char b[256];
  const AxisFlags& f = s.flags;
  std::snprintf(b, sizeof b, "axis %d  %11.5f deg  %10.5f deg/s  %-8s%s%s%s%s%s%s%s%s", axis + 1, s.position_deg,
                s.rate_degps, mode_name(s.mode), f.in_position ? " in-position" : "", f.at_rate ? " at-rate" : "",
                f.moving ? " moving" : "", f.homed ? " homed" : "", f.fault ? " FAULT" : "",
                f.interlock_open ? " INTERLOCK-OPEN" : "", f.estop ? " E-STOP" : "",
                f.watchdog_tripped ? " WATCHDOG-TRIPPED" : "");
  return b;
}

struct Table {
  drivers::BenchConfig bench;
  std::unique_ptr<Clock> clock;
  std::unique_ptr<drivers::RateTable> table;
};

// A table opened to look at or stop: no lock, the watchdog left alone. On a
// link with room for one conversation (a serial line, the ASCII dialect) a
// table another process holds cannot be reached: say who holds it.
Result<Table> open_table(const Common& c) {
  RB_TRY(bench, drivers::load_bench_file(c.bench));
  if (!bench.table) return Error::bad_input(c.bench + ": the bench file has no table");
  const std::string lock = drivers::table_lock_name(*bench.table);
  if (const std::string who = drivers::BenchLock::holder(lock);
      !who.empty() && drivers::single_conversation(*bench.table)) {
    return Error::fault("the table on " + lock + " is held by " + who +
                        ", and its link carries one conversation: stop that process (Ctrl-C or SIGTERM stops the "
                        "table) to reach it");
  }
  Table t;
  t.clock = drivers::make_clock(bench);
  RB_TRY(table, drivers::connect_table(bench));
  t.bench = std::move(bench);
  t.table = std::move(table);
  return t;
}

// A table opened to command motion: behind the motion supervisor, which
// holds the bench lock, arms and feeds the watchdog, stops on a signal and
// stops on every way out (its destructor included).
struct Motion {
  drivers::BenchConfig bench;
  std::unique_ptr<Clock> clock;
  std::unique_ptr<drivers::MotionSupervisor> table;
};

Result<Motion> open_motion(const Common& c, const std::string& what) {
  RB_TRY(bench, drivers::load_bench_file(c.bench));
  if (!bench.table) return Error::bad_input(c.bench + ": the bench file has no table");
  // The lock first: nothing reaches a table another process commands.
  RB_TRY(lock, drivers::BenchLock::acquire(drivers::table_lock_name(*bench.table),
                                           "ratebench table " + what + " --bench " + c.bench));
  Motion m;
  m.clock = drivers::make_clock(bench);
  RB_TRY(raw, drivers::connect_table(bench));
  drivers::SupervisorOptions o = drivers::supervisor_options(*bench.table);
  o.stop_requested = [] { return stop_requested(); };
  o.stop_reason = [] { return stop_reason(); };
  o.lock = lock;
  RB_TRY(sup, drivers::MotionSupervisor::create(std::move(raw), *m.clock, std::move(o)));
  m.bench = std::move(bench);
  m.table = std::move(sup);
  return m;
}

Status check_axis(const drivers::RateTable& t, int axis) {
  if (axis < 1 || axis > t.axes()) {
    return Error::bad_input("--axis " + std::to_string(axis) + ": the table has axes 1 to " + std::to_string(t.axes()));
  }
  return Status::success();
}

Error stopped_by_signal() { return Error::fault("stopped by " + stop_reason() + ": the table was brought to rest"); }

// Waits on the bench clock until `done` says so, printing progress; a
// signal, a fault, an open interlock, an e-stop or a tripped watchdog ends
// the wait with an error (the caller's stop_all() then brings the table to
// rest before anything is reported).
Status wait_for(Motion& m, int axis, double timeout_s, bool quiet,
                const std::function<bool(const TableAxisState&)>& done) {
  const double until = m.clock->now_s() + timeout_s;
  const bool tty = isatty(STDERR_FILENO) && !quiet;
  for (;;) {
    if (stop_requested()) return stopped_by_signal();
    RB_TRY(s, m.table->state(axis));
    if (tty) std::cerr << "\r" << state_line(axis, s) << "   " << std::flush;
    RB_CHECK(m.table->watch());
    if (done(s)) return Status::success();
    if (m.clock->now_s() > until) {
      return Error::fault("table axis " + std::to_string(axis + 1) + ": not done within " +
                          std::to_string(static_cast<int>(timeout_s)) + " s of bench time; stopped");
    }
    m.clock->sleep_for_s(0.05);
  }
}

// Runs one motion command. Whatever way `body` ends (done, an error, a
// signal; an exception unwinds through the supervisor's destructor), every
// axis is stopped and at rest before anything is printed.
int with_motion(const Common& c, const std::string& what, int axis, const std::function<Status(Motion&, int)>& body) {
  install_stop_signals();
  RB_TRY_EXIT(m, open_motion(c, what));
  if (Status s = check_axis(*m.table, axis); !s) return report(s.error());
  const int k = axis - 1;
  const Status done = body(m, k);
  const Status stopped = m.table->stop_all();
  if (isatty(STDERR_FILENO) && !c.json) std::cerr << "\n";
  if (!done) {
    // A signal may also interrupt a call on the wire: the signal is the cause.
    const int rc = report(stop_requested() ? stopped_by_signal() : done.error());
    if (!stopped) report(stopped.error());
    return rc;
  }
  if (!stopped) return report(stopped.error());
  if (stop_requested()) return report(stopped_by_signal());
  Result<TableAxisState> s = m.table->state(k);
  if (!s) return report(s.error());
  if (c.json) {
    std::cout << state_json(k, *s).dump() << "\n";
  } else {
    std::cout << state_line(k, *s) << "\n";
  }
  return 0;
}

int run_status(const Common& c) {
  RB_TRY_EXIT(t, open_table(c));
  Result<drivers::Identity> id = t.table->identify();
  if (!id) return report(id.error());
  json j{{"model", id->model}, {"serial", id->serial}, {"firmware", id->firmware}, {"axes", json::array()}};
  if (!c.json) std::cout << id->model << " " << id->serial << " firmware " << id->firmware << "\n";
  for (int k = 0; k < t.table->axes(); ++k) {
    Result<TableAxisState> s = t.table->state(k);
    if (!s) return report(s.error());
    j["axes"].push_back(state_json(k, *s));
    if (!c.json) std::cout << state_line(k, *s) << "\n";
  }
  if (c.json) std::cout << j.dump() << "\n";
  return 0;
}

struct MoveArgs {
  int axis = 1;
  std::optional<double> to_deg, by_deg;
  double rate_degps = 10.0, accel_degps2 = 10.0, timeout_s = 600.0;
};

int run_move(const Common& c, const MoveArgs& a) {
  if (a.to_deg.has_value() == a.by_deg.has_value()) return report(Error::bad_input("give one of --to or --by"));
  return with_motion(c, "move", a.axis, [&](Motion& m, int k) -> Status {
    RB_CHECK(a.to_deg ? m.table->move_absolute(k, *a.to_deg, a.rate_degps, a.accel_degps2)
                      : m.table->move_relative(k, *a.by_deg, a.rate_degps, a.accel_degps2));
    // Let the move start before waiting for in-position.
    m.clock->sleep_for_s(0.05);
    return wait_for(m, k, a.timeout_s, c.json, [](const TableAxisState& st) { return st.flags.in_position; });
  });
}

int run_home(const Common& c, int axis, double timeout_s) {
  return with_motion(c, "home", axis, [&](Motion& m, int k) -> Status {
    RB_CHECK(m.table->home(k));
    m.clock->sleep_for_s(0.05);
    return wait_for(m, k, timeout_s, c.json,
                    [](const TableAxisState& st) { return st.flags.homed && st.flags.in_position; });
  });
}

struct RateArgs {
  int axis = 1;
  double rate_degps = 0.0, accel_degps2 = 10.0;
  std::optional<double> for_s;  // none: until Ctrl-C
};

int run_rate(const Common& c, const RateArgs& r) {
  return with_motion(c, "rate", r.axis, [&](Motion& m, int k) -> Status {
    RB_CHECK(m.table->constant_rate(k, r.rate_degps, r.accel_degps2));
    const double end = m.clock->now_s() + r.for_s.value_or(1e18);
    // Runs for the time asked (a normal end), or until a signal (exit 3).
    return wait_for(m, k, 1e18, c.json, [&](const TableAxisState&) { return m.clock->now_s() >= end; });
  });
}

int run_stop(const Common& c, int axis) {
  RB_TRY_EXIT(t, open_table(c));
  for (int k = 0; k < t.table->axes(); ++k) {
    if (axis != 0 && k != axis - 1) continue;
    if (Status s = t.table->stop(k); !s) return report(s.error());
    if (!c.json) std::cout << "axis " << k + 1 << " stopping\n";
  }
  if (c.json) std::cout << json{{"stopped", axis == 0 ? json("all") : json(axis)}}.dump() << "\n";
  return 0;
}

int run_level(const Common& c, int count) {
  RB_TRY_EXIT(bench, drivers::load_bench_file(c.bench));
  std::unique_ptr<Clock> clock = drivers::make_clock(bench);
  RB_TRY_EXIT(level, drivers::connect_level(bench, *clock));
  json all = json::array();
  for (int i = 0; i < count; ++i) {
    Result<LevelSample> s = level->read();
    if (!s) return report(s.error());
    json j{{"t_s", s->t_s}, {"tilt_x_deg", s->tilt_x_deg}, {"tilt_y_deg", s->tilt_y_deg}};
    if (s->has_temp) j["temp_c"] = s->temp_c;
    if (c.json) {
      all.push_back(j);
    } else {
      std::printf("t %10.3f s  x %+10.5f deg  y %+10.5f deg", s->t_s, s->tilt_x_deg, s->tilt_y_deg);
      if (s->has_temp) std::printf("  %.2f C", s->temp_c);
      std::printf("\n");
    }
    if (i + 1 < count) clock->sleep_for_s(0.2);
  }
  if (c.json) std::cout << (count == 1 ? all[0] : all).dump() << "\n";
  return 0;
}

struct StreamArgs {
  double seconds = 10.0;
  std::string csv;
  bool power_on = false;
};

int run_imu_stream(const Common& c, const StreamArgs& a) {
  install_stop_signals();
  RB_TRY_EXIT(bench, drivers::load_bench_file(c.bench));
  std::unique_ptr<Clock> clock = drivers::make_clock(bench);
  // Listening before the power comes on: the unit's first bytes are its identification.
  RB_TRY_EXIT(imu, drivers::connect_imu(bench, *clock));
  if (a.power_on) {
    RB_TRY_EXIT(power, drivers::connect_power(bench));
    if (Status s = power->set(true); !s) return report(s.error());
  }
  std::unique_ptr<log::LogWriter> csv;
  if (!a.csv.empty()) {
    log::LogHeader header;
    header.set_meta("source", "ratebench imu stream");
    header.set_meta("bench", c.bench);
    if (bench.has_latitude) header.set_meta("lat_deg", std::to_string(bench.latitude_deg));
    Result<log::LogWriter> w =
        log::LogWriter::create(a.csv, header,
                               {log::Column::t, log::Column::gx, log::Column::gy, log::Column::gz, log::Column::ax,
                                log::Column::ay, log::Column::az, log::Column::temp_c});
    if (!w) return report(w.error());
    csv = std::make_unique<log::LogWriter>(std::move(*w));
  }
  std::vector<ImuSample> batch;
  log::LogData rows;
  Eigen::Vector3d sum_w = Eigen::Vector3d::Zero(), sum_f = Eigen::Vector3d::Zero();
  uint64_t n = 0;
  double first_t = NAN, last_t = NAN;
  const double end = clock->now_s() + a.seconds;
  const bool tty = isatty(STDERR_FILENO) && !c.json;
  while (clock->now_s() < end && !stop_requested()) {
    batch.clear();
    Result<size_t> got = imu->poll(batch, 1 << 16);
    if (!got) return report(got.error());
    for (const ImuSample& s : batch) {
      sum_w += s.omega_b_radps;
      sum_f += s.f_b_mps2;
      if (n++ == 0) first_t = s.t_s;
      last_t = s.t_s;
      if (csv) log::append_imu_sample(rows, s);
    }
    if (csv && rows.rows() > 0) {
      if (Status st = csv->append(rows); !st) return report(st.error());
      rows.clear();
    }
    if (tty && *got > 0) {
      const drivers::ImuHealth h = imu->health();
      std::fprintf(stderr, "\r%8.1f s left  %llu frames  %llu crc errors  %llu gaps  %llu resyncs   ",
                   end - clock->now_s(), static_cast<unsigned long long>(h.frames),
                   static_cast<unsigned long long>(h.checksum_errors), static_cast<unsigned long long>(h.counter_gaps),
                   static_cast<unsigned long long>(h.resyncs));
    }
    clock->sleep_for_s(0.01);
  }
  if (tty) std::fprintf(stderr, "\n");
  if (csv) {
    if (Status st = csv->close(); !st) return report(st.error());
  }
  const drivers::ImuHealth h = imu->health();
  // What the unit said at its power-on (seen only when it powered on while we listened).
  Result<drivers::Identity> said = imu->identify();
  const drivers::Identity id = said ? *said : drivers::Identity{};
  const Eigen::Vector3d w = n ? Eigen::Vector3d(sum_w / static_cast<double>(n)) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d f = n ? Eigen::Vector3d(sum_f / static_cast<double>(n)) : Eigen::Vector3d::Zero();
  const double span = n > 1 ? last_t - first_t : 0.0;
  if (c.json) {
    std::cout << json{{"samples", n},
                      {"span_s", span},
                      {"rate_hz", n > 1 ? static_cast<double>(n - 1) / span : 0.0},
                      {"mean_gyro_degph",
                       {units::radps_to_degph(w.x()), units::radps_to_degph(w.y()), units::radps_to_degph(w.z())}},
                      {"mean_accel_ug", {units::mps2_to_ug(f.x()), units::mps2_to_ug(f.y()), units::mps2_to_ug(f.z())}},
                      {"health",
                       {{"frames", h.frames},
                        {"checksum_errors", h.checksum_errors},
                        {"counter_gaps", h.counter_gaps},
                        {"resyncs", h.resyncs},
                        {"bytes_discarded", h.bytes_discarded},
                        {"identity_frames", h.identity_frames}}},
                      {"identity",
                       {{"model", id.model}, {"serial", id.serial}, {"firmware", id.firmware}, {"source", id.source}}}}
                     .dump()
              << "\n";
  } else {
    std::printf("%llu samples over %.3f s (%.1f Hz)\n", static_cast<unsigned long long>(n), span,
                n > 1 ? static_cast<double>(n - 1) / span : 0.0);
    std::printf("unit        %s serial %s firmware %s (%s)\n", id.model.c_str(), id.serial.c_str(), id.firmware.c_str(),
                id.source == "device" ? "as it identified itself" : "as the bench file names it");
    std::printf("mean gyro   %+12.4f %+12.4f %+12.4f deg/h\n", units::radps_to_degph(w.x()),
                units::radps_to_degph(w.y()), units::radps_to_degph(w.z()));
    std::printf("mean accel  %+12.1f %+12.1f %+12.1f ug\n", units::mps2_to_ug(f.x()), units::mps2_to_ug(f.y()),
                units::mps2_to_ug(f.z()));
    std::printf(
        "link        %llu frames, %llu checksum errors, %llu counter gaps, %llu resyncs, %llu bytes discarded\n",
        static_cast<unsigned long long>(h.frames), static_cast<unsigned long long>(h.checksum_errors),
        static_cast<unsigned long long>(h.counter_gaps), static_cast<unsigned long long>(h.resyncs),
        static_cast<unsigned long long>(h.bytes_discarded));
  }
  if (n == 0) return report(Error::fault("no IMU samples in " + std::to_string(a.seconds) + " s (is its power on?)"));
  return 0;
}

int run_power(const Common& c, const std::string& what) {
  RB_TRY_EXIT(bench, drivers::load_bench_file(c.bench));
  RB_TRY_EXIT(power, drivers::connect_power(bench));
  if (what != "status") {
    if (Status s = power->set(what == "on"); !s) return report(s.error());
  }
  Result<bool> on = power->get();
  if (!on) return report(on.error());
  if (c.json) {
    std::cout << json{{"power", *on ? "on" : "off"}}.dump() << "\n";
  } else {
    std::cout << "power " << (*on ? "on" : "off") << "\n";
  }
  return 0;
}

void add_common(CLI::App* cmd, const std::shared_ptr<Common>& c) {
  cmd->add_option("--bench", c->bench, "Bench file (YAML) that says where the instruments are")->required();
  cmd->add_flag("--json", c->json, "Print one JSON object for programs");
}

}  // namespace

void add_instrument_commands(CLI::App& app, Action& action) {
  auto c = std::make_shared<Common>();
  CLI::App* table = app.add_subcommand("table", "Inspect and move the rate table of a bench file");
  table->require_subcommand(1);

  CLI::App* status = table->add_subcommand("status", "Identity and the state of every axis");
  add_common(status, c);
  status->callback([&action, c] { action = [c] { return run_status(*c); }; });

  auto home_axis = std::make_shared<int>(1);
  auto home_timeout = std::make_shared<double>(600.0);
  CLI::App* home = table->add_subcommand("home", "Home an axis and wait until it is homed");
  add_common(home, c);
  home->add_option("--axis", *home_axis, "Axis, from 1");
  home->add_option("--timeout", *home_timeout, "Give up (and stop) after this many bench seconds")
      ->check(CLI::Range(0.1, 86400.0));
  home->callback([&action, c, home_axis, home_timeout] {
    action = [c, home_axis, home_timeout] { return run_home(*c, *home_axis, *home_timeout); };
  });

  auto m = std::make_shared<MoveArgs>();
  CLI::App* move = table->add_subcommand("move", "Move an axis to an angle (--to) or by an angle (--by), and wait");
  add_common(move, c);
  move->add_option("--axis", m->axis, "Axis, from 1");
  move->add_option("--to", m->to_deg, "Absolute angle, deg");
  move->add_option("--by", m->by_deg, "Relative angle, deg (finite; sent as an absolute move)");
  move->add_option("--rate", m->rate_degps, "Move rate, deg/s (within the bench's limits)");
  move->add_option("--accel", m->accel_degps2, "Acceleration, deg/s^2 (within the bench's limits)");
  move->add_option("--timeout", m->timeout_s, "Give up (and stop) after this many bench seconds")
      ->check(CLI::Range(0.1, 86400.0));
  move->callback([&action, c, m] { action = [c, m] { return run_move(*c, *m); }; });

  auto r = std::make_shared<RateArgs>();
  CLI::App* rate =
      table->add_subcommand("rate", "Turn an axis at a constant rate for --for seconds or until Ctrl-C, then stop");
  add_common(rate, c);
  rate->add_option("--axis", r->axis, "Axis, from 1");
  rate->add_option("--rate", r->rate_degps, "Rate, deg/s (signed; within the bench's limits)")->required();
  rate->add_option("--accel", r->accel_degps2, "Acceleration, deg/s^2");
  rate->add_option("--for", r->for_s, "Bench seconds at rate, then stop (default: until a signal, exit 3)")
      ->check(CLI::Range(0.0, 1e9));
  rate->callback([&action, c, r] { action = [c, r] { return run_rate(*c, *r); }; });

  auto stop_axis = std::make_shared<int>(0);
  CLI::App* stop = table->add_subcommand("stop", "Bring one axis (--axis) or every axis to a controlled stop");
  add_common(stop, c);
  stop->add_option("--axis", *stop_axis, "Axis, from 1 (default: all)");
  stop->callback([&action, c, stop_axis] { action = [c, stop_axis] { return run_stop(*c, *stop_axis); }; });

  CLI::App* level = app.add_subcommand("level", "Read the digital level of a bench file");
  level->require_subcommand(1);
  auto count = std::make_shared<int>(1);
  CLI::App* read = level->add_subcommand("read", "X and Y tilt, deg (and temperature where the level gives it)");
  add_common(read, c);
  read->add_option("--count", *count, "Readings, 0.2 bench seconds apart")->check(CLI::Range(1, 100000));
  read->callback([&action, c, count] { action = [c, count] { return run_level(*c, *count); }; });

  CLI::App* imu = app.add_subcommand("imu", "Stream the IMU of a bench file");
  imu->require_subcommand(1);
  auto s = std::make_shared<StreamArgs>();
  CLI::App* stream = imu->add_subcommand("stream", "Read the IMU for --seconds: mean rates and forces, link health");
  add_common(stream, c);
  stream->add_option("--seconds", s->seconds, "Bench seconds to stream")->check(CLI::Range(0.01, 1e7));
  stream->add_option("--csv", s->csv, "Also write the samples as a canonical CSV log");
  stream->add_flag("--power-on", s->power_on, "Switch the IMU's power relay on first");
  stream->callback([&action, c, s] { action = [c, s] { return run_imu_stream(*c, *s); }; });

  CLI::App* power = app.add_subcommand("power", "Switch the IMU's power relay: on, off or status");
  auto what = std::make_shared<std::string>("status");
  power->add_option("state", *what, "on, off or status")->check(CLI::IsMember({"on", "off", "status"}));
  add_common(power, c);
  power->callback([&action, c, what] { action = [c, what] { return run_power(*c, *what); }; });
}

}  // namespace ratebench::cli
