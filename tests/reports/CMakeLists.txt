# The certification report in headless Chromium: screenshot and PNG checks.
# Needs Debian's chromium (scripts/setup); fails, saying so, without it. The structure test
# (test_reports, no browser) is declared in tests/CMakeLists.txt.
find_package(ZLIB REQUIRED)
add_executable(test_report_render test_report_render.cc)
target_link_libraries(test_report_render PRIVATE safed::reports ZLIB::ZLIB GTest::gtest_main)
gtest_discover_tests(test_report_render DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS chromium)
