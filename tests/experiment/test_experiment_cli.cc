// `safed experiment` through the CLI: bad input exits 2 with one located line (unknown system,
// --plans or --runs below 1, an unwritable --out, a missing bundle), and toy1d's Figure 1 end to
// end (its results.json and report.html).
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "common/file_io.h"
#include "tests/cli_test_util.h"

namespace safed {
namespace {

namespace fs = std::filesystem;
using testing::ExpectCliError;

std::string Dir(const std::string& name) {
  const std::string d = testing::TestTmpPath(name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(ExperimentCli, BadInputExits2WithALocatedMessage) {
  const std::string d = Dir("bad");
  ExpectCliError(
      "experiment --system mars --out " + d + "/o", 2,
      "system 'mars' has none (simulators: toy1d, quad10d, crazyflie, jackal): --system");
  ExpectCliError("experiment --system jackal --plans 0 --out " + d + "/o", 2,
                 "--plans must be >= 1, got 0: --plans");
  ExpectCliError("experiment --system jackal --runs 0 --out " + d + "/o", 2,
                 "--runs must be >= 1, got 0: --runs");
  ExpectCliError("experiment --system jackal --validation-rows 0 --out " + d + "/o", 2,
                 "--validation-rows must be >= 1");
  WriteFileAtomic(d + "/file", "x");
  ExpectCliError("experiment --system jackal --model " + d + "/none --out " + d + "/file/o", 2,
                 "cannot create the output folder");
  ExpectCliError("experiment --system toy1d --out " + d + "/file/o", 2,
                 "cannot create the output folder");
  ExpectCliError("experiment --system jackal --model " + d + "/none --out " + d + "/o", 2,
                 d + "/none");
  ExpectCliError("experiment --out " + d + "/o", 2, "--system is required");
}

// The shipped crazyflie bundle (the thrust-vector model with the flat-gain controller) with
// the experiment's defaults: certified on fresh data of the paper's size, every SAFED plan found
// and checked, no violation in any execution, and the naive baseline tracks worse.
TEST(ExperimentCli, ShippedCrazyflieCertifiesPlansAndExecutesSafely) {
  const std::string d = Dir("crazyflie");
  const std::string src = SAFED_SOURCE_DIR;
  const testing::CliResult r = testing::RunSafed(
      "experiment --system crazyflie --model " + src + "/models/crazyflie --scenario " + src +
      "/datasets/scenarios/crazyflie.json --quiet --out " + d + "/o");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const nlohmann::json j = nlohmann::json::parse(ReadFileBytes(d + "/o/results.json"));
  EXPECT_EQ(j["certified"], true);
  EXPECT_EQ(j["status"], "invariants_hold");
  EXPECT_EQ(j["certification"]["validation"]["rows"], 10800);  // the paper's validation size
  const nlohmann::json& safed = j["planners"]["safed"];
  EXPECT_GE(safed["found_within_budget_fraction"].get<double>(), 0.9);
  EXPECT_EQ(safed["plan_check"]["passed"], safed["plans_found"]);
  EXPECT_GT(safed["executions"].get<int>(), 0);
  for (const char* k : {"tube_violations", "collisions", "domain_exits"})
    EXPECT_EQ(safed[k], 0) << k;
  EXPECT_EQ(safed["event_steps"]["domain_u_exits"], 0);
  EXPECT_GT(j["planners"]["naive"]["tracking_error"]["mean"].get<double>(),
            safed["tracking_error"]["mean"].get<double>());
  EXPECT_TRUE(fs::exists(d + "/o/certificate.json"));
}

TEST(ExperimentCli, Toy1dReproducesFigureOne) {
  const std::string d = Dir("toy1d");
  const testing::CliResult r =
      testing::RunSafed("experiment --system toy1d --seed 3 --quiet --out " + d + "/o");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const nlohmann::json j = nlohmann::json::parse(ReadFileBytes(d + "/o/results.json"));
  EXPECT_EQ(j["system"], "toy1d");
  EXPECT_EQ(j["seeds"]["experiment"], "3");
  // The figure's point: the Lipschitz constant of the model error is unbounded (xi > 0) ...
  EXPECT_EQ(j["lipschitz_baseline"]["finite"], false);
  EXPECT_GT(j["lipschitz_baseline"]["xi"].get<double>(), 0.0);
  // ... while the band w + phi is certified and holds the true noise on D.
  EXPECT_EQ(j["phi"]["certified"], true);
  EXPECT_LE(j["band_vs_true_noise_bound"]["max_true_outside_band_at_u0"].get<double>(), 0.0);
  const std::string html = ReadFileBytes(d + "/o/report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
}

}  // namespace
}  // namespace safed
