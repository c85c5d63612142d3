# log: the canonical CSV log reader and writer (the contract in docs/contracts.md).
ratebench_module(log src/csv_log.cc)
target_link_libraries(ratebench_log PUBLIC ratebench::core PRIVATE FastFloat::fast_float)
