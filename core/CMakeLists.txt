# core: sample types, units, clocks, errors, earth model and attitude
# conventions. Pure: no file, device or database I/O, so every module,
# estimation included, may build on it.
ratebench_module(core src/clock.cc src/earth.cc src/large_array.cc)
target_link_libraries(ratebench_core PUBLIC Eigen3::Eigen)
