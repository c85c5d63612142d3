#include "ratebench/testutil/testutil.h"

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

// Every test links this library: a sanitizer build (the test build) that
// defines NDEBUG, and so tests code with its asserts compiled out, fails here.
#if defined(RATEBENCH_ASSERTS_REQUIRED) && defined(NDEBUG)
#error "a sanitizer build keeps its asserts: NDEBUG must not be defined (see CMakePresets.json)"
#endif

namespace ratebench::testutil {

::testing::AssertionResult near(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double tol) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure() << "size " << a.rows() << "x" << a.cols() << " vs " << b.rows() << "x"
                                         << b.cols();
  }
  Eigen::Index r = 0, c = 0;
  const double worst = (a - b).cwiseAbs().maxCoeff(&r, &c);
  if (worst <= tol && a.allFinite() && b.allFinite()) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os << "max |a - b| = " << worst << " > " << tol << " at (" << r << "," << c << ")\n a =\n" << a << "\n b =\n" << b;
  return ::testing::AssertionFailure() << os.str();
}

TempDir::TempDir() {
  std::random_device rd;
  const auto base = std::filesystem::temp_directory_path();
  for (;;) {
    path_ = base / ("ratebench-test-" + std::to_string(rd()));
    if (std::filesystem::create_directory(path_)) break;
  }
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string fixture_path(const std::string& relative) {
  const char* root = std::getenv("RATEBENCH_FIXTURES");
  return (std::filesystem::path(root ? root : RATEBENCH_FIXTURES_DEFAULT) / relative).string();
}

std::string param_name(double v) {
  std::string out = v < 0 ? "m" : "";
  out.append(std::to_string(static_cast<long>(std::abs(v))));
  return out;
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

}  // namespace ratebench::testutil
