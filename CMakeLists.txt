cmake_minimum_required(VERSION 3.18)
project(safed VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the statistics and simulators are numerically heavy.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Position-independent code everywhere: the Python module (python/) links the static libraries
# into a shared object.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
option(SAFED_WERROR "Treat warnings as errors" OFF)
if(SAFED_WERROR)
  add_compile_options(-Werror)
endif()

# ---- dependencies: all from Debian packages (scripts/setup installs them) -------------------
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nanoflann REQUIRED)
find_package(Ceres REQUIRED)            # brings SuiteSparse, glog, gflags
find_package(Boost 1.74 REQUIRED)       # Boost.Math is header-only
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)

# libtorch: training code only (src/learn), nothing else may include it.
find_package(Torch QUIET)
option(SAFED_WITH_TORCH "Build the libtorch training code" ${Torch_FOUND})
if(SAFED_WITH_TORCH AND NOT Torch_FOUND)
  message(FATAL_ERROR "SAFED_WITH_TORCH=ON but libtorch (Debian: libtorch-dev) was not found")
endif()
message(STATUS "safed: SAFED_WITH_TORCH=${SAFED_WITH_TORCH}")

include(GNUInstallDirs)
configure_file(cmake/version.h.in ${PROJECT_BINARY_DIR}/include/safed/version.h @ONLY)

# ---- modules (dependencies point one way: common <- datasets <- ... <- cli) ------------------
add_subdirectory(src/common)
add_subdirectory(src/physics)
add_subdirectory(certificates)
add_subdirectory(src/system)
add_subdirectory(datasets)
add_subdirectory(verify/evt)
add_subdirectory(src/domain)
add_subdirectory(src/models)
add_subdirectory(src/controller)
add_subdirectory(src/planner)
add_subdirectory(src/execute)
if(SAFED_WITH_TORCH)
  add_subdirectory(src/learn)
endif()
add_subdirectory(verify)
add_subdirectory(reports)
add_subdirectory(src/experiment)
add_subdirectory(src/cli)
add_subdirectory(python)

# ---- the installed CMake package: the libraries that consume certificates --------------------
# `cmake --install build --prefix P` gives find_package(safed CONFIG COMPONENTS gate planner
# controller) with headers under P/include/safed (cmake/safedConfig.cmake.in).
include(CMakePackageConfigHelpers)
set(SAFED_PACKAGE_TARGETS safed_common safed_physics safed_system safed_gate safed_models
    safed_domain safed_controller safed_planner)
install(TARGETS ${SAFED_PACKAGE_TARGETS} EXPORT safedTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(dir common physics system models domain controller planner)
  file(GLOB _headers "${PROJECT_SOURCE_DIR}/src/${dir}/*.h")
  install(FILES ${_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/safed/${dir})
endforeach()
foreach(h canonical_json certificate dsse gate keys ledger rfc3339)  # not signing.h
  install(FILES ${PROJECT_SOURCE_DIR}/certificates/${h}.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/safed/certificates)
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/include/safed/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/safed)
install(EXPORT safedTargets NAMESPACE safed:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/safed)
configure_package_config_file(cmake/safedConfig.cmake.in ${PROJECT_BINARY_DIR}/safedConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/safed)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/safedConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/safedConfig.cmake ${PROJECT_BINARY_DIR}/safedConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/safed)

# ---- tests and benchmarks -------------------------------------------------------------------
include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
