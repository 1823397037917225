// The experiment end to end on a bundle that certifies for real: the planar double
// integrator of experiment_test_util.h, fresh validation data, Certify, a signed certificate
// admitted by the gate, SAFED RRT and both baselines, executions on the true system. Checks the
// guarantee's invariants independently of the library's own booleans (SAFED: no tube
// violation, collision or domain exit; every goal error within mu + eta(T) / sqrt(lambda_min_M)
// from the plan files), the results.json schema and its integer types, the certificate through
// the gate, and the report's self-containment. Then executions with noise beyond the declared
// bound (the invariants fail), a refused certification (lambda too large: C1bar > 0), and
// invalid options and inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "certificates/keys.h"
#include "common/error.h"
#include "common/file_io.h"
#include "controller/tube.h"
#include "experiment/experiment.h"
#include "models/bundle.h"
#include "planner/admission.h"
#include "planner/plan.h"
#include "tests/experiment/experiment_test_util.h"
#include "tests/planner/planner_test_util.h"

namespace safed {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Case {
  std::string dir, bundle, scenario, out;
  testing::PlanarTrueSystem truth;
  experiment::ExperimentInputs Inputs() const {
    experiment::ExperimentInputs in;
    in.model_dir = bundle;
    in.scenario_path = scenario;
    in.system = &truth;
    in.out_dir = out;
    return in;
  }
};

Case MakeCase(double lambda = 1.0) {
  Case c;
  c.dir = testing::PlannerTestDir();
  c.bundle = testing::WriteCertifiablePlanarBundle(c.dir + "/bundle", lambda);
  c.scenario = testing::WritePlanarExperimentScenario(c.dir + "/scenario.json");
  c.out = c.dir + "/out";
  return c;
}

void ExpectStats(const json& s, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_TRUE(s.is_object());
  for (const char* k : {"mean", "std", "worst"}) {
    ASSERT_TRUE(s.contains(k)) << k;
    EXPECT_TRUE(s[k].is_number()) << k << ": " << s[k];
  }
}

TEST(Experiment, CertifiedPlanarEndToEndKeepsTheGuarantee) {
  const Case c = MakeCase();
  const experiment::ExperimentOptions o = testing::ReducedExperimentOptions(3, 2, 5000);
  const experiment::ExperimentSummary s = experiment::RunExperiment(c.Inputs(), o);
  std::cout << s.BriefReport();
  ASSERT_EQ(s.status, experiment::ExperimentStatus::kInvariantsHold) << s.reason;

  // results.json as written (not only the summary in memory).
  const json r = json::parse(ReadFileBytes(c.out + "/results.json"));
  EXPECT_EQ(r, s.results);
  EXPECT_EQ(r["system"], "planar");
  EXPECT_EQ(r["certified"], true);
  ASSERT_TRUE(r["planners"].is_object());
  for (const char* name : {"safed", "unsafe", "naive"}) {
    SCOPED_TRACE(name);
    const json& p = r["planners"][name];
    for (const char* k : {"plans_requested", "plans_found", "executions", "tube_violations",
                          "collisions", "domain_exits"}) {
      ASSERT_TRUE(p.contains(k)) << k;
      EXPECT_TRUE(p[k].is_number_integer()) << k << ": " << p[k];
    }
    EXPECT_EQ(p["plans_requested"], 3);
    for (const char* k : {"tracking_error", "goal_error", "plan_time_s"})
      ASSERT_TRUE(p[k].is_object()) << k;
    EXPECT_TRUE(p["found_within_budget_fraction"].is_number());
    EXPECT_TRUE(p["plan_check"]["passed"].is_number_integer());
    EXPECT_TRUE(p["plan_check"]["checked"].is_number_integer());
  }
  for (const char* k : {"phi", "C1bar", "delta_u", "L_Thetaw", "lambda_min_M"}) {
    EXPECT_TRUE(r["constants"][k]["value"].is_number()) << k;
    EXPECT_EQ(r["constants"][k]["certified"], true) << k;
  }
  EXPECT_TRUE(r["lipschitz_baseline"]["xi"].is_number());
  EXPECT_TRUE(r["lipschitz_baseline"]["finite"].is_boolean());
  EXPECT_TRUE(r["seeds"]["experiment"].is_string());
  EXPECT_EQ(r["seeds"]["plans"].size(), 3u);
  EXPECT_TRUE(r.contains("paper"));
  EXPECT_EQ(r["invariants"]["vacuous"], false);  // SAFED executions exist
  EXPECT_EQ(r["invariants"]["all_hold"], true);
  for (auto it = r["invariants"].begin(); it != r["invariants"].end(); ++it) {
    if (it.value().is_boolean() && it.key() != "vacuous") {
      EXPECT_TRUE(it.value().get<bool>()) << it.key();
    }
  }

  // The SAFED invariants, checked here from the counts and the plan files.
  const json& safed = r["planners"]["safed"];
  ASSERT_GE(safed["plans_found"].get<int>(), 1) << "the invariants would hold vacuously";
  EXPECT_EQ(safed["executions"].get<int>(), 2 * safed["plans_found"].get<int>());
  EXPECT_EQ(safed["tube_violations"], 0);
  EXPECT_EQ(safed["collisions"], 0);
  EXPECT_EQ(safed["domain_exits"], 0);
  EXPECT_EQ(safed["plan_check"]["passed"], safed["plans_found"]);
  ExpectStats(safed["tracking_error"], "safed tracking error");
  ExpectStats(safed["goal_error"], "safed goal error");
  int goal_checks = 0;
  for (const json& entry : safed["plans"]) {
    if (entry["status"] != "solved") continue;
    const planner::Plan plan = planner::ReadPlan(c.out + "/" + entry["file"].get<std::string>());
    ASSERT_TRUE(plan.tube.has_value());
    const double allowed = plan.goal.mu + EuclideanRadius(plan.eta.back(), plan.tube->lambda_min_m);
    for (const json& g : entry["goal_errors"]) {
      EXPECT_LE(g.get<double>(), allowed);
      ++goal_checks;
    }
  }
  EXPECT_EQ(goal_checks, safed["executions"].get<int>());

  // The certificate passes the gate for the bundle with the experiment's fresh key.
  ASSERT_TRUE(fs::exists(c.out + "/certificate.json"));
  const ModelBundle model = LoadModelBundle(c.bundle);
  const planner::AdmittedModel admitted = planner::AdmitCertificate(
      model, ReadFileBytes(c.out + "/certificate.json"), "certificate.json",
      {certificates::LoadPublicKey(c.out + "/auditor.pub")}, o.issued_at_unix_s + 1, 0.0);
  EXPECT_EQ(admitted.certificate.certificate_id, r["certification"]["certificate"]["id"]);
  EXPECT_EQ(admitted.tube.lambda, 1.0);
  EXPECT_EQ(admitted.tube.l_theta_w, 0.0);

  // The report: self-contained and small.
  const std::string html = ReadFileBytes(c.out + "/report.html");
  EXPECT_LT(html.size(), 2u << 20);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("id=\"results\""), std::string::npos);
  EXPECT_NE(html.find("certification_report.html"), std::string::npos);
  for (const char* forbidden : {"<script", "<link", "<img", "<iframe", "@import", "url(http",
                                "url('", "url(\"", "https://"}) {
    EXPECT_EQ(html.find(forbidden), std::string::npos) << forbidden;
  }
  std::string::size_type at = 0;
  while ((at = html.find("http://", at)) != std::string::npos) {  // only the SVG namespace
    EXPECT_EQ(html.compare(at, 26, "http://www.w3.org/2000/svg"), 0) << html.substr(at, 60);
    ++at;
  }
  EXPECT_TRUE(fs::exists(c.out + "/certification_report.html"));
  EXPECT_TRUE(fs::exists(c.out + "/validation.csv.json"));
}

// The bounded-gain controller end to end: certification states the controller, its exact
// projections and the interval route; SAFED plans with the shaped tube, every plan passes the
// independent check, and no execution leaves any projection, the tube, D or collides. The
// tube's position projection is narrower than the min-norm ball of the same metric.
TEST(Experiment, BoundedGainPlanarEndToEndKeepsTheGuarantee) {
  Case c;
  c.dir = testing::PlannerTestDir();
  c.bundle = testing::WriteBoundedGainPlanarBundle(c.dir + "/bundle");
  c.scenario = testing::WritePlanarExperimentScenario(c.dir + "/scenario.json");
  c.out = c.dir + "/out";
  const experiment::ExperimentOptions o = testing::ReducedExperimentOptions(3, 3, 5000);
  const experiment::ExperimentSummary s = experiment::RunExperiment(c.Inputs(), o);
  std::cout << s.BriefReport();
  ASSERT_EQ(s.status, experiment::ExperimentStatus::kInvariantsHold) << s.reason;
  const json r = json::parse(ReadFileBytes(c.out + "/results.json"));
  EXPECT_EQ(r["certified"], true);
  EXPECT_NEAR(r["constants"]["C1bar"]["value"].get<double>(), -1.0, 1e-9);  // exact: -I
  const json& safed = r["planners"]["safed"];
  ASSERT_GE(safed["plans_found"].get<int>(), 2);
  EXPECT_EQ(safed["plan_check"]["passed"], safed["plans_found"]);
  EXPECT_EQ(safed["tube_violations"], 0);
  EXPECT_EQ(safed["collisions"], 0);
  EXPECT_EQ(safed["domain_exits"], 0);
  EXPECT_EQ(safed["event_steps"]["projection_violations"], 0);
  EXPECT_EQ(safed["event_steps"]["domain_u_exits"], 0);

  const ModelBundle model = LoadModelBundle(c.bundle);
  const planner::AdmittedModel admitted = planner::AdmitCertificate(
      model, ReadFileBytes(c.out + "/certificate.json"), "certificate.json",
      {certificates::LoadPublicKey(c.out + "/auditor.pub")}, o.issued_at_unix_s + 1, 0.0);
  ASSERT_TRUE(admitted.tube.projections.has_value());
  const TubeProjections& p = *admitted.tube.projections;
  EXPECT_LT(p.position, 1.0 / std::sqrt(admitted.tube.lambda_min_m));
  for (const json& entry : safed["plans"]) {
    if (entry["status"] != "solved") continue;
    const planner::Plan plan = planner::ReadPlan(c.out + "/" + entry["file"].get<std::string>());
    ASSERT_TRUE(plan.tube.has_value() && plan.tube->projections.has_value());
    EXPECT_NEAR(entry["position_tube_m"]["final"].get<double>(), plan.eta.back() * p.position,
                1e-12);
    for (const json& g : entry["goal_errors"]) {
      EXPECT_LE(g.get<double>(), plan.goal.mu + plan.eta.back() * p.position);
    }
  }
}

// The invariants are not vacuous: with the executions' noise 30 times the declared bound (the
// certificate still holds for the data), SAFED's executions leave their tubes and the
// experiment says which invariant failed.
TEST(Experiment, NoiseBeyondTheCertifiedBoundBreaksTheInvariants) {
  const Case c = MakeCase();
  experiment::ExperimentOptions o = testing::ReducedExperimentOptions(1, 2, 2000);
  o.execute.noise_scale = 30.0;
  const experiment::ExperimentSummary s = experiment::RunExperiment(c.Inputs(), o);
  EXPECT_EQ(s.status, experiment::ExperimentStatus::kInvariantViolated);
  EXPECT_NE(s.reason.find("safed_zero_tube_violations"), std::string::npos) << s.reason;
  EXPECT_EQ(s.results["invariants"]["all_hold"], false);
  EXPECT_GT(s.results["planners"]["safed"]["tube_violations"].get<int>(), 0);
}

TEST(Experiment, RefusedCertificationRunsOnlyTheNaiveBaseline) {
  const Case c = MakeCase(2.0);  // C1 = (2 lambda - 3) I = +I: not contracting
  const experiment::ExperimentSummary s =
      experiment::RunExperiment(c.Inputs(), testing::ReducedExperimentOptions(1, 1, 2000));
  EXPECT_EQ(s.status, experiment::ExperimentStatus::kRefused);
  const json r = json::parse(ReadFileBytes(c.out + "/results.json"));
  EXPECT_EQ(r["certified"], false);
  EXPECT_FALSE(r["certification"]["reasons"].empty());
  bool c1_reason = false;  // the exact bound exists (+1) but is not < 0
  for (const json& reason : r["certification"]["reasons"])
    c1_reason |= reason.get<std::string>().rfind("C1bar", 0) == 0;
  EXPECT_TRUE(c1_reason) << r["certification"]["reasons"];
  EXPECT_GT(r["constants"]["C1bar"]["value"].get<double>(), 0.0);
  EXPECT_FALSE(fs::exists(c.out + "/certificate.json"));  // never a certificate for a refusal
  for (const char* name : {"safed", "unsafe"}) {
    EXPECT_EQ(r["planners"][name]["plans_found"], 0) << name;
    EXPECT_EQ(
        r["planners"][name]["reason"].get<std::string>().rfind("refused: certification refused", 0),
        0u)
        << name;
    EXPECT_TRUE(r["planners"][name]["tube_violations"].is_null()) << name;  // nothing checked
  }
  // No SAFED execution: the invariants are vacuous, all_hold is null (not true).
  EXPECT_EQ(r["invariants"]["vacuous"], true);
  EXPECT_TRUE(r["invariants"]["all_hold"].is_null());
  EXPECT_EQ(r["planners"]["naive"]["plans_found"], 1);
  EXPECT_EQ(r["planners"]["naive"]["executions"], 1);
  EXPECT_TRUE(r["planners"]["naive"]["tube_violations"].is_null());  // no certified tube
  EXPECT_TRUE(fs::exists(c.out + "/report.html"));
  EXPECT_TRUE(fs::exists(c.out + "/certification_report.html"));
}

TEST(Experiment, InvalidOptionsAndInputsNameTheValue) {
  const Case c = MakeCase();
  auto expect_error = [&](const experiment::ExperimentInputs& in,
                          const experiment::ExperimentOptions& o, const std::string& fragment) {
    try {
      experiment::RunExperiment(in, o);
      ADD_FAILURE() << "no error; expected " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  experiment::ExperimentOptions o = testing::ReducedExperimentOptions(1, 1, 2000);
  o.safed.plans = 0;
  expect_error(c.Inputs(), o, "safed plans must be >= 1, got 0");
  o = testing::ReducedExperimentOptions(1, 1, 2000);
  o.naive.runs = 0;
  expect_error(c.Inputs(), o, "naive runs must be >= 1, got 0");
  o = testing::ReducedExperimentOptions(1, 1, 2000);
  experiment::ExperimentInputs in = c.Inputs();
  WriteFileAtomic(c.dir + "/a_file", "x");
  in.out_dir = c.dir + "/a_file/out";
  expect_error(in, o, "cannot create the output folder");
  in = c.Inputs();
  const auto other = MakeTrueSystem("toy1d");
  in.system = other.get();
  expect_error(in, o, "the bundle is for system 'planar', the true system is 'toy1d'");
  in = c.Inputs();
  in.out_dir = c.bundle + "/out";
  expect_error(in, o, "the output folder may not be inside the bundle");
}

TEST(Experiment, PaperDefaults) {
  experiment::ExperimentOptions o;
  experiment::PaperBudgets("jackal", &o);
  EXPECT_EQ(o.safed.plans, 8);
  EXPECT_EQ(o.unsafe.plans, 5);
  EXPECT_EQ(o.naive.runs, 3);
  experiment::PaperBudgets("quad10d", &o);
  EXPECT_EQ(o.naive.plans, 20);
  EXPECT_EQ(o.naive.runs, 5);
  EXPECT_EQ(experiment::PaperValidationRows("quad10d"), 100000);
  experiment::CertificationDefaults("quad10d", &o);
  EXPECT_EQ(o.validation_rows, 100000);
  EXPECT_EQ(o.certify.phi_num_batches, 50);
  experiment::CertificationDefaults("jackal", &o);
  EXPECT_EQ(o.validation_rows, 110000);
  EXPECT_EQ(o.certify.phi_num_batches, 250);
  EXPECT_THROW(experiment::CertificationDefaults("mars", &o), InputError);
  EXPECT_TRUE(experiment::PaperResults("toy1d").is_null());
  EXPECT_DOUBLE_EQ(
      experiment::PaperResults("jackal")["safed"]["tracking_error"]["mean"].get<double>(), 0.193);
  EXPECT_THROW(experiment::PaperBudgets("mars", &o), InputError);
}

}  // namespace
}  // namespace safed
