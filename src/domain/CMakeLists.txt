# safed::domain — the trusted domain D = D_x x D_u (boxes, unions of balls, KD-tree).
# Lightweight (common, Eigen, nanoflann): the planner links it.
add_library(safed_domain domain.cc)
add_library(safed::domain ALIAS safed_domain)
set_target_properties(safed_domain PROPERTIES EXPORT_NAME domain)
target_link_libraries(safed_domain PUBLIC safed::common PRIVATE nanoflann::nanoflann)
