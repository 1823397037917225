# safed::verify_evt — the EVT engine: GEV maximum likelihood (Ceres), end-point bounds, exact
# KS tests, goodness of fit, calibration study (the confidence composition is
# common/confidence.h). Depends on safed::common, Ceres (gev_fit.cc only) and Boost.Math
# (header-only, .cc files only).
add_library(safed_verify_evt
  gev.cc
  gev_fit.cc
  endpoint_bound.cc
  ks.cc
  gof.cc
  calibration.cc
)
add_library(safed::verify_evt ALIAS safed_verify_evt)
target_include_directories(safed_verify_evt PUBLIC ${PROJECT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(safed_verify_evt
  PUBLIC safed::common
  PRIVATE Ceres::ceres Boost::headers Threads::Threads)
