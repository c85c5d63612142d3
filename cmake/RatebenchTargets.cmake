# Helpers shared by every module's CMakeLists.txt.

# The allowed direct dependencies between ratebench's own targets. Anything a
# module links that is not listed here fails configuration. The picture is in
# docs/architecture.md; keep the two in step.
set(RATEBENCH_ALLOWED_core "")
set(RATEBENCH_ALLOWED_log "core")
set(RATEBENCH_ALLOWED_config "core")
set(RATEBENCH_ALLOWED_estimation "core")
set(RATEBENCH_ALLOWED_drivers "core;config")
set(RATEBENCH_ALLOWED_drivers_sim "core;config;drivers")
set(RATEBENCH_ALLOWED_db "core;log")
set(RATEBENCH_ALLOWED_procedures "core;log;config;estimation;drivers;db")
set(RATEBENCH_ALLOWED_ratebench_cli "core;log;config;estimation;drivers;drivers_sim;db;procedures")
set(RATEBENCH_MODULES core log config estimation drivers drivers_sim db procedures ratebench_cli)
# Third-party libraries estimation may link: it is pure numerics.
set(RATEBENCH_ESTIMATION_EXTERNAL "Eigen3::Eigen;Ceres::ceres;Boost::headers")

# The same warnings for every target the project compiles: the modules, the
# CLI, the tests and their libraries, the tools, the benchmarks and the fuzz
# targets. C++-only flags are kept off C sources (the pty shim).
function(ratebench_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor> -Wconversion -Wno-sign-conversion)
  # GCC 12 reports std::string concatenation as an overlapping memcpy (GCC bug
  # 105329, a false positive fixed in later releases).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(RATEBENCH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# Sanitizers: AddressSanitizer with UndefinedBehaviorSanitizer (the asan
# preset), ThreadSanitizer (the tsan preset), or, with clang, ASan and UBSan
# with libFuzzer's coverage (the fuzz preset; only the fuzz targets link
# libFuzzer itself). One at a time: TSan does not combine with ASan.
if((RATEBENCH_SANITIZE AND (RATEBENCH_TSAN OR RATEBENCH_FUZZ)) OR (RATEBENCH_TSAN AND RATEBENCH_FUZZ))
  message(FATAL_ERROR "RATEBENCH_SANITIZE, RATEBENCH_TSAN and RATEBENCH_FUZZ are exclusive: one build tree each")
endif()
if(RATEBENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(RATEBENCH_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(RATEBENCH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RATEBENCH_FUZZ needs clang (libFuzzer): cmake --preset fuzz")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# A sanitizer build is a test build: its asserts stay on. CMake's
# RelWithDebInfo and Release add -DNDEBUG, so the presets override those flags;
# a build that still defines NDEBUG stops here.
if(RATEBENCH_SANITIZE OR RATEBENCH_TSAN OR RATEBENCH_FUZZ)
  string(TOUPPER "${CMAKE_BUILD_TYPE}" _rb_config)
  foreach(_rb_flags CMAKE_CXX_FLAGS CMAKE_CXX_FLAGS_${_rb_config} CMAKE_C_FLAGS CMAKE_C_FLAGS_${_rb_config})
    if("${${_rb_flags}}" MATCHES "NDEBUG")
      message(FATAL_ERROR "${_rb_flags} (${${_rb_flags}}) defines NDEBUG: a sanitizer build keeps its asserts")
    endif()
  endforeach()
  add_compile_definitions(RATEBENCH_ASSERTS_REQUIRED)
endif()

# ratebench_module(NAME SOURCES...) -> static library ratebench_NAME with the
# alias ratebench::NAME and public headers in include/.
function(ratebench_module name)
  add_library(ratebench_${name} STATIC ${ARGN})
  target_include_directories(ratebench_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  ratebench_warnings(ratebench_${name})
  add_library(ratebench::${name} ALIAS ratebench_${name})
endfunction()

function(ratebench_check_module_graph)
  foreach(module IN LISTS RATEBENCH_MODULES)
    if(TARGET ratebench_${module})
      set(target ratebench_${module})
    else()
      set(target ${module})
    endif()
    get_target_property(type ${target} TYPE)
    if(type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(libs ${target} INTERFACE_LINK_LIBRARIES)
    else()
      get_target_property(libs ${target} LINK_LIBRARIES)
    endif()
    if(NOT libs)
      set(libs "")
    endif()
    foreach(lib IN LISTS libs)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" lib "${lib}")
      if(lib MATCHES "^ratebench::(.+)$")
        set(dep ${CMAKE_MATCH_1})
        if(NOT dep IN_LIST RATEBENCH_ALLOWED_${module})
          message(FATAL_ERROR "module graph: ${module} must not depend on ${dep} "
            "(allowed: ${RATEBENCH_ALLOWED_${module}}); see docs/architecture.md")
        endif()
      elseif(module STREQUAL "estimation" AND NOT lib IN_LIST RATEBENCH_ESTIMATION_EXTERNAL)
        message(FATAL_ERROR "module graph: estimation links only Eigen, Ceres and Boost headers "
          "(and ratebench::core), not ${lib}")
      endif()
    endforeach()
  endforeach()
endfunction()

# ratebench_discovered_labels(LIST_VAR LABELS...): gives the tests that
# gtest_discover_tests listed in LIST_VAR (its TEST_LIST) their labels.
# gtest_discover_tests flattens a property's list value (LABELS "a;b" would
# become LABELS a and a stray property b), so the labels are set by a script
# ctest reads after the discovered tests.
function(ratebench_discovered_labels list_var)
  set(script ${CMAKE_CURRENT_BINARY_DIR}/${list_var}_labels.cmake)
  file(WRITE ${script} "if(${list_var})\n  set_tests_properties(\${${list_var}} PROPERTIES LABELS \"${ARGN}\")\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${script})
endfunction()

# ratebench_test(NAME SOURCES... [LIBS ...] [LABELS ...] [RUN_SERIAL]) -> one
# gtest executable registered with ctest test by test, each test carrying the
# labels (unit, sim, ...; see tests/CMakeLists.txt).
function(ratebench_test name)
  cmake_parse_arguments(T "RUN_SERIAL" "" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_LABELS)
    message(FATAL_ERROR "ratebench_test(${name}): give its LABELS")
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ratebench::testutil ${T_LIBS} GTest::gtest_main GTest::gmock)
  ratebench_warnings(${name})
  set(props ENVIRONMENT "RATEBENCH_FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
  if(T_RUN_SERIAL)
    list(APPEND props RUN_SERIAL TRUE)
  endif()
  # NO_PRETTY_VALUES: unnamed parameters are numbered (their printed values may coincide).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 NO_PRETTY_VALUES TEST_LIST ${name}_tests PROPERTIES ${props})
  ratebench_discovered_labels(${name}_tests ${T_LABELS})
endfunction()
