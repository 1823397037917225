# safed::controller — geodesics (Ipopt), the CCM min-norm feedback, the tracking tube.
# Lightweight: models, Eigen, Ipopt; never Ceres or libtorch. Ipopt is included in
# geodesic.cc only.
add_library(safed_controller
  geodesic.cc
  feedback.cc
  ccm_controller.cc
  tube.cc
  tube_shape.cc
  flat_tube.cc
)
add_library(safed::controller ALIAS safed_controller)
target_link_libraries(safed_controller PUBLIC safed::models PRIVATE PkgConfig::IPOPT)
