#include "ratebench/drivers/ascii_table.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <utility>

#include "ratebench/drivers/limits.h"

namespace ratebench::drivers {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6f", v);
  return b;
}

// A device's bytes as text a person (and a JSON or UTF-8 sink) can take:
// printable ASCII as it is, anything else as \xNN.
std::string printable(const std::string& s) {
  std::string out;
  for (const char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    if (u >= 0x20 && u < 0x7F) {
      out += ch;
    } else {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02X", u);
      out += b;
    }
  }
  return out;
}

bool parse_double(const std::string& s, double* v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(*v);
}

}  // namespace

Result<std::unique_ptr<AsciiRateTable>> AsciiRateTable::connect(std::unique_ptr<ByteStream> link,
                                                                const AsciiTableConfig& c) {
  if (c.axes < 1 || c.axes > 3) {
    return Error::bad_input("ASCII table on " + link->name() + ": needs 1 to 3 axes");
  }
  std::unique_ptr<AsciiRateTable> t(new AsciiRateTable(std::move(link), c));
  t->link_->flush_input();
  if (Result<Identity> id = t->identify(); !id) return id.error();
  return t;
}

Status AsciiRateTable::send(const std::string& command) { return link_->write(command + "\r\n"); }

Result<std::string> AsciiRateTable::transact(const std::string& command) {
  if (Status s = send(command); !s) return s.error();
  // After a timeout or a garbled answer a late reply may still be on its way:
  // drain it, so the next command's answer is its own. An ERR answer with its
  // prompt leaves the conversation in step.
  Result<std::string> response = read_line(*link_, pending_, c_.timeout_ms);
  if (!response) return resync(), response.error();
  Result<std::string> prompt = read_line(*link_, pending_, c_.timeout_ms);
  if (!prompt) return resync(), prompt.error();
  if (*prompt != ">") {
    resync();
    return Error::fault("ASCII table on " + link_->name() + ": \"" + command + "\": expected the prompt, got \"" +
                        printable(*prompt) + "\"");
  }
  if (response->rfind("ERR", 0) == 0) {
    // ERR 5: the controller refuses motion (interlock, e-stop, fault).
    const std::string text =
        "ASCII table on " + link_->name() + ": \"" + command + "\" answered " + printable(*response);
    return response->rfind("ERR 5", 0) == 0 ? Error::motion(text) : Error::fault(text);
  }
  return response;
}

void AsciiRateTable::resync() {
  pending_.clear();
  link_->flush_input();
  // Read until the line has been quiet for one answer time: a reply later
  // than twice the timeout counts as lost (bounded: 64 reads).
  for (int i = 0; i < 64; ++i) {
    uint8_t b[512];
    Result<size_t> n = link_->read(b, c_.timeout_ms);
    if (!n || *n == 0) break;
  }
  pending_.clear();
}

Result<std::string> AsciiRateTable::expect_ok(const std::string& command) {
  Result<std::string> r = transact(command);
  if (!r) return r;
  if (*r != "OK")
    return Error::fault("ASCII table on " + link_->name() + ": \"" + command + "\" answered \"" + *r + "\"");
  return r;
}

Status AsciiRateTable::check_axis(int axis) const {
  if (axis < 0 || axis >= c_.axes) {
    return Error::bad_input("axis " + std::to_string(axis + 1) + " does not exist: the table has " +
                            std::to_string(c_.axes));
  }
  return Status::success();
}

Result<Identity> AsciiRateTable::identify() {
  Result<std::string> r = transact("IDN");
  if (!r) return r.error();
  Identity id;
  const size_t a = r->find(','), b = a == std::string::npos ? a : r->find(',', a + 1);
  if (a == std::string::npos || b == std::string::npos) {
    return Error::fault("ASCII table on " + link_->name() + ": IDN answered \"" + printable(*r) +
                        "\" (expected MODEL,SERIAL,FIRMWARE)");
  }
  id.model = r->substr(0, a);
  id.serial = r->substr(a + 1, b - a - 1);
  id.firmware = r->substr(b + 1);
  return id;
}

Result<TableAxisState> AsciiRateTable::state(int axis) {
  if (Status s = check_axis(axis); !s) return s.error();
  const std::string n = std::to_string(axis + 1);
  TableAxisState st;
  Result<std::string> pos = transact("PPO " + n), vel = pos ? transact("PVE " + n) : pos,
                      sta = vel ? transact("STA " + n) : vel;
  if (!sta) return sta.error();
  int bits = 0;
  if (!parse_double(*pos, &st.position_deg) || !parse_double(*vel, &st.rate_degps) ||
      std::from_chars(sta->data(), sta->data() + sta->size(), bits).ec != std::errc()) {
    resync();
    return Error::fault("ASCII table on " + link_->name() + ": axis " + n + ": malformed state \"" + printable(*pos) +
                        "\" \"" + printable(*vel) + "\" \"" + printable(*sta) + "\"");
  }
  st.flags = {(bits & 1) != 0,  (bits & 2) != 0,  (bits & 4) != 0,  (bits & 8) != 0,
              (bits & 16) != 0, (bits & 32) != 0, (bits & 64) != 0, (bits & 128) != 0};
  st.mode = st.flags.at_rate ? AxisMode::kRate : st.flags.moving ? AxisMode::kPosition : AxisMode::kIdle;
  return st;
}

Status AsciiRateTable::home(int axis) {
  if (Status s = check_axis(axis); !s) return s;
  Result<std::string> r = expect_ok("HOM " + std::to_string(axis + 1));
  return r ? Status::success() : Status(r.error());
}

Status AsciiRateTable::move_absolute(int axis, double position, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  for (auto [what, v] : {std::pair{"position", position}, {"rate", rate}, {"acceleration", accel}}) {
    RB_CHECK(check_wire_value(axis, what, v, 1e9));
  }
  const std::string n = std::to_string(axis + 1);
  for (const std::string& cmd :
       {"VEL " + n + " " + num(rate), "ACL " + n + " " + num(accel), "MOV " + n + " " + num(position)}) {
    if (Result<std::string> r = expect_ok(cmd); !r) return r.error();
  }
  return Status::success();
}

Status AsciiRateTable::move_relative(int axis, double delta, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  // Sent as an absolute move: a command repeated after a lost answer cannot
  // move twice.
  Result<TableAxisState> st = state(axis);
  if (!st) return st.error();
  return move_absolute(axis, st->position_deg + delta, rate, accel);
}

Status AsciiRateTable::constant_rate(int axis, double rate, double accel) {
  if (Status s = check_axis(axis); !s) return s;
  RB_CHECK(check_wire_value(axis, "rate", rate, 1e9));
  RB_CHECK(check_wire_value(axis, "acceleration", accel, 1e9));
  const std::string n = std::to_string(axis + 1);
  if (Result<std::string> r = expect_ok("ACL " + n + " " + num(accel)); !r) return r.error();
  // JOG answers no prompt: send STA and read to its prompt to resynchronise.
  if (Status s = send("JOG " + n + " " + num(rate)); !s) return s;
  Result<std::string> sta = transact("STA " + n);
  return sta ? Status::success() : Status(sta.error());
}

Status AsciiRateTable::stop(int axis) {
  if (Status s = check_axis(axis); !s) return s;
  Result<std::string> r = expect_ok("STO " + std::to_string(axis + 1));
  return r ? Status::success() : Status(r.error());
}

Status AsciiRateTable::keep_alive() {
  Result<std::string> r = expect_ok("KAL");
  return r ? Status::success() : Status(r.error());
}

Status AsciiRateTable::arm_watchdog(double timeout_s) {
  if (!(timeout_s >= 0.0 && timeout_s <= 60.0)) {
    return Error::bad_input("watchdog timeout " + std::to_string(timeout_s) + " s: must be 0 (off) to 60 s");
  }
  Result<std::string> r = expect_ok("WDT " + std::to_string(std::lround(timeout_s * 1000.0)));
  return r ? Status::success() : Status(r.error());
}

}  // namespace ratebench::drivers
