// libFuzzer target: the Nivel answer parser and the BEI stream parser on
// arbitrary bytes. Invariants: no crash; every sample is finite and in range.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ratebench/drivers/level_protocols.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ratebench::drivers;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto a = parse_nivel_answer(text);
  if (a.ok() && !(std::isfinite(a->tilt_x_deg) && std::isfinite(a->tilt_y_deg) && std::abs(a->tilt_x_deg) < 6.0)) {
    __builtin_trap();
  }
  BeiStreamParser p;
  std::vector<ratebench::LevelSample> out;
  for (size_t i = 0; i < size; i += 5) p.feed(text.substr(i, 5), out);
  for (const auto& s : out) {
    if (!(std::abs(s.tilt_x_deg) <= 90.0 && std::abs(s.tilt_y_deg) <= 90.0)) __builtin_trap();
  }
  if (out.size() != p.health().samples) __builtin_trap();
  return 0;
}
