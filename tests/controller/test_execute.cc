// Closed-loop execution on a certified synthetic model: a double integrator
// with a constant CCM whose certificate (signed with a test key) passes the gate, executing a
// hand-written feasible nominal trajectory on its true system.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/error.h"
#include "execute/certified.h"
#include "execute/execute.h"
#include "tests/controller/execute_test_util.h"

namespace safed {
namespace {

using execute::ExecuteOptions;
using execute::ExecuteStatus;
using execute::ExecutionSummary;
using testing::CertifiedCase;

// A test folder holding a certified double integrator and the plan: accelerate, coast,
// brake (2 s edges, 10 grid intervals each: a 0.2 s grid).
struct Fixture {
  explicit Fixture(const std::vector<double>& inputs = {0.5, 0.0, -0.5},
                   const Eigen::Vector2d& x0 = Eigen::Vector2d(-1.5, 0))
      : dir(testing::PlannerTestDir()), certified(testing::CertifiedDoubleIntegrator(dir)) {
    std::vector<Eigen::VectorXd> u;
    for (double a : inputs) u.push_back(Eigen::VectorXd::Constant(1, a));
    plan = testing::CertifiedNominalPlan(certified, x0, u, 2.0, 10, {0}, 0.05);
  }
  std::unique_ptr<execute::CertifiedExecution> Load() const {
    return testing::LoadCertified(certified, plan, dir);
  }
  // Loads (gate first) and executes.
  ExecutionSummary Execute(const ExecuteOptions& o) const {
    return execute::ExecutePlan(Load()->Problem(), o);
  }
  std::string dir;
  CertifiedCase certified;
  planner::Plan plan;
};

ExecuteOptions Options(int runs, double noise_scale = 1.0, std::uint64_t seed = 1) {
  ExecuteOptions o;
  o.runs = runs;
  o.noise_scale = noise_scale;
  o.seed = seed;
  return o;
}

TEST(Execute, CertifiedRunsStayInsideTheTube) {
  const Fixture f;
  const ExecutionSummary s = f.Execute(Options(20, 1.0, 3));
  EXPECT_EQ(s.status, ExecuteStatus::kInsideTube) << s.BriefReport();
  ASSERT_EQ(s.runs.size(), 20u);
  EXPECT_EQ(s.control_steps, 600);  // 6 s at 100 Hz
  EXPECT_LT(s.max_nominal_deviation, 1e-9);
  EXPECT_TRUE(s.tube_within_delta_u_radius);  // the double integrator's delta_u holds everywhere
  for (const execute::RunResult& r : s.runs) {
    const execute::EventCounts& e = r.events;
    EXPECT_EQ(e.tube_violations, 0) << "run " << r.run;
    EXPECT_EQ(e.euclidean_violations, 0) << "run " << r.run;
    EXPECT_EQ(e.domain_x_exits + e.domain_u_exits + e.collisions, 0) << "run " << r.run;
    EXPECT_EQ(e.geodesic_fallbacks + e.infeasible_feedback, 0) << "run " << r.run;
    EXPECT_LT(r.worst_distance_ratio, 1.0);
    EXPECT_GT(r.tracking_error.worst, 0.0);  // the noise does move the state
    EXPECT_TRUE(r.goal_reached);
    // Trajectories: every 10th control step and the final time.
    EXPECT_EQ(r.trajectory.t_s.size(), 61u);
    EXPECT_EQ(r.trajectory.t_s.back(), f.plan.t_s.back());
  }
  EXPECT_FALSE(s.collisions_checked);
  EXPECT_EQ(s.tracking_error.count, 20 * 601);
}

TEST(Execute, NoiseBeyondTheCertifiedBoundLeavesTheTube) {
  // The check can fail: noise draws 30 times the declared bound (which w covers) push the
  // state out of the tube in every run (at scale 1 the worst ratio sqrt(E) / eta is 0.44,
  // reached in the first steps, where eta is smallest).
  const ExecutionSummary s = Fixture().Execute(Options(20, 30.0));
  EXPECT_EQ(s.status, ExecuteStatus::kViolated);
  EXPECT_GT(s.events.tube_violations, 0);
  EXPECT_EQ(s.runs_with_tube_violation, 20) << s.BriefReport();
  EXPECT_GT(s.worst_distance_ratio, 1.0);
  EXPECT_NE(s.reason.find("left the tube"), std::string::npos) << s.reason;
}

TEST(Execute, NoiseOffTracksTheNominalExactly) {
  // The model is the true system's mean, so without noise the simulated state follows x*
  // to rounding and the feedback stays zero.
  const ExecutionSummary s = Fixture().Execute(Options(1, 0.0));
  EXPECT_LT(s.tracking_error.worst, 1e-12);
  EXPECT_LT(s.runs[0].goal_error, 1e-12);
}

TEST(Execute, SeededAndDeterministic) {
  const Fixture f;
  const ExecutionSummary a = f.Execute(Options(3, 1.0, 11)), b = f.Execute(Options(3, 1.0, 11));
  const ExecutionSummary c = f.Execute(Options(3, 1.0, 12));
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(a.runs[r].trajectory.x, b.runs[r].trajectory.x);
    EXPECT_EQ(a.runs[r].seed, b.runs[r].seed);
    EXPECT_NE(a.runs[r].trajectory.x, c.runs[r].trajectory.x);
  }
  EXPECT_NE(a.runs[0].trajectory.x, a.runs[1].trajectory.x);  // independent streams
}

TEST(Execute, ControlRateAndSimulationStep) {
  // 20 Hz control over 0.01 s simulation steps: 5 steps per control period; still inside.
  const Fixture f;
  ExecuteOptions o = Options(5);
  o.control_period_s = 0.05;
  const ExecutionSummary s = f.Execute(o);
  EXPECT_EQ(s.sim_steps_per_control, 5);
  EXPECT_EQ(s.control_steps, 120);
  EXPECT_EQ(s.status, ExecuteStatus::kInsideTube) << s.BriefReport();
  // A period that is no multiple of the step, or does not divide the 0.2 s grid: input errors.
  o.control_period_s = 0.015;
  EXPECT_THROW(f.Execute(o), InputError);
  o.control_period_s = 0.03;
  EXPECT_THROW(f.Execute(o), InputError);
  EXPECT_THROW(f.Execute(Options(0)), InputError);
}

TEST(Execute, CountsCollisionsWithTheWorkspace) {
  const Fixture f;
  const auto loaded = f.Load();
  planner::Workspace w;
  w.position_indices = {0};
  w.lower = Eigen::VectorXd::Constant(1, -10);
  w.upper = Eigen::VectorXd::Constant(1, 10);
  planner::Obstacle wall;  // the nominal passes p = 0 at t = 2.5 s
  wall.kind = planner::Obstacle::Kind::kBox;
  wall.lower = Eigen::VectorXd::Constant(1, -0.05);
  wall.upper = Eigen::VectorXd::Constant(1, 0.05);
  w.obstacles.push_back(wall);
  execute::ExecuteProblem p = loaded->Problem();
  p.workspace = &w;
  const ExecutionSummary s = execute::ExecutePlan(p, Options(2));
  EXPECT_TRUE(s.collisions_checked);
  EXPECT_EQ(s.runs_with_collision, 2);
  EXPECT_EQ(s.status, ExecuteStatus::kViolated);
}

TEST(Execute, RefusesAPlanOutsideTheCertifiedDomain) {
  // Accelerating for 6 s takes v to 6 > 2, outside D_x.
  const Fixture f({1.0, 1.0, 1.0});
  try {
    f.Execute(Options(1));
    ADD_FAILURE() << "not refused";
  } catch (const CheckRefused& e) {
    EXPECT_NE(std::string(e.what()).find("leaves the certified domain"), std::string::npos)
        << e.what();
  }
  ExecuteOptions o = Options(1);
  o.allow_outside_domain = true;
  const ExecutionSummary s = f.Execute(o);
  EXPECT_FALSE(s.nominal_inside_domain);
  EXPECT_GT(s.events.domain_x_exits, 0);
}

TEST(Execute, RefusesAPlanThatIsNotASolutionOfTheModel) {
  Fixture f;
  f.plan.x_star(7, 1) += 0.01;
  EXPECT_THROW(f.Execute(Options(1)), CheckRefused);
}

TEST(Execute, CertifiedLoadingRefusals) {
  Fixture f;
  // Another system in the plan.
  planner::Plan other = f.plan;
  other.system = "toy1d";
  EXPECT_THROW(testing::LoadCertified(f.certified, other, f.dir), CheckRefused);
  // Another model.json digest.
  other = f.plan;
  other.model_sha256 = std::string(64, 'b');
  EXPECT_THROW(testing::LoadCertified(f.certified, other, f.dir), CheckRefused);
  // Made under another certificate.
  other = f.plan;
  other.certificate->sha256 = std::string(64, 'c');
  EXPECT_THROW(testing::LoadCertified(f.certified, other, f.dir), CheckRefused);
  // Other tube constants.
  other = f.plan;
  other.tube->phi = 0.5;
  EXPECT_THROW(testing::LoadCertified(f.certified, other, f.dir), CheckRefused);
  // An untrusted signer: the gate refuses.
  CertifiedCase untrusted = f.certified;
  untrusted.public_key_path =
      testing::WriteTestPublicKey(f.dir, testing::PlannerTestKey(0x11), "other");
  try {
    testing::LoadCertified(untrusted, f.plan, f.dir);
    ADD_FAILURE() << "not refused";
  } catch (const CheckRefused& e) {
    EXPECT_NE(std::string(e.what()).find("certificate invalid (signature)"), std::string::npos)
        << e.what();
  }
  // An expired certificate.
  CertifiedCase late = f.certified;
  late.now_unix_s = 4102444800;  // 2100-01-01
  EXPECT_THROW(testing::LoadCertified(late, f.plan, f.dir), CheckRefused);
  // A true system other than the plan's.
  CertifiedCase wrong_system = f.certified;
  wrong_system.system = [] { return MakeTrueSystem("toy1d"); };
  EXPECT_THROW(testing::LoadCertified(wrong_system, f.plan, f.dir), CheckRefused);
}

TEST(Execute, RolloutsJson) {
  const Fixture f;
  const auto loaded = f.Load();
  ExecuteOptions o = Options(2);
  o.keep_every = 50;
  const ExecutionSummary s = execute::ExecutePlan(loaded->Problem(), o);
  const nlohmann::json j = execute::RolloutsJson(s, loaded->Problem(), o, loaded->Provenance());
  EXPECT_EQ(j["format"], "safed-rollouts/1");
  EXPECT_EQ(j["system"], "double_integrator");
  EXPECT_EQ(j["provenance"]["certificate"]["id"], "planner-test-double_integrator");
  EXPECT_EQ(j["provenance"]["plan"]["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(j["summary"]["status"], "inside_tube");
  EXPECT_EQ(j["options"]["seed"], "1");
  ASSERT_EQ(j["runs"].size(), 2u);
  const auto& t = j["runs"][1]["trajectory"];
  EXPECT_EQ(t["t_s"].size(), 13u);  // 600 / 50 + 1
  EXPECT_EQ(t["x"][0].size(), 2u);
  EXPECT_EQ(t["u"][0].size(), 1u);
  EXPECT_EQ(t["eta"].size(), t["distance"].size());
  EXPECT_TRUE(j["summary"]["controller_time_s"]["p99"].is_number());
  EXPECT_EQ(j["summary"]["tube_violations"], 0);
  EXPECT_EQ(j["runs"][0]["geodesic_fallbacks"], 0);
}

}  // namespace
}  // namespace safed
