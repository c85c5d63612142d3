// `ratebench sim`: the simulated lab on loopback, serving until SIGINT or
// SIGTERM. It writes a bench file that points at its endpoints (atomically,
// so a client waiting for the file never reads half of it).

#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.h"
#include "ratebench/drivers/imu_frames.h"
#include "ratebench/drivers_sim/sim_lab.h"
#include "signals.h"

namespace ratebench::cli {

namespace {

struct SimArgs {
  std::string bench_out;
  std::string view_bench_out;
  double speed = 50.0;
  uint64_t seed = 1;
  std::string faults;
  int axes = 2;
  std::string serial = "tcp";
  std::string table = "modbus";
  std::string imu = "kvh";
  std::string imu_serial = sim::SimLabOptions{}.imu_identity.serial;
  double imu_rate_hz = 400.0;
  std::string level = "nivel";
  bool power_on = false;
  SimScenarioArgs scenario;
};

int run_sim(const SimArgs& a) {
  sim::SimLabOptions o;
  if (Status s = apply_sim_scenario(a.scenario, o); !s) return report(s.error());
  o.speed = a.speed;
  o.seed = a.seed;
  o.axes = a.axes;
  o.serial_link = a.serial == "pty" ? sim::LinkKind::kPty : sim::LinkKind::kTcp;
  o.imu_format = a.imu == "stim" ? drivers::ImuFormat::kStim : drivers::ImuFormat::kKvh;
  o.imu_rate_hz = a.imu_rate_hz;
  if (a.imu_serial.size() > drivers::kIdentitySerialBytes) {
    return report(Error::bad_input("--imu-serial: at most " + std::to_string(drivers::kIdentitySerialBytes) +
                                   " characters (the identification frame's field)"));
  }
  o.imu_identity.serial = a.imu_serial;
  o.level_bei = a.level == "bei";
  Result<std::vector<sim::Fault>> faults = sim::parse_faults(a.faults);
  if (!a.faults.empty() && !faults) return report(faults.error());
  if (!a.faults.empty()) o.faults = *faults;
  install_stop_signals();
  Result<std::unique_ptr<sim::SimLab>> lab = sim::SimLab::start(o);
  if (!lab) return report(lab.error());
  if (a.power_on) (*lab)->set_power(true);
  const sim::BenchTable pick = a.table == "rtu"     ? sim::BenchTable::kModbusRtu
                               : a.table == "ascii" ? sim::BenchTable::kAscii
                                                    : sim::BenchTable::kModbusTcp;
  // Written whole, then renamed: a reader never sees half a bench file.
  const auto write_bench = [&](const std::string& path, sim::BenchTable table) -> Status {
    const std::string tmp = path + ".tmp";
    {
      std::ofstream out(tmp);
      out << (*lab)->bench_yaml(table);
      if (!out) return Error::bad_input(path + ": cannot write the bench file");
    }
    std::filesystem::rename(tmp, path);
    return Status::success();
  };
  // The view bench file comes first: the main one's appearance says both are there.
  if (!a.view_bench_out.empty()) {
    if (Status s = write_bench(a.view_bench_out, sim::BenchTable::kModbusTcp); !s) return report(s.error());
  }
  if (Status s = write_bench(a.bench_out, pick); !s) return report(s.error());
  std::cerr << "ratebench sim: serving on 127.0.0.1 at " << a.speed << "x; bench file " << a.bench_out
            << "; Ctrl-C to stop\n";
  while (!stop_requested()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  (*lab)->stop();
  std::error_code ec;
  std::filesystem::remove(a.bench_out, ec);  // its endpoints are gone
  if (!a.view_bench_out.empty()) std::filesystem::remove(a.view_bench_out, ec);
  std::cerr << "ratebench sim: stopped after " << (*lab)->clock().now_s() << " s of bench time\n";
  return 0;
}

}  // namespace

void add_sim_scenario_options(CLI::App* cmd, SimScenarioArgs& a, const std::string& prefix_text) {
  // "--sim: heading ..." under run; "Heading ..." under sim.
  const auto prefix = [&prefix_text](std::string text) {
    if (!prefix_text.empty()) text[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(text[0])));
    return prefix_text + text;
  };
  const sim::SimLabOptions lab;
  a.heading_deg = lab.table_heading_deg;
  a.latitude_deg = lab.latitude_deg;
  a.grade = lab.imu_grade;
  a.options.push_back(cmd->add_option("--heading", a.heading_deg,
                                      prefix("Heading of the table's plate x axis at table zero, deg from north"))
                          ->check(CLI::Range(0.0, 360.0))
                          ->capture_default_str());
  a.options.push_back(cmd->add_option("--latitude", a.latitude_deg,
                                      prefix("Site latitude, deg (north positive): earth rate and gravity"))
                          ->check(CLI::Range(-90.0, 90.0))
                          ->capture_default_str());
  a.options.push_back(cmd->add_option("--grade", a.grade,
                                      prefix("The IMU's error model: nav (0.003 deg/h), tactical (1 deg/h) or mems "
                                             "(30 deg/h)"))
                          ->check(CLI::IsMember({"nav", "tactical", "mems"}))
                          ->capture_default_str());
  a.options.push_back(cmd->add_option("--truth-out", a.truth_out,
                                      prefix("Write the lab's truth here (JSON: site, geometry, error model, every "
                                             "power-up's turn-on biases; docs/simulated-lab.md)")));
}

bool sim_scenario_given(const SimScenarioArgs& a) {
  for (const CLI::Option* o : a.options) {
    if (o->count() > 0) return true;
  }
  return false;
}

Status apply_sim_scenario(const SimScenarioArgs& a, sim::SimLabOptions& o) {
  // CLI11's range checks let NaN through: every value is checked again here.
  if (!(a.heading_deg >= 0.0 && a.heading_deg <= 360.0))
    return Error::bad_input("--heading: give a heading from 0 to 360 deg");
  if (!(a.latitude_deg >= -90.0 && a.latitude_deg <= 90.0))
    return Error::bad_input("--latitude: give a latitude from -90 to 90 deg");
  if (!sim::ImuErrorModel::by_grade(a.grade, &o.imu_model))
    return Error::bad_input("--grade " + a.grade + ": give nav, tactical or mems");
  o.imu_grade = a.grade;
  o.table_heading_deg = a.heading_deg;
  o.latitude_deg = a.latitude_deg;
  o.truth_out = a.truth_out;
  return Status::success();
}

void add_sim_command(CLI::App& app, Action& action) {
  auto args = std::make_shared<SimArgs>();
  CLI::App* sim = app.add_subcommand(
      "sim",
      "Run the simulated lab on loopback: a rate table (Modbus TCP, Modbus RTU on a pty, ASCII), an IMU, a level and "
      "a power relay, all driven by one truth model. Serves until Ctrl-C or SIGTERM.");
  sim->add_option("--bench-out", args->bench_out, "Write the bench file that points at the lab's endpoints here")
      ->required();
  sim->add_option("--view-bench-out", args->view_bench_out,
                  "Also write a bench file whose table is the same simulated table's Modbus TCP front end "
                  "(a second connection to watch it, whatever --table serves)");
  sim->add_option("--speed", args->speed, "Simulated seconds per wall second")->check(CLI::Range(0.01, 1000.0));
  sim->add_option("--seed", args->seed, "Seed of every random draw (turn-on biases, noise, faults)");
  sim->add_option("--faults", args->faults,
                  "Faults to inject: NAME[=VALUE][@START[+DURATION]],... e.g. imu.crc=0.001,interlock@300s+20s "
                  "(docs/simulated-lab.md)");
  sim->add_option("--axes", args->axes, "Table axes: 1 (azimuth) or 2 (azimuth on a tilt axis)")
      ->check(CLI::Range(1, 2));
  sim->add_option("--serial", args->serial, "Where the IMU, level and ASCII table serve: tcp or pty")
      ->check(CLI::IsMember({"tcp", "pty"}));
  sim->add_option("--table", args->table, "The table front end the bench file names: modbus, rtu or ascii")
      ->check(CLI::IsMember({"modbus", "rtu", "ascii"}));
  sim->add_option("--imu", args->imu, "IMU wire format: kvh or stim")->check(CLI::IsMember({"kvh", "stim"}));
  sim->add_option("--imu-serial", args->imu_serial,
                  "The serial number the IMU gives in its power-on identification (a run's --imu must match)")
      ->capture_default_str();
  sim->add_option("--imu-rate", args->imu_rate_hz, "IMU data rate, Hz")->check(CLI::Range(1.0, 5000.0));
  sim->add_option("--level", args->level, "Level protocol: nivel or bei")->check(CLI::IsMember({"nivel", "bei"}));
  sim->add_flag("--power-on", args->power_on, "Start with the IMU's power on");
  add_sim_scenario_options(sim, args->scenario, "");
  sim->callback([&action, args] { action = [args] { return run_sim(*args); }; });
}

}  // namespace ratebench::cli
