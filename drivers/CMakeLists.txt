# drivers: instrument interfaces and their real protocol implementations.
ratebench_module(drivers src/ascii_table.cc src/imu_frames.cc src/level_protocols.cc src/limits.cc src/modbus_table.cc)
target_link_libraries(ratebench_drivers PUBLIC ratebench::core PRIVATE PkgConfig::MODBUS)

add_subdirectory(sim)
