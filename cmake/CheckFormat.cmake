# cmake -DSOURCE_DIR=... -DCLANG_FORMAT=... [-DFIX=ON] -P CheckFormat.cmake
cmake_minimum_required(VERSION 3.25)
# Fails when any C or C++ source differs from what .clang-format makes of it;
# with FIX=ON (scripts/format.sh) formats them in place instead. Every
# top-level folder is covered, so a new module is checked from its first
# file; left out are build trees (build*/), the version control folder and
# the test data that must stay as it is (tests/data).
set(files "")
file(GLOB tops RELATIVE ${SOURCE_DIR} ${SOURCE_DIR}/*)
foreach(top IN LISTS tops)
  if(NOT IS_DIRECTORY ${SOURCE_DIR}/${top} OR top MATCHES "^(build|\\.)")
    continue()
  endif()
  file(GLOB_RECURSE found ${SOURCE_DIR}/${top}/*.h ${SOURCE_DIR}/${top}/*.cc ${SOURCE_DIR}/${top}/*.c)
  list(APPEND files ${found})
endforeach()
list(FILTER files EXCLUDE REGEX "^${SOURCE_DIR}/tests/data/")
list(LENGTH files n)
if(n EQUAL 0)
  message(FATAL_ERROR "format: no sources found under ${SOURCE_DIR}")
endif()
if(FIX)
  execute_process(COMMAND ${CLANG_FORMAT} -i ${files} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "clang-format failed (${rc})")
  endif()
  message(STATUS "format: ${n} files formatted")
  return()
endif()
execute_process(COMMAND ${CLANG_FORMAT} --dry-run -Werror ${files}
  RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "clang-format: these files need formatting (run scripts/format.sh):\n${err}")
endif()
message(STATUS "format: ${n} files ok")
