# safed::verify — the certification pipeline's model-side checks: the CCM conditions and the
# samples of the five constants (the EVT engine, verify/evt, bounds them).
add_library(safed_verify
  ccm.cc
  samples.cc
)
add_library(safed::verify ALIAS safed_verify)
target_link_libraries(safed_verify PUBLIC safed::models safed::domain safed::controller safed::datasets)
find_package(Threads REQUIRED)
target_link_libraries(safed_verify PRIVATE Threads::Threads)

# safed::certify — the pipeline: samples -> EVT bounds -> verdict. Links the EVT engine
# (Ceres inside verify/evt/gev_fit.cc only).
add_library(safed_certify certify.cc)
add_library(safed::certify ALIAS safed_certify)
target_link_libraries(safed_certify PUBLIC safed::verify safed::verify_evt)

# safed::certificate_issue — from a certified summary to a signed certificate (what `safed
# certify` and `safed experiment` both do; verify/certificate_from_summary.h).
add_library(safed_certificate_issue certificate_from_summary.cc)
add_library(safed::certificate_issue ALIAS safed_certificate_issue)
target_link_libraries(safed_certificate_issue PUBLIC safed::certify safed::certificates)
