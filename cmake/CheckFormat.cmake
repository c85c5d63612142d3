# cmake -DSOURCE_DIR=... -DCLANG_FORMAT=... -P CheckFormat.cmake
cmake_minimum_required(VERSION 3.25)
# Fails when any C++ source differs from what .clang-format makes of it.
set(files "")
foreach(dir core log estimation drivers db procedures bench tests benchmarks)
  file(GLOB_RECURSE found ${SOURCE_DIR}/${dir}/*.h ${SOURCE_DIR}/${dir}/*.cc)
  list(APPEND files ${found})
endforeach()
list(FILTER files EXCLUDE REGEX "/tests/data/")
execute_process(COMMAND ${CLANG_FORMAT} --dry-run -Werror ${files}
  RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "clang-format: these files need formatting (run scripts/format.sh):\n${err}")
endif()
message(STATUS "format: ok")
