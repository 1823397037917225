// Controller library: quadrature, geodesics, the min-norm feedback, the tube ODE and the
// Riemannian/Euclidean conversion.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "controller/feedback.h"
#include "controller/geodesic.h"
#include "controller/tube.h"
#include "tests/models/model_test_util.h"
#include "tests/verify/verify_test_util.h"

namespace safed {
namespace {

using testing::RandomMlp;
using testing::RandomVector;

CholeskyNetworkMetric NetworkMetric(Rng& rng) {
  return CholeskyNetworkMetric(
      RandomMlp({3, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 16, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 2}, 5, 0.1);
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

TEST(Geodesic, EnergyGradientMatchesFiniteDifferences) {
  Rng rng(1);
  const CholeskyNetworkMetric metric = NetworkMetric(rng);
  const GeodesicSolver solver(metric);
  const Eigen::MatrixXd c = Eigen::MatrixXd::NullaryExpr(5, 6, [&]() { return rng.Uniform(-1, 1); });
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
  // Tight options: this test asks whether Ipopt finds a local minimum, not for control speed.
  GeodesicOptions options;
  options.max_iterations = 200;
  options.tolerance = 1e-10;
  const GeodesicSolver solver(metric, options);
  int optimal = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd xs = RandomVector(5, -1.5, 1.5, rng), x = RandomVector(5, -1.5, 1.5, rng);
    const Geodesic g = solver.Solve(xs, x);
    EXPECT_LE(g.energy, g.straight_line_energy);
    EXPECT_EQ(g.points.col(0), xs);
    EXPECT_EQ(g.points.col(g.points.cols() - 1), x);
    // The Chebyshev series itself meets the ends to rounding.
    EXPECT_LT((g.coefficients.rowwise().sum() - x).cwiseAbs().maxCoeff(), 1e-12);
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

using testing::DoubleIntegratorBundle;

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
                            k3 = field(z + 0.5 * dt * k2, t + 0.5 * dt), k4 = field(z + dt * k3, t + dt);
      z += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      t += dt;
      if (step % 100 == 0) {
        const double d = solver.Solve(z.tail<2>(), z.head<2>()).distance();
        EXPECT_LE(d, d0 * std::exp(-sys.lambda * t) * (1 + 1e-6) + 1e-12) << "t = " << t;
      }
    }
  }
}

TEST(Tube, RungeKuttaMatchesTheClosedFormForConstantInputs) {
  TubeConstants c{0.8, 0.01, 0.05, 0.4, 0.25};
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

}  // namespace
}  // namespace safed
