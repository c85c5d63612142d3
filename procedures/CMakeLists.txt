# procedures: procedure format, validation, dry run, runner, reports.
ratebench_module(procedures src/procedure.cc src/repeatability.cc src/runner.cc)
target_link_libraries(ratebench_procedures PUBLIC ratebench::core ratebench::log ratebench::config ratebench::estimation
  ratebench::drivers ratebench::db PRIVATE nlohmann_json::nlohmann_json)
