# The test suite, by area. Every test carries labels, so that a part of the
# suite can be run alone (`ctest --preset asan -L unit` is the quick loop):
#   unit     pure code and in-process checks: seconds, no simulated time
#   sim      the simulated lab and the real drivers on loopback and ptys
#   cli      the ratebench command as a user runs it
#   peer     ratebench against independent implementations (mbpoll, pymodbus)
#   browser  the HTML report rendered by a real browser
#   slow     a minute or more (`ctest -LE slow` leaves them out)
#   tsan     also built and run under ThreadSanitizer (cmake --preset tsan)
#   pg       against a real PostgreSQL server (the lab store; the fixture lab_pg starts it)
# RUN_SERIAL marks tests that need the whole machine: they run alone.
include(GoogleTest)

# --- core, the log, estimation: unit tests --------------------------------
ratebench_test(core_test SOURCES core_test.cc LIBS ratebench::core LABELS unit)
ratebench_test(csv_log_test SOURCES csv_log_test.cc LIBS ratebench::log LABELS unit)
ratebench_test(sim_truth_test SOURCES sim_truth_test.cc LIBS ratebench::drivers_sim LABELS unit)
ratebench_test(coarse_alignment_test SOURCES coarse_alignment_test.cc
  LIBS ratebench::estimation LABELS unit)
ratebench_test(allan_test SOURCES allan_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(noise_terms_test SOURCES noise_terms_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(chebyshev_test SOURCES chebyshev_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(gauss_markov_test SOURCES gauss_markov_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(static_detection_test SOURCES static_detection_test.cc
  LIBS ratebench::estimation ratebench::drivers_sim LABELS unit)
ratebench_test(rotation_method_test SOURCES rotation_method_test.cc
  LIBS ratebench::estimation ratebench::drivers_sim LABELS unit)
# The rotation method's Monte Carlo on its own simulator (no drivers_sim).
ratebench_test(rotation_mc_test SOURCES rotation_mc_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(fine_alignment_test SOURCES fine_alignment_test.cc
  LIBS ratebench::estimation ratebench::drivers_sim LABELS unit)
ratebench_test(multiposition_test SOURCES multiposition_test.cc
  LIBS ratebench::estimation ratebench::drivers_sim LABELS unit)
ratebench_test(multipos_optimum_test SOURCES multipos_optimum_test.cc
  LIBS ratebench::estimation ratebench::drivers_sim LABELS unit)
ratebench_test(positions_montecarlo_test SOURCES positions_montecarlo_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(statistics_test SOURCES statistics_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(segments_test SOURCES segments_test.cc LIBS ratebench::estimation LABELS unit)
ratebench_test(rate_test_test SOURCES rate_test_test.cc LIBS ratebench::estimation LABELS unit)

# Regenerates fixtures/logs (see the comments in the program).
add_executable(make_fixtures tools/make_fixtures.cc)
target_link_libraries(make_fixtures PRIVATE ratebench::drivers_sim ratebench::log)
ratebench_warnings(make_fixtures)

# --- the build's own contracts: unit --------------------------------------
# Estimation includes no I/O, driver or database header; no module includes
# a module above it; each check is also fed a violation it must reject. The
# link graph is checked at configure time.
add_test(NAME module_includes COMMAND ${CMAKE_COMMAND}
  -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/CheckModuleIncludes.cmake)
add_test(NAME module_includes_rejects_violation COMMAND ${CMAKE_COMMAND}
  -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/data/bad_tree -P ${PROJECT_SOURCE_DIR}/cmake/CheckModuleIncludes.cmake)
set_tests_properties(module_includes_rejects_violation PROPERTIES
  PASS_REGULAR_EXPRESSION "module graph violation: [^\n]*bad\\.cc: estimation does no I/O")
add_test(NAME module_graph_rejects_violation COMMAND ${CMAKE_COMMAND}
  -S ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_graph -B ${CMAKE_CURRENT_BINARY_DIR}/bad_graph
  -DRATEBENCH_CMAKE_DIR=${PROJECT_SOURCE_DIR}/cmake)
set_tests_properties(module_graph_rejects_violation PROPERTIES
  PASS_REGULAR_EXPRESSION "module graph: estimation must not depend on db")
set_tests_properties(module_includes module_includes_rejects_violation module_graph_rejects_violation
  PROPERTIES LABELS unit)
# Formatting is part of the build's contract (every source folder).
find_program(CLANG_FORMAT NAMES clang-format-14 clang-format)
if(CLANG_FORMAT)
  add_test(NAME format_check COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DCLANG_FORMAT=${CLANG_FORMAT} -P ${PROJECT_SOURCE_DIR}/cmake/CheckFormat.cmake)
  set_tests_properties(format_check PROPERTIES LABELS unit)
endif()

# --- the store and the reports ---------------------------------------------
add_executable(store_writer tools/store_writer.cc)
target_link_libraries(store_writer PRIVATE ratebench::db)
ratebench_warnings(store_writer)
ratebench_test(store_test SOURCES store_test.cc LIBS ratebench::db SQLite::SQLite3 LABELS unit)
target_compile_definitions(store_test PRIVATE RATEBENCH_STORE_WRITER="$<TARGET_FILE:store_writer>")
add_dependencies(store_test store_writer)
# Simulated turn-ons in a store (ratebench::testsim, tests/util).
add_executable(make_trials tools/make_trials.cc)
target_link_libraries(make_trials PRIVATE ratebench::testsim)
ratebench_warnings(make_trials)
ratebench_test(repeatability_test SOURCES repeatability_test.cc
  LIBS ratebench::procedures ratebench::testsim ratebench::drivers_sim nlohmann_json::nlohmann_json LABELS unit)
# The HTML report rendered by a real browser (Debian's chromium, headless).
find_program(CHROMIUM NAMES chromium chromium-browser)
add_test(NAME report_renders_in_chromium COMMAND ${CMAKE_COMMAND}
  -DRATEBENCH=$<TARGET_FILE:ratebench_cli> -DMAKE_TRIALS=$<TARGET_FILE:make_trials> -DCHROMIUM=${CHROMIUM}
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/report_test -P ${CMAKE_CURRENT_SOURCE_DIR}/report_browser_test.cmake)
set_tests_properties(report_renders_in_chromium PROPERTIES LABELS "browser;slow" RUN_SERIAL TRUE TIMEOUT 600)

# --- wire formats: decoders, unit tests and bounded fuzzing ---------------
ratebench_test(imu_frames_test SOURCES imu_frames_test.cc LIBS ratebench::drivers LABELS unit)
ratebench_test(stream_imu_timing_test SOURCES stream_imu_timing_test.cc LIBS ratebench::drivers LABELS unit)
ratebench_test(level_protocols_test SOURCES level_protocols_test.cc LIBS ratebench::drivers LABELS unit)
ratebench_test(bench_file_test SOURCES bench_file_test.cc LIBS ratebench::drivers LABELS unit)
# Bounded libFuzzer runs of every frame and line decoder: scripts/fuzz.sh
# builds the fuzz preset (clang; tests/fuzz) and runs each target 15 s. It
# compiles with every core, so it runs alone.
find_program(CLANGXX NAMES clang++-14 clang++)
if(CLANGXX)
  add_test(NAME fuzz_decoders COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh 15 ${CMAKE_CURRENT_BINARY_DIR}/fuzz
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(fuzz_decoders PROPERTIES LABELS slow RUN_SERIAL TRUE TIMEOUT 1200
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1")
endif()

# --- table drivers against the simulated tables on loopback: sim ----------
ratebench_test(modbus_table_test SOURCES modbus_table_test.cc
  LIBS ratebench::drivers ratebench::drivers_sim PkgConfig::MODBUS LABELS "sim;tsan")
ratebench_test(ascii_table_test SOURCES ascii_table_test.cc
  LIBS ratebench::drivers ratebench::drivers_sim LABELS "sim;tsan")

# --- the register map against independent peers: peer ---------------------
# mbpoll and python3-pymodbus.
add_executable(sim_table_server tools/sim_table_server.cc)
target_link_libraries(sim_table_server PRIVATE ratebench::drivers_sim)
ratebench_warnings(sim_table_server)
add_executable(table_probe tools/table_probe.cc)
target_link_libraries(table_probe PRIVATE ratebench::drivers)
ratebench_warnings(table_probe)
add_test(NAME modbus_peers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/modbus_peers_test.sh $<TARGET_FILE:sim_table_server>
         $<TARGET_FILE:table_probe> ${CMAKE_CURRENT_SOURCE_DIR}/pymodbus_table_server.py ${CMAKE_CURRENT_BINARY_DIR}/modbus_peers)
set_tests_properties(modbus_peers PROPERTIES LABELS peer TIMEOUT 300)

# --- the simulated lab through the real drivers: sim ----------------------
# Every case twice: with the serial instruments on TCP (tcp.*), and on
# pseudo-terminals opened by the real libserialport (pty.*) with the
# test-only shim preloaded (tests/pty_shim). The shim is preloaded by name
# from its folder: LD_PRELOAD splits on spaces, and a checkout path may hold one.
add_library(ratebench_pty_shim SHARED pty_shim/pty_shim.c)
set_target_properties(ratebench_pty_shim PROPERTIES LINKER_LANGUAGE C)
target_link_libraries(ratebench_pty_shim PRIVATE dl)
# Preloaded before the sanitizer runtime, so built without it.
set_property(TARGET ratebench_pty_shim PROPERTY COMPILE_OPTIONS "")
set_property(TARGET ratebench_pty_shim PROPERTY LINK_OPTIONS "")
ratebench_warnings(ratebench_pty_shim)
add_executable(sim_lab_test sim_lab_test.cc)
target_link_libraries(sim_lab_test PRIVATE ratebench::drivers_sim ratebench::drivers GTest::gtest_main GTest::gmock
  nlohmann_json::nlohmann_json)
ratebench_warnings(sim_lab_test)
add_dependencies(sim_lab_test ratebench_pty_shim)
gtest_discover_tests(sim_lab_test TEST_PREFIX tcp. TEST_LIST sim_lab_tcp_tests DISCOVERY_TIMEOUT 120
  PROPERTIES ENVIRONMENT RATEBENCH_SIM_LINK=tcp)
gtest_discover_tests(sim_lab_test TEST_PREFIX pty. TEST_LIST sim_lab_pty_tests DISCOVERY_TIMEOUT 120
  PROPERTIES ENVIRONMENT RATEBENCH_SIM_LINK=pty)
ratebench_discovered_labels(sim_lab_tcp_tests sim tsan)
ratebench_discovered_labels(sim_lab_pty_tests sim tsan)
# gtest_discover_tests passes one value a property: the pty cases' other
# variables are set by a script ctest reads after the discovered tests.
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/sim_lab_pty_env.cmake CONTENT
"if(sim_lab_pty_tests)
  set_tests_properties(\${sim_lab_pty_tests} PROPERTIES
    ENVIRONMENT \"RATEBENCH_SIM_LINK=pty;LD_PRELOAD=$<TARGET_FILE_NAME:ratebench_pty_shim>\"
    ENVIRONMENT_MODIFICATION \"LD_LIBRARY_PATH=path_list_prepend:$<TARGET_FILE_DIR:ratebench_pty_shim>;ASAN_OPTIONS=string_append::verify_asan_link_order=0\")
endif()
")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/sim_lab_pty_env.cmake)

# --- procedures and the runner ----------------------------------------------
# The format and validation are unit tests; the runner drives the simulated lab.
add_executable(procedure_test procedure_test.cc)
target_link_libraries(procedure_test PRIVATE ratebench::testutil ratebench::procedures ratebench::drivers_sim
  SQLite::SQLite3 GTest::gtest_main GTest::gmock)
ratebench_warnings(procedure_test)
gtest_discover_tests(procedure_test TEST_FILTER "-Runner*" TEST_LIST procedure_unit_tests DISCOVERY_TIMEOUT 120
  PROPERTIES ENVIRONMENT "RATEBENCH_FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
gtest_discover_tests(procedure_test TEST_FILTER "Runner*" TEST_LIST procedure_sim_tests DISCOVERY_TIMEOUT 120
  PROPERTIES ENVIRONMENT "RATEBENCH_FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
ratebench_discovered_labels(procedure_unit_tests unit tsan)
ratebench_discovered_labels(procedure_sim_tests sim tsan)

# --- the command line: cli ---------------------------------------------------
# The contract: --help, --version, exit codes, log check, analyze, db, report.
add_test(NAME cli_test COMMAND ${CMAKE_COMMAND}
  -DRATEBENCH=$<TARGET_FILE:ratebench_cli> -DFIXTURES=${PROJECT_SOURCE_DIR}/fixtures
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_test -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)
set_tests_properties(cli_test PROPERTIES LABELS cli)
# analyze allan --format kalibr: the imu.yaml against the --json noise terms.
add_test(NAME kalibr_export COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/kalibr_export_test.py
  $<TARGET_FILE:ratebench_cli> ${PROJECT_SOURCE_DIR}/fixtures/logs/static-long-tactical.csv
  ${CMAKE_CURRENT_BINARY_DIR}/kalibr_export)
set_tests_properties(kalibr_export PROPERTIES LABELS cli)
# analyze gm per channel: drift on one axis, white noise alone on the others.
add_test(NAME gauss_markov_cli COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/gauss_markov_cli_test.py
  $<TARGET_FILE:ratebench_cli> ${CMAKE_CURRENT_BINARY_DIR}/gauss_markov_cli)
set_tests_properties(gauss_markov_cli PROPERTIES LABELS cli)
# `ratebench sim` and the inspection commands against it, in two processes.
add_test(NAME sim_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.sh $<TARGET_FILE:ratebench_cli>
  ${CMAKE_CURRENT_BINARY_DIR}/sim_cli_test ${PROJECT_SOURCE_DIR})
set_tests_properties(sim_cli PROPERTIES LABELS "cli;sim" TIMEOUT 600)
# Every standard procedure on the embedded simulated lab, through the CLI.
add_test(NAME standard_procedures COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/standard_procedures_test.sh
  $<TARGET_FILE:ratebench_cli> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/standard_procedures)
set_tests_properties(standard_procedures PROPERTIES LABELS "cli;sim;slow" TIMEOUT 1200)
# End-to-end accuracy: each standard procedure on the embedded simulated lab,
# its stored estimates against the lab's truth file (--truth-out), within
# bands from the noise (tests/sim_accuracy_test.py says which and why).
# Wall time at 100x, alone on 2 cores: rotation-bias (four headings) and
# allan-static (an hour of MEMS data) about 30 s each, the others under 10 s.
foreach(case rotation-bias leveling gyrocompass six-position 24-position rate-test allan-static)
  add_test(NAME sim_accuracy_${case} COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/sim_accuracy_test.py ${case}
    $<TARGET_FILE:ratebench_cli> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/sim_accuracy/${case})
  set_tests_properties(sim_accuracy_${case} PROPERTIES LABELS "cli;sim" TIMEOUT 600)
endforeach()
set_tests_properties(sim_accuracy_rotation-bias sim_accuracy_allan-static PROPERTIES LABELS "cli;sim;slow")

# Fail-safe motion: real `ratebench` processes on `ratebench sim` (Modbus
# TCP, Modbus RTU on a pty, ASCII), ended by signals, a closed pipe, SIGKILL.
add_executable(safety_test safety_test.cc)
target_link_libraries(safety_test PRIVATE ratebench::drivers ratebench::db ratebench::testutil GTest::gtest_main
  GTest::gmock)
ratebench_warnings(safety_test)
target_compile_definitions(safety_test PRIVATE RATEBENCH_BIN="$<TARGET_FILE:ratebench_cli>")
add_dependencies(safety_test ratebench_cli ratebench_pty_shim)
add_test(NAME safety COMMAND safety_test)
# The RTU table is on a pty: the shim is preloaded by name (see sim_lab_test).
set_tests_properties(safety PROPERTIES TIMEOUT 900 LABELS "cli;sim;slow"
  ENVIRONMENT "LD_PRELOAD=$<TARGET_FILE_NAME:ratebench_pty_shim>;RATEBENCH_LOCK_DIR=${CMAKE_CURRENT_BINARY_DIR}"
  ENVIRONMENT_MODIFICATION
  "LD_LIBRARY_PATH=path_list_prepend:$<TARGET_FILE_DIR:ratebench_pty_shim>;ASAN_OPTIONS=string_append::verify_asan_link_order=0")

# Docs that must follow the code: the module folders named in docs/architecture.md, and
# docs/cli.md generated from the command line (ratebench help-reference).
add_test(NAME architecture_doc COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/check_architecture_doc.cmake)
add_test(NAME cli_reference COMMAND ${CMAKE_COMMAND} -DRATEBENCH=$<TARGET_FILE:ratebench_cli>
  -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cli_reference.cmake)
set_tests_properties(architecture_doc PROPERTIES LABELS unit)
set_tests_properties(cli_reference PROPERTIES LABELS cli)

# --- the lab store on a real PostgreSQL server ---------------------------------
# One server for these tests (Debian's postgresql: initdb + pg_ctl on a fresh
# directory, a free port on 127.0.0.1, as nobody when run as root), started by
# the fixture's setup test and stopped by its cleanup test whatever the tests
# did; a guard process stops it too if ctest itself dies. Each test makes its
# own database; the mid-sync stop test starts a server of its own.
set(RATEBENCH_PG_DIR ${CMAKE_CURRENT_BINARY_DIR}/lab_pg)
add_test(NAME lab_pg_start COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/pg_server.sh start ${RATEBENCH_PG_DIR})
add_test(NAME lab_pg_stop COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/pg_server.sh stop ${RATEBENCH_PG_DIR})
set_tests_properties(lab_pg_start PROPERTIES FIXTURES_SETUP lab_pg LABELS "unit;pg")
set_tests_properties(lab_pg_stop PROPERTIES FIXTURES_CLEANUP lab_pg LABELS "unit;pg")
add_executable(lab_store_test lab_store_test.cc)
target_link_libraries(lab_store_test PRIVATE ratebench::testutil ratebench::testsim ratebench::db ratebench::procedures
  SQLite::SQLite3 PkgConfig::LIBPQ nlohmann_json::nlohmann_json GTest::gtest_main)
ratebench_warnings(lab_store_test)
target_compile_definitions(lab_store_test PRIVATE RATEBENCH_PG_DIR="${RATEBENCH_PG_DIR}"
  RATEBENCH_PG_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/tools/pg_server.sh" RATEBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RATEBENCH_BIN="$<TARGET_FILE:ratebench_cli>")
add_dependencies(lab_store_test ratebench_cli)
gtest_discover_tests(lab_store_test DISCOVERY_TIMEOUT 120 TEST_LIST lab_store_tests
  PROPERTIES FIXTURES_REQUIRED lab_pg ENVIRONMENT "RATEBENCH_FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
ratebench_discovered_labels(lab_store_tests "unit;pg")
