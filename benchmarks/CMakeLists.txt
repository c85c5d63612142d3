# Benchmarks: figures, not assertions (run: build/release/benchmarks/ratebench_benchmarks).
# The asan preset compiles them too, so CI keeps them building; it never runs them.
# The store benchmarks' simulated trials come from ratebench::testsim
# (tests/util), which is built with or without the test suite.
# The lab-store benchmarks need a PostgreSQL server: RATEBENCH_PG_URI (skipped without).
add_executable(ratebench_benchmarks csv_log_benchmark.cc estimation_benchmark.cc imu_frames_benchmark.cc
  store_benchmark.cc lab_store_benchmark.cc)
target_link_libraries(ratebench_benchmarks PRIVATE ratebench::log ratebench::estimation ratebench::drivers
  ratebench::drivers_sim ratebench::procedures ratebench::testsim benchmark::benchmark benchmark::benchmark_main
  PkgConfig::LIBPQ)
target_compile_definitions(ratebench_benchmarks PRIVATE RATEBENCH_BIN="$<TARGET_FILE:ratebench_cli>")
ratebench_warnings(ratebench_benchmarks)

# A one-hour, 400 Hz, six-channel log for measuring `ratebench analyze`'s
# peak resident size (see docs/estimation.md): make_big_log OUT.csv
add_executable(make_big_log make_big_log.cc)
target_link_libraries(make_big_log PRIVATE ratebench::log ratebench::drivers_sim)
ratebench_warnings(make_big_log)
