#pragma once
// Debian's dygraphs (libjs-dygraphs), compiled in so that every HTML report is
// one self-contained file that works offline (procedures/CMakeLists.txt).

#include <cstddef>

namespace ratebench::procedures {

extern const char kDygraphJs[];
extern const std::size_t kDygraphJsSize;
extern const char kDygraphCss[];
extern const std::size_t kDygraphCssSize;

}  // namespace ratebench::procedures
