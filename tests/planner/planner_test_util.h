// GoogleTest helpers for the planner tests, over the synthetic certified models.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/planner/synthetic_models.h"

namespace safed::testing {

// A folder unique to the running test (ctest runs tests in parallel), created empty.
inline std::string PlannerTestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string dir =
      ::testing::TempDir() + "/safed_planner_" + info->test_suite_name() + "_" + info->name();
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace safed::testing
