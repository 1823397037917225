# safed::physics — the physics of the known models, shared by the stand-ins (datasets) and the
# known-model dynamics (models). Depends on Eigen only.
add_library(safed_physics quadrotor.cc)
add_library(safed::physics ALIAS safed_physics)
set_target_properties(safed_physics PROPERTIES EXPORT_NAME physics)
target_include_directories(safed_physics PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/safed>)
target_link_libraries(safed_physics PUBLIC Eigen3::Eigen)
