#include "ratebench/drivers/level_protocols.h"

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace ratebench::drivers {

namespace {

constexpr double kDegPerMrad = 0.057295779513082323;

// The number after `key` in `line` ("X:" -> "+0.123"), ending at a space or
// the end of the line; false if there is none.
bool number_after(std::string_view line, std::string_view key, double* v) {
  const size_t at = line.find(key);
  if (at == std::string_view::npos) return false;
  size_t b = at + key.size();
  while (b < line.size() && line[b] == ' ') ++b;
  size_t e = b;
  while (e < line.size() &&
         (std::isdigit(static_cast<unsigned char>(line[e])) || line[e] == '+' || line[e] == '-' || line[e] == '.'))
    ++e;
  if (e < line.size() && line[e] != ' ') return false;  // "0a.5": not a number
  std::string_view num = line.substr(b, e - b);
  if (!num.empty() && num.front() == '+') num.remove_prefix(1);
  const auto r = std::from_chars(num.data(), num.data() + num.size(), *v);
  return r.ec == std::errc() && r.ptr == num.data() + num.size() && !num.empty() && std::isfinite(*v);
}

std::string_view trim_eol(std::string_view s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
  return s;
}

}  // namespace

std::string nivel_request(int node, int channel) {
  char b[32];
  std::snprintf(b, sizeof b, "\x16\x02N%dC%d G A\x03\r\n", node, channel);
  return b;
}

Result<LevelSample> parse_nivel_answer(std::string_view raw) {
  const std::string_view line = trim_eol(raw);
  const auto bad = [&](const char* field) {
    return Error::fault("Nivel answer \"" + std::string(line.substr(0, 60)) + "\": field " + field +
                        " missing or not a number");
  };
  LevelSample s;
  double x = 0, y = 0, t = 0;
  if (!number_after(line, "X:", &x)) return bad("X");
  if (!number_after(line, "Y:", &y)) return bad("Y");
  if (std::abs(x) > 100.0 || std::abs(y) > 100.0) {  // beyond any Nivel's range: a corrupt line
    return Error::fault("Nivel answer \"" + std::string(line.substr(0, 60)) + "\": tilt beyond +-100 mrad");
  }
  s.tilt_x_deg = x * kDegPerMrad;
  s.tilt_y_deg = y * kDegPerMrad;
  if (number_after(line, "T:", &t)) {
    s.temp_c = t;
    s.has_temp = true;
  }
  return s;
}

std::string format_nivel_answer(const LevelSample& s, int node, int channel) {
  char b[96];
  std::snprintf(b, sizeof b, "C%dN%d X:%+.4f Y:%+.4f T:%+.2f\r\n", channel, node, s.tilt_x_deg / kDegPerMrad,
                s.tilt_y_deg / kDegPerMrad, s.temp_c);
  return b;
}

std::string nivel_identity_request(int node, int channel) {
  char b[32];
  std::snprintf(b, sizeof b, "\x16\x02N%dC%d G I\x03\r\n", node, channel);
  return b;
}

std::optional<Identity> parse_nivel_identity(std::string_view raw) {
  const std::string_view line = trim_eol(raw);
  const size_t at = line.find(" ID:");
  if (at == std::string_view::npos) return std::nullopt;
  std::string_view rest = line.substr(at + 4);
  std::array<std::string, 3> f;
  for (size_t k = 0; k < 3; ++k) {
    const size_t comma = rest.find(',');
    if ((comma == std::string_view::npos) != (k == 2)) return std::nullopt;  // exactly three fields
    f[k] = std::string(rest.substr(0, comma));
    if (comma != std::string_view::npos) rest.remove_prefix(comma + 1);
  }
  if (f[0].empty()) return std::nullopt;
  return Identity{f[0], f[1], f[2], "device"};
}

std::string format_nivel_identity(const Identity& id, int node, int channel) {
  return "C" + std::to_string(channel) + "N" + std::to_string(node) + " ID:" + id.model + "," + id.serial + "," +
         id.firmware + "\r\n";
}

void BeiStreamParser::feed(std::string_view bytes, std::vector<LevelSample>& out) {
  buf_.append(bytes);
  size_t start = 0;
  for (;;) {
    const size_t nl = buf_.find('\n', start);
    if (nl == std::string::npos) break;
    line(trim_eol(std::string_view(buf_).substr(start, nl - start)), out);
    start = nl + 1;
  }
  buf_.erase(0, start);
  if (buf_.size() > 256) {  // no line ends: garbage
    health_.bytes_discarded += buf_.size();
    buf_.clear();
  }
}

void BeiStreamParser::line(std::string_view l, std::vector<LevelSample>& out) {
  if (l.empty()) return;
  double v = 0.0;
  const bool is_x = l.rfind("X=", 0) == 0, is_y = l.rfind("Y=", 0) == 0;
  if ((!is_x && !is_y) || !number_after(l, is_x ? "X=" : "Y=", &v) || std::abs(v) > 90.0) {
    ++health_.bad_lines;
    health_.bytes_discarded += l.size();
    have_x_ = false;
    return;
  }
  if (is_x) {
    if (have_x_) ++health_.unpaired;
    have_x_ = true;
    x_deg_ = v;
    return;
  }
  if (!have_x_) {
    ++health_.unpaired;
    return;
  }
  LevelSample s;
  s.tilt_x_deg = x_deg_;
  s.tilt_y_deg = v;
  out.push_back(s);
  ++health_.samples;
  have_x_ = false;
}

std::string format_bei(const LevelSample& s) {
  char b[48];
  std::snprintf(b, sizeof b, "X=%+07.3f\r\nY=%+07.3f\r\n", s.tilt_x_deg, s.tilt_y_deg);
  return b;
}

}  // namespace ratebench::drivers
