# safed::controller — geodesics (Ipopt), the CCM min-norm feedback, the tracking tube, the
# runtime tube monitor.
# Lightweight: models, Eigen, Ipopt; never Ceres or libtorch. Ipopt is included in
# geodesic.cc only.
add_library(safed_controller
  geodesic.cc
  feedback.cc
  ccm_controller.cc
  tube.cc
  tube_shape.cc
  flat_tube.cc
  tube_monitor.cc
)
add_library(safed::controller ALIAS safed_controller)
set_target_properties(safed_controller PROPERTIES EXPORT_NAME controller)
target_link_libraries(safed_controller PUBLIC safed::models PRIVATE PkgConfig::IPOPT)
