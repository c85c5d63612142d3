# estimation: pure numerics on samples. No I/O, no driver or database
# headers; links Eigen, Ceres, the header-only Boost (Math's distributions)
# and the pure ratebench::core only (checked by
# ratebench_check_module_graph and the module_includes test).
ratebench_module(estimation
  src/allan.cc
  src/chebyshev.cc
  src/coarse_alignment.cc
  src/fine_alignment.cc
  src/gauss_markov.cc
  src/multiposition.cc
  src/positions.cc
  src/noise_terms.cc
  src/rate_test.cc
  src/rotation_method.cc
  src/segments.cc
  src/static_detection.cc
  src/statistics.cc
)
find_package(Boost 1.74 REQUIRED)
target_link_libraries(ratebench_estimation PUBLIC ratebench::core Eigen3::Eigen Ceres::ceres Boost::headers)
