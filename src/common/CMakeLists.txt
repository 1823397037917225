# safed::common — errors, RNG, file and CSV I/O, hashing, progress. Depends on std, Eigen,
# nlohmann_json and libsodium (SHA-256) only.
add_library(safed_common
  error.cc
  file_io.cc
  csv.cc
  sha256.cc
  progress.cc
)
add_library(safed::common ALIAS safed_common)
target_include_directories(safed_common PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(safed_common
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::SODIUM)
