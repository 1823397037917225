# safed::common — errors, RNG, file and CSV I/O, hashing, progress, the strict JSON parser and
# reader. Depends on std, Eigen, nlohmann_json and libsodium (SHA-256) only.
add_library(safed_common
  error.cc
  file_io.cc
  csv.cc
  sha256.cc
  progress.cc
  confidence.cc
  strict_parse.cc
  strict_json.cc
)
add_library(safed::common ALIAS safed_common)
set_target_properties(safed_common PROPERTIES EXPORT_NAME common)
# Installed headers live under include/safed/<module>/ and include each other as
# "<module>/x.h": both include and include/safed are on the consumer's path.
target_include_directories(safed_common PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/safed>)
target_link_libraries(safed_common
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SODIUM)
