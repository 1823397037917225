# safed::learn — training: linear least squares and the constant CCM (Eigen, Ipopt),
# the bounded-gain CCM (SDPA), the networks f, w and the neural CCM (libtorch), the training
# driver and its configuration. Built only with SAFED_WITH_TORCH. libtorch is included in
# torch_train.cc only; Ipopt in ccm_sdp.cc only; SDPA in gain_sdp.cc only; no public header
# includes any of them.
#
# SDPA (Debian libsdpa-dev) ships only a static libsdpa.a. Its own undefined symbols are
# dmumps_c (sequential MUMPS), BLAS/LAPACK routines and pthreads; the shared libdmumps_seq
# brings the rest of MUMPS (mumps_common_seq, PORD, Scotch, gfortran) as its own dependencies,
# and is the same library Ipopt loads, so the process holds one MUMPS.
# (/usr/share/sdpa/make.inc lists the equivalent fully static line.)
find_path(SDPA_INCLUDE_DIR sdpa_call.h REQUIRED)
find_library(SDPA_LIBRARY NAMES libsdpa.a sdpa REQUIRED)
find_library(SDPA_DMUMPS_LIBRARY NAMES dmumps_seq REQUIRED)
find_library(SDPA_LAPACK_LIBRARY NAMES lapack REQUIRED)
find_library(SDPA_BLAS_LIBRARY NAMES blas REQUIRED)
set(SAFED_SDPA_LIBRARIES
  ${SDPA_LIBRARY} ${SDPA_DMUMPS_LIBRARY} ${SDPA_LAPACK_LIBRARY} ${SDPA_BLAS_LIBRARY})
find_package(Threads REQUIRED)

add_library(safed_learn
  config.cc
  linear.cc
  ccm_sdp.cc
  gain_sdp.cc
  gain_ccm.cc
  flat_gain.cc
  planar_ccm.cc
  torch_train.cc
  train.cc
)
add_library(safed::learn ALIAS safed_learn)
target_link_libraries(safed_learn
  PUBLIC safed::models safed::domain safed::datasets safed::verify
  PRIVATE PkgConfig::IPOPT ${TORCH_LIBRARIES} ${SAFED_SDPA_LIBRARIES} Threads::Threads
          ${CMAKE_DL_LIBS})
target_include_directories(safed_learn SYSTEM PRIVATE ${SDPA_INCLUDE_DIR})
