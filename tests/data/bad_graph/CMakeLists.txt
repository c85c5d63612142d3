# Deliberately wrong: estimation links db. Configuring this must fail in
# ratebench_check_module_graph (test module_graph_rejects_violation).
cmake_minimum_required(VERSION 3.25)
project(bad_graph LANGUAGES NONE)
include(${RATEBENCH_CMAKE_DIR}/RatebenchTargets.cmake)
add_library(ratebench_db INTERFACE)
add_library(ratebench::db ALIAS ratebench_db)
add_library(ratebench_estimation INTERFACE)
target_link_libraries(ratebench_estimation INTERFACE ratebench::db)
ratebench_check_module_graph()
