// Running the built `safed` binary (path in the SAFED_BIN macro) from tests, as a user would.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "common/file_io.h"

namespace safed::testing {

struct CliResult {
  int exit_code;
  std::string out;
  std::string err;
};

// A path unique to the running test (ctest runs tests in parallel).
inline std::string TestTmpPath(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return ::testing::TempDir() + "/safed_" + info->test_suite_name() + "_" + info->name() + "_" +
         name;
}

inline CliResult RunSafed(const std::string& args) {
  const std::string out = TestTmpPath("stdout"), err = TestTmpPath("stderr");
  const std::string cmd = std::string(SAFED_BIN) + " " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadFileBytes(out);
  r.err = ReadFileBytes(err);
  return r;
}

// Exit `code` with exactly one line "safed: error: ..." on stderr containing `fragment`.
inline void ExpectErrorLine(const CliResult& r, int code, const std::string& fragment) {
  EXPECT_EQ(r.exit_code, code) << r.out << r.err;
  EXPECT_EQ(r.err.rfind("safed: error: ", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
}

inline void ExpectCliError(const std::string& args, int code, const std::string& fragment) {
  SCOPED_TRACE(args);
  ExpectErrorLine(RunSafed(args), code, fragment);
}

}  // namespace safed::testing
