// The safed CLI as a user runs it: exit codes, one-line located errors, outputs.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/file_io.h"

namespace {

struct Result {
  int exit_code;
  std::string out;
  std::string err;
};

Result RunSafed(const std::string& args) {
  // Per-test file names: ctest runs tests in parallel.
  const std::string base = ::testing::TempDir() + "/safed_cli_" +
                           ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::string out = base + ".out", err = base + ".err";
  const std::string cmd = std::string(SAFED_BIN) + " " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = safed::ReadFileBytes(out);
  r.err = safed::ReadFileBytes(err);
  return r;
}

// Exit 2 with exactly one line "safed: error: <what>: <where>" containing `fragment`.
void ExpectUsageError(const std::string& args, const std::string& fragment) {
  const Result r = RunSafed(args);
  EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
  EXPECT_EQ(r.err.rfind("safed: error: ", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
}

std::string Tmp(const std::string& name) {
  return ::testing::TempDir() + "/" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + name;
}

TEST(Cli, HelpAndVersion) {
  Result r = RunSafed("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("data"), std::string::npos);
  r = RunSafed("data --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("generate"), std::string::npos);
  r = RunSafed("data generate --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--samples"), std::string::npos);
  r = RunSafed("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out.rfind("safed ", 0), 0u);
}

TEST(Cli, BadUsage) {
  ExpectUsageError("", "command line");
  ExpectUsageError("frobnicate", "command line");
  ExpectUsageError("data generate --system toy1d --seed 1 --out x.csv", "--samples");
}

TEST(Cli, UnknownSystem) {
  ExpectUsageError("data generate --system segway --samples 10 --seed 1 --out " + Tmp("a.csv"),
                   "unknown system 'segway'");
}

TEST(Cli, NonPositiveSampleCount) {
  ExpectUsageError("data generate --system toy1d --samples 0 --seed 1 --out " + Tmp("a.csv"),
                   "sample count must be positive, got 0");
  ExpectUsageError("data generate --system toy1d --samples -5 --seed 1 --out " + Tmp("a.csv"),
                   "-5");
  ExpectUsageError("data generate --system toy1d --samples ten --seed 1 --out " + Tmp("a.csv"),
                   "ten");
}

TEST(Cli, UnwritableOutputPath) {
  ExpectUsageError("data generate --system toy1d --samples 10 --seed 1 --out /nonexistent/d/a.csv",
                   "/nonexistent/d/a.csv");
}

TEST(Cli, BadModeAndTerrain) {
  ExpectUsageError("data generate --system toy1d --samples 10 --seed 1 --mode walk --out " +
                       Tmp("a.csv"),
                   "unknown mode 'walk'");
  ExpectUsageError("data generate --system toy1d --samples 10 --seed 1 --terrain rough --out " +
                       Tmp("a.csv"),
                   "jackal only");
  ExpectUsageError("data generate --system jackal --samples 10 --seed 1 --terrain mud --out " +
                       Tmp("a.csv"),
                   "unknown terrain 'mud'");
}

TEST(Cli, GeneratesDeterministicallyAndInspects) {
  const std::string a = Tmp("cli_a.csv"), b = Tmp("cli_b.csv");
  const std::string args = "data generate --system jackal --terrain mixed --mode rollout "
                           "--samples 300 --seed 4 --quiet --out ";
  Result r = RunSafed(args + a);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("300 rows of jackal"), std::string::npos) << r.out;
  ASSERT_EQ(RunSafed(args + b).exit_code, 0);
  EXPECT_EQ(safed::ReadFileBytes(a), safed::ReadFileBytes(b));
  r = RunSafed("data inspect " + a);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("300 rows of jackal"), std::string::npos) << r.out;
  // Inspecting as another system is a located header error.
  ExpectUsageError("data inspect " + a + " --system quad10d", "manifest names system");
  std::remove((a + ".json").c_str());
  ExpectUsageError("data inspect " + a + " --system quad10d", "wrong header");
  ExpectUsageError("data inspect " + a, "name the system with --system");
  ExpectUsageError("data inspect " + Tmp("missing.csv") + " --system toy1d", "cannot read file");
}

TEST(Cli, InspectReportsBadRowsWithLocation) {
  const std::string path = Tmp("cli_bad.csv");
  safed::WriteFileAtomic(path, "x0,u0,xdot0\n1,2,3\n1,nan,3\n");
  ExpectUsageError("data inspect " + path + " --system toy1d", path + ":3:3");
}

TEST(Cli, SystemsListsAll) {
  const Result r = RunSafed("systems");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name : {"toy1d", "quad10d", "crazyflie", "jackal"}) {
    EXPECT_NE(r.out.find(name), std::string::npos) << name;
  }
}

}  // namespace
