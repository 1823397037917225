# Certificates: two libraries.
#
# safed::gate -- everything needed to READ and CHECK a certificate: RFC 8785 canonical JSON,
# DSSE/Ed25519 verification, public keys, the certificate schema and
# the validity gate. Planners and controllers link it; it depends on safed::common,
# nlohmann_json and libsodium only (no Ceres, no libtorch, nothing from verify/).
add_library(safed_gate
  canonical_json.cc
  dsse.cc
  keys.cc
  rfc3339.cc
  certificate.cc
  ledger.cc
  gate.cc
)
add_library(safed::gate ALIAS safed_gate)
set_target_properties(safed_gate PROPERTIES EXPORT_NAME gate)
target_include_directories(safed_gate PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(safed_gate
  PUBLIC safed::common nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SODIUM)

# safed::certificates -- ISSUING: secret keys, signing, certificate issue. Kept apart so that
# the gate contains no secret-key code.
add_library(safed_certificates
  signing.cc
)
add_library(safed::certificates ALIAS safed_certificates)
target_link_libraries(safed_certificates
  PUBLIC safed::gate
  PRIVATE PkgConfig::SODIUM)
