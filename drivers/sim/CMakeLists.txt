# drivers_sim: the simulated lab, beside the real drivers: one truth model
# behind every simulated instrument.
ratebench_module(drivers_sim src/endpoint.cc src/faults.cc src/modbus_server.cc src/scenarios.cc src/sim_ascii_table.cc
  src/sim_lab.cc src/sim_modbus_table.cc src/sim_truth_file.cc src/table_kinematics.cc src/truth.cc)
target_include_directories(ratebench_drivers_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ratebench_drivers_sim PUBLIC ratebench::core ratebench::drivers
  PRIVATE ratebench::config PkgConfig::MODBUS Threads::Threads FastFloat::fast_float nlohmann_json::nlohmann_json util)
