// The thrust-vector model and its flat outputs (models/thrust_vector.h): the Jacobian against
// finite differences, the exact inverse of the input map, the exact linear flat dynamics, and
// each closed-form bound against brute-force sampling of its set.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "common/error.h"
#include "common/rng.h"
#include "datasets/systems.h"
#include "models/thrust_vector.h"
#include "tests/matrix_compare.h"

namespace safed {
namespace {

using testing::CompareMatrices;

constexpr double kG = kGravity_mps2;

ThrustVectorDynamics Model() {
  Eigen::MatrixXd a_v = Eigen::MatrixXd::Zero(3, 6);
  a_v.rightCols<3>() = Eigen::Vector3d(-0.21, -0.21, -0.23).asDiagonal();
  a_v(0, 2) = 0.01;  // a small coupling, so that A_v is not only drag
  return ThrustVectorDynamics(a_v, Eigen::Vector3d(0.01, -0.02, 0.03), kG);
}

CoordinateBox Box6() {
  Eigen::VectorXd lo(6), hi(6);
  lo << -2, -2, 0.3, -1, -1, -1;
  hi << 2, 2, 2, 1, 1, 1;
  return {lo, hi};
}

Eigen::VectorXd SampleIn(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, Rng& rng) {
  Eigen::VectorXd x(lo.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = rng.Uniform(lo[i], hi[i]);
  return x;
}

Eigen::VectorXd SampleInput(const Eigen::VectorXd& u_abs, Rng& rng) {
  return SampleIn(-u_abs, u_abs, rng);
}

TEST(ThrustVectorDynamics, JacobianMatchesFiniteDifferences) {
  const ThrustVectorDynamics dyn = Model();
  Rng rng(1);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = SampleIn(Box6().lower, Box6().upper, rng);
    const Eigen::VectorXd u = SampleInput(Eigen::Vector3d(0.35, 0.35, 3), rng);
    Eigen::MatrixXd fd(6, 6);
    for (int k = 0; k < 6; ++k) {
      Eigen::VectorXd xp = x, xm = x;
      xp[k] += h;
      xm[k] -= h;
      fd.col(k) = (dyn.Evaluate(xp, u) - dyn.Evaluate(xm, u)) / (2 * h);
    }
    EXPECT_TRUE(CompareMatrices(fd, dyn.DfDx(x), 1e-8));
    EXPECT_TRUE(CompareMatrices(dyn.F(x), dyn.Evaluate(x, Eigen::VectorXd::Zero(3)), 0.0 + 1e-15));
  }
}

TEST(ThrustVectorDynamics, MatchesTheCrazyflieStandInsNominalWithItsDrag) {
  Eigen::MatrixXd a_v = Eigen::MatrixXd::Zero(3, 6);
  a_v.rightCols<3>() = Eigen::Vector3d(-0.21, -0.21, -0.23).asDiagonal();
  const ThrustVectorDynamics dyn(a_v, Eigen::Vector3d::Zero(), kG);
  const Crazyflie truth;
  Rng rng(2);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd x = SampleIn(Box6().lower, Box6().upper, rng);
    const Eigen::VectorXd u = SampleInput(Eigen::Vector3d(0.35, 0.35, 3), rng);
    EXPECT_TRUE(CompareMatrices(dyn.Evaluate(x, u), truth.Nominal(x, u), 1e-12));
  }
}

TEST(ThrustVectorDynamics, RefusesBadParameters) {
  EXPECT_THROW(ThrustVectorDynamics(Eigen::MatrixXd::Zero(3, 5), Eigen::Vector3d::Zero(), kG),
               InputError);
  EXPECT_THROW(ThrustVectorDynamics(Eigen::MatrixXd::Zero(3, 6), Eigen::Vector2d::Zero(), kG),
               InputError);
  EXPECT_THROW(ThrustVectorDynamics(Eigen::MatrixXd::Zero(3, 6), Eigen::Vector3d::Zero(), 0.0),
               InputError);
  Eigen::MatrixXd nan = Eigen::MatrixXd::Zero(3, 6);
  nan(1, 1) = std::nan("");
  EXPECT_THROW(ThrustVectorDynamics(nan, Eigen::Vector3d::Zero(), kG), InputError);
}

TEST(ThrustVectorFlatOutputs, InputMapInvertsAndTheFlatDynamicsAreExactlyLinear) {
  const ThrustVectorDynamics dyn = Model();
  const FlatOutputs& f = *dyn.flat_outputs();
  Rng rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd x = SampleIn(Box6().lower, Box6().upper, rng);
    const Eigen::VectorXd u = SampleInput(Eigen::Vector3d(1.2, 1.2, 6), rng);
    EXPECT_TRUE(CompareMatrices(f.InputOfFlat(x, f.FlatInput(x, u)), u, 1e-12));
    const Eigen::VectorXd linear = f.A() * f.Z(x) + f.B() * f.FlatInput(x, u);
    EXPECT_TRUE(CompareMatrices(f.Dz(x) * dyn.Evaluate(x, u), linear, 1e-12));
  }
}

TEST(ThrustVectorFlatOutputs, FlatGainMakesTheNominalErrorLinear) {
  const ThrustVectorDynamics dyn = Model();
  const FlatOutputs& f = *dyn.flat_outputs();
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(3, 6);
  for (int axis = 0; axis < 3; ++axis) k(axis, axis) = -4, k(axis, 3 + axis) = -4;
  const FlatFeedbackGain gain(k, f);
  Rng rng(4);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd xs = SampleIn(Box6().lower, Box6().upper, rng);
    const Eigen::VectorXd x =
        xs + SampleIn(Eigen::VectorXd::Constant(6, -0.1), Eigen::VectorXd::Constant(6, 0.1), rng);
    const Eigen::VectorXd us = SampleInput(Eigen::Vector3d(0.3, 0.3, 2.5), rng);
    const Eigen::VectorXd u = gain.Control(xs, us, x);
    const Eigen::VectorXd edot = dyn.Evaluate(x, u) - dyn.Evaluate(xs, us);
    EXPECT_TRUE(CompareMatrices(edot, gain.ClosedLoop() * f.Error(x, xs), 1e-12));
  }
}

TEST(ThrustVectorFlatOutputs, InputHalfWidthsBoundTheFeedback) {
  const ThrustVectorDynamics dyn = Model();
  const FlatOutputs& f = *dyn.flat_outputs();
  const CoordinateBox b = Box6();
  const Eigen::Vector3d h_nu(0.4, 0.3, 0.5), u_abs(0.3, 0.3, 2.5);
  Eigen::VectorXd h_x(6);
  h_x << 0.05, 0.05, 0.08, 0.1, 0.1, 0.15;
  Rng rng(5);
  for (int nominal = 0; nominal < 40; ++nominal) {
    const Eigen::VectorXd xs = SampleIn(b.lower, b.upper, rng);
    const Eigen::VectorXd widths = f.InputHalfWidths(h_nu, h_x, xs, xs, u_abs, b);
    ASSERT_TRUE(widths.allFinite());
    Eigen::VectorXd worst = Eigen::VectorXd::Zero(3);
    for (int trial = 0; trial < 3000; ++trial) {
      const Eigen::VectorXd x = xs + SampleIn(-h_x, h_x, rng);
      const Eigen::VectorXd us = SampleInput(u_abs, rng), v = SampleIn(-h_nu, h_nu, rng);
      const Eigen::VectorXd u = f.InputOfFlat(x, f.FlatInput(xs, us) + v);
      worst = worst.cwiseMax((u - us).cwiseAbs());
    }
    EXPECT_TRUE((worst.array() <= widths.array()).all()) << worst.transpose() << "\n"
                                                         << widths.transpose();
    // Not loose by orders of magnitude: the sampled worst case is a fair part of the bound.
    EXPECT_GT(worst.minCoeff() / widths.maxCoeff(), 0.01);
  }
  // A flat input error as large as the smallest vertical thrust has no bound.
  EXPECT_FALSE(
      f.InputHalfWidths(Eigen::Vector3d(0, 0, 8), h_x, b.lower, b.lower, u_abs, b).allFinite());
  EXPECT_FALSE(f.InputHalfWidths(h_nu, h_x, b.lower, b.lower, Eigen::Vector3d(1.6, 0.3, 2.5), b)
                   .allFinite());
}

TEST(ThrustVectorFlatOutputs, InputMapRateBoundsTheHeldFlatInputsRate) {
  const ThrustVectorDynamics dyn = Model();
  const FlatOutputs& f = *dyn.flat_outputs();
  const CoordinateBox b = Box6();
  const Eigen::Vector3d u_abs(0.35, 0.35, 3);
  Eigen::VectorXd d_abs(6);
  d_abs << 0.002, 0.002, 0.002, 0.08, 0.08, 0.13;
  const Eigen::VectorXd bound = f.InputMapRate(u_abs, d_abs, b);
  Rng rng(6);
  Eigen::VectorXd worst = Eigen::VectorXd::Zero(3);
  const double h = 1e-6;
  for (int trial = 0; trial < 20000; ++trial) {
    const Eigen::VectorXd x = SampleIn(b.lower, b.upper, rng), u = SampleInput(u_abs, rng);
    const Eigen::VectorXd xdot = dyn.Evaluate(x, u) + SampleIn(-d_abs, d_abs, rng);
    const Eigen::VectorXd rate =
        (f.FlatInput(x + h * xdot, u) - f.FlatInput(x - h * xdot, u)) / (2 * h);
    worst = worst.cwiseMax(rate.cwiseAbs());
  }
  EXPECT_TRUE((worst.array() <= bound.array() * (1 + 1e-9)).all()) << worst.transpose() << "\n"
                                                                   << bound.transpose();
}

TEST(ThrustVectorFlatOutputs, FeedbackLipschitzBoundsTheControllerOnPairsInsideU) {
  const ThrustVectorDynamics dyn = Model();
  const FlatOutputs& f = *dyn.flat_outputs();
  const CoordinateBox b = Box6();
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(3, 6);
  for (int axis = 0; axis < 3; ++axis) k(axis, axis) = -4, k(axis, 3 + axis) = -4;
  const FlatFeedbackGain gain(k, f);
  const Eigen::Vector3d u_abs(0.35, 0.35, 3);
  const double delta = f.FeedbackLipschitz(k.operatorNorm(), u_abs, b);
  ASSERT_TRUE(std::isfinite(delta));
  Rng rng(7);
  double worst = 0;
  int inside = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const Eigen::VectorXd xs = SampleIn(b.lower, b.upper, rng);
    const Eigen::VectorXd x =
        xs + SampleIn(Eigen::VectorXd::Constant(6, -0.3), Eigen::VectorXd::Constant(6, 0.3), rng);
    const Eigen::VectorXd us = SampleInput(u_abs, rng);
    const Eigen::VectorXd u = gain.Control(xs, us, x);
    if ((u.cwiseAbs().array() > u_abs.array()).any()) continue;  // the bound is for u inside U
    ++inside;
    worst = std::max(worst, (u - us).norm() / (x - xs).norm());
  }
  EXPECT_GT(inside, 1000);
  EXPECT_LE(worst, delta);
}

}  // namespace
}  // namespace safed
