cmake_minimum_required(VERSION 3.25)
project(ratebench VERSION 0.1.0 LANGUAGES CXX C)

# Every dependency is a Debian 12 package; nothing is downloaded or vendored.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(RATEBENCH_WERROR "Treat compiler warnings as errors" OFF)
option(RATEBENCH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RATEBENCH_TSAN "Build with ThreadSanitizer" OFF)
option(RATEBENCH_FUZZ "Build the libFuzzer targets (clang; ASan and UBSan)" OFF)
option(RATEBENCH_BUILD_TESTS "Build the test suite" ON)
option(RATEBENCH_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(RatebenchTargets)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(FastFloat REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(SERIALPORT REQUIRED IMPORTED_TARGET libserialport)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)  # the lab store (db/src/pg_*.cc)

if(RATEBENCH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

add_subdirectory(core)
add_subdirectory(log)
add_subdirectory(config)
add_subdirectory(estimation)
add_subdirectory(drivers)
add_subdirectory(db)
add_subdirectory(procedures)
add_subdirectory(bench)

# The helpers that tests and benchmarks share (simulated trials in a store;
# with the tests, the gtest utilities): benchmarks build without the tests.
if(RATEBENCH_BUILD_TESTS OR RATEBENCH_BUILD_BENCHMARKS)
  add_subdirectory(tests/util)
endif()
if(RATEBENCH_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(RATEBENCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(benchmarks)
endif()
if(RATEBENCH_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# The module graph is part of the design: a link that points the wrong way
# fails configuration here, before anything is compiled.
ratebench_check_module_graph()
