// Controller library: quadrature, geodesics, the min-norm feedback, the tube ODE and the
// Riemannian/Euclidean conversion.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "common/error.h"
#include "controller/ccm_controller.h"
#include "controller/feedback.h"
#include "controller/geodesic.h"
#include "controller/tube.h"
#include "models/planar_metric.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"
#include "tests/verify/verify_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::DoubleIntegratorBundle;
using testing::RandomMlp;
using testing::RandomVector;

CholeskyNetworkMetric NetworkMetric(Rng& rng) {
  return CholeskyNetworkMetric(
      RandomMlp({3, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 16, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 2}, 5, 0.1);
}

// Tight options: for tests that ask whether the solver finds a local minimum, not for speed.
GeodesicOptions Tight(GeodesicMethod method = GeodesicMethod::kQuasiNewton) {
  GeodesicOptions o;
  o.method = method;
  o.max_iterations = 200;
  o.tolerance = method == GeodesicMethod::kIpopt ? 1e-10 : 1e-12;
  return o;
}

// f a small network, g = [0; I_2] (the jackal's structure).
NetworkConstantGDynamics JackalLikeDynamics(Rng& rng) {
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  return NetworkConstantGDynamics(
      RandomMlp({5, 16, 5}, {Activation::kTanh, Activation::kIdentity}, rng), g);
}

TEST(ClenshawCurtis, IntegratesPolynomialsExactly) {
  for (int n : {1, 2, 5, 10, 11}) {
    Eigen::VectorXd t, w;
    ClenshawCurtis(n, &t, &w);
    EXPECT_NEAR(w.sum(), 2.0, 1e-14);
    EXPECT_EQ(t[0], -1.0);
    EXPECT_NEAR(t[n], 1.0, 1e-15);
    for (int k = 0; k <= n; ++k) {
      const double exact = k % 2 == 1 ? 0.0 : 2.0 / (k + 1);
      EXPECT_NEAR(w.dot(t.array().pow(k).matrix()), exact, 1e-13) << "N " << n << " k " << k;
    }
  }
}

TEST(Geodesic, ConstantMetricIsTheStraightLine) {
  Eigen::MatrixXd w(2, 2);
  w << 2, 0.5, 0.5, 1;
  const ConstantMetric metric(w);
  const GeodesicSolver solver(metric);
  const Eigen::Vector2d xs(0.3, -1), x(1.5, 2);
  const Geodesic g = solver.Solve(xs, x);
  EXPECT_EQ(g.status, GeodesicStatus::kStraightLine);
  const Eigen::Vector2d e = x - xs;
  EXPECT_NEAR(g.energy, e.dot(w.inverse() * e), 1e-13);
  EXPECT_EQ(g.points.col(0), xs);
  EXPECT_EQ(g.points.col(g.points.cols() - 1), x);
}

// Caller data of the wrong shape is an InputError naming the sizes, not an abort.
TEST(Geodesic, WrongSizesAreInputErrorsNamingThem) {
  Rng rng(1);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver solver(metric);
  const Eigen::VectorXd x5 = Eigen::VectorXd::Zero(5), x4 = Eigen::VectorXd::Zero(4);
  auto expect_input_error = [](const auto& call, const std::string& fragment) {
    try {
      call();
      ADD_FAILURE() << "no InputError for " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_input_error([&] { solver.Solve(x5, x4); }, "the endpoints have 5 and 4 coordinates");
  expect_input_error([&] { solver.Energy(Eigen::MatrixXd::Zero(5, 3)); }, "are 5 x 3");
}

TEST(Geodesic, EnergyGradientMatchesFiniteDifferences) {
  Rng rng(1);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver solver(metric);
  const Eigen::MatrixXd c =
      Eigen::MatrixXd::NullaryExpr(5, 6, [&]() { return rng.Uniform(-1, 1); });
  Eigen::MatrixXd grad;
  solver.Energy(c, &grad);
  const double h = 1e-6;
  for (int i = 0; i < c.size(); ++i) {
    Eigen::MatrixXd cp = c, cm = c;
    cp.data()[i] += h;
    cm.data()[i] -= h;
    const double numeric = (solver.Energy(cp) - solver.Energy(cm)) / (2 * h);
    EXPECT_NEAR(grad.data()[i], numeric, 1e-6 * std::max(1.0, std::abs(numeric))) << i;
  }
}

TEST(Geodesic, NeverAboveTheStraightLineEndpointsExactAndLocallyOptimal) {
  Rng rng(2);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver solver(metric, Tight());
  int optimal = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd xs = RandomVector(5, -1.5, 1.5, rng), x = RandomVector(5, -1.5, 1.5, rng);
    const Geodesic g = solver.Solve(xs, x);
    EXPECT_LE(g.energy, g.straight_line_energy);
    EXPECT_EQ(g.points.col(0), xs);
    EXPECT_EQ(g.points.col(g.points.cols() - 1), x);
    // The Chebyshev series itself meets the ends to rounding.
    EXPECT_TRUE(CompareMatrices(g.coefficients.rowwise().sum(), x, 1e-12));
    if (g.status != GeodesicStatus::kOptimal) continue;
    EXPECT_EQ(g.message, "") << "iterations " << g.iterations;
    ++optimal;
    // Interior perturbations (vanishing at both ends: T_2 - T_0, T_3 - T_1) raise the energy.
    for (int dir = 0; dir < 5; ++dir) {
      Eigen::MatrixXd delta = Eigen::MatrixXd::Zero(5, g.coefficients.cols());
      const Eigen::VectorXd v = RandomVector(5, -1, 1, rng) * 1e-3;
      const int j = 2 + dir % 2;
      delta.col(j) = v;
      delta.col(j - 2) = -v;
      EXPECT_GE(solver.Energy(g.coefficients + delta), g.energy * (1 - 1e-9));
    }
    // A warm start from the answer returns (about) the same energy.
    EXPECT_NEAR(solver.Solve(xs, x, &g).energy, g.energy, 1e-6 * g.energy);
  }
  EXPECT_GE(optimal, 8);
}

// W(x) = (x_0^2 - 1/4) I: positive definite at x_0 = +-1, indefinite on the straight line
// between them (x_0 = 0), so every geodesic solver must fall back.
class IndefiniteMetric final : public Metric {
 public:
  std::string kind() const override { return "indefinite_test"; }
  int dim() const override { return 2; }
  Eigen::MatrixXd W(const Eigen::VectorXd& x) const override {
    return (x[0] * x[0] - 0.25) * Eigen::MatrixXd::Identity(2, 2);
  }
  Eigen::MatrixXd WDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override {
    return 2 * x[0] * v[0] * Eigen::MatrixXd::Identity(2, 2);
  }
  Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd& x,
                                        const Eigen::VectorXd& v) const override {
    return Eigen::Vector2d(2 * x[0] * v.squaredNorm(), 0);
  }
  bool is_constant() const override { return false; }
  std::vector<int> input_indices() const override { return {0}; }
};

TEST(Geodesic, OptionsValidation) {
  std::string error;
  GeodesicOptions o;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.num_nodes = o.degree;
  EXPECT_FALSE(o.IsValid(&error));
  o = GeodesicOptions();
  o.tolerance = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = GeodesicOptions();
  o.max_iterations = 0;  // allowed for quasi-Newton: the better of line and warm start
  EXPECT_TRUE(o.IsValid(&error));
  o.method = GeodesicMethod::kIpopt;
  EXPECT_FALSE(o.IsValid(&error));
  o.max_iterations = -1;
  o.method = GeodesicMethod::kQuasiNewton;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(GeodesicSolver(ConstantMetric(Eigen::MatrixXd::Identity(2, 2)), o), InputError);
}

TEST(Geodesic, QuasiNewtonReachesIpoptsEnergy) {
  // Tight tolerances: both solvers should find the same local minimum from the straight line.
  Rng rng(5);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver fast(metric, Tight()), reference(metric, Tight(GeodesicMethod::kIpopt));
  int agree = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd xs = RandomVector(5, -1.5, 1.5, rng), x = RandomVector(5, -1.5, 1.5, rng);
    const Geodesic a = fast.Solve(xs, x), b = reference.Solve(xs, x);
    EXPECT_EQ(a.status, GeodesicStatus::kOptimal);
    EXPECT_LE(a.energy, a.straight_line_energy);
    EXPECT_EQ(a.straight_line_energy, b.straight_line_energy);
    // The quasi-Newton energy is never worse than Ipopt's beyond its tolerance.
    EXPECT_LE(a.energy, b.energy * (1 + 1e-8)) << "trial " << trial;
    if (std::abs(a.energy - b.energy) <= 1e-8 * b.energy) ++agree;
    // The reported energy is the energy of the returned curve.
    EXPECT_NEAR(fast.Energy(a.coefficients), a.energy, 1e-12 * a.energy);
  }
  EXPECT_GE(agree, 9);
}

TEST(Geodesic, WarmStartAlongADriftingPair) {
  // A pair drifting as in a control loop: with the previous geodesic as warm start every
  // solve stays at or below the straight line with exact ends, reaches the cold solve's
  // energy, and needs fewer iterations in total.
  Rng rng(6);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  GeodesicOptions options;
  options.tolerance = 1e-9;
  options.max_iterations = 100;
  const GeodesicSolver solver(metric, options);
  Eigen::VectorXd xs = RandomVector(5, -1, 1, rng), x = xs + RandomVector(5, -0.5, 0.5, rng);
  const Eigen::VectorXd drift = RandomVector(5, -0.02, 0.02, rng);
  Geodesic last = solver.Solve(xs, x);
  int warm_iterations = 0, cold_iterations = 0;
  for (int step = 0; step < 30; ++step) {
    xs += drift;
    x += drift + 0.01 * Eigen::VectorXd::Constant(5, std::sin(0.3 * step));
    const Geodesic warm = solver.Solve(xs, x, &last), cold = solver.Solve(xs, x);
    EXPECT_LE(warm.energy, warm.straight_line_energy);
    EXPECT_EQ(warm.points.col(0), xs);
    EXPECT_EQ(warm.points.col(warm.points.cols() - 1), x);
    EXPECT_TRUE(CompareMatrices(warm.coefficients.rowwise().sum(), x, 1e-12));
    EXPECT_NEAR(warm.energy, cold.energy, 1e-6 * cold.energy) << "step " << step;
    warm_iterations += warm.iterations;
    cold_iterations += cold.iterations;
    last = warm;
  }
  EXPECT_LT(warm_iterations, cold_iterations);
}

TEST(Geodesic, IterationCapAndEndTangents) {
  Rng rng(7);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  GeodesicOptions capped;
  capped.max_iterations = 0;
  const GeodesicSolver none(metric, capped), solver(metric);
  const Eigen::VectorXd xs = RandomVector(5, -1.5, 1.5, rng), x = RandomVector(5, -1.5, 1.5, rng);
  const Geodesic line = none.Solve(xs, x);
  EXPECT_EQ(line.iterations, 0);
  EXPECT_EQ(line.status, GeodesicStatus::kOptimal);
  EXPECT_EQ(line.message, "iteration limit");
  EXPECT_EQ(line.energy, line.straight_line_energy);
  const Geodesic g = solver.Solve(xs, x);
  EXPECT_LE(g.iterations, GeodesicOptions().max_iterations);
  EXPECT_LT(g.energy, line.energy);
  // The recorded M gamma_s at the ends are M(x*) gamma_s(0) and M(x) gamma_s(1).
  const Eigen::VectorXd m0 = metric.M(xs) * g.tangents.col(0);
  const Eigen::VectorXd m1 = metric.M(x) * g.tangents.col(g.tangents.cols() - 1);
  EXPECT_LT((g.m_tangent_start - m0).norm(), 1e-10 * m0.norm());
  EXPECT_LT((g.m_tangent_end - m1).norm(), 1e-10 * m1.norm());
}

TEST(Geodesic, FallsBackToTheStraightLineWhenWIsNotPositiveDefinite) {
  const IndefiniteMetric metric;
  const Eigen::Vector2d xs(-1, 0.5), x(1, -0.5);
  for (GeodesicMethod method : {GeodesicMethod::kQuasiNewton, GeodesicMethod::kIpopt}) {
    GeodesicOptions options;
    options.method = method;
    const GeodesicSolver solver(metric, options);
    const Geodesic g = solver.Solve(xs, x);
    EXPECT_EQ(g.status, GeodesicStatus::kFallback) << GeodesicMethodName(method);
    EXPECT_NE(g.message, "");
    EXPECT_EQ(g.energy, g.straight_line_energy);
    EXPECT_EQ(g.points.col(0), xs);
    EXPECT_EQ(g.points.col(g.points.cols() - 1), x);
    EXPECT_EQ(g.coefficients.rightCols(g.coefficients.cols() - 2).norm(), 0.0);
  }
  // An end where W is indefinite: no feedback can be computed, and the result says so.
  const GeodesicSolver solver(metric);
  const Geodesic g = solver.Solve(Eigen::Vector2d(0, 0), x);
  EXPECT_EQ(g.status, GeodesicStatus::kFallback);
  const ModelBundle sys = DoubleIntegratorBundle();
  const FeedbackResult fb = MinNormFeedback(*sys.dynamics, metric, g, Eigen::Vector2d(0, 0),
                                            Eigen::VectorXd::Zero(1), x, 1.0);
  EXPECT_FALSE(fb.feasible);
  EXPECT_EQ(fb.u_fb.norm(), 0.0);
  // Both ends positive definite (x0 = -1 and 1), W indefinite between them (|x0| < 0.5): the
  // energy is not finite, so no correction is valid; never an infinite or NaN control.
  const Geodesic gi = solver.Solve(xs, x);
  ASSERT_EQ(gi.status, GeodesicStatus::kFallback);
  const FeedbackResult fi =
      MinNormFeedback(*sys.dynamics, metric, gi, xs, Eigen::VectorXd::Zero(1), x, 1.0);
  EXPECT_FALSE(fi.feasible);
  EXPECT_TRUE(fi.u_fb.allFinite());
}

TEST(Feedback, ZeroOnTheNominalTrajectory) {
  const ModelBundle sys = DoubleIntegratorBundle();
  const GeodesicSolver solver(*sys.metric);
  const Eigen::Vector2d x(0.4, -0.2);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.7);
  const FeedbackResult r =
      MinNormFeedback(*sys.dynamics, *sys.metric, solver.Solve(x, x), x, u, x, sys.lambda);
  EXPECT_EQ(r.u_fb.norm(), 0.0);
  EXPECT_FALSE(r.constraint_active);
}

TEST(Feedback, ClosedLoopContractsAtRateLambda) {
  // Noise off: d(x(t), x*(t)) <= e^{-lambda t} d(x(0), x*(0)), checked on an RK4 simulation
  // of the joint (x, x*) system with the feedback evaluated at every stage.
  const ModelBundle sys = DoubleIntegratorBundle();
  const GeodesicSolver solver(*sys.metric);
  Rng rng(3);
  const double dt = 1e-3;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::Vector4d z;  // (x, x*)
    z << RandomVector(2, -1, 1, rng), RandomVector(2, -1, 1, rng);
    auto u_star = [](double t) { return Eigen::VectorXd::Constant(1, std::sin(t)); };
    auto field = [&](const Eigen::Vector4d& s, double t) {
      const Eigen::Vector2d x = s.head<2>(), xs = s.tail<2>();
      const Eigen::VectorXd us = u_star(t);
      const FeedbackResult fb =
          MinNormFeedback(*sys.dynamics, *sys.metric, solver.Solve(xs, x), xs, us, x, sys.lambda);
      Eigen::Vector4d d;
      d << sys.dynamics->Evaluate(x, us + fb.u_fb), sys.dynamics->Evaluate(xs, us);
      return d;
    };
    const double d0 = solver.Solve(z.tail<2>(), z.head<2>()).distance();
    double t = 0;
    for (int step = 1; step <= 3000; ++step) {
      const Eigen::Vector4d k1 = field(z, t), k2 = field(z + 0.5 * dt * k1, t + 0.5 * dt),
                            k3 = field(z + 0.5 * dt * k2, t + 0.5 * dt),
                            k4 = field(z + dt * k3, t + dt);
      z += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      t += dt;
      if (step % 100 == 0) {
        const double d = solver.Solve(z.tail<2>(), z.head<2>()).distance();
        EXPECT_LE(d, d0 * std::exp(-sys.lambda * t) * (1 + 1e-6) + 1e-12) << "t = " << t;
      }
    }
  }
}

TEST(Feedback, RecordedEndTangentsGiveTheSameCorrection) {
  // MinNormFeedback with the solver's recorded M gamma_s equals the one that factors W again.
  Rng rng(8);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const NetworkConstantGDynamics dyn = JackalLikeDynamics(rng);
  const GeodesicSolver solver(metric);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd xs = RandomVector(5, -1, 1, rng),
                          x = xs + RandomVector(5, -0.3, 0.3, rng);
    const Eigen::VectorXd u = RandomVector(2, -1, 1, rng);
    const Geodesic geo = solver.Solve(xs, x);
    Geodesic bare = geo;
    bare.m_tangent_start.resize(0);
    bare.m_tangent_end.resize(0);
    const FeedbackResult a = MinNormFeedback(dyn, metric, geo, xs, u, x, 0.5);
    const FeedbackResult b = MinNormFeedback(dyn, metric, bare, xs, u, x, 0.5);
    EXPECT_LT((a.u_fb - b.u_fb).norm(), 1e-10 * std::max(1.0, b.u_fb.norm()));
    EXPECT_NEAR(a.slack, b.slack, 1e-10 * std::max(1.0, std::abs(b.slack)));
  }
}

TEST(CcmController, WarmStartsAndAddsTheFeedback) {
  Rng rng(9);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const NetworkConstantGDynamics dyn = JackalLikeDynamics(rng);
  CcmController controller(dyn, metric, 0.5);
  const GeodesicSolver solver(metric);
  Eigen::VectorXd xs = RandomVector(5, -1, 1, rng), x = xs + RandomVector(5, -0.2, 0.2, rng);
  const Eigen::VectorXd u = RandomVector(2, -1, 1, rng);
  Geodesic previous;
  for (int step = 0; step < 5; ++step) {
    xs[0] += 0.01;
    x[0] += 0.012;
    const ControlStep c = controller.Compute(xs, u, x);
    // The same as solving by hand with the previous geodesic as warm start.
    const Geodesic geo = solver.Solve(xs, x, step > 0 ? &previous : nullptr);
    EXPECT_EQ(c.energy, geo.energy);
    const FeedbackResult fb = MinNormFeedback(dyn, metric, geo, xs, u, x, 0.5);
    EXPECT_EQ(c.u, u + fb.u_fb);
    EXPECT_EQ(c.distance(), std::sqrt(geo.energy));
    previous = geo;
  }
  controller.Reset();
  EXPECT_EQ(controller.Compute(xs, u, x).energy, solver.Solve(xs, x).energy);
  EXPECT_THROW(CcmController(dyn, metric, 0.0), InputError);
  EXPECT_THROW(CcmController(dyn, ConstantMetric(Eigen::MatrixXd::Identity(3, 3)), 1.0),
               InputError);
}

TEST(Tube, RungeKuttaMatchesTheClosedFormForConstantInputs) {
  TubeConstants c{0.8,         0.01, 0.05, 0.4, 0.25, std::numeric_limits<double>::infinity(),
                  std::nullopt};
  std::string error;
  ASSERT_TRUE(c.IsValid(&error)) << error;
  // a = -0.8 + 0.05 (1 + 0.4 / 0.5) = -0.71
  EXPECT_NEAR(TubeGrowthRate(c), -0.71, 1e-15);
  std::vector<double> times, terms;
  for (int k = 0; k <= 200; ++k) {
    times.push_back(0.025 * k);
    terms.push_back(0.3);
  }
  const std::vector<double> eta = IntegrateTube(times, terms, 0.02, c);
  // RK4 on y' = a y + b multiplies the transient (eta0 + b/a ~ -0.40) by the degree-4 Taylor
  // polynomial of e^z, z = a h = -0.01775, per step: error <= |z|^5 / 120 ~ 1.5e-11 per step,
  // over 200 steps <= 200 * 1.5e-11 * 0.40 ~ 1.2e-9.
  for (std::size_t k = 0; k < times.size(); ++k) {
    EXPECT_NEAR(eta[k], TubeClosedForm(0.02, 0.3, times[k], c), 1.5e-9) << k;
  }
  // Growing tube (a > 0) and the a = 0 branch.
  c.l_theta_w = 1.0;
  EXPECT_GT(TubeGrowthRate(c), 0);
  const std::vector<double> grow = IntegrateTube(times, terms, 0.0, c);
  EXPECT_NEAR(grow.back(), TubeClosedForm(0.0, 0.3, times.back(), c), 1e-7 * grow.back());
  c.l_theta_w = 0.8 / 1.8;
  EXPECT_NEAR(TubeClosedForm(0.1, 0.3, 2.0, c), 0.1 + 0.6, 1e-12);
  c.lambda = 0;
  EXPECT_FALSE(c.IsValid(&error));
}

TEST(Tube, EuclideanRadiusUsesTheSquareRoot) {
  // M = 4 I: d(x1, x2) = 2 ||x1 - x2||, lambda_min = 4. With the root the radius is exact;
  // dividing by lambda_min (the paper's text) would give half the true distance.
  const ConstantMetric metric(0.25 * Eigen::MatrixXd::Identity(3, 3));
  const GeodesicSolver solver(metric);
  const Eigen::Vector3d a(1, 2, 3), b(-1, 0.5, 2);
  const double d = solver.Solve(a, b).distance();
  EXPECT_NEAR(EuclideanRadius(d, 4.0), (a - b).norm(), 1e-14);
  EXPECT_LT(d / 4.0, (a - b).norm());
}

TEST(Tube, EuclideanBoundHoldsAtRandomPairs) {
  // ||x1 - x2|| <= d(x1, x2) / sqrt(lambda_min(M)) with lambda_min over the region the curves
  // cross (here the min over a dense sample of the box, less a 1 % margin for the sampling).
  Rng rng(4);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver solver(metric);
  double lambda_min = INFINITY;
  for (int i = 0; i < 20000; ++i) {
    lambda_min = std::min(lambda_min, metric.MEigenvalues(RandomVector(5, -2.5, 2.5, rng))[0]);
  }
  lambda_min *= 0.99;
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::VectorXd a = RandomVector(5, -1, 1, rng), b = RandomVector(5, -1, 1, rng);
    const Geodesic g = solver.Solve(a, b);
    ASSERT_LE(g.points.cwiseAbs().maxCoeff(), 2.5) << "curve left the sampled box";
    EXPECT_LE((a - b).norm(), EuclideanRadius(g.distance(), lambda_min));
  }
}

// The disturbance term's box supremum: the Gray-code enumeration against brute force over
// every vertex, every sampled point of the box below it, and the paper's one-vertex value
// ||Theta (w + phi)|| below the supremum where M couples two components negatively.
TEST(Tube, BoxSupremumIsTheLargestVertexAndBoundsTheBox) {
  Rng rng(41);
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 1 + trial % 7;
    const Eigen::MatrixXd a =
        Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return rng.Uniform(-1, 1); });
    const Eigen::MatrixXd m = a * a.transpose() + 0.01 * Eigen::MatrixXd::Identity(n, n);
    Eigen::VectorXd v = RandomVector(n, 0.0, 1.0, rng);
    if (n > 2 && trial % 3 == 0) v[1] = 0.0;  // an undisturbed component
    Eigen::VectorXd signs;
    const double b = MaxMNormOverBox(m, v, &signs);
    double brute = 0.0;
    for (int bits = 0; bits < (1 << n); ++bits) {
      Eigen::VectorXd d = v;
      for (int i = 0; i < n; ++i)
        if ((bits >> i) & 1) d[i] = -d[i];
      brute = std::max(brute, std::sqrt(d.dot(m * d)));
    }
    EXPECT_NEAR(b, brute, 1e-12 * (1 + brute));
    const Eigen::VectorXd sv = signs.cwiseProduct(v);
    EXPECT_NEAR(std::sqrt(sv.dot(m * sv)), b, 1e-12 * (1 + b));
    for (int k = 0; k < 200; ++k) {
      const Eigen::VectorXd d = v.cwiseProduct(RandomVector(n, -1, 1, rng));
      EXPECT_LE(std::sqrt(d.dot(m * d)), b * (1 + 1e-12));
    }
    EXPECT_GE(b * (1 + 1e-12), std::sqrt(v.dot(m * v)));
  }
  Eigen::Matrix2d m;
  m << 1, -0.5, -0.5, 1;
  EXPECT_NEAR(std::sqrt(Eigen::Vector2d(1, 1).dot(m * Eigen::Vector2d(1, 1))), 1.0, 1e-15);
  EXPECT_NEAR(MaxMNormOverBox(m, Eigen::Vector2d(1, 1)), std::sqrt(3.0), 1e-15);
  EXPECT_EQ(MaxMNormOverBox(m, Eigen::Vector2d(0, 0)), 0.0);
}

TEST(Tube, BoxSupremumRefusesNegativeAndNaNsNonFiniteHalfWidths) {
  const Eigen::MatrixXd m = Eigen::MatrixXd::Identity(2, 2);
  EXPECT_THROW(MaxMNormOverBox(m, Eigen::Vector2d(-0.1, 1)), InputError);
  EXPECT_TRUE(
      std::isnan(MaxMNormOverBox(m, Eigen::Vector2d(NAN, 1))));  // a NaN tube, refused downstream
  EXPECT_TRUE(std::isnan(MaxMNormOverBox(m, Eigen::Vector2d(1, INFINITY))));
  EXPECT_THROW(MaxMNormOverBox(Eigen::MatrixXd::Identity(25, 25), Eigen::VectorXd::Ones(25)),
               InputError);
}

// The planner's pre-check trusts DisturbanceTermIsConstant: where it says so, b is the same
// number at every state and input (bit for bit), and it says so only for a constant w with a
// constant or rotation-invariant metric.
TEST(Tube, DisturbanceTermIsConstantOnlyWhereItIs) {
  Rng rng(11);
  const ConstantDisturbanceBound w(Eigen::Vector4d(0.1, 0.2, 0.05, 0.3), 2);
  Eigen::MatrixXd p = Eigen::MatrixXd::Identity(4, 4);
  p(0, 1) = p(1, 0) = 0.3;
  p(2, 3) = p(3, 2) = -0.2;
  const ConstantMetric constant(p);
  const PlanarRotationMetric planar(p, 0, 1, 2);
  for (const Metric* m :
       {static_cast<const Metric*>(&constant), static_cast<const Metric*>(&planar)}) {
    ASSERT_TRUE(DisturbanceTermIsConstant(*m, w)) << m->kind();
    const double b0 =
        TubeDisturbanceTerm(*m, w, Eigen::Vector4d::Zero(), Eigen::Vector2d::Zero(), 0.01);
    for (int i = 0; i < 20; ++i) {
      const Eigen::VectorXd x = RandomVector(4, -3, 3, rng), u = RandomVector(2, -1, 1, rng);
      EXPECT_EQ(TubeDisturbanceTerm(*m, w, x, u, 0.01), b0) << m->kind();
    }
  }
  const NetworkDisturbanceBound net(
      RandomMlp({6, 8, 4}, {Activation::kReLU, Activation::kSoftplus}, rng), 4, 2);
  EXPECT_FALSE(DisturbanceTermIsConstant(constant, net));
  EXPECT_FALSE(DisturbanceTermIsConstant(planar, net));
  // A constant w with a metric that varies otherwise (a Cholesky network on x[0..2]).
  const CholeskyNetworkMetric varying = NetworkMetric(rng);
  EXPECT_FALSE(
      DisturbanceTermIsConstant(varying, ConstantDisturbanceBound(Eigen::VectorXd::Ones(5), 2)));
}

}  // namespace
}  // namespace safed
