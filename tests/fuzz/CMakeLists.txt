# libFuzzer targets (cmake --preset fuzz: clang, ASan + UBSan). Each links the
# module it fuzzes, compiled with coverage for the fuzzer; scripts/fuzz.sh
# builds them and runs each for a bounded time (ctest: fuzz_decoders).
add_custom_target(ratebench_fuzzers)
function(ratebench_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  ratebench_warnings(${name})
  add_dependencies(ratebench_fuzzers ${name})
endfunction()

ratebench_fuzzer(fuzz_imu_frames ratebench::drivers)
ratebench_fuzzer(fuzz_csv_log ratebench::log)
ratebench_fuzzer(fuzz_level_lines ratebench::drivers)
