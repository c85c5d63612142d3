# Benchmarks: figures, not assertions (run: build/release/benchmarks/ratebench_benchmarks).
add_executable(ratebench_benchmarks csv_log_benchmark.cc estimation_benchmark.cc imu_frames_benchmark.cc)
target_link_libraries(ratebench_benchmarks PRIVATE ratebench::log ratebench::estimation ratebench::drivers ratebench::drivers_sim
  benchmark::benchmark benchmark::benchmark_main)
ratebench_warnings(ratebench_benchmarks)
if(TARGET ratebench_testsim)
  target_sources(ratebench_benchmarks PRIVATE store_benchmark.cc)
  target_link_libraries(ratebench_benchmarks PRIVATE ratebench::procedures ratebench_testsim)
endif()

# A one-hour, 400 Hz, six-channel log for measuring `ratebench analyze`'s
# peak resident size (see docs/estimation.md): make_big_log OUT.csv
add_executable(make_big_log make_big_log.cc)
target_link_libraries(make_big_log PRIVATE ratebench::log ratebench::drivers_sim)
ratebench_warnings(make_big_log)
