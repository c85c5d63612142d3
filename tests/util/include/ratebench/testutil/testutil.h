#pragma once
// Shared test utilities: tolerant comparisons of vectors and matrices,
// temporary directories that clean up after themselves, fixture paths.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <filesystem>
#include <string>

namespace ratebench::testutil {

// Element-wise |a - b| <= tol, with a message that shows both and the worst index.
::testing::AssertionResult near(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double tol);

// A fresh directory under the system temp dir, removed with its contents.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Path of a file under fixtures/ (RATEBENCH_FIXTURES, set by ctest).
std::string fixture_path(const std::string& relative);

// A number as a gtest parameter name: 47.92 -> "47", -33 -> "m33".
std::string param_name(double v);

// Writes text to a file, for tests that feed bad input.
void write_file(const std::string& path, const std::string& text);

}  // namespace ratebench::testutil

#define EXPECT_MAT_NEAR(a, b, tol) EXPECT_TRUE(::ratebench::testutil::near((a), (b), (tol)))
#define ASSERT_MAT_NEAR(a, b, tol) ASSERT_TRUE(::ratebench::testutil::near((a), (b), (tol)))
