# drivers: instrument interfaces and their real protocol implementations.
ratebench_module(drivers src/imu_frames.cc src/level_protocols.cc)
target_link_libraries(ratebench_drivers PUBLIC ratebench::core)

add_subdirectory(sim)
