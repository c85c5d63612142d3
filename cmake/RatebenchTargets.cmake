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

function(ratebench_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    -Wnon-virtual-dtor -Wconversion -Wno-sign-conversion)
  # GCC 12 reports std::string concatenation as an overlapping memcpy (GCC bug
  # 105329, a false positive fixed in later releases).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  if(RATEBENCH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

if(RATEBENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# ratebench_module(NAME SOURCES...) -> static library ratebench_NAME with the
# alias ratebench::NAME and public headers in include/.
# A module without sources yet (headers only) is an INTERFACE library.
function(ratebench_module name)
  if(ARGN)
    add_library(ratebench_${name} STATIC ${ARGN})
    target_include_directories(ratebench_${name} PUBLIC
      $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
    ratebench_warnings(ratebench_${name})
  else()
    add_library(ratebench_${name} INTERFACE)
    target_include_directories(ratebench_${name} INTERFACE
      $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  endif()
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

# ratebench_test(NAME SOURCES... [LIBS ...]) -> one gtest executable registered
# with ctest test by test.
function(ratebench_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ratebench::testutil ${T_LIBS} GTest::gtest_main GTest::gmock)
  ratebench_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "RATEBENCH_FIXTURES=${PROJECT_SOURCE_DIR}/fixtures")
endfunction()
