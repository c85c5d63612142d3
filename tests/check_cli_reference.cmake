# cmake -DRATEBENCH=... -DSOURCE_DIR=... -P check_cli_reference.cmake
cmake_minimum_required(VERSION 3.25)
# Fails when docs/cli.md is not what `ratebench help-reference` writes from
# the command line's own definitions, so no command or flag goes undocumented.
execute_process(COMMAND ${RATEBENCH} help-reference OUTPUT_VARIABLE generated RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "ratebench help-reference failed (${rc})")
endif()
set(doc ${SOURCE_DIR}/docs/cli.md)
if(NOT EXISTS ${doc})
  message(FATAL_ERROR "${doc} is missing: run `ratebench help-reference -o docs/cli.md`")
endif()
file(READ ${doc} committed)
if(NOT generated STREQUAL committed)
  message(FATAL_ERROR "docs/cli.md is out of date with the command line: run "
    "`ratebench help-reference -o docs/cli.md` from the source folder and commit it")
endif()
message(STATUS "docs/cli.md matches the command line")
