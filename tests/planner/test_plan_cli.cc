// safed plan / safed plan check as a user runs them: exit codes (0 a plan or a passed check,
// 2 bad input, 3 the gate refused, no plan within budget, or a failed check naming the check),
// one-line errors, the naive planner's warning, and the plan file.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "common/file_io.h"
#include "models/bundle.h"
#include "models/network_kernel.h"
#include "planner/plan.h"
#include "tests/cli_test_util.h"
#include "tests/matrix_compare.h"
#include "tests/planner/planner_test_util.h"

namespace safed::planner {
namespace {

using safed::testing::CliResult;
using safed::testing::CompareMatrices;
using safed::testing::ExpectErrorLine;
using safed::testing::RunSafed;

// A certified planar bundle, its certificate and key, and the planar scenario.
class PlanCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = safed::testing::PlannerTestDir();
    safed::testing::WritePlanarBundle(dir_ + "/bundle");
    const auto key = safed::testing::PlannerTestKey();
    safed::testing::IssueTestCertificate(dir_ + "/bundle", safed::testing::PlanarConstants(),
                                         dir_ + "/cert.json", key);
    safed::testing::WriteTestPublicKey(dir_, key);
    WriteFileAtomic(dir_ + "/scenario.json", safed::testing::PlanarScenarioText());
    model_ = " --scenario " + dir_ + "/scenario.json --model " + dir_ + "/bundle";
    cert_ = " --cert " + dir_ + "/cert.json --trust " + dir_ + "/signer.pub --now " +
            safed::testing::kPlanTestNow;
  }
  std::string Plan(const std::string& extra) { return "plan" + model_ + cert_ + extra; }
  std::string dir_, model_, cert_;
};

TEST_F(PlanCli, PlansWritesThePlanAndTheCheckerPassesIt) {
  const std::string out = dir_ + "/plan.json";
  const CliResult r = RunSafed(Plan(" --seed 4 --out " + out));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_NE(r.out.find("status: solved"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("certificate planner-test-planar valid"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("region 'left half'"), std::string::npos) << r.out;
  const planner::Plan plan = ReadPlan(out);
  EXPECT_EQ(plan.planner, PlannerKind::kSafed);
  EXPECT_EQ(plan.seed, 4u);
  EXPECT_EQ(plan.system, "planar");
  ASSERT_TRUE(plan.certificate.has_value());
  EXPECT_EQ(plan.certificate->certificate_id, "planner-test-planar");
  EXPECT_TRUE(plan.tree.has_value());
  // Deterministic: the same seed gives the same bytes.
  const std::string again = dir_ + "/again.json";
  ASSERT_EQ(RunSafed(Plan(" --seed 4 --out " + again)).exit_code, 0);
  EXPECT_EQ(ReadFileBytes(out), ReadFileBytes(again));

  const CliResult c = RunSafed("plan check " + out + model_ + cert_ + " --refine 4");
  EXPECT_EQ(c.exit_code, 0) << c.out << c.err;
  EXPECT_NE(c.out.find("plan check: passed"), std::string::npos) << c.out;
  // A safed plan is only checked against its certificate.
  ExpectErrorLine(RunSafed("plan check " + out + model_), 2, "--cert");
  // A tampered plan fails the check that catches it.
  nlohmann::json j = nlohmann::json::parse(ReadFileBytes(out));
  j["x_star"][3][1] = j["x_star"][3][1].get<double>() + 0.01;
  WriteFileAtomic(dir_ + "/tampered.json", j.dump());
  ExpectErrorLine(RunSafed("plan check " + dir_ + "/tampered.json" + model_ + cert_), 3,
                  "plan check failed (dynamics)");
}

TEST_F(PlanCli, NaiveNeedsNoCertificateWarnsAndFailsTheTubeCheck) {
  const std::string out = dir_ + "/naive.json";
  const CliResult r = RunSafed("plan" + model_ + " --planner naive --seed 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.err.find("safed: warning: the naive planner"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no guarantee"), std::string::npos) << r.err;
  const planner::Plan plan = ReadPlan(out);
  EXPECT_FALSE(plan.certificate.has_value());
  // Its nominal path passes without a certificate; with it, the tube checks fail.
  const CliResult nominal = RunSafed("plan check " + out + model_);
  EXPECT_EQ(nominal.exit_code, 0) << nominal.out << nominal.err;
  EXPECT_NE(nominal.out.find("NOT checked"), std::string::npos) << nominal.out;
  const CliResult full = RunSafed("plan check " + out + model_ + cert_);
  ExpectErrorLine(full, 3, "plan check failed (");
  EXPECT_TRUE(full.err.find("(collision_tube)") != std::string::npos ||
              full.err.find("(domain_tube)") != std::string::npos ||
              full.err.find("(feedback_ball)") != std::string::npos)
      << full.err;
}

TEST_F(PlanCli, TheGateRefusesNamingTheFailedCheck) {
  ExpectErrorLine(RunSafed("plan" + model_ + " --cert " + dir_ + "/cert.json --trust " + dir_ +
                           "/signer.pub --now 2036-06-01T00:00:00Z"),
                  3, "certificate invalid (expired)");
  const auto other = safed::testing::PlannerTestKey(0x11);
  safed::testing::WriteTestPublicKey(dir_, other, "other");
  ExpectErrorLine(RunSafed("plan" + model_ + " --cert " + dir_ + "/cert.json --trust " + dir_ +
                           "/other.pub --now " + safed::testing::kPlanTestNow),
                  3, "certificate invalid (signature)");
  // The certificate of another bundle of the same system.
  safed::testing::WritePlanarBundle(dir_ + "/other_bundle", 0.02);
  ExpectErrorLine(RunSafed("plan --scenario " + dir_ + "/scenario.json --model " + dir_ +
                           "/other_bundle" + cert_),
                  3, "certificate invalid (subject_digest_mismatch)");
}

TEST_F(PlanCli, BadInputIsExit2WithTheLocationNamed) {
  ExpectErrorLine(RunSafed("plan" + model_), 2,
                  "the safed and unsafe planners need a certificate: give --cert");
  ExpectErrorLine(RunSafed("plan" + model_ + " --planner unsafe"), 2, "--cert");
  ExpectErrorLine(RunSafed(Plan(" --planner fastest")), 2, "unknown planner 'fastest'");
  ExpectErrorLine(RunSafed("plan --model " + dir_ + "/bundle" + cert_), 2, "missing --scenario");
  ExpectErrorLine(
      RunSafed("plan --scenario " + dir_ + "/nope.json --model " + dir_ + "/bundle" + cert_), 2,
      "nope.json");
  nlohmann::json s = nlohmann::json::parse(safed::testing::PlanarScenarioText());
  s["obstacles"][1]["radius_m"] = 1;  // a box has no radius
  WriteFileAtomic(dir_ + "/bad.json", s.dump());
  ExpectErrorLine(
      RunSafed("plan --scenario " + dir_ + "/bad.json --model " + dir_ + "/bundle" + cert_), 2,
      "bad.json: field 'obstacles[1].radius_m'");
  s = nlohmann::json::parse(safed::testing::PlanarScenarioText());
  s["system"] = "jackal";
  WriteFileAtomic(dir_ + "/other_system.json", s.dump());
  ExpectErrorLine(RunSafed("plan --scenario " + dir_ + "/other_system.json --model " + dir_ +
                           "/bundle" + cert_),
                  2, "field 'system'");
  ExpectErrorLine(RunSafed(Plan(" --out " + dir_ + "/no/such/dir/plan.json")), 2, "plan.json");
  WriteFileAtomic(dir_ + "/garbage.json", "{\"format\": \"safed-plan/3\"}");
  ExpectErrorLine(RunSafed("plan check " + dir_ + "/garbage.json" + model_ + cert_), 2,
                  "garbage.json: field 'system'");
  // The previous version is refused with the command that makes a new one.
  WriteFileAtomic(dir_ + "/old.json", "{\"format\": \"safed-plan/1\"}");
  ExpectErrorLine(RunSafed("plan check " + dir_ + "/old.json" + model_ + cert_), 2,
                  "plan again with `safed plan`");
  WriteFileAtomic(dir_ + "/v2.json", "{\"format\": \"safed-plan/2\"}");
  ExpectErrorLine(RunSafed("plan check " + dir_ + "/v2.json" + model_ + cert_), 2,
                  "safed-plan/2 has no stationary tube flag; plan again with `safed plan`");
}

TEST_F(PlanCli, NoPlanWithinBudgetAndAnInvalidStartAreExit3) {
  ExpectErrorLine(RunSafed(Plan(" --max-iterations 3")), 3,
                  "no plan (no_plan_within_budget): no node reached the goal ball within 3 "
                  "iterations");
  WriteFileAtomic(dir_ + "/wall.json", safed::testing::PlanarScenarioText("", "[0, 2, 0, 0]"));
  ExpectErrorLine(
      RunSafed("plan --scenario " + dir_ + "/wall.json --model " + dir_ + "/bundle" + cert_), 3,
      "no plan (start_invalid)");
}

// The shipped jackal bundle and scenario, as `safed plan` will run them once the bundle has a
// certificate: the gate admits a certificate of the shipped bundle (here a synthetic one with
// the paper's constants) and planning runs; the naive planner needs none.
TEST(PlanCliShipped, JackalBundleAndScenario) {
  const std::string dir = safed::testing::PlannerTestDir();
  const std::string bundle = std::string(SAFED_SOURCE_DIR) + "/models/jackal";
  const std::string scenario =
      " --scenario " + std::string(SAFED_SOURCE_DIR) + "/datasets/scenarios/jackal.json";
  const auto key = safed::testing::PlannerTestKey();
  // The paper's constants at the bundle's own rate: a certificate for another lambda does not
  // describe this bundle's controller and is refused by name.
  TubeConstants paper = safed::testing::JackalPaperConstants();
  safed::testing::IssueTestCertificate(bundle, paper, dir + "/other_lambda.json", key);
  safed::testing::WriteTestPublicKey(dir, key);
  ExpectErrorLine(RunSafed("plan" + scenario + " --model " + bundle + " --cert " + dir +
                           "/other_lambda.json --trust " + dir + "/signer.pub --now " +
                           safed::testing::kPlanTestNow),
                  3, "certificate invalid (lambda)");
  paper.lambda = LoadModelBundle(bundle).lambda;
  safed::testing::IssueTestCertificate(bundle, paper, dir + "/cert.json", key);
  // With the paper's constants the shipped bundle's tube (lambda 0.107, lambda_min(M) 0.05)
  // is wider than D_x's speed range: no plan, but the gate passed.
  const CliResult safed =
      RunSafed("plan" + scenario + " --model " + bundle + " --cert " + dir + "/cert.json --trust " +
               dir + "/signer.pub --now " + safed::testing::kPlanTestNow + " --max-iterations 30");
  EXPECT_NE(safed.out.find("certificate planner-test-jackal valid"), std::string::npos)
      << safed.out << safed.err;
  ExpectErrorLine(safed, 3, "no plan (");
  const std::string out = dir + "/naive.json";
  const CliResult naive =
      RunSafed("plan" + scenario + " --model " + bundle + " --planner naive --seed 4 --out " + out);
  ASSERT_EQ(naive.exit_code, 0) << naive.out << naive.err;
  const CliResult check = RunSafed("plan check " + out + scenario + " --model " + bundle);
  EXPECT_EQ(check.exit_code, 0) << check.out << check.err;
}

// The reference kernel gives the plans the planner gave before its candidates were integrated
// together (tests/data/jackal_naive_seed6_plan_before.json: `safed plan --planner naive` on the
// shipped jackal, seed 6, with Algorithm 1's progress test, the default then, written by
// commit 4d9a62e without its tree): the same grid, nominal, inputs and iterations, bit for bit.
// The AVX2/FMA kernel, where the processor has it, finds the same tree (the same iterations)
// with the nominal within 1e-12, and both plans pass the independent checker.
TEST(PlanCliShipped, ReferenceKernelGivesThePlansOfBeforeAndAvx2StaysWithinRounding) {
  const std::string dir = safed::testing::PlannerTestDir();
  const std::string src = SAFED_SOURCE_DIR;
  nlohmann::json s = nlohmann::json::parse(ReadFileBytes(src + "/datasets/scenarios/jackal.json"));
  s["planner"]["require_progress"] = true;
  WriteFileAtomic(dir + "/scenario.json", s.dump(2));
  const std::string args = " --scenario " + dir + "/scenario.json --model " + src +
                           "/models/jackal --planner naive --seed 6 --no-tree";
  const Plan before = ReadPlan(src + "/tests/data/jackal_naive_seed6_plan_before.json");
  std::vector<std::string> kernels = {"reference"};
  if (NetworkKernelSupported(NetworkKernel::kAvx2Fma)) kernels.push_back("avx2_fma");
  for (const std::string& k : kernels) {
    SCOPED_TRACE(k);
    const std::string out = dir + "/" + k + ".json";
    const CliResult r = RunSafed("plan" + args + " --network-kernel " + k + " --out " + out);
    ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
    const Plan p = ReadPlan(out);
    EXPECT_EQ(p.iterations, before.iterations);
    ASSERT_EQ(p.t_s, before.t_s);
    if (k == "reference") {
      EXPECT_EQ(p.x_star, before.x_star);
      EXPECT_EQ(p.u_star, before.u_star);
    } else {
      EXPECT_TRUE(CompareMatrices(p.x_star, before.x_star, 1e-12));
      EXPECT_EQ(p.u_star, before.u_star);  // the same draws
    }
    const CliResult check = RunSafed("plan check " + out + " --scenario " + dir +
                                     "/scenario.json --model " + src + "/models/jackal");
    EXPECT_EQ(check.exit_code, 0) << check.out << check.err;
  }
}

}  // namespace
}  // namespace safed::planner
