// The planner library: plan files, scenarios, the KD-tree, SAFED RRT and its baselines, the
// gate in front of it and the independent checker, on a synthetic certified planar double
// integrator (tests/planner/planner_test_util.h).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "certificates/gate.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "controller/tube_shape.h"
#include "planner/admission.h"
#include "planner/check.h"
#include "planner/nearest.h"
#include "planner/plan.h"
#include "planner/propagate.h"
#include "planner/rrt.h"
#include "planner/scenario.h"
#include "tests/planner/planner_test_util.h"

namespace safed::planner {
namespace {

using safed::testing::FailedCheck;
using safed::testing::PlannerTestDir;

// ---- a certified planar problem ---------------------------------------------------------

// The planar bundle, its certificate and a planar scenario in a fresh folder.
struct PlanarFixture : safed::testing::CertifiedProblem {
  explicit PlanarFixture(const std::string& scenario_text = safed::testing::PlanarScenarioText())
      : CertifiedProblem(Prepare(scenario_text), safed::testing::PlanarConstants()) {}
  static std::string Prepare(const std::string& scenario_text) {
    const std::string dir = PlannerTestDir();
    safed::testing::WritePlanarBundle(dir + "/bundle");
    WriteFileAtomic(dir + "/scenario.json", scenario_text);
    return dir;
  }
};

// ---- plan files ---------------------------------------------------------------------------

TEST(PlanFile, RoundTripsExactlyAndRefusesWithTheJsonPathNamed) {
  const PlanarFixture fx;
  const PlanResult r = fx.Run(PlannerKind::kSafed, 3);
  ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
  const std::string text = PlanToJsonText(*r.plan);
  const std::string path = fx.dir + "/plan.json";
  WritePlan(path, *r.plan);
  EXPECT_EQ(ReadFileBytes(path), text);
  const Plan back = ReadPlan(path);
  EXPECT_EQ(PlanToJsonText(back), text);  // every double round-trips
  EXPECT_EQ(back.x_star, r.plan->x_star);
  EXPECT_EQ(back.eta, r.plan->eta);
  ASSERT_TRUE(back.tree.has_value());
  EXPECT_EQ(back.tree->parent, r.plan->tree->parent);

  auto expect_refused = [&](const std::string& bad, const std::string& fragment) {
    SCOPED_TRACE(fragment);
    try {
      PlanFromJsonText(bad, "p.json");
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  nlohmann::json j = nlohmann::json::parse(text);
  nlohmann::json bad = j;
  bad["x_star"][1][2] = "x";
  expect_refused(bad.dump(), "p.json: field 'x_star[1][2]'");
  bad = j;
  bad["extra"] = 1;
  expect_refused(bad.dump(), "p.json: field 'extra'");
  bad = j;
  bad.erase("eta");
  expect_refused(bad.dump(), "field 'eta'");
  bad = j;
  bad["u_star"][0][0] = 0.123456;
  expect_refused(bad.dump(), "u_star[1]");  // not constant over the edge
  bad = j;
  bad.erase("certificate");
  expect_refused(bad.dump(), "field 'certificate'");
  bad = j;
  bad["tube"]["lambda_min_M"] = -1;
  expect_refused(bad.dump(), "field 'tube'");
  bad = j;
  bad["tube"].erase("delta_u_radius");
  expect_refused(bad.dump(), "field 'tube.delta_u_radius'");
  for (const nlohmann::json& r : {nlohmann::json(0.0), nlohmann::json(-1.0), nlohmann::json("1")}) {
    bad = j;
    bad["tube"]["delta_u_radius"] = r;
    expect_refused(bad.dump(), "field 'tube.delta_u_radius'");
  }
  // The certificate's radius is carried; null stands for no limit (infinity) and round-trips.
  EXPECT_EQ(j["tube"]["delta_u_radius"], safed::testing::kTestDeltaURadius);
  bad = j;
  bad["tube"]["delta_u_radius"] = nullptr;
  const Plan unlimited = PlanFromJsonText(bad.dump(), "p.json");
  EXPECT_TRUE(std::isinf(unlimited.tube->delta_u_radius));
  EXPECT_TRUE(nlohmann::json::parse(PlanToJsonText(unlimited))["tube"]["delta_u_radius"].is_null());
  bad = j;
  bad["seed"] = 3;
  expect_refused(bad.dump(), "field 'seed'");
  bad = j;
  bad["tree"]["parent"][2] = 7;
  expect_refused(bad.dump(), "tree.parent[2]");
  // Duplicate members are refused too (nlohmann alone would keep the last).
  std::string dup = text;
  dup.insert(dup.find("\"format\""), "\"dt_s\": 1, ");
  expect_refused(dup, "p.json");
}

// ---- scenarios ----------------------------------------------------------------------------

TEST(Scenario, GeometryOfObstaclesAndBounds) {
  Workspace w;
  w.position_indices = {0, 1, 2};
  w.lower = Eigen::Vector3d(-5, -5, -5);
  w.upper = Eigen::Vector3d(5, 5, 5);
  Obstacle box;
  box.kind = Obstacle::Kind::kBox;
  box.lower = Eigen::Vector3d(1, 1, 1);
  box.upper = Eigen::Vector3d(2, 2, 2);
  Obstacle cyl;
  cyl.kind = Obstacle::Kind::kCylinder;
  cyl.center = Eigen::Vector2d(-2, 0);
  cyl.radius_m = 0.5;
  cyl.axis_lower = 0;
  cyl.axis_upper = 1;
  Obstacle sphere;
  sphere.kind = Obstacle::Kind::kSphere;
  sphere.center = Eigen::Vector3d(0, -3, 0);
  sphere.radius_m = 1;
  EXPECT_DOUBLE_EQ(box.Distance(Eigen::Vector3d(3, 1.5, 1.5)), 1.0);
  EXPECT_DOUBLE_EQ(box.Distance(Eigen::Vector3d(3, 3, 1.5)), std::sqrt(2.0));
  EXPECT_DOUBLE_EQ(box.Distance(Eigen::Vector3d(1.5, 1.5, 1.5)), 0.0);
  EXPECT_DOUBLE_EQ(cyl.Distance(Eigen::Vector3d(-2, 1.5, 0.5)), 1.0);
  EXPECT_DOUBLE_EQ(cyl.Distance(Eigen::Vector3d(-2, 0, 3)), 2.0);  // above the cap
  EXPECT_DOUBLE_EQ(cyl.Distance(Eigen::Vector3d(-2, 1.5, 4)), std::hypot(1.0, 3.0));
  EXPECT_DOUBLE_EQ(sphere.Distance(Eigen::Vector3d(0, 0, 0)), 2.0);
  w.obstacles = {box, cyl, sphere};
  w.robot_radius_m = 0.25;
  EXPECT_DOUBLE_EQ(w.Clearance(Eigen::Vector3d(4.5, 4, 4)), 0.5);  // the bounds
  EXPECT_TRUE(w.BallFree(Eigen::Vector3d(3, 1.5, 1.5), 0.7));
  EXPECT_FALSE(w.BallFree(Eigen::Vector3d(3, 1.5, 1.5), 0.75));  // 0.75 + 0.25 = distance
  EXPECT_FALSE(w.BallFree(Eigen::Vector3d(6, 0, 0), 0.0));       // outside the bounds
}

TEST(Scenario, ShippedScenariosReadAndRefusalsNameTheField) {
  for (const char* name : {"quad10d", "crazyflie", "jackal"}) {
    SCOPED_TRACE(name);
    const Scenario s =
        ReadScenario(std::string(SAFED_SOURCE_DIR) + "/datasets/scenarios/" + name + ".json");
    EXPECT_EQ(s.system, name);
    EXPECT_FALSE(s.workspace.obstacles.empty());
    const PlannerOptions o = PlannerOptionsFromJson(s.planner_options, s.source);
    EXPECT_TRUE(o.IsValid(nullptr));
    for (std::uint64_t seed : {1, 2, 3}) {
      const StartGoal sg = ResolveStartGoal(s, seed);
      EXPECT_TRUE(s.workspace.BallFree(s.workspace.Position(sg.start), 0.0));
    }
  }
  const Scenario jackal =
      ReadScenario(std::string(SAFED_SOURCE_DIR) + "/datasets/scenarios/jackal.json");
  ASSERT_EQ(jackal.regions.size(), 1u);
  EXPECT_EQ(jackal.regions[0].lower, Eigen::Vector2d(-2.5, -2.1));
  EXPECT_EQ(jackal.workspace.obstacles.size(), 5u);  // two barrels plus three more

  auto expect_refused = [](const std::string& text, const std::string& fragment) {
    SCOPED_TRACE(fragment);
    try {
      ScenarioFromJsonText(text, "s.json", 4, 2);
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  nlohmann::json j = nlohmann::json::parse(safed::testing::PlanarScenarioText());
  nlohmann::json bad = j;
  bad["obstacles"][2]["radius_m"] = -1;
  expect_refused(bad.dump(), "s.json: field 'obstacles[2].radius_m'");
  bad = j;
  bad["obstacles"][0]["kind"] = "cone";
  expect_refused(bad.dump(), "field 'obstacles[0].kind'");
  bad = j;
  bad["start"] = {1, 2, 3};
  expect_refused(bad.dump(), "field 'start'");
  bad = j;
  bad["goal"]["mu"] = 0;
  expect_refused(bad.dump(), "field 'goal.mu'");
  bad = j;
  bad["planner"]["num_candidate_controls"] = 0;
  bad["colour"] = "red";
  expect_refused(bad.dump(), "field 'colour'");
  bad = j;
  bad["bounds"]["upper"][0] = -6;
  expect_refused(bad.dump(), "field 'bounds.upper'");
  // Planner options are checked member by member too.
  EXPECT_THROW(PlannerOptionsFromJson({{"dt_s", -1}}, "s.json"), InputError);
  EXPECT_THROW(PlannerOptionsFromJson({{"speed", 1}}, "s.json"), InputError);
}

// ---- nearest neighbours -------------------------------------------------------------------

TEST(NearestIndex, AgreesWithBruteForce) {
  Rng rng(11);
  const std::vector<int> indices = {0, 2, 3};
  const std::vector<double> weights = {1.0, 0.5, 2.0};
  NearestIndex index(indices, weights, 3000);
  Eigen::MatrixXd nodes(3000, 5);
  int checked = 0;
  for (int i = 0; i < 3000; ++i) {
    Eigen::VectorXd x(5);
    for (int k = 0; k < 5; ++k) x[k] = rng.Uniform(-1, 1);
    nodes.row(i) = x.transpose();
    index.Add(x);
    if (i % 100 != 0) continue;
    for (int q = 0; q < 20; ++q) {
      Eigen::VectorXd y(5);
      for (int k = 0; k < 5; ++k) y[k] = rng.Uniform(-1.2, 1.2);
      double d_tree = 0, d_brute = 0;
      const int a = index.Nearest(y, &d_tree);
      const int b = BruteForceNearest(nodes.topRows(i + 1), indices, weights, y, &d_brute);
      EXPECT_EQ(d_tree, d_brute);
      EXPECT_EQ(a, b);  // ties have probability zero here
      EXPECT_EQ(index.SquaredDistance(nodes.row(a).transpose(), y), d_tree);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 600);
  EXPECT_EQ(index.size(), 3000u);
  // Retired nodes (the planner's dead ends) are never returned.
  std::vector<bool> active(3000, true);
  for (int i = 0; i < 3000; i += 3) {
    index.Remove(i);
    active[i] = false;
  }
  EXPECT_EQ(index.active_size(), 2000u);
  for (int q = 0; q < 200; ++q) {
    Eigen::VectorXd y(5);
    for (int k = 0; k < 5; ++k) y[k] = rng.Uniform(-1.2, 1.2);
    double d_tree = 0, d_brute = 0;
    const int a = index.Nearest(y, &d_tree);
    EXPECT_EQ(a, BruteForceNearest(nodes, indices, weights, y, &d_brute, active));
    EXPECT_EQ(d_tree, d_brute);
    EXPECT_NE(a % 3, 0);
  }
}

// ---- the tube along an edge ---------------------------------------------------------------

TEST(Propagate, TubeMatchesTheClosedFormForAConstantDisturbanceTerm) {
  const PlanarFixture fx;
  const TubeConstants k = fx.admitted->tube;
  const EdgeTrajectory e = IntegrateLearnedDyn(*fx.model.dynamics, Eigen::Vector4d(0, 0, 0.5, 0),
                                               Eigen::Vector2d(0.2, -0.1), 0.5, 5);
  // Exact for a double integrator: RK4 integrates polynomials of degree <= 4 exactly.
  EXPECT_NEAR(e.x(5, 0), 0.5 * 0.5 + 0.5 * 0.2 * 0.25, 1e-15);
  EXPECT_NEAR(e.x(5, 3), -0.05, 1e-15);
  const std::vector<double> eta = TrkErrBnd(*fx.model.metric, *fx.model.disturbance, k, e.x,
                                            Eigen::Vector2d(0.2, -0.1), 0.5, 0.01);
  const double b = TubeDisturbanceTerm(*fx.model.metric, *fx.model.disturbance,
                                       e.x.row(0).transpose(), Eigen::Vector2d(0.2, -0.1), k.phi);
  // RK4 on the scalar ODE: fourth order, |a h| = 0.08.
  for (int i = 0; i <= 5; ++i)
    EXPECT_NEAR(eta[i], TubeClosedForm(0.01, b, 0.1 * i, k), 1e-6 * eta[i]);
}

// ---- planning -----------------------------------------------------------------------------

TEST(SafedRrt, PlansPassTheIndependentCheckerForEverySeed) {
  const PlanarFixture fx;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SCOPED_TRACE(seed);
    const PlanResult r = fx.Run(PlannerKind::kSafed, seed);
    ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
    const CheckReport c = fx.Check(*r.plan);
    EXPECT_TRUE(c.passed()) << c.BriefReport();
    EXPECT_TRUE(c.tube_checked);
    EXPECT_LT(c.max_state_deviation, 1e-12);  // linear dynamics: RK4 is exact
    EXPECT_GT(c.min_clearance_m, 0.0);
    EXPECT_EQ(r.plan->planner, PlannerKind::kSafed);
    EXPECT_EQ(r.plan->certificate->sha256, fx.admitted->certificate.sha256);
    EXPECT_EQ(r.plan->eta[0], 0.01);
  }
}

TEST(SafedRrt, IsDeterministicForASeed) {
  const PlanarFixture fx;
  const PlanResult a = fx.Run(PlannerKind::kSafed, 7), b = fx.Run(PlannerKind::kSafed, 7);
  ASSERT_EQ(a.summary.status, PlanStatus::kSolved);
  EXPECT_EQ(PlanToJsonText(*a.plan), PlanToJsonText(*b.plan));
  EXPECT_EQ(a.summary.iterations, b.summary.iterations);
  const PlanResult c = fx.Run(PlannerKind::kSafed, 8);
  ASSERT_EQ(c.summary.status, PlanStatus::kSolved);
  EXPECT_NE(PlanToJsonText(*a.plan), PlanToJsonText(*c.plan));
}

// A control sampler of the user's: bang-bang controls at 0.8 of U's corners. SAFED plans with
// it, every edge's control is one of its draws, and the plan passes the independent checker;
// a sampler that returns the wrong size is refused by name.
class CornerControls final : public ControlSampler {
 public:
  CornerControls(Eigen::VectorXd lo, Eigen::VectorXd hi) : lo_(std::move(lo)), hi_(std::move(hi)) {}
  void Sample(Rng& rng, const Eigen::VectorXd&, double, Eigen::VectorXd* u) override {
    ++calls;
    u->resize(lo_.size());
    for (Eigen::Index i = 0; i < u->size(); ++i) {
      (*u)[i] = 0.8 * (rng.Uniform01() < 0.5 ? lo_[i] : hi_[i]);
    }
  }
  int calls = 0;

 private:
  Eigen::VectorXd lo_, hi_;
};

class WrongSize final : public ControlSampler {
 public:
  void Sample(Rng&, const Eigen::VectorXd&, double, Eigen::VectorXd* u) override { u->resize(1); }
};

TEST(PlannerParts, ACustomControlSamplerPlansAndPassesTheChecker) {
  const PlanarFixture fx;
  CornerControls corners(fx.u_lower, fx.u_upper);
  PlanProblem problem = fx.Problem(PlannerKind::kSafed, 3);
  problem.control_sampler = &corners;
  Rng rng(3);
  const PlanResult r = PlanRrt(problem, fx.Options(PlannerKind::kSafed), rng);
  ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
  EXPECT_GT(corners.calls, 0);
  for (Eigen::Index i = 0; i < r.plan->u_star.rows(); ++i) {
    for (Eigen::Index j = 0; j < r.plan->u_star.cols(); ++j) {
      const double u = r.plan->u_star(i, j);
      EXPECT_TRUE(u == 0.8 * fx.u_lower[j] || u == 0.8 * fx.u_upper[j]) << u;
    }
  }
  const CheckReport c = fx.Check(*r.plan);
  EXPECT_TRUE(c.passed()) << c.BriefReport();

  WrongSize wrong;
  problem.control_sampler = &wrong;
  Rng rng2(3);
  try {
    PlanRrt(problem, fx.Options(PlannerKind::kSafed), rng2);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("control sampler returned 1 inputs"), std::string::npos)
        << e.what();
  }
}

// A check of the user's: a keep-out half-plane (the second position above y_max) on every grid
// point of an edge. It runs after the kind's own checks, so the refusals it counts are edges
// those passed; the plan keeps out and still passes the independent checker.
class KeepBelow final : public EdgeCheckStep {
 public:
  KeepBelow(int index, double y_max) : index_(index), y_max_(y_max) {}
  EdgeVerdict Check(const CandidateEdge& e) override {
    ++calls;
    for (Eigen::Index k = 0; k < e.nominal.x.rows(); ++k) {
      if (e.nominal.x(k, index_) > y_max_) return EdgeVerdict::kExtraCheck;
    }
    return EdgeVerdict::kPass;
  }
  int calls = 0;

 private:
  int index_;
  double y_max_;
};

TEST(PlannerParts, AnExtraEdgeCheckRefusesMoreEdgesAndThePlanKeepsOut) {
  const PlanarFixture fx;
  const int y = fx.scenario.workspace.position_indices[1];
  KeepBelow keep_below(y, 0.3);
  PlanProblem problem = fx.Problem(PlannerKind::kSafed, 3);
  problem.extra_edge_check = &keep_below;
  Rng rng(3);
  const PlanResult r = PlanRrt(problem, fx.Options(PlannerKind::kSafed), rng);
  ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
  EXPECT_GT(r.summary.rejected_extra_check, 0);
  EXPECT_GE(keep_below.calls, r.summary.rejected_extra_check + r.summary.tree_nodes - 1);
  EXPECT_LE(r.plan->x_star.col(y).maxCoeff(), 0.3);
  const CheckReport c = fx.Check(*r.plan);
  EXPECT_TRUE(c.passed()) << c.BriefReport();
  // Without it the same seed's tree goes above the line.
  Rng rng2(3);
  const PlanResult free =
      PlanRrt(fx.Problem(PlannerKind::kSafed, 3), fx.Options(PlannerKind::kSafed), rng2);
  ASSERT_TRUE(free.tree.has_value());
  EXPECT_GT(free.tree->states.col(y).maxCoeff(), 0.3);
}

// The planar scenario with a closed box around the goal: no plan exists.
std::string BoxedGoalScenario() {
  return safed::testing::PlanarScenarioText(
      R"(, {"kind": "box", "lower": [3, -1.5], "upper": [4.8, -1.2]},
         {"kind": "box", "lower": [3, 1.2], "upper": [4.8, 1.5]},
         {"kind": "box", "lower": [3, -1.5], "upper": [3.3, 1.5]},
         {"kind": "box", "lower": [4.5, -1.5], "upper": [4.8, 1.5]})");
}

// The caller's stop request, asked every 16 iterations, ends a run that would go on (a goal in
// a closed box) with its reason.
TEST(PlannerParts, AStopRequestEndsTheRunWithItsReason) {
  const PlanarFixture boxed(BoxedGoalScenario());
  PlanProblem problem = boxed.Problem(PlannerKind::kSafed, 3);
  int asked = 0;
  problem.stop_requested = [&asked] { return ++asked >= 2; };
  PlannerOptions options = boxed.Options(PlannerKind::kSafed);
  options.max_iterations = 1000000;
  options.max_wall_time_s = 0.0;
  Rng rng(3);
  const PlanResult r = PlanRrt(problem, options, rng);
  EXPECT_EQ(r.summary.status, PlanStatus::kNoPlanWithinBudget);
  EXPECT_EQ(r.summary.reason, "stopped at the caller's request");
  EXPECT_EQ(r.summary.iterations, 32);
  EXPECT_EQ(asked, 2);
}

TEST(SafedRrt, UnreachableGoalEndsWithNoPlanWithinBudget) {
  const PlanarFixture fx(BoxedGoalScenario());
  const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 1500);
  EXPECT_EQ(r.summary.status, PlanStatus::kNoPlanWithinBudget);
  EXPECT_FALSE(r.plan.has_value());
  EXPECT_EQ(r.summary.iterations, 1500);
  EXPECT_NE(r.summary.reason.find("1500 iterations"), std::string::npos) << r.summary.reason;
  EXPECT_GT(r.summary.rejected_collision, 0);
}

// A certificate whose tube cannot fit after one edge is refused at once, with the numbers,
// and only where it certainly cannot (the planar bundle: constant metric, constant w).
struct PlanarCertified : safed::testing::CertifiedProblem {
  explicit PlanarCertified(const TubeConstants& c)
      : CertifiedProblem(PlanarFixture::Prepare(safed::testing::PlanarScenarioText()), c) {}
};

TEST(SafedRrt, ATubeThatCannotFitAfterOneEdgeIsRefusedAtOnce) {
  const PlannerOptions o =
      PlanarCertified(safed::testing::PlanarConstants()).Options(PlannerKind::kSafed);
  const TubeConstants base = safed::testing::PlanarConstants();
  {
    // The feedback ball: delta_u large enough that its radius after one edge from eta0 is wider
    // than U in every input.
    TubeConstants c = base;
    c.delta_u = 1e4;
    const PlanarCertified fx(c);
    for (PlannerKind k : {PlannerKind::kSafed, PlannerKind::kUnsafe}) {
      const PlanResult r = fx.Run(k, 1);
      EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit) << PlannerKindName(k);
      EXPECT_EQ(r.summary.iterations, 0);
      EXPECT_NE(r.summary.reason.find("feedback ball"), std::string::npos) << r.summary.reason;
      // The bound the refusal states: eta after one edge from eta0, the planner's own tube.
      const double b =
          TubeDisturbanceTerm(*fx.model.metric, *fx.model.disturbance, fx.Problem(k, 1).start,
                              Eigen::VectorXd::Zero(fx.model.nu), c.phi);
      const double eta1 = TubeClosedForm(fx.scenario.eta0, b, o.dt_s, c);
      EXPECT_GT(2 * FeedbackBallRadius(eta1, c), (fx.u_upper - fx.u_lower).maxCoeff());
    }
    // The naive planner has no tube: it plans.
    EXPECT_EQ(fx.Run(PlannerKind::kNaive, 1).summary.status, PlanStatus::kSolved);
  }
  {
    // The tube ball: phi so large that the ball is wider than D_x; delta_u 0 keeps the
    // feedback ball a point.
    TubeConstants c = base;
    c.phi = 50.0;
    c.delta_u = 0.0;
    const PlanarCertified fx(c);
    const PlanResult r = fx.Run(PlannerKind::kSafed, 1);
    EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit);
    EXPECT_NE(r.summary.reason.find("does not fit in D_x"), std::string::npos) << r.summary.reason;
  }
  {
    // Just inside: the shipped planar constants plan as before (every safed plan of the
    // fixture is checked in PlansPassTheIndependentCheckerForEverySeed).
    const PlanarCertified fx(base);
    EXPECT_EQ(fx.Run(PlannerKind::kSafed, 1).summary.status, PlanStatus::kSolved);
  }
}

TEST(SafedRrt, StartInCollisionOrOutsideDIsRefused) {
  {
    const PlanarFixture fx(safed::testing::PlanarScenarioText("", "[0, 2, 0, 0]"));  // in a wall
    for (PlannerKind k : {PlannerKind::kSafed, PlannerKind::kUnsafe, PlannerKind::kNaive}) {
      const PlanResult r = fx.Run(k, 1);
      EXPECT_EQ(r.summary.status, PlanStatus::kStartInvalid) << PlannerKindName(k);
      EXPECT_NE(r.summary.reason.find("collision"), std::string::npos);
    }
  }
  {
    const PlanarFixture fx(safed::testing::PlanarScenarioText("", "[-4, 0, 1.5, 0]"));  // vx > 1
    EXPECT_EQ(fx.Run(PlannerKind::kSafed, 1).summary.status, PlanStatus::kStartInvalid);
    EXPECT_NE(fx.Run(PlannerKind::kUnsafe, 1).summary.reason.find("D_x"), std::string::npos);
    // The naive planner does not check D.
    EXPECT_NE(fx.Run(PlannerKind::kNaive, 1).summary.status, PlanStatus::kStartInvalid);
  }
  {
    const PlanarFixture fx(safed::testing::PlanarScenarioText("", "[-4, 0, 0, 0]", "[0, 3]"));
    EXPECT_EQ(fx.Run(PlannerKind::kSafed, 1).summary.status, PlanStatus::kGoalInvalid);
  }
}

TEST(Baselines, NaivePlansFailTheTubeChecksWhereTheyDo) {
  const PlanarFixture fx;
  int naive_tube_failures = 0, unsafe_collision_failures = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    SCOPED_TRACE(seed);
    const PlanResult naive = fx.Run(PlannerKind::kNaive, seed);
    ASSERT_EQ(naive.summary.status, PlanStatus::kSolved) << naive.summary.BriefReport();
    EXPECT_FALSE(naive.plan->certificate.has_value());
    EXPECT_FALSE(naive.plan->tube.has_value());
    // Without the certificate only the nominal checks run, and the naive plan passes them.
    const CheckReport nominal = fx.Check(*naive.plan, false);
    EXPECT_TRUE(nominal.passed()) << nominal.BriefReport();
    EXPECT_FALSE(nominal.tube_checked);
    // With the certificate the tube is checked too.
    const CheckReport full = fx.Check(*naive.plan, true);
    EXPECT_FALSE(FailedCheck(full, "dynamics"));
    EXPECT_FALSE(FailedCheck(full, "collision_nominal"));
    EXPECT_FALSE(FailedCheck(full, "tube_understated"));  // a naive plan claims no tube
    if (FailedCheck(full, "collision_tube") || FailedCheck(full, "domain_tube") ||
        FailedCheck(full, "feedback_ball")) {
      ++naive_tube_failures;
    }
    const PlanResult unsafe = fx.Run(PlannerKind::kUnsafe, seed);
    ASSERT_EQ(unsafe.summary.status, PlanStatus::kSolved) << unsafe.summary.BriefReport();
    const CheckReport u = fx.Check(*unsafe.plan);
    EXPECT_FALSE(FailedCheck(u, "domain_tube")) << u.BriefReport();
    EXPECT_FALSE(FailedCheck(u, "feedback_ball")) << u.BriefReport();
    if (FailedCheck(u, "collision_tube")) ++unsafe_collision_failures;
  }
  EXPECT_GE(naive_tube_failures, 4);
  std::printf(
      "naive plans failing a tube check: %d of 8; unsafe plans whose tube collides: %d of 8\n",
      naive_tube_failures, unsafe_collision_failures);
}

TEST(Checker, FindsATamperedPlan) {
  const PlanarFixture fx;
  const PlanResult r = fx.Run(PlannerKind::kSafed, 2);
  ASSERT_EQ(r.summary.status, PlanStatus::kSolved);
  {
    Plan p = *r.plan;
    p.x_star(3, 0) += 1e-3;
    EXPECT_TRUE(FailedCheck(fx.Check(p), "dynamics"));
  }
  {
    Plan p = *r.plan;
    for (double& e : p.eta) e *= 0.5;
    p.eta[0] = p.eta0 = r.plan->eta0 * 0.5;
    const CheckReport c = fx.Check(p);
    EXPECT_TRUE(FailedCheck(c, "tube_understated")) << c.BriefReport();
    EXPECT_TRUE(FailedCheck(c, "provenance"));  // eta0 is not the scenario's
  }
  {
    Plan p = *r.plan;
    p.tube->phi = 0;  // constants other than the certificate's
    EXPECT_TRUE(FailedCheck(fx.Check(p), "provenance"));
  }
  {
    // A hostile control (finite, parses) whose integration overflows: refused, not aborted.
    Plan p = *r.plan;
    p.u_star.topRows(p.substeps_per_edge).setConstant(1e300);  // the first edge's rows
    const CheckReport c = fx.Check(p);
    EXPECT_TRUE(FailedCheck(c, "control_set"));
    EXPECT_TRUE(FailedCheck(c, "dynamics")) << c.BriefReport();
  }
  {
    Plan p = *r.plan;
    p.u_star.bottomRows(p.substeps_per_edge + 1).array() += 5.0;  // outside U, and off course
    const CheckReport c = fx.Check(p);
    EXPECT_TRUE(FailedCheck(c, "control_set"));
    EXPECT_TRUE(FailedCheck(c, "dynamics"));
  }
  {
    Plan p = *r.plan;
    EXPECT_THROW(fx.Check(p, false), InputError);  // a safed plan needs its certificate
  }
}

// ---- the gate in front of the planner -------------------------------------------------------

TEST(Admission, RefusesWithTheFailedCheckNamed) {
  const PlanarFixture fx;
  const std::string bytes = ReadFileBytes(fx.dir + "/cert.json");
  auto expect_refused = [&](const ModelBundle& model, const std::string& cert,
                            const std::vector<certificates::PublicKey>& keys, std::int64_t now,
                            double min_conf, const std::string& fragment) {
    SCOPED_TRACE(fragment);
    try {
      AdmitCertificate(model, cert, "cert.json", keys, now, min_conf);
      ADD_FAILURE() << "admitted";
    } catch (const CheckRefused& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  const auto key = fx.key.public_key();
  const auto other = safed::testing::PlannerTestKey(0x11).public_key();
  expect_refused(fx.model, bytes, {other}, safed::testing::kPlanTestNowUnix, 0, "(signature)");
  expect_refused(fx.model, bytes, {key}, 2200000000, 0, "(expired)");
  expect_refused(fx.model, bytes, {key}, 1000000000, 0, "(not_yet_valid)");
  // Another bundle of the same system: its model.json digest is not the certificate's.
  safed::testing::WritePlanarBundle(fx.dir + "/other", 0.02);
  const ModelBundle other_model = LoadModelBundle(fx.dir + "/other");
  expect_refused(other_model, bytes, {key}, safed::testing::kPlanTestNowUnix, 0,
                 "(subject_digest_mismatch)");
  std::string tampered = bytes;
  tampered[tampered.size() / 2] ^= 1;
  expect_refused(fx.model, tampered, {key}, safed::testing::kPlanTestNowUnix, 0,
                 "certificate invalid");
  const AdmittedModel& a = *fx.admitted;
  EXPECT_EQ(a.tube.lambda, 1.0);
  EXPECT_EQ(a.tube.phi, 0.005);
  EXPECT_TRUE(a.domain.x.is_box());
}

}  // namespace
}  // namespace safed::planner

namespace safed::planner {

using safed::testing::PlannerTestDir;

// ---- the bounded-gain tube ----------------------------------------------------------------

namespace {

// The planar bounded-gain bundle (synthetic_models.h) with its exact projections.
struct GainFixture {
  explicit GainFixture(bool patch = false) : dir(PlannerTestDir()) {
    safed::testing::WriteBoundedGainPlanarBundle(dir + "/bundle", patch);
    WriteFileAtomic(dir + "/scenario.json", safed::testing::PlanarScenarioText());
    const safed::ModelBundle m = safed::LoadModelBundle(dir + "/bundle");
    constants.lambda = m.lambda;
    constants.phi = 0.001;
    constants.lambda_min_m = m.metric->MEigenvalues(Eigen::VectorXd::Zero(4))[0];
    constants.delta_u = 1.0;
    constants.delta_u_radius = 10.0;
    constants.projections = safed::ExactTubeProjections(*m.metric, *m.gain, m.position_indices);
  }
  std::string dir;
  safed::TubeConstants constants;
};

std::string AdmissionRefusal(const GainFixture& g, const safed::TubeConstants& issued) {
  try {
    safed::testing::CertifiedProblem p(g.dir, issued);
  } catch (const safed::CheckRefused& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(BoundedGainTube, PlansAndPassesTheCheckWithTheShapedTube) {
  const GainFixture g;
  const safed::testing::CertifiedProblem p(g.dir, g.constants);
  ASSERT_TRUE(p.admitted->tube.projections.has_value());
  EXPECT_TRUE(std::isinf(p.admitted->tube.delta_u_radius));  // exact at every distance
  const PlanResult r = p.Run(PlannerKind::kSafed, 3);
  ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.reason;
  const CheckReport report = p.Check(*r.plan);
  EXPECT_TRUE(report.passed()) << (report.failures.empty() ? "" : report.failures[0].message);
  // The checker tests each output's projection: with the position projection 30 times wider
  // the same plan's tube collides (besides no longer being the certificate's).
  CheckInputs wide;
  wide.model = &p.model;
  wide.scenario = &p.scenario;
  wide.input_lower = p.u_lower;
  wide.input_upper = p.u_upper;
  wide.domain = &p.admitted->domain;
  TubeProjections widened = *p.admitted->tube.projections;
  widened.position *= 30.0;
  TubeConstants wide_tube = p.admitted->tube;
  wide_tube.projections = widened;
  wide.tube = wide_tube;
  wide.certificate = p.admitted->certificate;
  const CheckReport failed = CheckPlan(*r.plan, wide, CheckOptions());
  bool collision = false;
  for (const CheckFinding& f : failed.failures)
    collision = collision || f.check == "collision_tube";
  EXPECT_TRUE(collision);
}

// A w that rises on a patch: the planner's and the checker's tubes bound the term over the
// tube's set by interval propagation (the radius loop), SAFED plans pass the check, and a tube
// that passes through the patch grows there (eta well above the floor's steady value).
TEST(BoundedGainTube, PatchWGrowsTheTubeThereAndPlansPassTheCheck) {
  const GainFixture g(true);
  const safed::testing::CertifiedProblem p(g.dir, g.constants);
  int solved = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const PlanResult r = p.Run(PlannerKind::kSafed, seed);
    if (r.summary.status != PlanStatus::kSolved) continue;
    ++solved;
    const CheckReport report = p.Check(*r.plan);
    EXPECT_TRUE(report.passed()) << (report.failures.empty() ? "" : report.failures[0].message);
  }
  EXPECT_GE(solved, 2);
  // The tube along a nominal parked on the patch, against one parked on the floor.
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(2);
  auto tube_at = [&](double px, double py) {
    const planner::EdgeTrajectory e = planner::IntegrateLearnedDyn(
        *p.model.dynamics, (Eigen::VectorXd(4) << px, py, 0, 0).finished(), u, 4.0, 40);
    return planner::TrkErrBnd(*p.model.metric, *p.model.disturbance, p.admitted->tube, e.x, u, 4.0,
                              0.01, &e.xdot)
        .back();
  };
  EXPECT_GT(tube_at(-3.0, 3.0), 5.0 * tube_at(3.0, -3.0));
}

TEST(BoundedGainTube, AdmissionRefusesAnotherControllerOrOtherProjections) {
  const GainFixture g;
  safed::TubeConstants min_norm = g.constants;
  min_norm.projections.reset();
  EXPECT_NE(AdmissionRefusal(g, min_norm).find("certificate invalid (controller)"),
            std::string::npos)
      << AdmissionRefusal(g, min_norm);
  safed::TubeProjections narrower = *g.constants.projections;
  narrower.position *= 0.5;  // a narrower tube than the bundle's metric gives
  safed::TubeConstants other = g.constants;
  other.projections = narrower;
  EXPECT_NE(AdmissionRefusal(g, other).find("certificate invalid (projections)"), std::string::npos)
      << AdmissionRefusal(g, other);
}

// A tube that cannot fit after one edge (phi 250 times the bundle's w) is refused at once,
// naming the output that does not fit; with the pre-check off the planner searches in vain.
TEST(BoundedGainTube, RefusesAtOnceWhenTheShapedTubeCannotFit) {
  const GainFixture g;
  safed::TubeConstants wide = g.constants;
  wide.phi = 5.0;
  const safed::testing::CertifiedProblem p(g.dir, wide);
  const PlanResult r = p.Run(PlannerKind::kSafed, 3);
  EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit);
  EXPECT_NE(r.summary.reason.find("does not fit"), std::string::npos) << r.summary.reason;
  PlannerOptions o = p.Options(PlannerKind::kSafed);
  o.tube_precheck = false;
  o.max_iterations = 200;
  Rng rng(3);
  EXPECT_EQ(PlanRrt(p.Problem(PlannerKind::kSafed, 3), o, rng).summary.status,
            PlanStatus::kNoPlanWithinBudget);
}

TEST(BoundedGainTube, RefusesAWorkspaceOnOtherPositions) {
  const GainFixture g;
  std::string text = safed::testing::PlanarScenarioText();
  const std::string from = "\"position_indices\": [0, 1]";
  text.replace(text.find(from), from.size(), "\"position_indices\": [0, 2]");
  WriteFileAtomic(g.dir + "/other.json", text);
  const safed::testing::CertifiedProblem p(g.dir, g.constants, "", g.dir + "/other.json");
  EXPECT_THROW(p.Run(PlannerKind::kSafed, 1, 10), safed::InputError);
}

}  // namespace safed::planner
