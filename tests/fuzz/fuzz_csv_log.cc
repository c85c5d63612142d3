// libFuzzer target: the canonical CSV reader on arbitrary text. Invariants:
// no crash; on success every column has one value per row, every value is
// finite, and time strictly increases.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "ratebench/log/csv_log.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ratebench::log;
  auto reader = LogReader::from_string("fuzz.csv", std::string(reinterpret_cast<const char*>(data), size));
  if (!reader.ok()) return 0;
  LogData d;
  for (;;) {
    auto n = reader->read(d, 7);
    if (!n.ok() || *n == 0) break;
  }
  const auto& h = reader->header();
  const auto& t = d[Column::t];
  for (int c = 0; c < kNumNumericColumns; ++c) {
    const auto& v = d.values[static_cast<size_t>(c)];
    if (h.has(static_cast<Column>(c)) && v.size() != t.size()) __builtin_trap();
    for (double x : v) {
      if (!std::isfinite(x)) __builtin_trap();
    }
  }
  for (size_t i = 1; i < t.size(); ++i) {
    if (!(t[i] > t[i - 1])) __builtin_trap();
  }
  if (h.has(Column::pos) && d.pos.size() != t.size()) __builtin_trap();
  return 0;
}
