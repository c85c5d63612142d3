# bench: the ratebench command, the composition root.

# The version comes from git at build time (not only at configure time), so a
# rebuilt binary never reports a stale commit.
add_custom_target(ratebench_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/version.cc
          -DFALLBACK=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/GitVersion.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/version.cc
  COMMENT "ratebench version from git")

add_executable(ratebench_cli
  src/main.cc
  src/app.cc
  src/analysis_input.cc
  src/cmd_analyze.cc
  src/cmd_db.cc
  src/cmd_report.cc
  src/cmd_log.cc
  src/cmd_sim.cc
  src/cmd_run.cc
  src/cmd_instruments.cc
  src/cli_reference.cc
  src/signals.cc
  ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
add_dependencies(ratebench_cli ratebench_version)
set_target_properties(ratebench_cli PROPERTIES OUTPUT_NAME ratebench)
target_link_libraries(ratebench_cli PRIVATE
  ratebench::core ratebench::log ratebench::config ratebench::estimation ratebench::drivers ratebench::drivers_sim
  ratebench::db ratebench::procedures
  CLI11::CLI11 nlohmann_json::nlohmann_json)
ratebench_warnings(ratebench_cli)
