#pragma once
// Digital level protocols (docs/wire-formats.md): line-level encoders and parsers,
// shared by the drivers and the simulated lab.
//
// Leica Nivel210/220 (RS-232/RS-485, request/response): the request for
// node N, channel C is "\x16\x02" "N{N}C{C} G A" "\x03\r\n"; the answer line
// is "C{C}N{N} X:{x} Y:{y} T:{t}" with X and Y in mrad (signed, e.g. +0.123)
// and T in degrees C.
// Identification (ratebench's request; Leica's manual is not public, and a
// level that does not answer it keeps its bench file identity): the request
// "\x16\x02" "N{N}C{C} G I" "\x03\r\n", the answer "C{C}N{N} ID:{model},{serial},{firmware}".
// BEI inclinometers (9600 8E1): a stream of "X=+00.430\r\n" "Y=-00.084\r\n"
// lines in degrees, every 100 ms; "R" reads once. An X line and the Y line
// after it make one sample; a Y without its X, or a malformed line, is
// dropped and counted.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"
#include "ratebench/drivers/instruments.h"

namespace ratebench::drivers {

std::string nivel_request(int node = 0, int channel = 0);
// The answer line (terminator optional) as a level sample; t_s left at 0.
Result<LevelSample> parse_nivel_answer(std::string_view line);
std::string format_nivel_answer(const LevelSample& s, int node = 0, int channel = 0);
std::string nivel_identity_request(int node = 0, int channel = 0);
// The identification answer (source "device"); nothing when the line is not one.
std::optional<Identity> parse_nivel_identity(std::string_view line);
std::string format_nivel_identity(const Identity& id, int node = 0, int channel = 0);

struct LineHealth {
  uint64_t samples = 0;
  uint64_t bad_lines = 0;  // malformed, or a value out of range
  uint64_t unpaired = 0;   // a Y without its X, or an X followed by another X
  uint64_t bytes_discarded = 0;
};

class BeiStreamParser {
 public:
  // Appends complete samples (t_s left at 0) to `out`.
  void feed(std::string_view bytes, std::vector<LevelSample>& out);
  const LineHealth& health() const { return health_; }

 private:
  void line(std::string_view l, std::vector<LevelSample>& out);
  std::string buf_;
  bool have_x_ = false;
  double x_deg_ = 0.0;
  LineHealth health_;
};

std::string format_bei(const LevelSample& s);  // "X=+00.430\r\nY=-00.084\r\n"

}  // namespace ratebench::drivers
