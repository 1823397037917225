// The flat-gain controller's box tube (controller/flat_tube.h): the impulse-response bound
// against a fine integration and against the worst input it implies, the contraction
// condition, and the tube against brute-force closed-loop simulation of the nominal model
// with disturbances at the bound's corners.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "common/error.h"
#include "common/rng.h"
#include "controller/ccm_controller.h"
#include "controller/flat_tube.h"
#include "datasets/systems.h"
#include "models/components.h"
#include "models/flat_outputs.h"

namespace safed {
namespace {

// Per axis poles at -w (a triple integrator), the yaw pole at -wy.
Eigen::MatrixXd AxisGain(double w, double wy) {
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(4, 10);
  for (int axis = 0; axis < 3; ++axis) {
    k(axis, axis) = -w * w * w;
    k(axis, 3 + axis) = -3 * w * w;
    k(axis, 6 + axis) = -3 * w;
  }
  k(3, 9) = -wy;
  return k;
}

// P with A^T P + P A = -I by integrating e^{A^T s} e^{A s} (a reference independent of the
// Kronecker solve in src/learn).
Eigen::MatrixXd LyapunovByQuadrature(const Eigen::MatrixXd& a) {
  const Eigen::Index n = a.rows();
  const double h = 1e-3;
  const Eigen::MatrixXd step = (a * h).exp();
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(n, n), p = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < 60000; ++k) {
    const Eigen::MatrixXd next = step * phi;
    p += 0.5 * h * (phi.transpose() * phi + next.transpose() * next);
    phi = next;
  }
  return 0.5 * (p + p.transpose());
}

double LyapunovRate(const Eigen::MatrixXd& p) {
  return 1.0 / (2.0 * Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(p).eigenvalues().maxCoeff());
}

TEST(ImpulseResponseL1, BoundsAndNearlyEqualsAFineIntegral) {
  Eigen::MatrixXd a(3, 3);  // one axis: a triple integrator with poles at -1.5
  a << 0, 1, 0, 0, 0, 1, -3.375, -6.75, -4.5;
  const Eigen::MatrixXd p = LyapunovByQuadrature(a);
  const double lambda = 0.95 * LyapunovRate(p);
  Eigen::MatrixXd c(4, 3);
  c << Eigen::MatrixXd::Identity(3, 3), a.row(2);  // the states and the feedback row
  const Eigen::MatrixXd bound = ImpulseResponseL1(a, c, p, lambda);
  // Fine reference: Simpson on |c e^{As} e_j| over [0, 60 s].
  const double h = 2e-4;
  const Eigen::MatrixXd step = (a * h).exp();
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(3, 3), ref = Eigen::MatrixXd::Zero(4, 3);
  for (int k = 0; k < 300000; ++k) {
    const Eigen::MatrixXd mid = (a * (0.5 * h)).exp() * phi, next = step * phi;
    ref += h / 6 * ((c * phi).cwiseAbs() + 4 * (c * mid).cwiseAbs() + (c * next).cwiseAbs());
    phi = next;
  }
  EXPECT_TRUE((bound.array() >= ref.array()).all()) << bound << "\n" << ref;
  EXPECT_TRUE((bound.array() <= 1.02 * ref.array() + 1e-9).all()) << bound << "\n" << ref;
}

TEST(ImpulseResponseL1, TheWorstInputAttainsIt) {
  Eigen::MatrixXd a(2, 2);  // a damped oscillator: its impulse response changes sign
  a << 0, 1, -4, -0.8;
  const Eigen::MatrixXd p = LyapunovByQuadrature(a);
  const double lambda = 0.9 * LyapunovRate(p);
  const Eigen::MatrixXd c = Eigen::RowVector2d(1, 0);
  const double bound = ImpulseResponseL1(a, c, p, lambda)(0, 1);
  // y(T) under d(s) = sign(c e^{A (T - s)} e_2), Euler-exact steps of e^{A h} with held d.
  const double h = 1e-3, t_end = 40.0;
  const int steps = static_cast<int>(t_end / h);
  const Eigen::MatrixXd step = (a * h).exp();
  const Eigen::Vector2d gamma =
      a.fullPivLu().solve((step - Eigen::Matrix2d::Identity()) * Eigen::Vector2d(0, 1));
  Eigen::Vector2d e = Eigen::Vector2d::Zero();
  for (int k = 0; k < steps; ++k) {
    const double s_mid = t_end - (k + 0.5) * h;
    const double d = (c * (a * s_mid).exp() * Eigen::Vector2d(0, 1))(0) >= 0 ? 1.0 : -1.0;
    e = step * e + gamma * d;
  }
  const double attained = (c * e)(0);
  EXPECT_LE(attained, bound);
  EXPECT_GT(attained, 0.97 * bound);
}

// The block sum bounds the response to a sawtooth of slope 1 and period T at any phase:
// int_0^inf |h(tau)| sigma(tau) dtau <= block_sum T / 2, sigma(tau) = (tau + phase) mod T.
TEST(ImpulseResponseL1, BlockSumBoundsASawtoothAtAnyPhase) {
  Eigen::MatrixXd a(2, 2);
  a << 0, 1, -4, -0.8;
  const Eigen::MatrixXd p = LyapunovByQuadrature(a);
  const double lambda = 0.9 * LyapunovRate(p), period = 0.05;
  const Eigen::MatrixXd c = Eigen::RowVector2d(1, 0);
  Eigen::MatrixXd blocks;
  const Eigen::MatrixXd l1 = ImpulseResponseL1(a, c, p, lambda, period, &blocks);
  const double bound = blocks(0, 1) * period / 2;
  EXPECT_LT(blocks(0, 1), 1.1 * l1(0, 1));  // close to the L1 norm for a slow response
  const double h = 1e-4;
  const Eigen::MatrixXd step = (a * h).exp();
  double worst = 0.0;
  for (double phase : {0.0, 0.013, 0.025, 0.049}) {
    Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(2, 2);
    double integral = 0.0;
    for (int k = 0; k < 400000; ++k) {
      const double tau = (k + 0.5) * h;
      const Eigen::MatrixXd mid = (a * (0.5 * h)).exp() * phi;
      integral += h * std::abs((c * mid)(0, 1)) * std::fmod(tau + phase, period);
      phi = step * phi;
    }
    worst = std::max(worst, integral);
  }
  EXPECT_LE(worst, bound);
  EXPECT_GT(worst, 0.8 * bound);  // not vacuous
}

TEST(ImpulseResponseL1, RefusesAFalseCertificate) {
  Eigen::MatrixXd a(2, 2);
  a << 0, 1, -4, -0.8;
  const Eigen::MatrixXd c = Eigen::RowVector2d(1, 0);
  // P = I does not certify this non-normal A at any positive rate.
  EXPECT_THROW(ImpulseResponseL1(a, c, Eigen::Matrix2d::Identity(), 0.1), InputError);
  EXPECT_THROW(ImpulseResponseL1(a, c, LyapunovByQuadrature(a), 0.0), InputError);
}

struct FlatCase {
  Quad10dNominalDynamics dyn;
  Eigen::MatrixXd k = AxisGain(2.0, 3.0);
  // Held over 10 ms, nominal inputs within (0.5, 0.2, 0.2, 0.3).
  FlatFeedbackGain gain{k, *dyn.flat_outputs(), {0.01, Eigen::Vector4d(0.5, 0.2, 0.2, 0.3)}};
  Eigen::MatrixXd p = LyapunovByQuadrature(gain.ClosedLoop());
  FlatMetric metric{p, *dyn.flat_outputs()};
  double lambda = 0.9 * LyapunovRate(p);
  CoordinateBox x_box, u_box;
  Eigen::VectorXd w_bound =
      (Eigen::VectorXd(10) << 0.01, 0.01, 0.01, 0.05, 0.05, 0.05, 0.07, 0.07, 0.07, 0.001)
          .finished();
  ConstantDisturbanceBound w{w_bound, 4};
  FlatCase() {
    x_box.lower = (Eigen::VectorXd(10) << -5, -5, -5, -1.5, -1.5, -1.5, 0.85 * kGravity_mps2, -0.26,
                   -0.26, -3.1)
                      .finished();
    x_box.upper =
        (Eigen::VectorXd(10) << 5, 5, 5, 1.5, 1.5, 1.5, 1.15 * kGravity_mps2, 0.26, 0.26, 3.1)
            .finished();
    u_box.lower = -Eigen::Vector4d(3, 1.5, 1.5, 1.5);
    u_box.upper = Eigen::Vector4d(3, 1.5, 1.5, 1.5);
  }
};

TEST(FlatTube, ContractionConditionIsExact) {
  const FlatCase fc;
  EXPECT_LT(FlatContractionC1(fc.gain, fc.p, fc.lambda), 0.0);
  EXPECT_GT(FlatContractionC1(fc.gain, fc.p, 1.2 * LyapunovRate(fc.p)), 0.0);
}

// The nominal model with a disturbance d held per step (corners of |d| <= w + phi, switched
// at random times), under the flat controller evaluated every 10 ms and held (RK4 steps of
// 1 ms), from x(0) = x*(0) on a nominal that climbs and turns: every state error and feedback
// stays inside the box tube, which includes the hold's mismatch.
TEST(FlatTube, HoldsUnderCornerDisturbances) {
  const FlatCase fc;
  const double phi = 0.002;
  const FlatTube tube =
      FlatTubeBounds(fc.gain, fc.metric, fc.lambda, fc.w, phi, fc.x_box, fc.u_box, {0, 1, 2});
  const TubeProjections& pr = tube.projections;
  ASSERT_EQ(pr.flat_input.size(), 4);
  const FlatOutputs& f = *fc.dyn.flat_outputs();
  Rng rng(21);
  Eigen::VectorXd worst_x = Eigen::VectorXd::Zero(10), worst_u = Eigen::VectorXd::Zero(4);
  double worst_ratio_u = 0.0;
  const Eigen::Vector4d us(0.3, 0.1, -0.1, 0.2);
  for (int run = 0; run < 20; ++run) {
    Eigen::VectorXd xs = Eigen::VectorXd::Zero(10), x;
    xs[6] = kGravity_mps2;
    x = xs;
    Eigen::VectorXd d = Eigen::VectorXd::Zero(10), u;
    const double h = 1e-3;
    for (int k = 0; k < 3000; ++k) {  // 3 s: the thrust stays inside the box
      if (k % 200 == 0 || rng.Uniform01() < 0.01) {
        for (int i = 0; i < 10; ++i)
          d[i] = (rng.Uniform01() < 0.5 ? -1 : 1) * (fc.w_bound[i] + phi);
      }
      if (k % 10 == 0) u = fc.gain.Control(xs, us, x);
      const Eigen::VectorXd widths =
          f.InputHalfWidths(pr.flat_input, pr.state, xs, xs, us.cwiseAbs(), fc.x_box);
      worst_x = worst_x.cwiseMax((x - xs).cwiseAbs());
      worst_u = worst_u.cwiseMax((u - us).cwiseAbs());
      worst_ratio_u =
          std::max(worst_ratio_u, ((u - us).cwiseAbs().array() / widths.array()).maxCoeff());
      // Exact flat steps are not available for the state; RK4 on x with u and d held.
      auto rhs = [&](const Eigen::VectorXd& y, const Eigen::VectorXd& uu) {
        return Eigen::VectorXd(fc.dyn.Evaluate(y, uu) + d);
      };
      auto nominal = [&](const Eigen::VectorXd& y) {
        return Eigen::VectorXd(fc.dyn.Evaluate(y, us));
      };
      const Eigen::VectorXd k1 = rhs(x, u), k2 = rhs(x + 0.5 * h * k1, u),
                            k3 = rhs(x + 0.5 * h * k2, u), k4 = rhs(x + h * k3, u);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      const Eigen::VectorXd n1 = nominal(xs), n2 = nominal(xs + 0.5 * h * n1),
                            n3 = nominal(xs + 0.5 * h * n2), n4 = nominal(xs + h * n3);
      xs += h / 6 * (n1 + 2 * n2 + 2 * n3 + n4);
    }
  }
  EXPECT_TRUE((worst_x.array() <= pr.state.array()).all()) << worst_x.transpose() << "\n"
                                                           << pr.state.transpose();
  EXPECT_LE(worst_ratio_u, 1.0);
  // Not vacuous: the position error reaches a visible part of its bound.
  EXPECT_GT(worst_x.head<3>().maxCoeff(), 0.1 * pr.state.head<3>().maxCoeff());
}

TEST(FlatTube, ControllerStepIsTheFlatLaw) {
  const FlatCase fc;
  CcmController controller(fc.dyn, fc.metric, fc.gain, fc.lambda);
  Eigen::VectorXd xs = Eigen::VectorXd::Zero(10), x;
  xs[6] = kGravity_mps2;
  x = xs;
  x[0] += 0.05;
  x[7] += 0.02;
  const Eigen::Vector4d us(0.1, 0.0, 0.0, 0.0);
  const ControlStep step = controller.Compute(xs, us, x);
  EXPECT_EQ(step.u, fc.gain.Control(xs, us, x));
  const Eigen::VectorXd e = fc.dyn.flat_outputs()->Error(x, xs);
  EXPECT_DOUBLE_EQ(step.energy, e.dot(fc.p * e));
  // Another system's outputs are refused.
  const Quad10dNominalDynamics other;
  EXPECT_THROW(CcmController(other, fc.metric, fc.gain, fc.lambda), InputError);
}

TEST(FlatTube, TheHoldWidensTheBoxAndALongHoldIsRefused) {
  const FlatCase fc;
  const FlatTube held =
      FlatTubeBounds(fc.gain, fc.metric, fc.lambda, fc.w, 0.0, fc.x_box, fc.u_box, {0, 1, 2});
  const FlatFeedbackGain continuous(fc.k, *fc.dyn.flat_outputs(),
                                    {0.0, Eigen::Vector4d(0.5, 0.2, 0.2, 0.3)});
  const FlatTube cont =
      FlatTubeBounds(continuous, fc.metric, fc.lambda, fc.w, 0.0, fc.x_box, fc.u_box, {0, 1, 2});
  EXPECT_TRUE((held.hold_mismatch.array() > 0).head<3>().all());
  EXPECT_TRUE((held.projections.state.array() > cont.projections.state.array()).head<3>().all());
  const FlatFeedbackGain slow(fc.k, *fc.dyn.flat_outputs(),
                              {1.0, Eigen::Vector4d(0.5, 0.2, 0.2, 0.3)});
  EXPECT_THROW(FlatTubeBounds(slow, fc.metric, fc.lambda, fc.w, 0.0, fc.x_box, fc.u_box, {0, 1, 2}),
               InputError);
  EXPECT_THROW(FlatFeedbackGain(fc.k, *fc.dyn.flat_outputs(), {-0.01, {}}), InputError);
  EXPECT_THROW(FlatFeedbackGain(fc.k, *fc.dyn.flat_outputs(), {0.01, Eigen::Vector3d(1, 1, 1)}),
               InputError);
}

TEST(FlatTube, RefusesABadPhiAndAnUnboundedAttitude) {
  const FlatCase fc;
  EXPECT_THROW(
      FlatTubeBounds(fc.gain, fc.metric, fc.lambda, fc.w, -1.0, fc.x_box, fc.u_box, {0, 1, 2}),
      InputError);
  const ConstantDisturbanceBound huge(Eigen::VectorXd::Constant(10, 50.0), 4);
  EXPECT_THROW(
      FlatTubeBounds(fc.gain, fc.metric, fc.lambda, huge, 0.0, fc.x_box, fc.u_box, {0, 1, 2}),
      InputError);
}

}  // namespace
}  // namespace safed
