# safed::reports — self-contained HTML reports with inline SVG, rendered from results JSON.
# No solver dependencies.
add_library(safed_reports svg.cc certification_report.cc experiment_report.cc)
add_library(safed::reports ALIAS safed_reports)
target_include_directories(safed_reports PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(safed_reports PUBLIC nlohmann_json::nlohmann_json)
