// The quadrotor's flat outputs (models/flat_outputs.h): derivatives against finite
// differences, the exact linear flat dynamics, and each closed-form bound against brute-force
// sampling of its set (the inverse flat map in closed form).
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>

#include "common/error.h"
#include "common/rng.h"
#include "datasets/systems.h"
#include "models/components.h"
#include "models/flat_outputs.h"
#include "tests/matrix_compare.h"

namespace safed {
namespace {

using testing::CompareMatrices;

constexpr double kG = kGravity_mps2;

CoordinateBox HoverBox() {
  Eigen::VectorXd lo(10), hi(10);
  lo << -5, -5, -5, -1.5, -1.5, -1.5, 0.85 * kG, -0.26, -0.26, -3.1;
  hi << 5, 5, 5, 1.5, 1.5, 1.5, 1.15 * kG, 0.26, 0.26, 3.1;
  return {lo, hi};
}

Eigen::VectorXd SampleIn(const CoordinateBox& b, Rng& rng) {
  Eigen::VectorXd x(b.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = rng.Uniform(b.lower[i], b.upper[i]);
  return x;
}

// The inverse flat map: the state whose flat outputs are z (tau > 0, |angles| < pi/2).
Eigen::VectorXd StateOf(const Eigen::VectorXd& z) {
  Eigen::VectorXd x(10);
  x.head<6>() = z.head<6>();
  const Eigen::Vector3d t(-z[6], -z[7], kG - z[8]);  // t = tau b = g e3 - a
  const double tau = t.norm();
  const Eigen::Vector3d b = t / tau;
  x[6] = tau;
  x[8] = std::asin(b[0]);
  x[7] = std::atan2(-b[1], b[2]);
  x[9] = z[9];
  return x;
}

bool Inside(const CoordinateBox& b, const Eigen::VectorXd& x) {
  return (x.array() >= b.lower.array()).all() && (x.array() <= b.upper.array()).all();
}

TEST(QuadrotorFlatOutputs, DerivativesMatchFiniteDifferences) {
  const Quad10dNominalDynamics dyn;
  const FlatOutputs& f = *dyn.flat_outputs();
  Rng rng(11);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = SampleIn(HoverBox(), rng), v = SampleIn(HoverBox(), rng);
    Eigen::MatrixXd fd(10, 10), fd_dir = Eigen::MatrixXd::Zero(10, 10);
    for (int k = 0; k < 10; ++k) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(10, k) * h;
      fd.col(k) = (f.Z(x + e) - f.Z(x - e)) / (2 * h);
    }
    fd_dir = (f.Dz(x + h * v) - f.Dz(x - h * v)) / (2 * h);
    EXPECT_TRUE(CompareMatrices(fd, f.Dz(x), 1e-7));
    EXPECT_TRUE(CompareMatrices(fd_dir, f.DzDirectional(x, v), 1e-6));
    // The thrust Jacobian is the acceleration rows of the nominal model's state Jacobian.
    EXPECT_TRUE(CompareMatrices(dyn.DfDx(x).block<3, 3>(3, 6), f.Dz(x).block<3, 3>(6, 6), 1e-12));
    // Dz is the identity on the unactuated outputs (the orthogonality contract).
    EXPECT_EQ(f.Dz(x).topRows(6), Eigen::MatrixXd::Identity(10, 10).topRows(6));
  }
}

TEST(QuadrotorFlatOutputs, FlatDynamicsAreExactlyLinear) {
  const Quad10dNominalDynamics dyn;
  const FlatOutputs& f = *dyn.flat_outputs();
  Rng rng(12);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd x = SampleIn(HoverBox(), rng);
    Eigen::VectorXd u(4);
    for (int i = 0; i < 4; ++i) u[i] = rng.Uniform(-1.5, 1.5);
    const Eigen::VectorXd zdot = f.Dz(x) * dyn.Evaluate(x, u);
    const Eigen::VectorXd linear = f.A() * f.Z(x) + f.B() * f.FlatInput(x, u);
    EXPECT_TRUE(CompareMatrices(zdot, linear, 1e-12));
  }
}

TEST(QuadrotorFlatOutputs, InverseMapRoundTrips) {
  const QuadrotorFlatOutputs f(kG);
  Rng rng(13);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd x = SampleIn(HoverBox(), rng);
    EXPECT_TRUE(CompareMatrices(StateOf(f.Z(x)), x, 1e-12));
  }
}

TEST(QuadrotorFlatOutputs, DzAbsBoundHoldsAndIsAttained) {
  const QuadrotorFlatOutputs f(kG);
  const CoordinateBox b = HoverBox();
  const Eigen::MatrixXd bound = f.DzAbsBound(b);
  Eigen::MatrixXd seen = Eigen::MatrixXd::Zero(10, 10);
  Rng rng(14);
  for (int trial = 0; trial < 20000; ++trial) {
    Eigen::VectorXd x = SampleIn(b, rng);
    if (trial % 2 == 0) {  // corners and the zero angles, where the sups are
      for (int k = 6; k < 9; ++k) {
        const int pick = static_cast<int>(rng.UniformIndex(3));
        x[k] = pick == 0 ? b.lower[k] : pick == 1 ? b.upper[k] : (k == 6 ? b.upper[k] : 0.0);
      }
    }
    seen = seen.cwiseMax(f.Dz(x).cwiseAbs());
  }
  EXPECT_TRUE(((seen.array() <= bound.array() + 1e-12)).all());
  EXPECT_TRUE(CompareMatrices(bound, seen, 1e-9));  // each sup is attained on the box
}

TEST(QuadrotorFlatOutputs, StateHalfWidthsBoundTheInverseMap) {
  const QuadrotorFlatOutputs f(kG);
  const CoordinateBox b = HoverBox();
  Eigen::VectorXd h_z(10);
  h_z << 0.1, 0.05, 0.1, 0.1, 0.1, 0.1, 0.3, 0.5, 0.3, 0.05;
  const Eigen::VectorXd h_x = f.StateHalfWidths(h_z, b);
  Rng rng(15);
  Eigen::VectorXd worst = Eigen::VectorXd::Zero(10);
  int inside = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const Eigen::VectorXd xs = SampleIn(b, rng);
    Eigen::VectorXd e(10);
    for (int k = 0; k < 10; ++k)
      e[k] = (rng.Uniform01() < 0.5 ? -1 : 1) * h_z[k] * (trial % 3 ? 1.0 : rng.Uniform01());
    const Eigen::VectorXd x = StateOf(f.Z(xs) + e);
    if (!Inside(b, x)) continue;  // the bound is for true states inside the box
    ++inside;
    worst = worst.cwiseMax((x - xs).cwiseAbs());
  }
  ASSERT_GT(inside, 10000);
  EXPECT_TRUE((worst.array() <= h_x.array() * (1 + 1e-12)).all()) << worst.transpose() << "\n"
                                                                  << h_x.transpose();
  EXPECT_GT(worst[6], 0.6 * h_x[6]);  // not vacuous: the thrust error reaches most of its bound
  EXPECT_THROW(f.StateHalfWidths(Eigen::VectorXd::Constant(10, 9.0), b), InputError);
}

TEST(QuadrotorFlatOutputs, InputHalfWidthsBoundTheFeedback) {
  const QuadrotorFlatOutputs f(kG);
  const CoordinateBox b = HoverBox();
  Eigen::VectorXd h_nu(4), h_x(10), u_abs(4);
  h_nu << 1.0, 0.8, 0.6, 0.2;
  h_x << 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.5, 0.08, 0.07, 0.05;
  u_abs << 0.6, 0.4, 0.4, 0.3;
  Rng rng(16);
  for (int nominal = 0; nominal < 40; ++nominal) {
    const Eigen::VectorXd xs = SampleIn(b, rng);
    const Eigen::VectorXd widths = f.InputHalfWidths(h_nu, h_x, xs, xs, u_abs, b);
    ASSERT_TRUE(widths.allFinite());
    Eigen::VectorXd worst = Eigen::VectorXd::Zero(4);
    for (int trial = 0; trial < 3000; ++trial) {
      Eigen::VectorXd x = xs, us(4), v(4);
      for (int k = 6; k < 9; ++k) x[k] += rng.Uniform(-h_x[k], h_x[k]);
      if (!Inside(b, x)) continue;
      for (int i = 0; i < 4; ++i)
        us[i] = rng.Uniform(-u_abs[i], u_abs[i]), v[i] = rng.Uniform(-h_nu[i], h_nu[i]);
      const Eigen::VectorXd u = f.InputOfFlat(x, f.FlatInput(xs, us) + v);
      worst = worst.cwiseMax((u - us).cwiseAbs());
    }
    EXPECT_TRUE((worst.array() <= widths.array()).all()) << worst.transpose() << "\n"
                                                         << widths.transpose();
  }
  // A nominal range outside the box has no bound.
  Eigen::VectorXd far = 0.5 * (b.lower + b.upper);
  far[6] = 100.0;
  EXPECT_FALSE(f.InputHalfWidths(h_nu, h_x, far, far, u_abs, b).allFinite());
}

TEST(QuadrotorFlatOutputs, FeedbackLipschitzBoundsTheControllerOnPairs) {
  const Quad10dNominalDynamics dyn;
  const FlatOutputs& f = *dyn.flat_outputs();
  const CoordinateBox b = HoverBox();
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(4, 10);
  for (int axis = 0; axis < 3; ++axis) k.row(axis) << 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
  for (int axis = 0; axis < 3; ++axis)
    k(axis, axis) = -8, k(axis, 3 + axis) = -12, k(axis, 6 + axis) = -6;
  k(3, 9) = -4;
  const FlatFeedbackGain gain(k, f);
  const Eigen::VectorXd u_abs = Eigen::Vector4d(3, 1.5, 1.5, 1.5);
  const double delta = f.FeedbackLipschitz(k.operatorNorm(), u_abs, b);
  Rng rng(17);
  double worst = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const Eigen::VectorXd xs = SampleIn(b, rng), x = SampleIn(b, rng);
    Eigen::VectorXd us(4);
    for (int i = 0; i < 4; ++i) us[i] = rng.Uniform(-u_abs[i], u_abs[i]);
    worst = std::max(worst, (gain.Control(xs, us, x) - us).norm() / (x - xs).norm());
  }
  EXPECT_LE(worst, delta);
}

TEST(FlatFeedbackGain, MakesTheNominalErrorLinear) {
  const Quad10dNominalDynamics dyn;
  const FlatOutputs& f = *dyn.flat_outputs();
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(4, 10);
  for (int axis = 0; axis < 3; ++axis)
    k(axis, axis) = -8, k(axis, 3 + axis) = -12, k(axis, 6 + axis) = -6;
  k(3, 9) = -4;
  const FlatFeedbackGain gain(k, f);
  Rng rng(18);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd xs = SampleIn(HoverBox(), rng), x = SampleIn(HoverBox(), rng);
    Eigen::VectorXd us(4);
    for (int i = 0; i < 4; ++i) us[i] = rng.Uniform(-1, 1);
    const Eigen::VectorXd u = gain.Control(xs, us, x);
    // d/dt (z(x) - z(x*)) along the nominal model = (A + B K) e exactly (e with the yaw
    // wrapped, as the controller reads it; the wrap does not change the derivative).
    const Eigen::VectorXd edot = f.Dz(x) * dyn.Evaluate(x, u) - f.Dz(xs) * dyn.Evaluate(xs, us);
    const Eigen::VectorXd e = f.Error(x, xs);
    EXPECT_TRUE(CompareMatrices(edot, gain.ClosedLoop() * e, 1e-10));
  }
}

TEST(FlatFeedbackGain, RefusesBadGains) {
  const QuadrotorFlatOutputs f(kG);
  EXPECT_THROW(FlatFeedbackGain(Eigen::MatrixXd::Zero(4, 10), f), InputError);  // not Hurwitz
  EXPECT_THROW(FlatFeedbackGain(Eigen::MatrixXd::Zero(3, 10), f), InputError);  // wrong size
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(4, 10);
  k(0, 0) = std::nan("");
  EXPECT_THROW(FlatFeedbackGain(k, f), InputError);
}

TEST(QuadrotorFlatOutputs, RefusesSingularBoxes) {
  const QuadrotorFlatOutputs f(kG);
  CoordinateBox b = HoverBox();
  b.lower[6] = 0.0;
  EXPECT_THROW(f.CheckBox(b), InputError);
  b = HoverBox();
  b.upper[8] = 1.6;
  EXPECT_THROW(f.DzAbsBound(b), InputError);
  b = HoverBox();
  b.lower[7] = 1.0;  // lower above upper
  EXPECT_THROW(f.CheckBox(b), InputError);
}

TEST(FlatMetric, IsThePullBackOfP) {
  const QuadrotorFlatOutputs f(kG);
  Rng rng(19);
  Eigen::MatrixXd a(10, 10);
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) a(i, j) = rng.Uniform(-1, 1);
  const Eigen::MatrixXd p = a * a.transpose() + Eigen::MatrixXd::Identity(10, 10);
  const FlatMetric metric(p, f);
  const double h = 1e-6;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd x = SampleIn(HoverBox(), rng), v = SampleIn(HoverBox(), rng);
    const Eigen::MatrixXd m = f.Dz(x).transpose() * p * f.Dz(x);
    EXPECT_TRUE(CompareMatrices(metric.W(x) * m, Eigen::MatrixXd::Identity(10, 10), 1e-9));
    const Eigen::MatrixXd fd = (metric.W(x + h * v) - metric.W(x - h * v)) / (2 * h);
    EXPECT_TRUE(
        CompareMatrices(fd, metric.WDirectional(x, v), 1e-5 * (1 + fd.cwiseAbs().maxCoeff())));
    Eigen::VectorXd grad_fd(10);
    for (int k = 0; k < 10; ++k) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(10, k) * h;
      grad_fd[k] = (v.dot(metric.W(x + e) * v) - v.dot(metric.W(x - e) * v)) / (2 * h);
    }
    EXPECT_TRUE(CompareMatrices(grad_fd, metric.QuadraticFormGradient(x, v),
                                1e-5 * (1 + grad_fd.cwiseAbs().maxCoeff())));
  }
  EXPECT_EQ(metric.input_indices(), (std::vector<int>{6, 7, 8}));
  EXPECT_THROW(FlatMetric(-p, f), InputError);
  EXPECT_THROW(FlatMetric(Eigen::MatrixXd::Identity(9, 9), f), InputError);
}

}  // namespace
}  // namespace safed
