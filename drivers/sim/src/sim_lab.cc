#include "ratebench/drivers_sim/sim_lab.h"

#include <unistd.h>

#include <modbus/modbus.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>

#include "ratebench/core/attitude.h"
#include "ratebench/core/clock.h"
#include "ratebench/core/earth.h"
#include "ratebench/core/units.h"
#include "ratebench/drivers/imu_frames.h"
#include "ratebench/drivers/level_protocols.h"

namespace ratebench::sim {

using units::deg_to_rad;

namespace {
void wall_pause_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

// Wall-clock UTC with milliseconds (the store stamps trials to the second).
std::string utc_now() { return iso8601_utc(std::chrono::system_clock::now(), true); }
}  // namespace

SimLab::SimLab(const SimLabOptions& o)
    : o_(o),
      clock_(o.paced ? ScaledClock(o.speed, ScaledClock::Pacing{std::min(o.speed, std::max(1.0, o.speed / 50.0))})
                     : ScaledClock(o.speed)),
      table_(clock_, o.axes),
      modbus_tcp_(table_, SimTableOptions{}),
      modbus_rtu_(table_,
                  [] {
                    SimTableOptions r;
                    r.link = ModbusLink::kRtu;
                    return r;
                  }()),
      ascii_(table_, o.serial_link),
      relay_(
          ModbusLink::kTcp, 1, 8, 0, [this](modbus_mapping_t& m) { m.tab_bits[0] = power_ ? 1 : 0; },
          [this](modbus_mapping_t& m) { set_power(m.tab_bits[0] != 0); }),
      imu_link_(o.serial_link),
      level_link_(o.serial_link),
      imu_errors_(o.imu_model, 1.0 / o.imu_rate_hz, o.seed) {
  table_.set_watchdog_speed(o.speed);
  if (o.paced) {
    for (SimEndpoint* e : {&imu_link_, &level_link_}) e->set_on_backpressure([this] { clock_.report_lag(); });
  }
  lat_rad_ = deg_to_rad(o.latitude_deg);
  g_mps2_ = earth::normal_gravity_mps2(lat_rad_, o.height_m);
  C_n_base_ =
      dcm_from_euler({deg_to_rad(o.base_tilt_deg[0]), deg_to_rad(o.base_tilt_deg[1]), deg_to_rad(o.table_heading_deg)});
  C_plate_b_ = dcm_from_euler({deg_to_rad(o.mount_deg[0]), deg_to_rad(o.mount_deg[1]), deg_to_rad(o.mount_deg[2])});
}

SimLab::~SimLab() { stop(); }

Result<std::unique_ptr<SimLab>> SimLab::start(const SimLabOptions& o) {
  if (o.axes < 1 || o.axes > 2) return Error::bad_input("simulated lab: the table has 1 or 2 axes");
  if (!(o.speed > 0.0 && o.speed <= 1000.0))
    return Error::bad_input("simulated lab: speed must be above 0, up to 1000");
  if (!(o.imu_rate_hz >= 1.0 && o.imu_rate_hz <= 5000.0))
    return Error::bad_input("simulated lab: IMU rate 1 to 5000 Hz");
  if (!(std::abs(o.latitude_deg) <= 90.0))
    return Error::bad_input("simulated lab: latitude must be within -90 to 90 deg");
  if (!std::isfinite(o.table_heading_deg) || !std::isfinite(o.height_m) || !o.base_tilt_deg.allFinite() ||
      !o.mount_deg.allFinite() || !o.level_bias_deg.allFinite())
    return Error::bad_input("simulated lab: heading, height, base tilt, mounting and level bias must be finite");
  std::unique_ptr<SimLab> lab(new SimLab(o));
  // The truth file first: a path that cannot be written is bad input, before anything serves.
  if (!o.truth_out.empty()) {
    if (Status s = lab->write_truth(); !s) return s.error();
  }
  if (Status s = lab->open(); !s) return s.error();
  return lab;
}

Status SimLab::open() {
  for (Status s : {modbus_tcp_.start(), modbus_rtu_.start(), ascii_.start(), relay_.start(), imu_link_.open(),
                   level_link_.open()}) {
    if (!s) return s;
  }
  running_ = true;
  imu_thread_ = std::thread([this] { imu_loop(); });
  level_thread_ = std::thread([this] { level_loop(); });
  fault_thread_ = std::thread([this] { fault_loop(); });
  return Status::success();
}

void SimLab::stop() {
  if (!running_.exchange(false)) return;
  for (std::thread* t : {&imu_thread_, &level_thread_, &fault_thread_}) {
    if (t->joinable()) t->join();
  }
  modbus_tcp_.stop();
  modbus_rtu_.stop();
  ascii_.stop();
  relay_.stop();
  stopped_ = true;
  if (!o_.truth_out.empty()) (void)write_truth();  // complete: nothing more will happen
}

void SimLab::set_power(bool on) {
  std::unique_lock<std::mutex> gate(power_mu_);  // the IMU's sends stop before the relay answers
  if (!on) {
    if (power_.exchange(false)) {
      {
        std::lock_guard<std::mutex> l(truth_mu_);
        if (!power_ups_.empty() && power_ups_.back().off_t_s < 0.0) power_ups_.back().off_t_s = clock_.now_s();
      }
      if (!o_.truth_out.empty()) (void)write_truth();
    }
    return;
  }
  // The time, then the count, then the power: the IMU thread reads the power
  // first, so once it sees it on it sees this turn-on's count and time too
  // (seeing the power before the count, it sent frames with the last
  // turn-on's errors and drew this one's later, from a different stream).
  // power_mu_ is held: no other set_power runs between the load and the store.
  if (!power_.load()) {
    power_on_t_s_ = clock_.now_s();
    ++power_cycles_;
    power_.store(true);
  }
}

SimLabStats SimLab::stats() const {
  return {frames_sent_.load(), frames_dropped_.load(), imu_link_.bytes_dropped(), power_cycles_.load()};
}

Eigen::Vector3d SimLab::gyro_turn_on_bias() const {
  std::lock_guard<std::mutex> l(truth_mu_);
  return imu_errors_.gyro_turn_on_bias();
}

Eigen::Vector3d SimLab::accel_turn_on_bias() const {
  std::lock_guard<std::mutex> l(truth_mu_);
  return imu_errors_.accel_turn_on_bias();
}

Eigen::Matrix3d SimLab::C_n_plate(const std::vector<double>& deg) const {
  const double inner = deg.empty() ? 0.0 : deg[0], outer = deg.size() > 1 ? deg[1] : 0.0;
  return C_n_base_ * rot_x(deg_to_rad(outer)) * rot_z(deg_to_rad(inner));
}

Eigen::Matrix3d SimLab::C_n_b(const std::vector<double>& deg) const {
  std::lock_guard<std::mutex> l(truth_mu_);
  return C_n_plate(deg) * C_plate_b_;
}

bool SimLab::remount(const std::string& face) {
  // The fixture face: a rotation taking body axis `face` to the plate's up
  // (-z), then the mounting misalignment as before.
  Eigen::Matrix3d R;
  if (face == "-z")
    R = Eigen::Matrix3d::Identity();
  else if (face == "+z")
    R = rot_x(M_PI);
  else if (face == "+x")
    R = rot_y(M_PI / 2);
  else if (face == "-x")
    R = rot_y(-M_PI / 2);
  else if (face == "+y")
    R = rot_x(-M_PI / 2);
  else if (face == "-y")
    R = rot_x(M_PI / 2);
  else
    return false;
  const Eigen::Matrix3d mount =
      dcm_from_euler({deg_to_rad(o_.mount_deg[0]), deg_to_rad(o_.mount_deg[1]), deg_to_rad(o_.mount_deg[2])});
  {
    std::lock_guard<std::mutex> l(truth_mu_);
    C_plate_b_ = mount * R;
    face_ = face;
    remounts_.push_back({clock_.now_s(), face});
  }
  if (!o_.truth_out.empty()) (void)write_truth();
  return true;
}

bool SimLab::fault_active(FaultKind k, double t_s, double* value) const {
  for (const Fault& f : o_.faults) {
    if (f.kind == k && f.active_at(t_s)) {
      if (value) *value = f.value;
      return true;
    }
  }
  return false;
}

void SimLab::imu_loop() {
  std::mt19937_64 rng(o_.seed ^ 0x9e3779b97f4a7c15ull);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double dt = 1.0 / o_.imu_rate_hz;
  const Eigen::Vector3d g_n = earth::gravity_n_mps2(g_mps2_);
  const auto axes = static_cast<size_t>(o_.axes);
  std::vector<double> cur_deg, a_deg(axes), b_deg(axes), times, at_times;
  uint64_t seen_cycles = 0;
  double on_at = 0.0, next_t = 0.0;
  uint32_t counter = 0;
  std::vector<uint8_t> out;
  bool carried = false;   // a_deg holds the last sample's end angle
  bool identify = false;  // this turn-on has not sent its identification yet
  while (running_) {
    wall_pause_ms(1);
    const double cur_t = table_.positions_deg(cur_deg);
    const bool on = power_;
    // A new turn-on by the relay's count, not by an off-to-on edge seen
    // here: an off and on again between two passes is a power cycle too.
    const uint64_t cycles = power_cycles_.load();
    if (on && cycles != seen_cycles) {
      seen_cycles = cycles;
      {
        std::lock_guard<std::mutex> l(truth_mu_);
        imu_errors_.power_on();
        power_ups_.push_back({power_on_t_s_.load(), -1.0, utc_now(), imu_errors_.gyro_turn_on_draw(),
                              imu_errors_.accel_turn_on_draw(), imu_errors_.gyro_drift(), imu_errors_.accel_drift()});
      }
      // Before this turn-on's first frame: a client with a frame finds its turn-on in the file.
      if (!o_.truth_out.empty()) (void)write_truth();
      on_at = cur_t;
      next_t = cur_t + o_.imu_boot_s;
      counter = 0;
      carried = false;
      identify = true;
    }
    out.clear();
    double value = 0.0;
    const bool silent = fault_active(FaultKind::kImuDisconnect, cur_t);
    imu_link_.set_disconnected(silent);
    // The table's angles at this batch's sample times, from its history: a
    // loop that woke late still sees each sample's own instant.
    times.clear();
    if (!carried) times.push_back(next_t);
    for (double t = next_t; on && t + dt <= cur_t;) times.push_back(t += dt);
    if (on && times.size() > (carried ? 0u : 1u)) table_.positions_at(times, at_times);
    size_t ti = 0;
    if (!carried && on && times.size() > 1) {
      std::copy_n(at_times.begin(), axes, a_deg.begin());
      carried = true;
      ti = 1;
    }
    while (on && next_t + dt <= cur_t) {
      next_t += dt;
      // Each sample starts where the last one ended (a_deg), so the angle
      // increments add up exactly to the table's motion across batches.
      std::copy_n(at_times.begin() + static_cast<std::ptrdiff_t>(ti++ * axes), axes, b_deg.begin());
      const Eigen::Matrix3d C0 = C_n_b(a_deg), C1 = C_n_b(b_deg);
      ImuSample s;
      {
        std::lock_guard<std::mutex> l(truth_mu_);
        s.omega_b_radps = imu_errors_.gyro(true_omega_b_radps(C0, C1, dt, lat_rad_));
        s.f_b_mps2 = imu_errors_.accel(-(C1.transpose() * g_n));
      }
      a_deg = b_deg;
      s.temp_c = 25.0 + 8.0 * (1.0 - std::exp(-(next_t - on_at) / 600.0));
      s.counter = counter++;
      if (fault_active(FaultKind::kImuDrop, next_t, &value) && u01(rng) < value) {
        ++frames_dropped_;
        continue;
      }
      if (identify) {  // the unit says who it is before its first data frame
        identify = false;
        const auto f = o_.imu_format == drivers::ImuFormat::kKvh ? drivers::encode_kvh_identity(o_.imu_identity)
                                                                 : drivers::encode_stim_identity(o_.imu_identity);
        out.insert(out.end(), f.begin(), f.end());
      }
      const size_t at_byte = out.size();
      if (o_.imu_format == drivers::ImuFormat::kKvh) {
        const auto f = drivers::encode_kvh(s);
        out.insert(out.end(), f.begin(), f.end());
      } else {
        const auto f = drivers::encode_stim(s);
        out.insert(out.end(), f.begin(), f.end());
      }
      if (fault_active(FaultKind::kImuCrc, next_t, &value) && u01(rng) < value) {
        out[at_byte + 5 + static_cast<size_t>(u01(rng) * 20.0)] ^= 0x10;
      }
      if (fault_active(FaultKind::kImuGarbage, next_t, &value) && u01(rng) < value) {
        const int n = 1 + static_cast<int>(u01(rng) * 40.0);
        for (int i = 0; i < n; ++i) out.push_back(static_cast<uint8_t>(u01(rng) * 256.0));
      }
      ++frames_sent_;
    }
    if (!on) next_t = cur_t, carried = false;
    // Sent only while this turn-on lasts: a power cut or cycle (under
    // power_mu_) stops it, so no frame of an earlier turn-on reaches a
    // driver after the power-on it answered with a flush.
    if (!out.empty() && !silent) {
      imu_link_.write(out.data(), out.size(), &power_mu_,
                      [&] { return power_.load() && power_cycles_.load() == seen_cycles; });
    }
  }
}

LevelSample SimLab::level_truth() {
  static thread_local std::mt19937_64 rng(o_.seed + 7);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<double> deg;
  const double t = table_.positions_deg(deg);
  const EulerZyx e = euler_from_dcm(C_n_plate(deg));
  LevelSample s;
  s.t_s = t;
  s.tilt_x_deg = units::rad_to_deg(e.roll_rad) + o_.level_bias_deg[0] + o_.level_noise_deg * n01(rng);
  s.tilt_y_deg = units::rad_to_deg(e.pitch_rad) + o_.level_bias_deg[1] + o_.level_noise_deg * n01(rng);
  s.temp_c = 22.5;
  s.has_temp = !o_.level_bei;
  return s;
}

void SimLab::level_loop() {
  std::mt19937_64 rng(o_.seed + 11);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::string pending;
  double next_bei_t = 0.0;
  while (running_) {
    const double now = clock_.now_s();
    double p = 0.0;
    const bool garbage = fault_active(FaultKind::kLevelGarbage, now, &p) && u01(rng) < p;
    level_link_.set_disconnected(fault_active(FaultKind::kLevelDisconnect, now));
    if (o_.level_bei) {
      wall_pause_ms(2);
      if (now >= next_bei_t) {  // a pair every 100 ms of bench time
        next_bei_t = now + 0.1;
        level_link_.write(garbage ? std::string("X=+0#.4?0\r\n") : drivers::format_bei(level_truth()));
      }
      uint8_t sink[256];
      level_link_.read(sink, sizeof sink, 0);  // "R" requests need no answer beyond the stream
      continue;
    }
    uint8_t b[256];
    const size_t n = level_link_.read(b, sizeof b, 10);
    pending.append(reinterpret_cast<const char*>(b), n);
    for (size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
      const std::string request = pending.substr(0, nl);
      pending.erase(0, nl + 1);
      if (request.find(" G I") != std::string::npos) {
        level_link_.write(drivers::format_nivel_identity(o_.level_identity));
        continue;
      }
      if (request.find(" G A") == std::string::npos) continue;  // not a measurement request
      level_link_.write(garbage ? std::string("C0N0 X:+0.1?? Y\r\n")
                                : drivers::format_nivel_answer(level_truth()) + "\r\n");
    }
    if (pending.size() > 1024) pending.clear();
  }
}

void SimLab::fault_loop() {
  std::vector<bool> started(o_.faults.size(), false), ended(o_.faults.size(), false);
  while (running_) {
    wall_pause_ms(1);
    const double now = clock_.now_s();
    for (size_t i = 0; i < o_.faults.size(); ++i) {
      const Fault& f = o_.faults[i];
      if (!started[i] && now >= f.start_s) {
        started[i] = true;
        switch (f.kind) {
          case FaultKind::kModbusTimeout:
            modbus_tcp_.drop_replies(f.value > 0 ? static_cast<int>(f.value) : 1 << 30);
            modbus_rtu_.drop_replies(f.value > 0 ? static_cast<int>(f.value) : 1 << 30);
            break;
          case FaultKind::kModbusException:
            modbus_tcp_.reply_exception_next(static_cast<int>(f.value));
            modbus_rtu_.reply_exception_next(static_cast<int>(f.value));
            break;
          case FaultKind::kModbusDrop:
            modbus_tcp_.server().drop_connections();
            relay_.drop_connections();
            break;
          case FaultKind::kTableDisconnect:
            modbus_tcp_.server().set_silent(true);
            modbus_rtu_.server().set_silent(true);
            ascii_.link().set_disconnected(true);
            break;
          case FaultKind::kTableFault:
            table_.set_fault(static_cast<uint16_t>(f.value));
            break;
          case FaultKind::kInterlock:
            table_.set_interlock_open(true);
            break;
          case FaultKind::kEstop:
            table_.set_estop(true);
            break;
          case FaultKind::kWatchdogTrip:
            table_.trip_watchdog();
            break;
          case FaultKind::kTableGarbage:
            ascii_.set_garbage(true);
            break;
          case FaultKind::kPowerDisconnect:
            relay_.set_silent(true);
            break;
          default:  // the rate and link faults are read where they act
            break;
        }
      }
      if (started[i] && !ended[i] && f.duration_s >= 0.0 && now >= f.start_s + f.duration_s) {
        ended[i] = true;
        switch (f.kind) {
          case FaultKind::kModbusTimeout:
            modbus_tcp_.drop_replies(0);
            modbus_rtu_.drop_replies(0);
            break;
          case FaultKind::kTableDisconnect:
            modbus_tcp_.server().set_silent(false);
            modbus_rtu_.server().set_silent(false);
            ascii_.link().set_disconnected(false);
            break;
          case FaultKind::kInterlock:
            table_.set_interlock_open(false);
            break;
          case FaultKind::kEstop:
            table_.set_estop(false);
            break;
          case FaultKind::kTableGarbage:
            ascii_.set_garbage(false);
            break;
          case FaultKind::kPowerDisconnect:
            relay_.set_silent(false);
            break;
          default:
            break;
        }
      }
    }
  }
}

std::string SimLab::bench_yaml(BenchTable pick) const {
  std::ostringstream y;
  const auto link = [&](const SimEndpoint& e) {
    std::ostringstream l;
    if (e.kind() == LinkKind::kTcp) {
      l << "{transport: tcp, host: 127.0.0.1, port: " << e.port() << "}";
    } else {
      l << "{transport: serial, device: " << e.device() << ", baud: 115200}";
    }
    return l.str();
  };
  y << "# ratebench bench file, written by `ratebench sim`: a simulated lab on loopback.\n"
    << "# Other front ends of the same simulated table:\n"
    << "#   modbus tcp 127.0.0.1:" << modbus_tcp_.port() << "   modbus rtu " << modbus_rtu_.device() << "   ascii "
    << (ascii_.device().empty() ? "127.0.0.1:" + std::to_string(ascii_.port()) : ascii_.device()) << "\n"
    << "bench: simulated-lab\nsimulated: true\n"
    << "clock: {speed: " << o_.speed << ", origin_ns: " << clock_.origin_monotonic_ns() << ", pid: " << ::getpid()
    << "}\n";
  char lat[64];
  std::snprintf(lat, sizeof lat, "%.6f deg", o_.latitude_deg);
  y << "site: {latitude: " << lat << ", height_m: " << o_.height_m << "}\n";
  y << "table:\n";
  if (pick == BenchTable::kAscii) {
    y << "  protocol: ascii\n  link: ";
    if (ascii_.device().empty()) {
      y << "{transport: tcp, host: 127.0.0.1, port: " << ascii_.port() << "}\n";
    } else {
      y << "{transport: serial, device: " << ascii_.device() << ", baud: 115200}\n";
    }
  } else if (pick == BenchTable::kModbusRtu) {
    y << "  protocol: modbus\n  link: {transport: serial, device: " << modbus_rtu_.device()
      << ", baud: 115200}\n  unit_id: 1\n";
  } else {
    y << "  protocol: modbus\n  link: {transport: tcp, host: 127.0.0.1, port: " << modbus_tcp_.port()
      << "}\n  unit_id: 1\n";
  }
  y << "  watchdog: 2 s\n  axes:\n"
    << "    - {name: azimuth, max_rate: 200 deg/s, max_accel: 100 deg/s^2}\n";
  // The tilt axis has a slip ring (no travel limit): the rate test turns it at constant rate.
  if (o_.axes > 1) y << "    - {name: tilt, max_rate: 60 deg/s, max_accel: 30 deg/s^2}\n";
  y << "level: {protocol: " << (o_.level_bei ? "bei" : "nivel") << ", link: " << link(level_link_) << "}\n";
  y << "imu: {format: " << (o_.imu_format == drivers::ImuFormat::kKvh ? "kvh" : "stim")
    << ", rate_hz: " << o_.imu_rate_hz << ", model: SIM-IMU, link: " << link(imu_link_);
  // The simulated unit's own noise figures, as a data sheet states them (the
  // largest axis; the Gauss-Markov drift with its time constant), so that
  // the estimators that take figures get the truth model's.
  const TriadErrors& ge = o_.imu_model.gyro;
  const TriadErrors& ae = o_.imu_model.accel;
  char fig[256];
  if (ge.white.maxCoeff() > 0.0 || ge.gm_sigma.maxCoeff() > 0.0) {
    y << ",\n      gyro_noise: {";
    const char* sep = "";
    if (ge.white.maxCoeff() > 0.0) {
      std::snprintf(fig, sizeof fig, "arw: %.6g deg/sqrt(h)", units::rad_to_deg(ge.white.maxCoeff()) * 60.0);
      y << fig;
      sep = ", ";
    }
    if (ge.gm_sigma.maxCoeff() > 0.0) {
      std::snprintf(fig, sizeof fig, "%sgm_sigma: %.6g deg/h, gm_tau: %.6g s", sep,
                    units::radps_to_degph(ge.gm_sigma.maxCoeff()), ge.gm_tau_s.maxCoeff());
      y << fig;
    }
    y << "}";
  }
  if (ae.gm_sigma.maxCoeff() > 0.0) {
    std::snprintf(fig, sizeof fig, ",\n      accel_noise: {gm_sigma: %.6g ug, gm_tau: %.6g s}",
                  ae.gm_sigma.maxCoeff() / units::ug_to_mps2(1.0), ae.gm_tau_s.maxCoeff());
    y << fig;
  }
  y << "}\n";
  y << "power: {link: {transport: tcp, host: 127.0.0.1, port: " << relay_.port() << "}, unit_id: 1, coil: 0}\n";
  return y.str();
}

}  // namespace ratebench::sim
