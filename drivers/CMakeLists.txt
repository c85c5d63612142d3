# drivers: instrument interfaces and their real protocol implementations.
ratebench_module(drivers)
target_link_libraries(ratebench_drivers INTERFACE ratebench::core)

add_subdirectory(sim)
