# procedures: procedure format, validation, dry run, runner, reports.
# The reports' charts: Debian's dygraphs, compiled in (src/web_assets.h).
set(RATEBENCH_DYGRAPHS_DIR /usr/share/javascript/dygraphs CACHE PATH "dygraphs (Debian: libjs-dygraphs)")
set(dygraph_js ${RATEBENCH_DYGRAPHS_DIR}/dygraph.min.js)
set(dygraph_css ${RATEBENCH_DYGRAPHS_DIR}/dygraph.min.css)
if(NOT EXISTS ${dygraph_js} OR NOT EXISTS ${dygraph_css})
  message(FATAL_ERROR "${dygraph_js} not found: install libjs-dygraphs (scripts/install-deps.sh does)")
endif()
set(web_assets ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cc)
add_custom_command(OUTPUT ${web_assets}
  COMMAND ${CMAKE_COMMAND} -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake ${web_assets} ratebench::procedures
          kDygraphJs ${dygraph_js} kDygraphCss ${dygraph_css}
  DEPENDS ${dygraph_js} ${dygraph_css} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
  COMMENT "Embedding dygraphs for the HTML reports" VERBATIM)
ratebench_module(procedures src/method_outputs.cc src/procedure.cc src/repeatability.cc src/runner.cc ${web_assets})
target_link_libraries(ratebench_procedures PUBLIC ratebench::core ratebench::log ratebench::config ratebench::estimation
  ratebench::drivers ratebench::db PRIVATE nlohmann_json::nlohmann_json)
