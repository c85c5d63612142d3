# Libraries the tests and the benchmarks share.

# Simulated turn-ons in a store, for the report tests and the store
# benchmarks. No gtest: the benchmarks link it without the test suite.
add_library(ratebench_testsim STATIC src/sim_trials.cc)
add_library(ratebench::testsim ALIAS ratebench_testsim)
target_include_directories(ratebench_testsim PUBLIC include)
target_link_libraries(ratebench_testsim PUBLIC ratebench::db PRIVATE ratebench::drivers_sim ratebench::estimation
  nlohmann_json::nlohmann_json)
ratebench_warnings(ratebench_testsim)

# Tolerant comparisons, temporary folders and the fixtures' path (gtest).
if(RATEBENCH_BUILD_TESTS)
  add_library(ratebench_testutil STATIC src/testutil.cc)
  add_library(ratebench::testutil ALIAS ratebench_testutil)
  target_include_directories(ratebench_testutil PUBLIC include)
  target_compile_definitions(ratebench_testutil PRIVATE RATEBENCH_FIXTURES_DEFAULT="${PROJECT_SOURCE_DIR}/fixtures")
  target_link_libraries(ratebench_testutil PUBLIC GTest::gtest Eigen3::Eigen)
  ratebench_warnings(ratebench_testutil)
endif()
