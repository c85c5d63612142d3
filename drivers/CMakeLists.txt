# drivers: instrument interfaces and their real protocol implementations.
ratebench_module(drivers src/ascii_table.cc src/bench_file.cc src/factory.cc src/imu_frames.cc src/level_protocols.cc
  src/limits.cc src/modbus_link.cc src/modbus_table.cc src/noise_figures.cc src/power_relay.cc src/stream.cc
  src/stream_instruments.cc)
# The one owner of table motion: limits, lock, watchdog, stop on every exit.
target_sources(ratebench_drivers PRIVATE src/motion_supervisor.cc)
target_link_libraries(ratebench_drivers PUBLIC ratebench::core ratebench::config PRIVATE PkgConfig::MODBUS PkgConfig::SERIALPORT)

add_subdirectory(sim)
