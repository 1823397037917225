// The tube's geometry in the planner and the independent checker beyond the unit-metric,
// D_u = U fixtures of test_planner.cc: lambda_min(M) != 1 (the Euclidean tube radius is
// eta / sqrt(lambda_min(M)), docs/method.md "Euclidean vs Riemannian distance"), a
// trusted input set D_u strictly inside U (the feedback-ball branch), and the checker's
// intervals between fine grid points (not only the points themselves).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "common/file_io.h"
#include "common/rng.h"
#include "planner/check.h"
#include "planner/plan.h"
#include "planner/propagate.h"
#include "planner/rrt.h"
#include "planner/scenario.h"
#include "tests/planner/planner_test_util.h"

namespace safed::planner {
namespace {

using safed::testing::CertifiedProblem;
using safed::testing::FailedCheck;
using safed::testing::PlannerTestDir;

// Edits of the planar scenario text (tests/planner/synthetic_models.h PlanarScenarioText).
struct ScenarioEdits {
  std::string extra_obstacles;
  std::string start = "[-4, 0, 0, 0]";
  std::string goal = "[4, 0]";
  double eta0 = 0.01;
  double robot_radius_m = 0.1;
  double u_half_width = 1.0;  // U = [-u, u]^2 (D_u is [-1, 1]^2)
  bool tube_precheck = true;  // the planner's refusal when no edge can be kept
};

std::string ScenarioText(const ScenarioEdits& e) {
  nlohmann::json j =
      nlohmann::json::parse(safed::testing::PlanarScenarioText(e.extra_obstacles, e.start, e.goal));
  j["eta0"] = e.eta0;
  j["robot_radius_m"] = e.robot_radius_m;
  j["input_set"] = {{"lower", {-e.u_half_width, -e.u_half_width}},
                    {"upper", {e.u_half_width, e.u_half_width}}};
  j["planner"]["tube_precheck"] = e.tube_precheck;
  return j.dump();
}

// The planar bundle with lambda_min(M) = lambda_min_m, certified with that lambda_min_M and
// delta_u, and the edited scenario, in a fresh folder.
struct Fixture : CertifiedProblem {
  Fixture(double lambda_min_m, double delta_u, const ScenarioEdits& edits)
      : CertifiedProblem(Prepare(lambda_min_m, edits),
                         safed::testing::PlanarConstants(lambda_min_m, delta_u)) {}
  static std::string Prepare(double lambda_min_m, const ScenarioEdits& edits) {
    const std::string dir = PlannerTestDir();
    safed::testing::WritePlanarBundle(dir + "/bundle", 0.01, lambda_min_m);
    WriteFileAtomic(dir + "/scenario.json", ScenarioText(edits));
    return dir;
  }
};

// A plan by hand: u = 0 from the scenario's start for `edges` edges (a straight line at the
// start's velocity), with the tube of the certificate unless naive.
Plan StraightPlan(const CertifiedProblem& p, PlannerKind kind, int edges) {
  const PlannerOptions o = p.Options(kind);
  const StartGoal sg = ResolveStartGoal(p.scenario, 1);
  const int s = o.substeps_per_edge, n = edges * s + 1;
  Plan plan;
  plan.system = p.model.system;
  plan.planner = kind;
  plan.seed = 1;
  plan.iterations = edges;
  plan.model_sha256 = p.model.manifest_sha256;
  if (kind != PlannerKind::kNaive) {
    plan.certificate = p.admitted->certificate;
    plan.tube = p.admitted->tube;
  }
  plan.scenario = {p.scenario.name, p.scenario.sha256};
  plan.dt_s = o.dt_s;
  plan.substeps_per_edge = s;
  plan.t_s.resize(n);
  plan.x_star.resize(n, p.model.nx);
  plan.u_star = Eigen::MatrixXd::Zero(n, p.model.nu);
  plan.eta.assign(n, 0.0);
  plan.eta0 = kind == PlannerKind::kNaive ? 0.0 : p.scenario.eta0;
  plan.eta[0] = plan.eta0;
  plan.x_star.row(0) = sg.start.transpose();
  for (int e = 0; e < edges; ++e) {
    const Eigen::VectorXd x0 = plan.x_star.row(e * s).transpose();
    const Eigen::VectorXd u = Eigen::VectorXd::Zero(p.model.nu);
    const EdgeTrajectory edge = IntegrateLearnedDyn(*p.model.dynamics, x0, u, o.dt_s, s);
    std::vector<double> eta(s + 1, 0.0);
    if (kind != PlannerKind::kNaive) {
      eta = TrkErrBnd(*p.model.metric, *p.model.disturbance, p.admitted->tube, edge.x, u, o.dt_s,
                      plan.eta[e * s]);
    }
    for (int k = 1; k <= s; ++k) {
      plan.x_star.row(e * s + k) = edge.x.row(k);
      plan.eta[e * s + k] = eta[k];
    }
  }
  for (int i = 0; i < n; ++i) plan.t_s[i] = i * o.dt_s / s;
  plan.goal = sg.goal;
  std::string error;
  EXPECT_TRUE(IsValidPlan(plan, &error)) << error;
  return plan;
}

// ---- the planner's integrator ----------------------------------------------------------------

// Rk4Integrator (work vectors kept, g u formed once, A x + c in place for linear dynamics,
// f(x0) shared between candidates) gives the same bits as a plain RK4 on Dynamics::Evaluate.
TEST(Propagate, IntegratorMatchesAPlainRk4BitForBit) {
  const std::string dir = PlannerTestDir();
  safed::testing::WritePlanarBundle(dir + "/planar");
  safed::testing::WriteQuad10dBundle(dir + "/quad10d");
  for (const char* name : {"planar", "quad10d"}) {
    SCOPED_TRACE(name);
    const ModelBundle model = LoadModelBundle(dir + "/" + name);
    const Dynamics& d = *model.dynamics;
    Rng rng(3);
    Rk4Integrator rk4(d);
    EdgeTrajectory e;
    for (int trial = 0; trial < 20; ++trial) {
      Eigen::VectorXd x0(model.nx), u(model.nu);
      for (int i = 0; i < model.nx; ++i) x0[i] = rng.Uniform(-1, 1);
      if (model.nx == 10) x0[6] = 9.81;
      for (int i = 0; i < model.nu; ++i) u[i] = rng.Uniform(-1, 1);
      const double dt = 0.25, h = dt / 5;
      Eigen::MatrixXd ref(6, model.nx);
      Eigen::VectorXd y = x0;
      ref.row(0) = y.transpose();
      for (int k = 0; k < 5; ++k) {
        const Eigen::VectorXd k1 = d.Evaluate(y, u);
        const Eigen::VectorXd k2 = d.Evaluate(y + 0.5 * h * k1, u);
        const Eigen::VectorXd k3 = d.Evaluate(y + 0.5 * h * k2, u);
        const Eigen::VectorXd k4 = d.Evaluate(y + h * k3, u);
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        ref.row(k + 1) = y.transpose();
      }
      rk4.Integrate(x0, u, dt, 5, &e);
      EXPECT_EQ(e.x, ref);
      EXPECT_EQ(e.xdot.row(5).transpose(), d.Evaluate(y, u));
      Eigen::VectorXd f0;
      rk4.FreeDrift(x0, &f0);
      EdgeTrajectory shared;
      rk4.Integrate(x0, u, dt, 5, &shared, &f0);
      EXPECT_EQ(shared.x, ref);
      EXPECT_EQ(shared.xdot, e.xdot);
      EXPECT_EQ(IntegrateLearnedDyn(d, x0, u, dt, 5).x, ref);
      EXPECT_EQ(Rk4Step(d, x0, u, h), ref.row(1).transpose());
    }
  }
}

// IntegrateColumns (every candidate's stages in one drift call) gives each input the bits
// Integrate gives it alone, with either network kernel, on a network f (the shipped jackal's,
// in lockstep) and on the linear and known models (one input at a time: no network to share).
TEST(Propagate, ColumnsInLockstepGiveEachInputsBits) {
  const std::string dir = PlannerTestDir();
  safed::testing::WritePlanarBundle(dir + "/planar");
  safed::testing::WriteQuad10dBundle(dir + "/quad10d");
  for (const std::string& path :
       {dir + "/planar", dir + "/quad10d", std::string(SAFED_SOURCE_DIR) + "/models/jackal"}) {
    const ModelBundle model = LoadModelBundle(path);
    for (NetworkKernel kernel : {NetworkKernel::kReference, FastestNetworkKernel()}) {
      SCOPED_TRACE(path + " " + NetworkKernelName(kernel));
      Rk4Integrator rk4(*model.dynamics, kernel), alone(*model.dynamics, kernel);
      Rng rng(4);
      Eigen::VectorXd x0(model.nx);
      for (int i = 0; i < model.nx; ++i) x0[i] = rng.Uniform(-1, 1);
      if (model.nx == 10) x0[6] = 9.81;
      if (model.nx == 5) x0[3] = 0.8;  // the jackal's forward speed, inside its domain
      std::vector<Eigen::VectorXd> us(7);
      std::vector<EdgeTrajectory> edges(7);
      std::vector<const Eigen::VectorXd*> inputs;
      std::vector<EdgeTrajectory*> outs;
      for (std::size_t c = 0; c < us.size(); ++c) {
        us[c].resize(model.nu);
        for (int i = 0; i < model.nu; ++i) us[c][i] = rng.Uniform(-0.5, 0.5);
        inputs.push_back(&us[c]);
        outs.push_back(&edges[c]);
      }
      Eigen::VectorXd f0;
      rk4.FreeDrift(x0, &f0);
      rk4.IntegrateColumns(x0, inputs, 0.75, 5, outs, &f0);
      for (std::size_t c = 0; c < us.size(); ++c) {
        EdgeTrajectory e;
        alone.Integrate(x0, us[c], 0.75, 5, &e, &f0, /*end_derivative=*/false);
        EXPECT_EQ(edges[c].x, e.x) << "input " << c;
        EXPECT_EQ(edges[c].xdot.topRows(5), e.xdot.topRows(5)) << "input " << c;
      }
      // With a stop rule (the first coordinate past the median end value): an input stops at
      // its first grid point past it, with the same bits up to there; the others run on.
      std::vector<double> ends;
      for (const EdgeTrajectory& e : edges) ends.push_back(e.x(5, 0));
      std::nth_element(ends.begin(), ends.begin() + 3, ends.end());
      const double limit = ends[3];
      const std::function<bool(const Eigen::VectorXd&)> past = [limit](const Eigen::VectorXd& x) {
        return x[0] > limit;
      };
      std::vector<EdgeTrajectory> cut(7);
      std::vector<EdgeTrajectory*> cut_outs;
      for (EdgeTrajectory& e : cut) cut_outs.push_back(&e);
      std::vector<char> stopped;
      rk4.IntegrateColumns(x0, inputs, 0.75, 5, cut_outs, &f0, &past, &stopped);
      for (std::size_t c = 0; c < us.size(); ++c) {
        int first = -1;
        for (int k = 1; k <= 5 && first < 0; ++k) first = edges[c].x(k, 0) > limit ? k : -1;
        EXPECT_EQ(stopped[c] != 0, first >= 0) << "input " << c;
        const int rows = first >= 0 ? first + 1 : 6;
        EXPECT_EQ(cut[c].x.topRows(rows), edges[c].x.topRows(rows)) << "input " << c;
      }
    }
  }
}

// ---- lambda_min(M) != 1 -----------------------------------------------------------------

// ||x - x*|| <= d(x, x*) / sqrt(lambda_min(M)) for the bundle's constant metric (d is the
// M-norm of x - x*), with equality along the eigenvector of lambda_min; the text's
// d / lambda_min is below it for lambda_min > 1 (not conservative) and above it for < 1.
TEST(LambdaMin, EuclideanRadiusIsEtaOverRootLambdaMin) {
  for (double lm : {0.25, 4.0}) {
    SCOPED_TRACE(lm);
    const std::string dir = PlannerTestDir() + "/lm" + std::to_string(lm);
    safed::testing::WritePlanarBundle(dir, 0.01, lm);
    const ModelBundle model = LoadModelBundle(dir);
    const Eigen::MatrixXd m = model.metric->M(Eigen::VectorXd::Zero(4));
    EXPECT_NEAR(m.diagonal().minCoeff(), lm, 1e-12 * lm);
    Rng rng(5);
    for (int trial = 0; trial < 200; ++trial) {
      Eigen::VectorXd v(4);
      for (int i = 0; i < 4; ++i) v[i] = rng.Uniform(-1, 1);
      const double d = std::sqrt(v.dot(m * v));
      EXPECT_LE(v.norm(), EuclideanRadius(d, lm) * (1 + 1e-12));
    }
    const Eigen::Vector4d e1(0.3, 0, 0, 0);  // eigenvector of lambda_min
    const double d1 = std::sqrt(e1.dot(m * e1));
    EXPECT_NEAR(e1.norm(), EuclideanRadius(d1, lm), 1e-12);
    if (lm > 1) {
      EXPECT_GT(e1.norm(), d1 / lm);  // the unrooted radius misses this point
    } else {
      EXPECT_LT(e1.norm(), d1 / lm);
    }
  }
}

// The planner refuses a start whose tube ball eta0 / sqrt(lambda_min) reaches the wall, and
// accepts one that only a radius of eta0 / lambda_min (lambda_min < 1) or eta0 (> 1) would
// refuse. The wall's face is at x = -0.5, the robot radius 0.1.
struct StartClearanceCase {
  const char* name;   // the test's name
  double lm, free_m;  // the start's clearance minus the robot radius
  bool accepted;
};
std::ostream& operator<<(std::ostream& o, const StartClearanceCase& c) { return o << c.name; }

class LambdaMinStartCheck : public ::testing::TestWithParam<StartClearanceCase> {};

TEST_P(LambdaMinStartCheck, PlannerStartCheckUsesTheRootedRadius) {
  const StartClearanceCase& c = GetParam();
  SCOPED_TRACE("lambda_min " + std::to_string(c.lm) + ", free " + std::to_string(c.free_m));
  ScenarioEdits edits;
  edits.eta0 = 0.1;
  edits.start = "[" + FormatDouble(-0.5 - 0.1 - c.free_m) + ", 2, 0, 0]";
  const Fixture fx(c.lm, 1.0, edits);
  const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 50);
  if (c.accepted) {
    EXPECT_NE(r.summary.status, PlanStatus::kStartInvalid) << r.summary.reason;
  } else {
    EXPECT_EQ(r.summary.status, PlanStatus::kStartInvalid);
    EXPECT_NE(r.summary.reason.find("collision"), std::string::npos) << r.summary.reason;
  }
}

// eta0 = 0.1: lambda_min 4 -> radius 0.05; lambda_min 0.25 -> radius 0.2.
INSTANTIATE_TEST_SUITE_P(
    LambdaMin, LambdaMinStartCheck,
    ::testing::Values(StartClearanceCase{"Lambda4Free004Refused", 4.0, 0.04, false},
                      StartClearanceCase{"Lambda4Free006Accepted", 4.0, 0.06, true},
                      StartClearanceCase{"LambdaQuarterFree019Refused", 0.25, 0.19, false},
                      StartClearanceCase{"LambdaQuarterFree025Accepted", 0.25, 0.25, true}),
    [](const ::testing::TestParamInfo<StartClearanceCase>& i) {
      return std::string(i.param.name);
    });

// SAFED plans with lambda_min != 1 pass the checker, and at every plan point the tube ball of
// radius eta / sqrt(lambda_min) (plus the robot) is clear of the obstacles.
TEST(LambdaMin, SafedPlansPassTheCheckerWithTheRootedRadius) {
  for (double lm : {0.25, 4.0}) {
    SCOPED_TRACE(lm);
    const Fixture fx(lm, 1.0, ScenarioEdits{});
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      SCOPED_TRACE(seed);
      const PlanResult r = fx.Run(PlannerKind::kSafed, seed);
      ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
      const CheckReport c = fx.Check(*r.plan);
      EXPECT_TRUE(c.passed()) << c.BriefReport();
      EXPECT_GT(c.min_clearance_m, 0.0);
      double min_free = 1e300;
      for (int i = 0; i < r.plan->num_points(); ++i) {
        const Eigen::VectorXd p = fx.scenario.workspace.Position(r.plan->x_star.row(i).transpose());
        min_free = std::min(
            min_free, fx.scenario.workspace.Clearance(p) - 0.1 - r.plan->eta[i] / std::sqrt(lm));
      }
      EXPECT_GT(min_free, 0.0);
      EXPECT_LE(c.min_clearance_m, min_free + 1e-12);  // the fine grid holds the plan's points
    }
  }
}

// The checker's threshold is the rooted radius: a straight plan past a disc at a clearance
// of 1.2 (passes) or 0.8 (fails) times eta / sqrt(lambda_min) at the closest point. For
// lambda_min = 4 the unrooted eta / 4 would pass 0.8; for 0.25 it would fail 1.2.
TEST(LambdaMin, CheckerCollisionThresholdIsEtaOverRootLambdaMin) {
  for (double lm : {0.25, 4.0}) {
    // eta where the path passes the disc's centre (x = -3.5, t = 1 s, grid point 10).
    ScenarioEdits base;
    base.start = "[-4, 0, 0.5, 0]";
    base.goal = "[-3, 0]";
    double eta_closest = 0.0;
    {
      const Fixture probe(lm, 1.0, base);
      eta_closest = StraightPlan(probe, PlannerKind::kSafed, 4).eta[10];
    }
    const double radius = eta_closest / std::sqrt(lm);
    for (double factor : {1.2, 0.8}) {
      SCOPED_TRACE("lambda_min " + std::to_string(lm) + ", clearance factor " +
                   std::to_string(factor));
      ScenarioEdits edits = base;
      const double y0 = 0.1 + 0.1 + factor * radius;  // disc radius + robot + clearance
      edits.extra_obstacles =
          R"(, {"kind": "sphere", "center": [-3.5, )" + FormatDouble(y0) + R"(], "radius_m": 0.1})";
      const Fixture fx(lm, 1.0, edits);
      const Plan plan = StraightPlan(fx, PlannerKind::kSafed, 4);
      const CheckReport c = fx.Check(plan);
      EXPECT_TRUE(c.tube_checked);
      EXPECT_FALSE(FailedCheck(c, "collision_nominal")) << c.BriefReport();
      EXPECT_FALSE(FailedCheck(c, "domain_tube")) << c.BriefReport();
      EXPECT_FALSE(FailedCheck(c, "feedback_ball")) << c.BriefReport();
      EXPECT_FALSE(FailedCheck(c, "tube_understated")) << c.BriefReport();
      EXPECT_EQ(FailedCheck(c, "collision_tube"), factor < 1) << c.BriefReport();
      EXPECT_EQ(c.passed(), factor > 1) << c.BriefReport();
    }
  }
}

// ---- D_u strictly inside U: the feedback ball ---------------------------------------------

// U = [-3, 3]^2 around D_u = [-1, 1]^2: the feedback ball's D_u branch is what refuses. With
// delta_u = 10 and eta0 = 0.12 the ball's radius is at least 1.2 from the start, wider than
// D_u, so every candidate fails it (and only it: its U test passes, 1 + 1.21 < 3). The
// planner sees it before its first iteration (tube_cannot_fit, naming D_u and U); with that
// refusal turned off, Algorithm 1 indeed keeps no edge.
TEST(FeedbackBall, OutsideDuRefusesEveryEdgeWhenTheBallIsWiderThanDu) {
  ScenarioEdits edits;
  edits.eta0 = 0.12;
  edits.u_half_width = 3.0;
  {
    const Fixture fx(1.0, 10.0, edits);
    const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 300);
    EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit) << r.summary.BriefReport();
    EXPECT_EQ(r.summary.iterations, 0);
    EXPECT_NE(r.summary.reason.find("feedback ball"), std::string::npos) << r.summary.reason;
    EXPECT_NE(r.summary.reason.find("D_u and U: input 0"), std::string::npos) << r.summary.reason;
  }
  edits.tube_precheck = false;
  const Fixture fx(1.0, 10.0, edits);
  const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 300);
  EXPECT_EQ(r.summary.status, PlanStatus::kNoPlanWithinBudget) << r.summary.BriefReport();
  EXPECT_GT(r.summary.rejected_feedback, 0);
  EXPECT_EQ(r.summary.rejected_collision, 0);
  EXPECT_EQ(r.summary.rejected_domain, 0);
  EXPECT_EQ(r.summary.tree_nodes, 1);
}

// The refusal at its boundary. delta_u is set (bisection; the radius grows with delta_u, also
// through the growth rate a = -1 + 0.1 (1 + delta_u)) so that the inflated feedback ball after
// one edge from eta0, (1 + tube_margin_fraction) FeedbackBallRadius(eta_1) with
// eta_1 = TubeClosedForm(eta0, b, dt_s), is (1 +- 1e-3) times half of D_u's width 2. Just past
// it the planner refuses at once, and with the refusal off it indeed keeps no edge; just
// inside it does not refuse at once (its edges may still fail the checks: the ball leaves room
// for |u| of about 1e-3 only). Both with eta0 = 0.12 and the planar bundle's constant b.
TEST(FeedbackBall, TheRefusalIsCertainJustPastItsBoundary) {
  ScenarioEdits edits;
  edits.eta0 = 0.12;
  edits.u_half_width = 3.0;
  const Fixture probe(1.0, 1.0, edits);
  const PlannerOptions o = probe.Options(PlannerKind::kSafed);
  const double b = TubeDisturbanceTerm(*probe.model.metric, *probe.model.disturbance,
                                       probe.Problem(PlannerKind::kSafed, 1).start,
                                       Eigen::VectorXd::Zero(2), probe.admitted->tube.phi);
  auto radius = [&](double delta_u) {
    const TubeConstants c = safed::testing::PlanarConstants(1.0, delta_u);
    return (1.0 + o.tube_margin_fraction) *
           FeedbackBallRadius(TubeClosedForm(edits.eta0, b, o.dt_s, c), c);
  };
  for (double side : {1.001, 0.999}) {
    SCOPED_TRACE("radius / half-width " + std::to_string(side));
    double lo = 0.0, hi = 100.0;  // radius(delta_u) increases with delta_u
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (radius(mid) < side ? lo : hi) = mid;
    }
    const double delta_u = hi;
    ASSERT_NEAR(radius(delta_u), side, 1e-9);
    const Fixture fx(1.0, delta_u, edits);
    const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 300);
    if (side > 1) {
      EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit) << r.summary.BriefReport();
      ScenarioEdits off = edits;
      off.tube_precheck = false;
      const Fixture fx_off(1.0, delta_u, off);
      const PlanResult r_off = fx_off.Run(PlannerKind::kSafed, 1, 300);
      EXPECT_EQ(r_off.summary.tree_nodes, 1) << r_off.summary.BriefReport();
      EXPECT_GT(r_off.summary.rejected_feedback, 0);
    } else {
      EXPECT_NE(r.summary.status, PlanStatus::kTubeCannotFit) << r.summary.reason;
    }
  }
}

// delta_u holds only within the certificate's delta_u_radius of x*: the planner keeps the
// tube's inflated Euclidean radius (1 + tube_margin_fraction) eta / sqrt(lambda_min_M) within
// it. With R = (1 +- 1e-3) times that radius after one edge from eta0 = 0.01 (the planar
// bundle's constant b): just past it the planner refuses at once, naming delta_u_radius, and with
// the refusal off it indeed keeps no edge (feedback refusals); just inside it does not refuse at
// once. A start whose eta0 ball is already wider is an invalid start. The independent checker
// fails a hand-made plan whose tube grows past R (feedback_ball), and passes it with a wider R.
TEST(FeedbackBall, ATubeWiderThanDeltaURadiusIsRefused) {
  ScenarioEdits edits;  // eta0 = 0.01, below the steady b / lambda: the tube grows
  const TubeConstants base = safed::testing::PlanarConstants(1.0, 1.0);
  const Fixture probe(1.0, 1.0, edits);
  const PlannerOptions o = probe.Options(PlannerKind::kSafed);
  const double b = TubeDisturbanceTerm(*probe.model.metric, *probe.model.disturbance,
                                       probe.Problem(PlannerKind::kSafed, 1).start,
                                       Eigen::VectorXd::Zero(2), base.phi);
  const double r1 = (1.0 + o.tube_margin_fraction) *
                    EuclideanRadius(TubeClosedForm(edits.eta0, b, o.dt_s, base), base.lambda_min_m);
  ASSERT_GT(r1, EuclideanRadius(edits.eta0, base.lambda_min_m));
  auto certified = [&](double radius, const ScenarioEdits& e) {
    TubeConstants c = base;
    c.delta_u_radius = radius;
    return CertifiedProblem(Fixture::Prepare(1.0, e), c);
  };
  for (double side : {1.001, 0.999}) {
    SCOPED_TRACE("tube radius / delta_u_radius " + std::to_string(side));
    const CertifiedProblem fx = certified(r1 / side, edits);
    EXPECT_EQ(fx.admitted->tube.delta_u_radius, r1 / side);  // carried by the certificate
    const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 300);
    if (side > 1) {
      EXPECT_EQ(r.summary.status, PlanStatus::kTubeCannotFit) << r.summary.BriefReport();
      EXPECT_NE(r.summary.reason.find("delta_u_radius"), std::string::npos) << r.summary.reason;
      ScenarioEdits off = edits;
      off.tube_precheck = false;
      const PlanResult r_off = certified(r1 / side, off).Run(PlannerKind::kSafed, 1, 300);
      EXPECT_EQ(r_off.summary.status, PlanStatus::kNoPlanWithinBudget)
          << r_off.summary.BriefReport();
      EXPECT_EQ(r_off.summary.tree_nodes, 1);
      EXPECT_GT(r_off.summary.rejected_feedback, 0);
    } else {
      // Edges from the start fit: the tree grows (so above, no edge kept is the radius's doing).
      EXPECT_NE(r.summary.status, PlanStatus::kTubeCannotFit) << r.summary.reason;
      EXPECT_GT(r.summary.tree_nodes, 1) << r.summary.BriefReport();
    }
  }
  {
    const CertifiedProblem fx =
        certified(0.99 * EuclideanRadius(edits.eta0, base.lambda_min_m), edits);
    const PlanResult r = fx.Run(PlannerKind::kSafed, 1, 300);
    EXPECT_EQ(r.summary.status, PlanStatus::kStartInvalid) << r.summary.BriefReport();
    EXPECT_NE(r.summary.reason.find("delta_u_radius"), std::string::npos) << r.summary.reason;
  }
  {
    // A straight plan of 4 edges: its tube grows from eta0 towards b / lambda.
    const CertifiedProblem wide = certified(safed::testing::kTestDeltaURadius, edits);
    const Plan plan = StraightPlan(wide, PlannerKind::kSafed, 4);
    const double r_max =
        *std::max_element(plan.eta.begin(), plan.eta.end()) / std::sqrt(base.lambda_min_m);
    const CheckReport ok = wide.Check(plan);
    EXPECT_FALSE(FailedCheck(ok, "feedback_ball")) << ok.BriefReport();
    const CertifiedProblem narrow = certified(0.9 * r_max, edits);
    Plan same = plan;
    same.certificate = narrow.admitted->certificate;
    same.tube = narrow.admitted->tube;
    const CheckReport c = narrow.Check(same);
    ASSERT_TRUE(FailedCheck(c, "feedback_ball")) << c.BriefReport();
    bool named = false;
    for (const CheckFinding& f : c.failures) {
      named = named || (f.check == "feedback_ball" &&
                        f.message.find("wider than delta_u_radius") != std::string::npos);
    }
    EXPECT_TRUE(named) << c.BriefReport();
  }
}

// delta_u = 3: the ball (radius 3 eta) fits but grows along edges, so some candidates near the
// edge of D_u fail it in the planner; the plans pass the checker, and every u* keeps its ball
// inside D_u. A naive plan (controls drawn in U) fails the checker's D_u branch.
TEST(FeedbackBall, OutsideDuFiresInThePlannerAndInTheChecker) {
  ScenarioEdits edits;
  edits.u_half_width = 3.0;
  const Fixture fx(1.0, 3.0, edits);
  std::int64_t refused = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    SCOPED_TRACE(seed);
    const PlanResult r = fx.Run(PlannerKind::kSafed, seed);
    ASSERT_EQ(r.summary.status, PlanStatus::kSolved) << r.summary.BriefReport();
    refused += r.summary.rejected_feedback;
    const CheckReport c = fx.Check(*r.plan);
    EXPECT_TRUE(c.passed()) << c.BriefReport();
    for (int i = 0; i + 1 < r.plan->num_points(); ++i) {
      const double r_fb = 3.0 * std::max(r.plan->eta[i], r.plan->eta[i + 1]);
      EXPECT_LE(r.plan->u_star.row(i).cwiseAbs().maxCoeff() + r_fb, 1.0 + 1e-12);
    }
  }
  EXPECT_GT(refused, 0);
  bool naive_fails_du = false;
  for (std::uint64_t seed = 1; seed <= 3 && !naive_fails_du; ++seed) {
    const PlanResult naive = fx.Run(PlannerKind::kNaive, seed);
    ASSERT_EQ(naive.summary.status, PlanStatus::kSolved) << naive.summary.BriefReport();
    const CheckReport c = fx.Check(*naive.plan);
    EXPECT_FALSE(FailedCheck(c, "control_set"));  // inside U
    for (const CheckFinding& f : c.failures) {
      if (f.check == "feedback_ball" && f.message.find("leaves D_u") != std::string::npos) {
        naive_fails_du = true;
      }
    }
  }
  EXPECT_TRUE(naive_fails_du);
}

// ---- the checker between fine points --------------------------------------------------------

// A wall 1 mm thick across a straight nominal path, strictly between two fine grid points
// (x = -3.9 and -3.89375 at refine 8; the wall spans [-3.898, -3.897]), robot radius 0: every
// fine point is clear (min clearance > 0), yet the interval between them is not, and the
// checker says so. Moved off the path, the same wall passes.
TEST(CheckerIntervals, AThinWallBetweenFinePointsIsFound) {
  for (bool on_path : {true, false}) {
    SCOPED_TRACE(on_path ? "on the path" : "off the path");
    ScenarioEdits edits;
    edits.start = "[-4, 0, 0.5, 0]";
    edits.goal = "[-3, 0]";
    edits.robot_radius_m = 0.0;
    edits.extra_obstacles = std::string(R"(, {"kind": "box", "lower": [-3.898, )") +
                            (on_path ? "-1" : "0.5") + R"(], "upper": [-3.897, 1]})";
    const Fixture fx(1.0, 1.0, edits);
    const Plan plan = StraightPlan(fx, PlannerKind::kNaive, 4);
    const CheckReport c = fx.Check(plan, false);  // the nominal checks
    EXPECT_FALSE(c.tube_checked);
    if (on_path) {
      EXPECT_GT(c.min_clearance_m, 0.0);  // every fine point is clear
      ASSERT_TRUE(FailedCheck(c, "collision_nominal")) << c.BriefReport();
      EXPECT_NE(c.failures.front().message.find("between"), std::string::npos)
          << c.failures.front().message;
      EXPECT_NEAR(c.failures.front().t_s, 16 * 0.0125, 1e-12);  // the interval from x = -3.9
    } else {
      EXPECT_TRUE(c.passed()) << c.BriefReport();
    }
  }
}

}  // namespace
}  // namespace safed::planner
