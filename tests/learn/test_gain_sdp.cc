// The bounded-gain CCM (learn.h, "bounded-gain CCM"): SDPA's sign convention on tiny SDPs, a
// double integrator checked LMI by LMI in Eigen and against an LQR design, and the nominal
// unicycle in its body frame through the cutting-plane trainer.
// Links safed::learn; includes no SDPA header.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>

#include "common/error.h"
#include "common/rng.h"
#include "learn/learn.h"
#include "models/gain.h"
#include "models/planar_metric.h"
#include "tests/learn/learn_test_util.h"

namespace safed::learn {
namespace {

double MinEig(const Eigen::MatrixXd& s) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()))
      .eigenvalues()
      .minCoeff();
}
double MaxEig(const Eigen::MatrixXd& s) { return -MinEig(-s); }

SdpBlock Block(int size, bool diagonal, std::vector<Eigen::MatrixXd> f) {
  SdpBlock b;
  b.size = size;
  b.diagonal = diagonal;
  b.f = std::move(f);
  return b;
}

Eigen::MatrixXd M2(double a, double b, double c, double d) {
  Eigen::MatrixXd m(2, 2);
  m << a, b, c, d;
  return m;
}
Eigen::MatrixXd M1(double a) { return Eigen::MatrixXd::Constant(1, 1, a); }

// SDPA: minimise c^T x subject to X = sum_k F_k x_k - F_0 >= 0. Here the SDP block is
// [[x1, 1], [1, x2]] >= 0 (x1 x2 >= 1; F_0's off-diagonal is -1, entered once, upper triangle)
// and the LP block x1 - 2 >= 0 (F_0 = +2). Any flipped sign or doubled off-diagonal moves the
// optimum x = (2, 1/2).
TEST(Sdpa, SignConventionOnTinyProblems) {
  SdpProblem p;
  p.c = Eigen::Vector2d(1.0, 1.0);
  p.blocks.push_back(Block(2, false, {M2(0, -1, -1, 0), M2(1, 0, 0, 0), M2(0, 0, 0, 1)}));
  p.blocks.push_back(Block(1, true, {M1(2.0), M1(1.0), M1(0.0)}));
  const SdpSolution s = SolveSdpWithSdpa(p, SdpaSettings{});
  EXPECT_TRUE(s.optimal) << s.phase;
  EXPECT_EQ(s.phase, "pdOPT");
  EXPECT_NEAR(s.x[0], 2.0, 1e-5);
  EXPECT_NEAR(s.x[1], 0.5, 1e-5);
  EXPECT_NEAR(s.primal_objective, 2.5, 1e-5);
  EXPECT_GT(s.iterations, 0);

  // Maximise x1 - x2 (c = (-1, 1)) with an LP block of two entries: 3 - x1 >= 0 and x2 >= 0.
  p.c = Eigen::Vector2d(-1.0, 1.0);
  p.blocks[1] = Block(2, true,
                      {Eigen::Vector2d(-3.0, 0.0).asDiagonal().toDenseMatrix(),
                       Eigen::Vector2d(-1.0, 0.0).asDiagonal().toDenseMatrix(),
                       Eigen::Vector2d(0.0, 1.0).asDiagonal().toDenseMatrix()});
  const SdpSolution t = SolveSdpWithSdpa(p, SdpaSettings{});
  EXPECT_TRUE(t.optimal) << t.phase;
  EXPECT_NEAR(t.x[0], 3.0, 1e-5);
  EXPECT_NEAR(t.x[1], 1.0 / 3.0, 1e-5);
  EXPECT_NEAR(t.primal_objective, -3.0 + 1.0 / 3.0, 1e-5);

  // Infeasible: x1 <= -1 (LP) with x1 x2 >= 1, x2 >= 0 (diagonal of the SDP block).
  p.blocks[1] = Block(1, true, {M1(1.0), M1(-1.0), M1(0.0)});
  const SdpSolution u = SolveSdpWithSdpa(p, SdpaSettings{});
  EXPECT_FALSE(u.primal_feasible) << u.phase;
  EXPECT_EQ(u.phase, "dUNBD");  // SDPA's dual (max F_0 . Y) is unbounded: x is infeasible

  SdpProblem bad = p;
  bad.blocks[0].f.pop_back();
  EXPECT_THROW(SolveSdpWithSdpa(bad, SdpaSettings{}), InputError);
}

// ---------------------------------------------------------------- double integrator
GainSdpProblem DoubleIntegrator() {
  GainSdpProblem p;
  Eigen::MatrixXd a(2, 2);
  a << 0, 1, 0, 0;
  p.a_set = {a};
  p.b = Eigen::Vector2d(0.0, 1.0);
  for (double s0 : {-0.1, 0.1})
    for (double s1 : {-0.1, 0.1}) p.disturbance_vertices.push_back(Eigen::Vector2d(s0, s1));
  p.groups = {{"position", {0}, 0.2}, {"velocity", {1}, 0.3}};
  p.input_targets = Eigen::VectorXd::Constant(1, 0.5);
  return p;
}

// The design's largest extent / target, squared, by hand: the tau it achieves.
double TauOf(const GainSdpProblem& p, const Eigen::MatrixXd& w, const Eigen::MatrixXd& k,
             double lambda) {
  double dn = 0.0;
  for (const Eigen::VectorXd& d : p.disturbance_vertices)
    dn = std::max(dn, d.dot(w.ldlt().solve(d)));
  const double eta = std::sqrt(dn) / lambda;
  double r = 0.0;
  for (const OutputGroup& g : p.groups) {
    r = std::max(r, eta * std::sqrt(w(g.indices[0], g.indices[0])) / g.target);
  }
  const Eigen::MatrixXd kwk = k * w * k.transpose();
  for (int i = 0; i < kwk.rows(); ++i)
    r = std::max(r, eta * std::sqrt(kwk(i, i)) / p.input_targets[i]);
  return r * r;
}

// Every LMI of learn.h at the returned (W, K = Y W^-1, tau, lambda), in Eigen.
void ExpectEveryLmi(const GainSdpProblem& p, const GainSdpResult& r, const GainSdpOptions& o) {
  const Eigen::MatrixXd& w = r.w;
  const Eigen::MatrixXd y = r.k * w;
  const int n = static_cast<int>(w.rows());
  const double scale = w.norm(), tol = 1e-6 * scale;
  for (const Eigen::MatrixXd& a : p.a_set) {  // (C), and the closed loop with B K W = B Y
    const Eigen::MatrixXd h = a * w + p.b * y;
    EXPECT_LE(MaxEig(h + h.transpose() + 2.0 * r.lambda * w), -0.5 * o.margin);
  }
  for (const Eigen::VectorXd& d : p.disturbance_vertices) {  // (D)
    Eigen::MatrixXd m(n + 1, n + 1);
    m << 1.0, d.transpose(), d, w;
    EXPECT_GE(MinEig(m), -tol);
    EXPECT_LE(d.dot(w.ldlt().solve(d)), 1.0 + 1e-5);
  }
  for (const OutputGroup& g : p.groups) {  // (P)
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(g.indices.size(), n);
    for (std::size_t i = 0; i < g.indices.size(); ++i) c(i, g.indices[i]) = 1.0;
    const Eigen::MatrixXd lhs =
        r.tau * std::pow(r.lambda * g.target, 2) * Eigen::MatrixXd::Identity(c.rows(), c.rows()) -
        c * w * c.transpose();
    EXPECT_GE(MinEig(lhs), -tol) << g.name;
  }
  for (int i = 0; i < p.b.cols(); ++i) {  // (U)
    Eigen::MatrixXd m(n + 1, n + 1);
    m << r.tau * std::pow(r.lambda * p.input_targets[i], 2), y.row(i), y.row(i).transpose(), w;
    EXPECT_GE(MinEig(m), -tol) << "input " << i;
  }
  double s = 0.0;  // (B), relative to s = max_j |d_j|^2
  for (const Eigen::VectorXd& d : p.disturbance_vertices) s = std::max(s, d.squaredNorm());
  EXPECT_GE(MinEig(w), o.w_min * s * (1.0 - 1e-6));
  EXPECT_LE(MaxEig(w), o.w_max * s * (1.0 + 1e-6));
  EXPECT_GE(r.tau, 0.0);
  // The evaluation: sqrt(tau) bounds every ratio and is attained (to the solver's accuracy).
  EXPECT_LE(r.evaluation.max_ratio, std::sqrt(r.tau) * (1.0 + 1e-4));
  EXPECT_GE(r.evaluation.max_ratio, std::sqrt(r.tau) * 0.99);
  EXPECT_NEAR(r.evaluation.max_ratio * r.evaluation.max_ratio, TauOf(p, w, r.k, r.lambda),
              1e-9 + 1e-9 * r.tau);
}

// An LQR pair: Q = I, R = 1 gives the Riccati solution P = [[sqrt 3, 1], [1, sqrt 3]] and
// K = -B^T P = -[1, sqrt 3]; W = P^-1 scaled so that max_j d_j^T W^-1 d_j = 1 ((D) tight).
// Its rate: the largest lambda with A_cl W + W A_cl^T + 2 lambda W <= 0.
void Lqr(const GainSdpProblem& p, Eigen::MatrixXd* w, Eigen::MatrixXd* k, double* rate) {
  const double r3 = std::sqrt(3.0);
  Eigen::MatrixXd riccati(2, 2);
  riccati << r3, 1.0, 1.0, r3;
  const Eigen::MatrixXd a = p.a_set[0];
  ASSERT_LT((a.transpose() * riccati + riccati * a - riccati * p.b * p.b.transpose() * riccati +
             Eigen::MatrixXd::Identity(2, 2))
                .norm(),
            1e-12);
  *k = -p.b.transpose() * riccati;
  *w = riccati.inverse();
  double dn = 0.0;
  for (const Eigen::VectorXd& d : p.disturbance_vertices)
    dn = std::max(dn, d.dot(w->ldlt().solve(d)));
  *w *= dn;
  const Eigen::MatrixXd l = w->llt().matrixL(), li = l.inverse();
  const Eigen::MatrixXd acl_w = (a + p.b * *k) * *w;
  *rate = -0.5 * MaxEig(li * (acl_w + acl_w.transpose()) * li.transpose());
}

TEST(BoundedGainSdp, DoubleIntegratorSatisfiesEveryLmiAndBeatsLqr) {
  const GainSdpProblem p = DoubleIntegrator();
  Eigen::MatrixXd w_lqr, k_lqr;
  double rate_lqr = 0.0;
  Lqr(p, &w_lqr, &k_lqr, &rate_lqr);
  ASSERT_GT(rate_lqr, 0.1);
  GainSdpOptions o;
  o.lambda_lo = 0.05;
  o.lambda_hi = 5.0;
  const double lambda = 0.9 * rate_lqr;  // the LQR pair is feasible here with room to spare
  const Eigen::MatrixXd acl_w = (p.a_set[0] + p.b * k_lqr) * w_lqr;
  ASSERT_LT(MaxEig(acl_w + acl_w.transpose() + 2.0 * lambda * w_lqr), -10.0 * o.margin);
  const double tau_lqr = TauOf(p, w_lqr, k_lqr, lambda);

  const GainSdpResult at = SolveBoundedGainSdpAtRate(p, lambda, o);
  ASSERT_TRUE(at.feasible) << at.summary.BriefReport() << "\n" << at.summary.log[0];
  EXPECT_EQ(at.summary.sdpa_phase, "pdOPT");
  ExpectEveryLmi(p, at, o);
  EXPECT_LE(at.tau, tau_lqr * (1.0 + 1e-6));

  const GainSdpResult best = SolveBoundedGainSdp(p, o);
  ASSERT_TRUE(best.feasible) << best.summary.BriefReport();
  EXPECT_EQ(best.summary.status, GainSdpStatus::kFeasible);
  ExpectEveryLmi(p, best, o);
  EXPECT_LE(best.tau, at.tau * (1.0 + 1e-6));
  EXPECT_EQ(best.summary.rates, o.lambda_grid + o.refine_iterations);
  EXPECT_GE(best.summary.solves, best.summary.rates);
  std::printf(
      "double integrator: LQR rate %.4g, tau %.5g at lambda %.4g; SDP tau %.5g there; "
      "best lambda %.4g tau %.5g (extents pos %.4g vel %.4g u %.4g); %d solves, "
      "%.3g ms each\n",
      rate_lqr, tau_lqr, lambda, at.tau, best.lambda, best.tau, best.evaluation.group_extents[0],
      best.evaluation.group_extents[1], best.evaluation.input_extents[0], best.summary.solves,
      1e3 * best.summary.solve_seconds / best.summary.solves);
  EXPECT_LT(best.tau, 0.9 * tau_lqr);  // the optimisation does something
}

TEST(BoundedGainSdp, BadInputsThrow) {
  const GainSdpProblem p = DoubleIntegrator();
  GainSdpOptions o;
  std::string why;
  o.lambda_lo = 0.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("lambda_lo"), std::string::npos);
  EXPECT_THROW(SolveBoundedGainSdp(p, o), InputError);
  o = GainSdpOptions{};
  o.w_max = o.w_min;
  EXPECT_THROW(SolveBoundedGainSdp(p, o), InputError);
  o = GainSdpOptions{};
  EXPECT_THROW(SolveBoundedGainSdpAtRate(p, -1.0, o), InputError);
  GainSdpProblem q = p;
  q.groups[0].indices = {2};
  EXPECT_THROW(SolveBoundedGainSdp(q, o), InputError);
  q = p;
  q.input_targets = Eigen::Vector2d(1.0, 1.0);
  EXPECT_THROW(SolveBoundedGainSdp(q, o), InputError);
  q = p;
  q.disturbance_vertices = {Eigen::Vector2d::Zero()};
  EXPECT_THROW(SolveBoundedGainSdp(q, o), InputError);
  q = p;
  q.a_set.clear();
  EXPECT_THROW(SolveBoundedGainSdp(q, o), InputError);
}

TEST(BoundedGainSdp, UnstabilisableIsInfeasible) {
  GainSdpProblem p = DoubleIntegrator();
  p.a_set[0] = Eigen::Vector2d(0.5, 0.0).asDiagonal();  // x0' = 0.5 x0, unactuated
  GainSdpOptions o;
  o.lambda_grid = 3;
  o.refine_iterations = 0;
  const GainSdpResult r = SolveBoundedGainSdp(p, o);
  EXPECT_FALSE(r.feasible);
  EXPECT_EQ(r.summary.status, GainSdpStatus::kInfeasible) << r.summary.BriefReport();
}

// ---------------------------------------------------------------- the unicycle
// px' = k v cos th, py' = k v sin th, th' = kw om, v' = a, om' = alpha.
using Unicycle = testing::TrueJackalNominal;

Box UnicycleBox() {
  const double pi = std::acos(-1.0);
  Box box;
  box.lower = (Eigen::VectorXd(5) << -4.2, -3.1, -pi, 0.3, -0.6).finished();
  box.upper = (Eigen::VectorXd(5) << 3.2, 3.1, pi, 1.2, 0.6).finished();
  return box;
}

BoundedGainOptions UnicycleOptions() {
  BoundedGainOptions o;
  o.disturbance = (Eigen::VectorXd(5) << 0.0151, 0.0151, 0.0252, 0.005, 0.005).finished();
  o.groups = {{"position", {0, 1}, 0.5}, {"theta", {2}, 0.5}, {"v", {3}, 0.3}, {"omega", {4}, 0.5}};
  o.input_targets = Eigen::Vector2d(0.6, 0.8);
  o.planar = true;
  o.sdp.lambda_lo = 0.03;
  o.sdp.lambda_hi = 1.0;
  o.sdp.lambda_grid = 10;
  o.sdp.refine_iterations = 8;
  o.initial_points = 4;  // few: the cutting planes must add states
  o.check_points = 2000;
  o.rounds = 4;
  o.seed = 3;
  return o;
}

TEST(DisturbanceVertices, TwelveGonTimesSigns) {
  const BoundedGainOptions o = UnicycleOptions();
  const std::vector<Eigen::VectorXd> v = DisturbanceVertices(o.disturbance, 0, 1, 12);
  ASSERT_EQ(v.size(), 96u);  // 12 x 2^3
  const double pi = std::acos(-1.0), r = std::hypot(0.0151, 0.0151);
  for (const Eigen::VectorXd& d : v) {
    EXPECT_NEAR(std::hypot(d[0], d[1]), r / std::cos(pi / 12.0), 1e-15);
    EXPECT_DOUBLE_EQ(std::abs(d[2]), 0.0252);
    EXPECT_DOUBLE_EQ(std::abs(d[3]), 0.005);
    EXPECT_DOUBLE_EQ(std::abs(d[4]), 0.005);
  }
  // The 12-gon's edges touch the disc of radius r: adjacent vertices' midpoint is at r.
  EXPECT_NEAR(0.5 * (v[0].head(2) + v[8].head(2)).norm(), r, 1e-15);          // 8 = 2^3: next angle
  EXPECT_EQ(DisturbanceVertices(Eigen::Vector3d(0.1, 0.0, 0.2)).size(), 4u);  // box: signs
  EXPECT_THROW(DisturbanceVertices(Eigen::Vector3d(-0.1, 0.0, 0.2)), InputError);
  EXPECT_THROW(DisturbanceVertices(Eigen::Vector3d(0.1, 0.0, 0.2), 0, 0), InputError);
  EXPECT_THROW(DisturbanceVertices(Eigen::Vector3d(0.1, 0.0, 0.2), 0, 1, 2), InputError);
}

// Independently, in world coordinates with the metric and gain objects: the largest eigenvalue
// of -dW/dt + (A + B K(x)) W(x) + W(x) (A + B K(x))^T + 2 lambda W(x) at fresh states, dW/dt
// along f (theta' does not depend on u). Also: K W K^T = K_b P K_b^T at every x.
double WorldFrameMaxEig(const Unicycle& dyn, const Box& box, const BoundedGainResult& r) {
  Rng rng(99);
  const Eigen::MatrixXd b = dyn.G(box.lower);
  double worst = -1e300;
  for (int i = 0; i < 2000; ++i) {
    Eigen::VectorXd x = box.Sample(rng);
    if (i % 2 == 0) {
      x[3] = rng.Uniform01() < 0.5 ? box.lower[3] : box.upper[3];
      x[4] = rng.Uniform01() < 0.5 ? box.lower[4] : box.upper[4];
    }
    const Eigen::MatrixXd w = r.metric->W(x);
    const Eigen::MatrixXd acl_w = (dyn.DfDx(x) + b * r.gain->K(x)) * w;
    const Eigen::MatrixXd c =
        -r.metric->WDirectional(x, dyn.F(x)) + acl_w + acl_w.transpose() + 2.0 * r.lambda * w;
    worst = std::max(worst, MaxEig(c));
    const Eigen::MatrixXd kx = r.gain->K(x);
    EXPECT_LT((kx * w * kx.transpose() - r.sdp.k * r.sdp.w * r.sdp.k.transpose()).norm(), 1e-12);
  }
  return worst;
}

// A' depends on (v, omega) only, affinely, and (C) is affine in A: the four vertices of the
// (v, omega) box imply (C) on the whole box. Every sampled A' lies in their hull, so the
// trainer's SDP is a relaxation of this one: its tau is no larger at any rate.
GainSdpProblem UnicycleVertexProblem(const Unicycle& dyn, const BoundedGainOptions& o) {
  GainSdpProblem p;
  p.b = dyn.G(Eigen::VectorXd::Zero(5));
  p.disturbance_vertices = DisturbanceVertices(o.disturbance, 0, 1, 12);
  p.groups = o.groups;
  p.input_targets = o.input_targets;
  const PlanarRotationMetric frame(Eigen::MatrixXd::Identity(5, 5), 0, 1, 2);
  for (double v : {0.3, 1.2}) {
    for (double om : {-0.6, 0.6}) {
      const Eigen::VectorXd x = (Eigen::VectorXd(5) << 0.0, 0.0, 0.7, v, om).finished();
      p.a_set.push_back(frame.BodyJacobian(x, dyn.DfDx(x), dyn.F(x)[2]));
    }
  }
  return p;
}

TEST(BoundedGainCcm, UnicycleBodyFrameDesign) {
  const Unicycle dyn;
  const Box box = UnicycleBox();
  const BoundedGainOptions o = UnicycleOptions();
  const BoundedGainResult r = TrainBoundedGainCcm(dyn, box, o);
  for (const std::string& line : r.log) std::printf("  %s\n", line.c_str());
  ASSERT_TRUE(r.sdp.feasible) << r.sdp.summary.BriefReport();
  ASSERT_NE(r.metric, nullptr);
  ASSERT_NE(r.gain, nullptr);
  EXPECT_EQ(r.metric->kind(), "planar_rotation");
  const GainDesignEvaluation& e = r.sdp.evaluation;
  std::printf(
      "unicycle: lambda %.4g tau %.5g ratio %.4g eta_ss %.4g; extents pos %.4g th %.4g "
      "v %.4g om %.4g, u (%.4g, %.4g); states %d, check max eig %.3g (%d violations); "
      "%d solves, %.3g ms each\n",
      r.lambda, r.sdp.tau, e.max_ratio, e.eta_ss, e.group_extents[0], e.group_extents[1],
      e.group_extents[2], e.group_extents[3], e.input_extents[0], e.input_extents[1], r.states,
      r.max_eig_check, r.check_violations, r.sdp.summary.solves,
      1e3 * r.sdp.summary.solve_seconds / r.sdp.summary.solves);
  std::printf("%s\n", r.info.dump().c_str());
  EXPECT_GE(r.info.at("rounds").size(), 2u);  // four initial states are not enough
  EXPECT_GT(r.lambda, 0.05);
  EXPECT_LT(r.lambda, 0.5);
  EXPECT_LT(e.group_extents[0], 0.5);
  EXPECT_NEAR(e.max_ratio, std::sqrt(r.sdp.tau), 1e-3 * std::sqrt(r.sdp.tau));
  EXPECT_EQ(r.check_violations, 0);
  EXPECT_LE(e.max_eig_closed_loop, -0.5 * o.sdp.margin);
  EXPECT_EQ(r.info.at("feasible"), true);
  EXPECT_EQ(r.info.at("disturbance_vertices"), 96);

  const double worst = WorldFrameMaxEig(dyn, box, r);
  EXPECT_LE(worst, -0.5 * o.sdp.margin);
  std::printf("world-frame check: max eig %.4g\n", worst);

  // The vertex problem's SDP is a tightening of the trainer's (UnicycleVertexProblem).
  const GainSdpProblem p = UnicycleVertexProblem(dyn, o);
  const GainSdpResult at_rate = SolveBoundedGainSdpAtRate(p, r.lambda, o.sdp);
  ASSERT_TRUE(at_rate.feasible) << at_rate.summary.BriefReport();
  EXPECT_LE(r.sdp.tau, at_rate.tau * (1.0 + 1e-4));
  const GainSdpResult at_015 = SolveBoundedGainSdpAtRate(p, 0.15, o.sdp);
  ASSERT_TRUE(at_015.feasible) << at_015.summary.BriefReport();
  const GainDesignEvaluation& f = at_015.evaluation;
  std::printf(
      "vertex SDP: at lambda %.4g tau %.5g (trainer %.5g); at 0.15 tau %.5g, extents pos "
      "%.4g th %.4g v %.4g om %.4g, u (%.4g, %.4g); %d SDPA runs (%d + %d retries), %.3g ms "
      "each\n",
      r.lambda, at_rate.tau, r.sdp.tau, at_015.tau, f.group_extents[0], f.group_extents[1],
      f.group_extents[2], f.group_extents[3], f.input_extents[0], f.input_extents[1],
      at_015.summary.solves, at_rate.summary.retries, at_015.summary.retries,
      1e3 * at_015.summary.solve_seconds / at_015.summary.solves);
}

TEST(BoundedGainCcm, BadOptionsThrow) {
  const Unicycle dyn;
  const Box box = UnicycleBox();
  BoundedGainOptions o = UnicycleOptions();
  o.rounds = 0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("rounds"), std::string::npos);
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  o = UnicycleOptions();
  o.disturbance = Eigen::Vector3d(0.1, 0.1, 0.1);
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  o = UnicycleOptions();
  o.input_targets = Eigen::VectorXd::Constant(1, 0.5);
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  o = UnicycleOptions();
  o.groups[0].indices = {0, 7};
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  o = UnicycleOptions();
  o.sdp.lambda_hi = 0.01;  // below lambda_lo
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  o = UnicycleOptions();
  o.polygon_sides = 2;
  EXPECT_THROW(TrainBoundedGainCcm(dyn, box, o), InputError);
  // Planar needs the position and heading unactuated.
  const LinearDynamics actuated(Eigen::MatrixXd::Zero(5, 5), Eigen::MatrixXd::Identity(5, 2),
                                Eigen::VectorXd::Zero(5));
  EXPECT_THROW(TrainBoundedGainCcm(actuated, box, UnicycleOptions()), InputError);
}

}  // namespace
}  // namespace safed::learn
