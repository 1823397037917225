# safed::learn — training (issue 5): linear least squares and the constant CCM (Eigen, Ipopt),
# the networks f, w and the neural CCM (libtorch), the training driver and its configuration.
# Built only with SAFED_WITH_TORCH. libtorch is included in torch_train.cc only; Ipopt in
# ccm_sdp.cc only; no public header includes either.
add_library(safed_learn
  config.cc
  linear.cc
  ccm_sdp.cc
  planar_ccm.cc
  torch_train.cc
  train.cc
)
add_library(safed::learn ALIAS safed_learn)
target_link_libraries(safed_learn
  PUBLIC safed::models safed::domain safed::datasets safed::verify
  PRIVATE PkgConfig::IPOPT ${TORCH_LIBRARIES})
