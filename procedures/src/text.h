#pragma once
// Numbers in plan lines, progress and messages: the shortest form that
// keeps `digits` significant digits.

#include <cstdio>
#include <string>

namespace ratebench::procedures {

inline std::string format_g(double v, int digits = 6) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

}  // namespace ratebench::procedures
