// `safed execute` end to end on toy1d (paper Figure 1's system) with a synthetic certified
// model: hhat = 0.5 x + u (the linearisation of -0.5 x + sin x at 0), a constant metric, and a
// constant w = 0.4 covering |h - hhat| + b <= 0.16 + 0.2 on D_x = [-1, 1]. Fully actuated, so
// any constant metric is a CCM; the feedback is u_fb = -(lambda + 0.5) e, so delta_u = 2.5.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/file_io.h"
#include "tests/cli_test_util.h"
#include "tests/controller/execute_test_util.h"
#include "tests/system_test_util.h"

namespace safed {
namespace {

using testing::ExpectCliError;
using testing::RunSafed;

// lambda 2 (the bundle's), phi 0.01 (slack: w already covers the error), L_Thetaw 0 (Theta w
// constant), delta_u 2.6 (>= 2.5), lambda_min(M) 1, delta_u_radius 2 (D_x's width: the model
// is linear with a constant metric, so delta_u holds at every distance).
TubeConstants Toy1dConstants() {
  return TubeConstants{2.0, 0.01, 0.0, 2.6, 1.0, 2.0, std::nullopt};
}

std::string WriteToy1dBundle(const std::string& dir, double w_bound = 0.4) {
  std::filesystem::create_directories(dir);
  const LinearDynamics dyn(Eigen::MatrixXd::Constant(1, 1, 0.5), Eigen::MatrixXd::Ones(1, 1),
                           Eigen::VectorXd::Zero(1));
  const ConstantDisturbanceBound w(Eigen::VectorXd::Constant(1, w_bound), 1);
  const ConstantMetric metric(Eigen::MatrixXd::Ones(1, 1));
  const nlohmann::json domain = {
      {"x", testing::BoxJson(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))},
      {"u", testing::BoxJson(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))}};
  testing::WriteModelBundle(dir, "toy1d", dyn, w, metric, 2.0, nlohmann::json::object(),
                            DType::kF64, domain);
  return dir;
}

// The scenario, its goal centre the plan's final state (the independent checker that
// `safed execute --scenario` runs requires the plan's goal ball to be the scenario's).
std::string ScenarioText(double goal_center) {
  return R"({"format": "safed-scenario/1", "name": "toy1d-line",
  "system": "toy1d", "position_indices": [0], "bounds": {"lower": [-2], "upper": [2]},
  "obstacles": [{"kind": "box", "lower": [1.5], "upper": [1.8]}],
  "start": [-0.5], "goal": {"indices": [0], "center": [)" +
         FormatDouble(goal_center) + R"(], "mu": 0.1}}
)";
}

// A certified toy1d bundle, its certificate, the signer's key, a scenario and a plan
// (-0.5 -> 0.19 -> -0.54 over 5 s, a 0.1 s grid) in a folder unique to the test.
struct Toy1dCase {
  explicit Toy1dCase(std::vector<double> inputs = {0.45, 0.45, -0.1, -0.3, -0.3}, double x0 = -0.5)
      : dir(testing::PlannerTestDir()) {
    bundle = WriteToy1dBundle(dir + "/bundle");
    cert = testing::IssueTestCertificate(bundle, Toy1dConstants(), dir + "/cert.json",
                                         testing::PlannerTestKey());
    pub = testing::WriteTestPublicKey(dir, testing::PlannerTestKey());
    scenario = dir + "/scenario.json";
    plan = dir + "/plan.json";
    std::vector<Eigen::VectorXd> u;
    for (double a : inputs) u.push_back(Eigen::VectorXd::Constant(1, a));
    auto make = [&](const std::string& scenario_sha256) {
      return testing::NominalPlan(LoadModelBundle(bundle), Toy1dConstants(),
                                  testing::CertificateRef(cert, "planner-test-toy1d"),
                                  Eigen::VectorXd::Constant(1, x0), u, 1.0, 10, 0.0, {0}, 0.1,
                                  {"toy1d-line", scenario_sha256});
    };
    scenario_text = ScenarioText(make("").goal.center[0]);
    WriteFileAtomic(scenario, scenario_text);
    nominal = make(Sha256HexOfFile(scenario));
    planner::WritePlan(plan, nominal);
  }
  std::string Args(const std::string& extra = "") const {
    return "execute --plan " + plan + " --model " + bundle + " --cert " + cert + " --trust " + pub +
           " --now " + testing::kPlanTestNow + " --quiet --out " + dir + "/rollouts.json " + extra;
  }
  nlohmann::json Rollouts() const {
    return nlohmann::json::parse(ReadFileBytes(dir + "/rollouts.json"));
  }

  std::string dir, bundle, cert, pub, scenario, scenario_text, plan;
  planner::Plan nominal;
};

TEST(ExecuteCli, CertifiedPlanStaysInsideTheTube) {
  const Toy1dCase c;
  const testing::CliResult r = RunSafed(c.Args("--runs 20 --seed 5 --scenario " + c.scenario));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("execution: inside_tube"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("controller time per step: median"), std::string::npos) << r.out;
  const nlohmann::json j = c.Rollouts();
  EXPECT_EQ(j["format"], "safed-rollouts/1");
  EXPECT_EQ(j["summary"]["status"], "inside_tube");
  EXPECT_EQ(j["summary"]["tube_violations"], 0);
  EXPECT_EQ(j["summary"]["collisions_checked"], true);
  EXPECT_EQ(j["summary"]["collisions"], 0);
  EXPECT_EQ(j["summary"]["goals_reached"], 20);
  EXPECT_LT(j["summary"]["worst_distance_ratio"].get<double>(), 1.0);
  EXPECT_GT(j["summary"]["tracking_error"]["worst"].get<double>(), 0.0);
  EXPECT_EQ(j["runs"].size(), 20u);
  EXPECT_EQ(j["runs"][0]["trajectory"]["t_s"].size(), 51u);  // 500 control steps / 10 + 1
  EXPECT_EQ(j["options"]["seed"], "5");
  EXPECT_EQ(j["provenance"]["scenario"]["name"], "toy1d-line");
}

TEST(ExecuteCli, NoiseBeyondTheCertifiedBoundShowsViolations) {
  const Toy1dCase c;
  const testing::CliResult r = RunSafed(c.Args("--runs 20 --noise-scale 20"));
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("execution: violated"), std::string::npos) << r.out;
  const nlohmann::json j = c.Rollouts();
  EXPECT_EQ(j["summary"]["status"], "violated");
  EXPECT_GT(j["summary"]["tube_violations"].get<int>(), 0);
  EXPECT_GT(j["summary"]["runs_with_tube_violation"].get<int>(), 0);
  EXPECT_EQ(j["summary"]["collisions_checked"], false);
}

TEST(ExecuteCli, RefusesAPlanForAnotherSystem) {
  Toy1dCase c;
  planner::Plan other = c.nominal;
  other.system = "jackal";
  planner::WritePlan(c.plan, other);
  ExpectCliError(c.Args(), 3, "the plan is for system 'jackal', the model for 'toy1d'");
}

TEST(ExecuteCli, RefusesAPlanOutsideTheCertifiedDomain) {
  const Toy1dCase c({0.5, 0.5}, 0.5);  // x* = -1 + 1.5 e^{t/2} reaches 1 at t = 0.58 s
  ExpectCliError(c.Args(), 3, "the plan leaves the certified domain: nominal state x*");
  EXPECT_EQ(RunSafed(c.Args("--runs 2 --allow-outside-domain")).exit_code, 0);
}

TEST(ExecuteCli, RefusesACertificateWhoseDigestsDoNotMatchTheModel) {
  // The certificate is for the 0.4-bound bundle; this bundle (w = 0.5) is another one.
  const Toy1dCase c;
  const std::string other = WriteToy1dBundle(c.dir + "/other", 0.5);
  planner::Plan p = c.nominal;
  p.model_sha256 = LoadModelBundle(other).manifest_sha256;
  planner::WritePlan(c.plan, p);
  ExpectCliError("execute --plan " + c.plan + " --model " + other + " --cert " + c.cert +
                     " --trust " + c.pub + " --now " + testing::kPlanTestNow + " --out " + c.dir +
                     "/r.json",
                 3, "certificate invalid (");
}

TEST(ExecuteCli, RefusesAScenarioOtherThanThePlans) {
  const Toy1dCase c;
  WriteFileAtomic(c.scenario, c.scenario_text + " ");
  ExpectCliError(c.Args("--scenario " + c.scenario), 3,
                 "the plan was made for scenario 'toy1d-line'");
}

TEST(ExecuteCli, WithTheScenarioAPlanFailingTheIndependentCheckIsRefused) {
  // The same plan with its tube halved after t = 0: the checker recomputes eta from the
  // certificate's constants and finds it understated, so nothing is executed.
  Toy1dCase c;
  planner::Plan understated = c.nominal;
  for (std::size_t i = 1; i < understated.eta.size(); ++i) understated.eta[i] *= 0.5;
  planner::WritePlan(c.plan, understated);
  ExpectCliError(c.Args("--scenario " + c.scenario), 3, "plan check failed (tube_understated)");
  EXPECT_FALSE(std::filesystem::exists(c.dir + "/rollouts.json"));
}

TEST(ExecuteCli, MalformedPlansExit2WithALocatedMessage) {
  const Toy1dCase c;
  nlohmann::json j = nlohmann::json::parse(ReadFileBytes(c.plan));
  j["substeps_per_edge"] = "ten";
  WriteFileAtomic(c.plan, j.dump());
  ExpectCliError(c.Args(), 2, "substeps_per_edge");
  WriteFileAtomic(c.plan, "{\"format\": \"safed-plan/1\", ");
  ExpectCliError(c.Args(), 2, c.plan);
}

TEST(ExecuteCli, UsageErrorsExit2) {
  const Toy1dCase c;
  ExpectCliError("execute --plan " + c.plan + " --model " + c.bundle + " --out x.json", 2,
                 "--cert");
  ExpectCliError(c.Args("--control-rate 30"), 2, "control period");
  ExpectCliError(c.Args("--terrain muddy"), 2, "muddy");
}

// Certifies the shipped bundle of `system` exactly as models/README.md documents it: fresh
// validation data (`generate`, the arguments of `safed data generate`), a fresh key, and
// `safed certify` with `certify_args`; `safed cert verify` must accept the certificate; the
// case is read at 2026-12-14T00:00:00Z.
testing::CertifiedCase CertifyShippedBundle(const std::string& system, const std::string& generate,
                                            const std::string& certify_args) {
  const std::string dir = testing::TestTmpPath(system + "_cert");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string bundle = std::string(SAFED_SOURCE_DIR) + "/models/" + system;
  EXPECT_EQ(RunSafed("data generate --system " + system + " " + generate + " --quiet --out " + dir +
                     "/val.csv")
                .exit_code,
            0);
  EXPECT_EQ(RunSafed("key generate --out " + dir + "/k").exit_code, 0);
  const testing::CliResult r =
      RunSafed("certify --model " + bundle + " --validation " + dir + "/val.csv --key " + dir +
               "/k.key " + certify_args +
               " --issued-at 2026-12-13T00:00:00Z --valid-days 36500 --out " + dir + "/cert.json");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  // safed cert verify accepts it for the shipped bundle (the issue's "cert verify accepts it").
  const testing::CliResult v = RunSafed("cert verify " + dir + "/cert.json --trust " + dir +
                                        "/k.pub --model " + bundle + " --now 2026-12-14T00:00:00Z");
  EXPECT_EQ(v.exit_code, 0) << v.out << v.err;
  testing::CertifiedCase c;
  c.bundle_dir = bundle;
  c.certificate_path = dir + "/cert.json";
  c.public_key_path = dir + "/k.pub";
  c.now_unix_s = 1797206400;  // 2026-12-14T00:00:00Z
  return c;
}

// 20 runs of `plan` on the true system inside the certified tube; with the noise scaled by
// `beyond` (past the certified bound w + phi), runs leave it: the check can fail.
void ExpectInsideTheTubeAndFailingBeyond(const testing::CertifiedCase& c, const planner::Plan& plan,
                                         double beyond, bool within_delta_u_radius = false) {
  const auto loaded = testing::LoadCertified(
      c, plan, std::filesystem::path(c.certificate_path).parent_path().string());
  execute::ExecuteOptions o;
  o.runs = 20;
  o.seed = 7;
  const execute::ExecutionSummary s = execute::ExecutePlan(loaded->Problem(), o);
  EXPECT_EQ(s.status, execute::ExecuteStatus::kInsideTube) << s.BriefReport();
  EXPECT_EQ(s.runs_with_tube_violation, 0);
  // The jackal's min-norm tube grows wider than the 0.05 its delta_u holds in (46 m): reported,
  // and eta stays certified (L_Thetaw = 0, so delta_u does not enter the tube ODE); the
  // feedback ball in D_u does not. quad10d's flat controller has an exact delta_u everywhere.
  EXPECT_EQ(s.tube_within_delta_u_radius, within_delta_u_radius);
  if (!within_delta_u_radius) {
    EXPECT_NE(s.BriefReport().find("exceeds the certificate's delta_u_radius"), std::string::npos);
  }
  std::printf(
      "noise scale 1: tracking %.4g +- %.4g (worst %.4g), worst d / eta %.3g, max eta %.4g, "
      "controller step median %.3g us, p99 %.3g us\n",
      s.tracking_error.mean, s.tracking_error.std, s.tracking_error.worst, s.worst_distance_ratio,
      s.max_eta, 1e6 * s.controller_time.median_s, 1e6 * s.controller_time.p99_s);
  o.noise_scale = beyond;
  const execute::ExecutionSummary b = execute::ExecutePlan(loaded->Problem(), o);
  EXPECT_GT(b.runs_with_tube_violation, 0);
  std::printf("noise scale %g: %s\n", beyond, b.BriefReport().c_str());
}

TEST(ExecuteCli, ShippedQuad10dCertifiedHoverStaysInsideTheTube) {
  // quad10d: 100,000 i.i.d. rows, seed 33, not the training's validation file; certify seed
  // 33: certified (this pins the documented run, not the rate). A hand-written nominal inside
  // its trusted box (hover, then a slow climb and tilt, 8 s) stays inside the flat
  // controller's box tube; 30 times the declared noise bound leaves it. SAFED RRT plans on the
  // shipped scenario and the plan passes `plan check`.
  const testing::CertifiedCase c =
      CertifyShippedBundle("quad10d", "--mode uniform --samples 100000 --seed 33", "--seed 33");
  ASSERT_FALSE(::testing::Test::HasFailure());
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(10);
  x0[6] = 9.81;
  const std::vector<Eigen::VectorXd> u = {
      Eigen::Vector4d(0, 0, 0, 0), Eigen::Vector4d(0.2, 0.02, 0, 0),
      Eigen::Vector4d(-0.2, -0.02, 0.02, 0), Eigen::Vector4d(0, 0, -0.02, 0)};
  ExpectInsideTheTubeAndFailingBeyond(
      c, testing::CertifiedNominalPlan(c, x0, u, 2.0, 10, {0, 1, 2}, 0.5), 30.0,
      /*within_delta_u_radius=*/true);
  const std::string dir = std::filesystem::path(c.certificate_path).parent_path().string();
  const std::string common = " --model " + c.bundle_dir + " --cert " + c.certificate_path +
                             " --trust " + c.public_key_path + " --now 2026-12-14T00:00:00Z";
  // Three planner seeds (deterministic); at the experiment's rate (18 of 20) at least two find
  // a plan, and every plan found passes the independent check.
  int found = 0;
  std::string first;
  for (int seed = 1; seed <= 3; ++seed) {
    const std::string plan = dir + "/safed_plan" + std::to_string(seed) + ".json";
    const testing::CliResult r = RunSafed(
        "plan --scenario " + std::string(SAFED_SOURCE_DIR) + "/datasets/scenarios/quad10d.json" +
        common + " --planner safed --seed " + std::to_string(seed) + " --out " + plan);
    if (r.exit_code != 0) {
      EXPECT_NE(r.err.find("no_plan_within_budget"), std::string::npos) << r.out << r.err;
      continue;
    }
    if (++found == 1) first = plan;
    const testing::CliResult check =
        RunSafed("plan check " + plan + " --scenario " + std::string(SAFED_SOURCE_DIR) +
                 "/datasets/scenarios/quad10d.json" + common);
    EXPECT_EQ(check.exit_code, 0) << check.out << check.err;
  }
  ASSERT_GE(found, 2);
  // A longer control period than the tube's is refused.
  const testing::CliResult slow =
      RunSafed("execute --plan " + first + common + " --control-rate 50 --runs 1 --out " + dir +
               "/slow.json");
  EXPECT_EQ(slow.exit_code, 2) << slow.out << slow.err;
  EXPECT_NE(slow.err.find("the flat controller's tube is certified for"), std::string::npos)
      << slow.err;
}

}  // namespace
}  // namespace safed
