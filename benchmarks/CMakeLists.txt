# Benchmarks: figures, not assertions (run: build/<preset>/benchmarks/ratebench_benchmarks).
add_executable(ratebench_benchmarks csv_log_benchmark.cc)
target_link_libraries(ratebench_benchmarks PRIVATE ratebench::log benchmark::benchmark benchmark::benchmark_main)
ratebench_warnings(ratebench_benchmarks)
