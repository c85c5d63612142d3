#include "ratebench/drivers/bench_file.h"

#include <signal.h>

#include <cerrno>

#include <cmath>
#include <fstream>
#include <sstream>

#include "ratebench/config/yaml_fields.h"

namespace ratebench::drivers {

using config::Dimension;
using config::Fields;

namespace {

int ms(double s) { return static_cast<int>(std::lround(s * 1000.0)); }

Result<LinkSpec> parse_link(const Fields& f) {
  RB_CHECK(f.expect_map({"transport", "host", "port", "device", "baud", "bits", "parity", "stop_bits"}));
  RB_TRY(transport, f.text("transport"));
  LinkSpec l;
  if (transport == "tcp") {
    RB_CHECK(f.expect_map({"transport", "host", "port"}));
    l.kind = LinkSpec::Kind::kTcp;
    RB_TRY(host, f.text_or("host", "127.0.0.1"));
    RB_TRY(port, f.integer("port"));
    if (port < 1 || port > 65535) return f.error(f.node()["port"], "port must be 1 to 65535");
    l.tcp.host = host;
    l.tcp.port = port;
    return l;
  }
  if (transport != "serial") return f.error(f.node()["transport"], "transport must be tcp or serial");
  RB_CHECK(f.expect_map({"transport", "device", "baud", "bits", "parity", "stop_bits"}));
  l.kind = LinkSpec::Kind::kSerial;
  RB_TRY(device, f.text("device"));
  RB_TRY(baud, f.integer_or("baud", 115200));
  RB_TRY(bits, f.integer_or("bits", 8));
  RB_TRY(parity, f.text_or("parity", "none"));
  RB_TRY(stop, f.integer_or("stop_bits", 1));
  if (baud <= 0) return f.error(f.node()["baud"], "baud must be positive");
  if (bits < 5 || bits > 8) return f.error(f.node()["bits"], "bits must be 5 to 8");
  if (stop != 1 && stop != 2) return f.error(f.node()["stop_bits"], "stop_bits must be 1 or 2");
  if (parity != "none" && parity != "even" && parity != "odd") {
    return f.error(f.node()["parity"], "parity must be none, even or odd");
  }
  l.serial = {device, baud, bits,
              parity == "even"  ? Parity::kEven
              : parity == "odd" ? Parity::kOdd
                                : Parity::kNone,
              stop};
  return l;
}

// A time setting with sane bounds (a timeout of hours hides a dead link).
Result<double> bounded_time(const Fields& f, const char* key, double fallback, double max_s) {
  RB_TRY(t, f.quantity_or(key, Dimension::kTime, fallback));
  if (!(t > 0.0 && t <= max_s)) {
    return f.error(f.node()[key],
                   std::string(key) + " must be above 0 and at most " + std::to_string(max_s).substr(0, 4) + " s");
  }
  return t;
}

Status fill_modbus_link(const Fields& f, const LinkSpec& link, ModbusLinkConfig& m) {
  if (link.kind == LinkSpec::Kind::kTcp) {
    m.transport = ModbusTransport::kTcp;
    m.host = link.tcp.host;
    m.port = link.tcp.port;
  } else {
    m.transport = ModbusTransport::kRtu;
    m.device = link.serial.device;
    m.baud = link.serial.baud;
    m.parity = link.serial.parity == Parity::kEven ? 'E' : link.serial.parity == Parity::kOdd ? 'O' : 'N';
  }
  RB_TRY(unit, f.integer_or("unit_id", 1));
  if (unit < 0 || unit > 247) return f.error(f.node()["unit_id"], "unit_id must be 0 to 247");
  m.unit_id = unit;
  RB_TRY(timeout, bounded_time(f, "timeout", 0.5, 10.0));
  RB_TRY(retries, f.integer_or("retries", 2));
  if (retries < 0 || retries > 10) return f.error(f.node()["retries"], "retries must be 0 to 10");
  m.timeout_ms = ms(timeout);
  m.retries = retries;
  return Status::success();
}

Result<TableSpec> parse_table(const Fields& f, bool simulated) {
  RB_CHECK(f.expect_map({"protocol", "link", "unit_id", "word_order", "timeout", "retries", "watchdog",
                         "allow_unguarded_motion", "axes"}));
  TableSpec t;
  RB_TRY(protocol, f.text("protocol"));
  if (protocol != "modbus" && protocol != "ascii")
    return f.error(f.node()["protocol"], "protocol must be modbus or ascii");
  t.protocol = protocol == "modbus" ? TableSpec::Protocol::kModbus : TableSpec::Protocol::kAscii;
  if (!f.has("link")) return f.error("table: missing \"link\"");
  RB_TRY(link, parse_link(f.child("link")));
  t.link = link;
  if (!f.has("axes") || !f.node()["axes"].IsSequence() || f.node()["axes"].size() < 1 || f.node()["axes"].size() > 3) {
    return f.error(f.has("axes") ? f.node()["axes"] : f.node(),
                   "table: \"axes\" must list 1 to 3 axes with their limits");
  }
  for (const YAML::Node& n : f.node()["axes"]) {
    const Fields a = f.child(n);
    RB_CHECK(a.expect_map({"name", "max_rate", "max_accel", "min", "max"}));
    AxisLimits l;
    RB_TRY(name, a.text_or("name", "axis " + std::to_string(t.limits.size() + 1)));
    RB_TRY(rate, a.quantity("max_rate", Dimension::kRate));
    RB_TRY(accel, a.quantity("max_accel", Dimension::kAccel));
    // Bounded after unit conversion: 1e306 rpm is no limit at all.
    if (rate <= 0.0) return a.error(n["max_rate"], "max_rate must be positive");
    if (!(rate <= 1e4)) return a.error(n["max_rate"], "max_rate must be at most 10000 deg/s");
    if (accel <= 0.0) return a.error(n["max_accel"], "max_accel must be positive");
    if (!(accel <= 1e5)) return a.error(n["max_accel"], "max_accel must be at most 100000 deg/s^2");
    l.max_rate_degps = rate;
    l.max_accel_degps2 = accel;
    if (a.has("min") != a.has("max")) return a.error("give both min and max travel, or neither (a slip-ring axis)");
    if (a.has("min")) {
      RB_TRY(lo, a.quantity("min", Dimension::kAngle));
      RB_TRY(hi, a.quantity("max", Dimension::kAngle));
      if (!(lo < hi)) return a.error(n["min"], "min travel must be below max travel");
      if (!(lo >= -1e5 && hi <= 1e5)) return a.error(n["min"], "travel must lie within +-100000 deg");
      l.min_position_deg = lo;
      l.max_position_deg = hi;
    }
    t.axis_names.push_back(name);
    t.limits.push_back(l);
  }
  // The watchdog stops the table when ratebench dies; a real bench states
  // its timeout, or says `none` for a controller that has no host-loss stop.
  double watchdog = 2.0;
  if (f.has("watchdog") && f.node()["watchdog"].IsScalar() && f.node()["watchdog"].Scalar() == "none") {
    watchdog = 0.0;
  } else {
    RB_TRY(w, f.quantity_or("watchdog", Dimension::kTime, 2.0));
    if (!(w >= 0.0 && w <= 60.0)) return f.error(f.node()["watchdog"], "watchdog must be 0.1 to 60 s, or none");
    if (w == 0.0 && !simulated) {
      return f.error(f.node()["watchdog"],
                     "watchdog: 0 would leave the table turning if ratebench died; give the controller's "
                     "host-loss timeout (0.1 to 60 s), or `none` for a table without one");
    }
    if (w > 0.0 && w < 0.1) return f.error(f.node()["watchdog"], "watchdog must be 0.1 to 60 s, or none");
    watchdog = w;
  }
  t.watchdog_s = watchdog;
  t.simulated = simulated;
  RB_TRY(unguarded, f.boolean_or("allow_unguarded_motion", false));
  t.allow_unguarded_motion = unguarded;
  if (unguarded && watchdog > 0.0) {
    return f.error(f.node()["allow_unguarded_motion"],
                   "allow_unguarded_motion is for a table without a host-loss stop (watchdog: none)");
  }
  if (t.protocol == TableSpec::Protocol::kModbus) {
    RB_CHECK(fill_modbus_link(f, t.link, t.modbus));
    RB_TRY(order, f.text_or("word_order", "ABCD"));
    if (order != "ABCD" && order != "CDAB") return f.error(f.node()["word_order"], "word_order must be ABCD or CDAB");
    t.modbus.word_order = order == "ABCD" ? WordOrder::kHighWordFirst : WordOrder::kLowWordFirst;
  } else {
    for (const char* k : {"unit_id", "word_order", "retries"}) {
      if (f.has(k))
        return f.error(f.node()[k], std::string("\"") + k + "\" is a Modbus setting; this table speaks ascii");
    }
    RB_TRY(timeout, bounded_time(f, "timeout", 0.5, 10.0));
    t.ascii.axes = static_cast<int>(t.limits.size());
    t.ascii.timeout_ms = ms(timeout);
  }
  return t;
}

Result<Identity> parse_identity(const Fields& f, const std::string& fallback_model) {
  Identity id;
  RB_TRY(model, f.text_or("model", fallback_model));
  RB_TRY(serial, f.text_or("serial", ""));
  id.model = model;
  id.serial = serial;
  id.source = "bench file";
  return id;
}

Result<LevelSpec> parse_level(const Fields& f) {
  RB_CHECK(f.expect_map({"protocol", "link", "timeout", "node", "channel", "model", "serial"}));
  LevelSpec l;
  RB_TRY(protocol, f.text("protocol"));
  if (protocol != "nivel" && protocol != "bei") return f.error(f.node()["protocol"], "protocol must be nivel or bei");
  l.protocol = protocol == "nivel" ? LevelSpec::Protocol::kNivel : LevelSpec::Protocol::kBei;
  if (!f.has("link")) return f.error("level: missing \"link\"");
  RB_TRY(link, parse_link(f.child("link")));
  l.link = link;
  RB_TRY(timeout, bounded_time(f, "timeout", 1.0, 10.0));
  RB_TRY(node, f.integer_or("node", 0));
  RB_TRY(channel, f.integer_or("channel", 0));
  RB_TRY(id, parse_identity(f, protocol == "nivel" ? "Nivel210" : "BEI inclinometer"));
  l.config = {id, ms(timeout), node, channel};
  return l;
}

Result<ImuSpec> parse_imu(const Fields& f) {
  RB_CHECK(f.expect_map({"format", "link", "rate_hz", "stale", "model", "serial", "gyro_noise", "accel_noise"}));
  ImuSpec s;
  RB_TRY(format, f.text("format"));
  if (format != "kvh" && format != "stim") return f.error(f.node()["format"], "format must be kvh or stim");
  s.config.format = format == "kvh" ? ImuFormat::kKvh : ImuFormat::kStim;
  if (!f.has("link")) return f.error("imu: missing \"link\"");
  RB_TRY(link, parse_link(f.child("link")));
  s.link = link;
  RB_TRY(rate, f.number("rate_hz"));
  if (rate < 1.0 || rate > 10000.0) return f.error(f.node()["rate_hz"], "rate_hz must be 1 to 10000");
  s.config.rate_hz = rate;
  RB_TRY(stale, bounded_time(f, "stale", 2.0, 60.0));
  s.config.stale_s = stale;
  RB_TRY(id, parse_identity(f, format == "kvh" ? "KVH 1750-style" : "STIM300-style"));
  s.config.identity = id;
  const ReadQuantity as_written = [&f](const YAML::Node& n, Dimension d) { return f.quantity_of(n, d); };
  if (f.has("gyro_noise")) {
    RB_TRY(g, read_gyro_noise(f.child("gyro_noise"), as_written));
    s.gyro_noise = g;
  }
  if (f.has("accel_noise")) {
    RB_TRY(a, read_accel_noise(f.child("accel_noise"), as_written));
    s.accel_noise = a;
  }
  return s;
}

Result<PowerSpec> parse_power(const Fields& f) {
  RB_CHECK(f.expect_map({"link", "unit_id", "timeout", "retries", "coil"}));
  PowerSpec p;
  if (!f.has("link")) return f.error("power: missing \"link\"");
  RB_TRY(link, parse_link(f.child("link")));
  RB_CHECK(fill_modbus_link(f, link, p.relay));
  RB_TRY(coil, f.integer_or("coil", 0));
  if (coil < 0 || coil > 65535) return f.error(f.node()["coil"], "coil must be 0 to 65535");
  p.relay.coil = coil;
  return p;
}

}  // namespace

std::string LinkSpec::describe() const {
  if (kind == Kind::kTcp) return "tcp " + tcp.host + ":" + std::to_string(tcp.port);
  const char p = serial.parity == Parity::kEven ? 'E' : serial.parity == Parity::kOdd ? 'O' : 'N';
  return "serial " + serial.device + " " + std::to_string(serial.baud) + " " + std::to_string(serial.bits) + p +
         std::to_string(serial.stop_bits);
}

Result<BenchConfig> parse_bench(const std::string& text, const std::string& name) {
  RB_TRY(root, Fields::load_text(text, name));
  const Fields f(name, root);
  RB_CHECK(f.expect_map({"bench", "simulated", "clock", "site", "table", "level", "imu", "power"}));
  BenchConfig b;
  b.file = name;
  b.text = text;
  RB_TRY(bench_name, f.text_or("bench", "bench"));
  b.name = bench_name;
  RB_TRY(simulated, f.boolean_or("simulated", false));
  b.simulated = simulated;
  if (f.has("clock")) {
    const Fields c = f.child("clock");
    RB_CHECK(c.expect_map({"speed", "origin_ns", "pid"}));
    RB_TRY(speed, c.number("speed"));
    RB_TRY(origin, c.text("origin_ns"));
    if (!(speed > 0.0 && speed <= 10000.0)) return c.error(c.node()["speed"], "speed must be above 0, up to 10000");
    if (!simulated && speed != 1.0)
      return c.error(c.node()["speed"], "only a simulated bench runs faster than real time");
    b.clock_speed = speed;
    try {
      b.clock_origin_ns = std::stoll(origin);
    } catch (const std::exception&) {
      return c.error(c.node()["origin_ns"], "origin_ns must be a whole number of nanoseconds");
    }
    // A bench file left behind by a simulated lab that is gone points at
    // endpoints nobody serves (or that another program now holds).
    if (c.has("pid")) {
      RB_TRY(pid, c.number("pid"));
      if (!(pid >= 1 && pid < 1e9) || (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)) {
        return c.error(c.node()["pid"], "the simulated lab that wrote this bench file (pid " +
                                            std::to_string(static_cast<long long>(pid)) +
                                            ") is no longer running: the file is stale; start ratebench sim again");
      }
    }
  }
  if (f.has("site")) {
    const Fields s = f.child("site");
    RB_CHECK(s.expect_map({"latitude", "height_m", "g_mps2"}));
    if (s.has("latitude")) {
      RB_TRY(lat, s.quantity("latitude", Dimension::kAngle));
      if (std::abs(lat) > 90.0) return s.error(s.node()["latitude"], "latitude must be within +-90 deg");
      b.latitude_deg = lat;
      b.has_latitude = true;
    }
    RB_TRY(h, s.number_or("height_m", 0.0));
    RB_TRY(g, s.number_or("g_mps2", 0.0));
    if (g != 0.0 && (g < 9.7 || g > 9.9)) return s.error(s.node()["g_mps2"], "g_mps2 must be 9.7 to 9.9 (or left out)");
    b.height_m = h;
    b.g_mps2 = g;
  }
  if (f.has("table")) {
    RB_TRY(t, parse_table(f.child("table"), b.simulated));
    b.table = t;
  }
  if (f.has("level")) {
    RB_TRY(l, parse_level(f.child("level")));
    b.level = l;
  }
  if (f.has("imu")) {
    RB_TRY(i, parse_imu(f.child("imu")));
    b.imu = i;
  }
  if (f.has("power")) {
    RB_TRY(p, parse_power(f.child("power")));
    b.power = p;
  }
  return b;
}

Result<BenchConfig> load_bench_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error::bad_input(path + ": cannot open the bench file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_bench(text.str(), path);
}

}  // namespace ratebench::drivers
