// The safed CLI as a user runs it: exit codes, one-line located errors, outputs.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "common/file_io.h"
#include "tests/cli_test_util.h"

namespace {

using safed::testing::CliResult;
using safed::testing::RunSafed;

// Bad usage or input: exit 2 and one located line.
void ExpectUsageError(const std::string& args, const std::string& fragment) {
  safed::testing::ExpectCliError(args, 2, fragment);
}

std::string Tmp(const std::string& name) { return safed::testing::TestTmpPath(name); }

TEST(Cli, HelpAndVersion) {
  CliResult r = RunSafed("--help");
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
  ExpectUsageError(
      "data generate --system segway --samples 10 --seed 1 --out " + Tmp("a.csv"),
      "system 'segway' has none (simulators: toy1d, quad10d, crazyflie, jackal): --system");
}

// A name with an escape sequence and a byte 0xff reaches the terminal escaped, not raw.
TEST(Cli, MessagesQuoteCallerBytesEscaped) {
  const CliResult r = RunSafed(
      "data generate --system '\x1b[31mseg\xff' --samples 10 --seed 1 --out " + Tmp("a.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("system '\\x1b[31mseg\\xff' has none"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\x1b'), std::string::npos);
  EXPECT_EQ(r.err.find('\xff'), std::string::npos);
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
  ExpectUsageError(
      "data generate --system toy1d --samples 10 --seed 1 --mode walk --out " + Tmp("a.csv"),
      "unknown mode 'walk'");
  ExpectUsageError(
      "data generate --system toy1d --samples 10 --seed 1 --terrain rough --out " + Tmp("a.csv"),
      "simulator with terrain");
  ExpectUsageError(
      "data generate --system jackal --samples 10 --seed 1 --terrain mud --out " + Tmp("a.csv"),
      "unknown terrain 'mud'");
}

TEST(Cli, GeneratesDeterministicallyAndInspects) {
  const std::string a = Tmp("cli_a.csv"), b = Tmp("cli_b.csv");
  const std::string args =
      "data generate --system jackal --terrain mixed --mode rollout "
      "--samples 300 --seed 4 --quiet --out ";
  CliResult r = RunSafed(args + a);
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
  ExpectUsageError("data inspect " + a + " --system quad10d",
                   "is not a column of system 'quad10d'");
  ExpectUsageError("data inspect " + a, "name the system with --system");
  ExpectUsageError("data inspect " + Tmp("missing.csv") + " --system toy1d", "cannot read file");
}

TEST(Cli, InspectReportsBadRowsWithLocation) {
  const std::string path = Tmp("cli_bad.csv");
  safed::WriteFileAtomic(path, "x,u,xdot_x\n1,2,3\n1,nan,3\n");
  ExpectUsageError("data inspect " + path + " --system toy1d", path + ":3:3");
}

TEST(Cli, SystemsListsAll) {
  const CliResult r = RunSafed("systems");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* name : {"toy1d", "quad10d", "crazyflie", "jackal"}) {
    EXPECT_NE(r.out.find(name), std::string::npos) << name;
  }
}

}  // namespace
