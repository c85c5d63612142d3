# drivers: instrument interfaces and their real protocol implementations.
ratebench_module(drivers src/imu_frames.cc)
target_link_libraries(ratebench_drivers PUBLIC ratebench::core)

add_subdirectory(sim)
