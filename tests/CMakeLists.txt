include(GoogleTest)

add_library(ratebench_testutil STATIC util/src/testutil.cc)
add_library(ratebench::testutil ALIAS ratebench_testutil)
target_include_directories(ratebench_testutil PUBLIC util/include)
target_compile_definitions(ratebench_testutil PRIVATE RATEBENCH_FIXTURES_DEFAULT="${PROJECT_SOURCE_DIR}/fixtures")
target_link_libraries(ratebench_testutil PUBLIC GTest::gtest Eigen3::Eigen)

ratebench_test(core_test SOURCES core_test.cc LIBS ratebench::core)
ratebench_test(csv_log_test SOURCES csv_log_test.cc LIBS ratebench::log)
ratebench_test(sim_truth_test SOURCES sim_truth_test.cc LIBS ratebench::drivers_sim)
ratebench_test(coarse_alignment_test SOURCES coarse_alignment_test.cc LIBS ratebench::estimation ratebench::drivers_sim)

# The command-line contract: --help, --version, exit codes, log check.
add_test(NAME cli_test COMMAND ${CMAKE_COMMAND}
  -DRATEBENCH=$<TARGET_FILE:ratebench_cli> -DFIXTURES=${PROJECT_SOURCE_DIR}/fixtures
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_test -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)

# Estimation includes no I/O, driver or database header; no module includes
# a module above it. The link graph is checked at configure time.
add_test(NAME module_includes COMMAND ${CMAKE_COMMAND}
  -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/CheckModuleIncludes.cmake)

# Formatting is part of the build's contract.
find_program(CLANG_FORMAT NAMES clang-format-14 clang-format)
if(CLANG_FORMAT)
  add_test(NAME format_check COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DCLANG_FORMAT=${CLANG_FORMAT} -P ${PROJECT_SOURCE_DIR}/cmake/CheckFormat.cmake)
endif()
add_test(NAME module_includes_rejects_violation COMMAND ${CMAKE_COMMAND}
  -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/data/bad_tree -P ${PROJECT_SOURCE_DIR}/cmake/CheckModuleIncludes.cmake)
set_tests_properties(module_includes_rejects_violation PROPERTIES
  PASS_REGULAR_EXPRESSION "module graph violations:.*bad.cc: estimation")

# Regenerates fixtures/logs (see the comments in the program).
add_executable(make_fixtures tools/make_fixtures.cc)
target_link_libraries(make_fixtures PRIVATE ratebench::drivers_sim ratebench::log)
ratebench_warnings(make_fixtures)
add_test(NAME module_graph_rejects_violation COMMAND ${CMAKE_COMMAND}
  -S ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_graph -B ${CMAKE_CURRENT_BINARY_DIR}/bad_graph
  -DRATEBENCH_CMAKE_DIR=${PROJECT_SOURCE_DIR}/cmake)
set_tests_properties(module_graph_rejects_violation PROPERTIES
  PASS_REGULAR_EXPRESSION "module graph: estimation must not depend on db")

ratebench_test(allan_test SOURCES allan_test.cc LIBS ratebench::estimation)
ratebench_test(chebyshev_test SOURCES chebyshev_test.cc LIBS ratebench::estimation)
ratebench_test(gauss_markov_test SOURCES gauss_markov_test.cc LIBS ratebench::estimation)
ratebench_test(static_detection_test SOURCES static_detection_test.cc LIBS ratebench::estimation ratebench::drivers_sim)
ratebench_test(rotation_method_test SOURCES rotation_method_test.cc LIBS ratebench::estimation ratebench::drivers_sim)
ratebench_test(fine_alignment_test SOURCES fine_alignment_test.cc LIBS ratebench::estimation ratebench::drivers_sim)
ratebench_test(multiposition_test SOURCES multiposition_test.cc LIBS ratebench::estimation ratebench::drivers_sim)

add_executable(store_writer tools/store_writer.cc)
target_link_libraries(store_writer PRIVATE ratebench::db)
ratebench_warnings(store_writer)
ratebench_test(store_test SOURCES store_test.cc LIBS ratebench::db SQLite::SQLite3)
target_compile_definitions(store_test PRIVATE RATEBENCH_STORE_WRITER="$<TARGET_FILE:store_writer>")
add_dependencies(store_test store_writer)
ratebench_test(statistics_test SOURCES statistics_test.cc LIBS ratebench::estimation)

# Simulated turn-ons in a store, for report tests and benchmarks.
add_library(ratebench_testsim STATIC util/src/sim_trials.cc)
target_include_directories(ratebench_testsim PUBLIC util/include)
target_link_libraries(ratebench_testsim PUBLIC ratebench::db PRIVATE ratebench::drivers_sim ratebench::estimation
  nlohmann_json::nlohmann_json)
add_executable(make_trials tools/make_trials.cc)
target_link_libraries(make_trials PRIVATE ratebench_testsim)
ratebench_warnings(make_trials)
ratebench_test(repeatability_test SOURCES repeatability_test.cc LIBS ratebench::procedures ratebench_testsim nlohmann_json::nlohmann_json)

# The HTML report rendered by a real browser (Debian's chromium, headless).
find_program(CHROMIUM NAMES chromium chromium-browser)
add_test(NAME report_renders_in_chromium COMMAND ${CMAKE_COMMAND}
  -DRATEBENCH=$<TARGET_FILE:ratebench_cli> -DMAKE_TRIALS=$<TARGET_FILE:make_trials> -DCHROMIUM=${CHROMIUM}
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/report_test -P ${CMAKE_CURRENT_SOURCE_DIR}/report_browser_test.cmake)
ratebench_test(imu_frames_test SOURCES imu_frames_test.cc LIBS ratebench::drivers)

# Bounded libFuzzer runs of every frame and line decoder (clang, ASan, UBSan).
find_program(CLANGXX NAMES clang++-14 clang++)
if(CLANGXX)
  add_test(NAME fuzz_decoders COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh 15 ${CMAKE_CURRENT_BINARY_DIR}/fuzz
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(fuzz_decoders PROPERTIES TIMEOUT 300 ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1")
endif()
ratebench_test(level_protocols_test SOURCES level_protocols_test.cc LIBS ratebench::drivers)
ratebench_test(modbus_table_test SOURCES modbus_table_test.cc LIBS ratebench::drivers ratebench::drivers_sim PkgConfig::MODBUS)

# The register map against independent peers: mbpoll and python3-pymodbus.
add_executable(sim_table_server tools/sim_table_server.cc)
target_link_libraries(sim_table_server PRIVATE ratebench::drivers_sim)
ratebench_warnings(sim_table_server)
add_executable(table_probe tools/table_probe.cc)
target_link_libraries(table_probe PRIVATE ratebench::drivers)
ratebench_warnings(table_probe)
add_test(NAME modbus_peers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/modbus_peers_test.sh $<TARGET_FILE:sim_table_server>
         $<TARGET_FILE:table_probe> ${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_table_server.py ${CMAKE_CURRENT_BINARY_DIR}/modbus_peers)
set_tests_properties(modbus_peers PROPERTIES TIMEOUT 120)
ratebench_test(ascii_table_test SOURCES ascii_table_test.cc LIBS ratebench::drivers ratebench::drivers_sim)

# The simulated lab through the real drivers: once with the serial
# instruments on TCP, once on pseudo-terminals opened by the real
# libserialport with the test-only shim preloaded (tests/pty_shim).
add_library(ratebench_pty_shim SHARED pty_shim/pty_shim.c)
set_target_properties(ratebench_pty_shim PROPERTIES LINKER_LANGUAGE C)
target_link_libraries(ratebench_pty_shim PRIVATE dl)
# Preloaded before the sanitizer runtime, so built without it.
set_property(TARGET ratebench_pty_shim PROPERTY COMPILE_OPTIONS "")
set_property(TARGET ratebench_pty_shim PROPERTY LINK_OPTIONS "")
add_executable(sim_lab_test sim_lab_test.cc)
target_link_libraries(sim_lab_test PRIVATE ratebench::drivers_sim ratebench::drivers GTest::gtest_main GTest::gmock)
ratebench_warnings(sim_lab_test)
add_test(NAME sim_lab_over_tcp COMMAND sim_lab_test)
add_test(NAME sim_lab_over_pty COMMAND sim_lab_test)
set_tests_properties(sim_lab_over_pty PROPERTIES ENVIRONMENT
  "RATEBENCH_SIM_LINK=pty;LD_PRELOAD=$<TARGET_FILE:ratebench_pty_shim>;ASAN_OPTIONS=verify_asan_link_order=0")
add_dependencies(sim_lab_test ratebench_pty_shim)
ratebench_test(bench_file_test SOURCES bench_file_test.cc LIBS ratebench::drivers)
add_test(NAME sim_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.sh $<TARGET_FILE:ratebench_cli>
  ${CMAKE_CURRENT_BINARY_DIR}/sim_cli_test ${PROJECT_SOURCE_DIR})
ratebench_test(procedure_test SOURCES procedure_test.cc LIBS ratebench::procedures ratebench::drivers_sim)
# Every standard procedure on the embedded simulated lab, through the CLI.
add_test(NAME standard_procedures COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/standard_procedures_test.sh
  $<TARGET_FILE:ratebench_cli> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/standard_procedures)

# Docs that must follow the code: the module folders named in docs/architecture.md, and
# docs/cli.md generated from the command line (ratebench help-reference).
add_test(NAME architecture_doc COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/check_architecture_doc.cmake)
add_test(NAME cli_reference COMMAND ${CMAKE_COMMAND} -DRATEBENCH=$<TARGET_FILE:ratebench_cli>
  -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cli_reference.cmake)
set_tests_properties(architecture_doc PROPERTIES LABELS unit)
set_tests_properties(cli_reference PROPERTIES LABELS cli)
