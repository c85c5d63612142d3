# Renders HTML repeatability reports in headless Chromium and checks what
# they show: the title, the estimates first, the per-label static tables,
# every chart drawn (dygraphs marks each it drew), the method.
if(NOT CHROMIUM)
  message(FATAL_ERROR "chromium not found: scripts/install-deps.sh installs it")
endif()
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
execute_process(COMMAND ${MAKE_TRIALS} ${WORK}/r.sqlite SN-HTML 6 120 20 --align RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "make_trials failed: ${rc}")
endif()
execute_process(COMMAND ${RATEBENCH} report repeatability --db ${WORK}/r.sqlite --imu SN-HTML --skip 5
                        --format html -o ${WORK}/r.html RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "report failed (${rc}): ${err}")
endif()
execute_process(COMMAND ${MAKE_TRIALS} ${WORK}/r.sqlite SN-ROT 5 60 20 --rotation RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "make_trials --rotation failed: ${rc}")
endif()
execute_process(COMMAND ${RATEBENCH} report repeatability --db ${WORK}/r.sqlite --imu SN-ROT
                        --format html -o ${WORK}/rot.html RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "report failed (${rc}): ${err}")
endif()
set(flags --headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking
          --disable-component-update --disable-sync --user-data-dir=${WORK}/profile)

# dom(FILE): the page as Chromium leaves it after its scripts ran; every
# chart must have drawn, and there must be at least MIN_CHARTS.
function(render file min_charts)
  execute_process(COMMAND ${CHROMIUM} ${flags} --dump-dom file://${file}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE dom ERROR_QUIET TIMEOUT 120)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "chromium --dump-dom ${file} failed: ${rc}")
  endif()
  string(REGEX MATCHALL "class=\"chart\"" charts "${dom}")
  string(REGEX MATCHALL "data-drawn=\"[1-9][0-9]*\"" drawn "${dom}")
  string(REGEX MATCHALL "<canvas" canvases "${dom}")
  list(LENGTH charts n_charts)
  list(LENGTH drawn n_drawn)
  list(LENGTH canvases n_canvas)
  if(n_charts LESS min_charts OR NOT n_drawn EQUAL n_charts OR n_canvas LESS n_charts)
    message(FATAL_ERROR "${file}: ${n_charts} charts (want >= ${min_charts}), ${n_drawn} drawn, ${n_canvas} canvases")
  endif()
  message(STATUS "${file}: ${n_charts} charts, all drawn")
  set(dom "${dom}" PARENT_SCOPE)
endfunction()
function(shows)
  foreach(want IN LISTS ARGN)
    string(FIND "${dom}" "${want}" at)
    if(at EQUAL -1)
      message(FATAL_ERROR "the rendered report does not show '${want}'")
    endif()
  endforeach()
endfunction()

# Stationary trials with alignments: one unlabelled static segment each.
render(${WORK}/r.html 11)
shows("Turn-on repeatability of IMU SN-HTML" "6 trials" "id=\"channels\"" "gx per turn-on"
      "az per turn-on" "Gyro Allan deviation" "Accelerometer Allan deviation" "align.yaw_deg per turn-on"
      "Alignment convergence" "Turn-on repeatability: sample standard deviation" "Static data: whole trial")
# The turn-on procedure's trials: estimates first, then each record's static data.
render(${WORK}/rot.html 20)
shows("id=\"measurements\"" "rotation.gyro_bias_x per turn-on" "rotation.azimuth per turn-on"
      "Static data: record 'before'" "Static data: record 'after'" "trend left out")
string(FIND "${dom}" "Estimates" at_estimates)
string(FIND "${dom}" "Static data" at_static)
if(at_estimates EQUAL -1 OR NOT at_estimates LESS at_static)
  message(FATAL_ERROR "the estimates do not come first")
endif()
execute_process(COMMAND ${CHROMIUM} ${flags} --window-size=1400,3000 --screenshot=${WORK}/rot.png file://${WORK}/rot.html
                RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET TIMEOUT 120)
file(SIZE ${WORK}/rot.png png_size)
if(NOT rc EQUAL 0 OR png_size LESS 20000)
  message(FATAL_ERROR "screenshot failed (${rc}, ${png_size} bytes)")
endif()
message(STATUS "screenshot ${png_size} bytes")
