// The runtime tube monitor (controller/tube_monitor.h): its nominal against an independent fine
// integration, its distances and margins for the stationary box tube (the shipped crazyflie)
// and for a Riemannian tube (a constant metric, where the distance is ||x - x*||_M exactly),
// and every refusal of bad input.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "controller/flat_tube.h"
#include "controller/tube_monitor.h"
#include "models/bundle.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"
#include "tests/system_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;

// RK4 of the model at step h from x for duration d (the test's own integration).
Eigen::VectorXd Integrate(const Dynamics& f, Eigen::VectorXd x, const Eigen::VectorXd& u, double d,
                          double h) {
  const int steps = static_cast<int>(std::round(d / h));
  for (int s = 0; s < steps; ++s) {
    const Eigen::VectorXd k1 = f.Evaluate(x, u), k2 = f.Evaluate(x + 0.5 * h * k1, u),
                          k3 = f.Evaluate(x + 0.5 * h * k2, u), k4 = f.Evaluate(x + h * k3, u);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

// A two-edge nominal of 1 s each on the model, from x0, with the inputs u0 then u1.
MonitoredPlan TwoEdges(const ModelBundle& m, const Eigen::VectorXd& x0, const Eigen::VectorXd& u0,
                       const Eigen::VectorXd& u1, std::vector<double> eta, TubeConstants tube) {
  MonitoredPlan p;
  p.t_s = {0.0, 1.0, 2.0};
  p.x_star.resize(3, m.nx);
  p.u_star.resize(3, m.nu);
  p.x_star.row(0) = x0.transpose();
  p.x_star.row(1) = Integrate(*m.dynamics, x0, u0, 1.0, 1e-3).transpose();
  p.x_star.row(2) = Integrate(*m.dynamics, p.x_star.row(1).transpose(), u1, 1.0, 1e-3).transpose();
  p.u_star << u0.transpose(), u1.transpose(), u1.transpose();
  p.eta = std::move(eta);
  p.tube = std::move(tube);
  return p;
}

struct Crazyflie {
  ModelBundle m = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/crazyflie");
  CoordinateBox x_box{Eigen::VectorXd::Zero(0), Eigen::VectorXd::Zero(0)};
  TubeConstants tube;
  Crazyflie() {
    Eigen::VectorXd lo(6), hi(6);
    lo << -2, -2, 0.3, -1, -1, -1;
    hi << 2, 2, 2, 1, 1, 1;
    x_box = {lo, hi};
    const CoordinateBox u_box{Eigen::Vector3d(-0.35, -0.35, -3), Eigen::Vector3d(0.35, 0.35, 3)};
    const FlatTube t = FlatTubeBounds(*m.flat_gain, *m.flat_metric, m.lambda, *m.disturbance, 0.0,
                                      x_box, u_box, m.position_indices);
    tube.lambda = m.lambda;
    tube.delta_u = t.delta_u;
    tube.lambda_min_m = t.lambda_min_m;
    tube.projections = t.projections;
    tube.stationary = true;
  }
  MonitoredPlan Plan() const {
    Eigen::VectorXd x0(6);
    x0 << 0, 0, 1, 0.2, 0, 0;
    return TwoEdges(m, x0, Eigen::Vector3d(0.05, -0.05, 0.3), Eigen::Vector3d(-0.05, 0.1, -0.2),
                    {1, 1, 1}, tube);
  }
};

TEST(TubeMonitor, NominalMatchesAFineIntegrationAndSitsOnTheCentre) {
  const Crazyflie c;
  const MonitoredPlan p = c.Plan();
  TubeMonitor monitor(c.m, p);
  for (double t : {0.0, 0.25, 0.999, 1.0, 1.37, 2.0}) {
    const int i = t < 1.0 ? 0 : (t < 2.0 ? 1 : 2);
    const Eigen::VectorXd expected = Integrate(*c.m.dynamics, p.x_star.row(i).transpose(),
                                               p.u_star.row(i).transpose(), t - p.t_s[i], 1e-5);
    const TubeReading r = monitor.Check(t, expected);
    EXPECT_TRUE(CompareMatrices(r.x_star, expected, 1e-9)) << t;
    EXPECT_TRUE(r.inside) << t;
    EXPECT_NEAR(r.margin, 1.0, 1e-6) << t;
    EXPECT_FALSE(r.past_end);
    EXPECT_EQ(r.u_star, p.u_star.row(i).transpose());
  }
  const TubeReading after = monitor.Check(2.5, p.x_star.row(2).transpose());
  EXPECT_TRUE(after.past_end);
  EXPECT_FALSE(after.inside);  // no tube is certified after the plan
}

// A clock a rounding below a grid point (steps x period) reads the next interval: its u* and
// its nominal; a nanosecond-scale difference past the end is still the end.
TEST(TubeMonitor, AClockARoundingOffTheGridReadsTheNextInterval) {
  const Crazyflie c;
  MonitoredPlan p = c.Plan();
  p.t_s[1] = std::nextafter(1.0, 2.0);  // 1.0000000000000002, as i x dt_s / S can round
  TubeMonitor monitor(c.m, p);
  const TubeReading before = monitor.Check(1.0 - 1e-6, p.x_star.row(1).transpose());
  EXPECT_EQ(before.u_star, p.u_star.row(0).transpose());
  const TubeReading r = monitor.Check(1.0, p.x_star.row(1).transpose());
  EXPECT_EQ(r.u_star, p.u_star.row(1).transpose());
  EXPECT_EQ(r.x_star, p.x_star.row(1).transpose());
  EXPECT_TRUE(r.inside);
  const TubeReading end = monitor.Check(2.0 - 1e-12, p.x_star.row(2).transpose());
  EXPECT_FALSE(end.past_end);
  EXPECT_TRUE(monitor.Check(2.0 + 1e-12, p.x_star.row(2).transpose()).inside);
  EXPECT_TRUE(monitor.Check(2.0 + 1e-6, p.x_star.row(2).transpose()).past_end);
}

TEST(TubeMonitor, BoxTubeMarginsAreTheLargestRatioToTheHalfWidths) {
  const Crazyflie c;
  TubeMonitor monitor(c.m, c.Plan());
  const Eigen::VectorXd& h = c.tube.projections->state;
  double t = 0.0;
  for (int k = 0; k < 6; ++k) {
    for (double f : {0.5, -0.9, 1.5}) {
      t += 0.05;
      const TubeReading at = monitor.Check(t, Eigen::VectorXd::Zero(6) /* any */);
      Eigen::VectorXd x = at.x_star;
      x[k] += f * h[k];
      const TubeReading r = monitor.Check(t, x);
      EXPECT_NEAR(r.distance, std::abs(f), 1e-9) << k << " " << f;
      EXPECT_NEAR(r.margin, 1.0 - std::abs(f), 1e-9);
      EXPECT_EQ(r.inside, std::abs(f) <= 1.0);
      EXPECT_TRUE(r.u.allFinite());
    }
  }
  Eigen::VectorXd bad = monitor.Check(t, Eigen::VectorXd::Zero(6)).x_star;
  bad[2] = std::nan("");  // one coordinate: the box's max must not skip it
  const TubeReading r = monitor.Check(t, bad);
  EXPECT_FALSE(r.inside);
  EXPECT_EQ(r.margin, -std::numeric_limits<double>::infinity());
}

TEST(TubeMonitor, RiemannianTubeComparesTheMetricDistanceWithEta) {
  const std::string dir = testing::FreshDir("tube_monitor_linear");
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 2), b(2, 1), w(2, 2);
  a(0, 1) = 1.0;
  b << 0, 1;
  w << 2.0, -0.5, -0.5, 1.0;
  testing::WriteModelBundle(dir, "toy2d", LinearDynamics(a, b, Eigen::Vector2d::Zero()),
                            ConstantDisturbanceBound(Eigen::Vector2d(0.01, 0.01), 1),
                            ConstantMetric(w), 0.5);
  const ModelBundle m = LoadModelBundle(dir);
  TubeConstants tube;
  tube.lambda = 0.5;
  tube.delta_u = 3.0;
  tube.lambda_min_m = 0.5;
  MonitoredPlan p = TwoEdges(m, Eigen::Vector2d(0, 1), Eigen::VectorXd::Constant(1, -0.5),
                             Eigen::VectorXd::Constant(1, 0.5), {0.0, 0.1, 0.3}, tube);
  TubeMonitor monitor(m, p);
  const Eigen::MatrixXd metric = w.inverse();
  // eta on an interval is the larger of its ends; at t = 0 exactly the start's 0.
  EXPECT_TRUE(monitor.Check(0.0, p.x_star.row(0).transpose()).inside);
  for (double t : {0.5, 1.5}) {
    const double eta = t < 1 ? 0.1 : 0.3;
    const Eigen::VectorXd xs = monitor.Check(t, p.x_star.row(0).transpose()).x_star;
    for (double scale : {0.5, 2.0}) {
      const Eigen::Vector2d e = Eigen::Vector2d(0.03, -0.02) * scale * eta / 0.05;
      const TubeReading r = monitor.Check(t, xs + e);
      const double d = std::sqrt(e.dot(metric * e));
      EXPECT_NEAR(r.distance, d, 1e-6 * d) << t;
      EXPECT_DOUBLE_EQ(r.eta, eta);
      EXPECT_EQ(r.inside, d <= eta);
      EXPECT_NEAR(r.margin, 1.0 - d / eta, 1e-6);
    }
  }
}

TEST(TubeMonitor, RefusesBadPlansAndInputs) {
  const Crazyflie c;
  auto refused = [&](const MonitoredPlan& p, const std::string& fragment) {
    try {
      TubeMonitor monitor(c.m, p);
      ADD_FAILURE() << "accepted: " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  MonitoredPlan p = c.Plan();
  p.eta.pop_back();
  refused(p, "the same number of points");
  p = c.Plan();
  p.x_star.conservativeResize(Eigen::NoChange, 5);
  refused(p, "x_star must have 6 columns");
  p = c.Plan();
  p.t_s[1] = 3.0;
  refused(p, "t_s must increase from 0, t_s[2] = 2");
  p = c.Plan();
  p.eta[1] = -1;
  refused(p, "eta[1] = -1 must be finite and >= 0");
  p = c.Plan();
  p.tube.projections.reset();
  refused(p, "stationary tube needs its projections");
  p = c.Plan();
  p.tube.projections->state.conservativeResize(5);
  refused(p, "the tube's projections are for 5 states");
  TubeMonitor monitor(c.m, c.Plan());
  EXPECT_THROW(monitor.Check(-0.1, Eigen::VectorXd::Zero(6)), InputError);
  EXPECT_THROW(monitor.Check(std::nan(""), Eigen::VectorXd::Zero(6)), InputError);
  EXPECT_THROW(monitor.Check(0.1, Eigen::VectorXd::Zero(5)), InputError);
}

}  // namespace
}  // namespace safed
