// The shipped quad10d bundle (models/quad10d, models/README.md) against the truth it was
// learned from. With the known nominal model the only model error is the noise, so the true
// phi is sup over D of max_k (|noise_k| - w_k)_+, computed here exactly from the declared noise
// bound b(x) of datasets/systems.h (each b_k depends on one coordinate: a fine 1-D grid per
// coordinate). Its flat-gain controller's box tube (controller/flat_tube.h), computed with
// that phi, must then hold for the true stand-in: closed-loop runs with the worst constant noise at the
// corners of its bound and with uniform noise stay inside every state's half-width and every
// input's per-nominal feedback bound, with the control held over the executor's 10 ms period.
#include <gtest/gtest.h>

#include <cstdio>

#include "common/rng.h"
#include "controller/flat_tube.h"
#include "datasets/systems.h"
#include "datasets/true_system.h"
#include "domain/domain.h"
#include "models/bundle.h"

namespace safed {
namespace {

struct Shipped {
  ModelBundle m = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/quad10d");
  TrustedDomain d{Region::FromJson(m.domain.at("x"), "x"), Region::FromJson(m.domain.at("u"), "u")};
  CoordinateBox x_box{d.x.bounding_lower(), d.x.bounding_upper()};
  CoordinateBox u_box{d.u.bounding_lower(), d.u.bounding_upper()};
};

// sup over D_x of the noise bound, per component (1-D grids of 100,001 points per coordinate,
// the others at the box's centre), and the true phi of the constant w.
Eigen::VectorXd NoiseSup(const Shipped& s, const TrueSystem& truth) {
  Eigen::VectorXd sup = Eigen::VectorXd::Zero(10);
  const Eigen::VectorXd centre = 0.5 * (s.x_box.lower + s.x_box.upper);
  for (int j = 0; j < 10; ++j) {
    for (int i = 0; i <= 100000; ++i) {
      Eigen::VectorXd x = centre;
      x[j] = s.x_box.lower[j] + (s.x_box.upper[j] - s.x_box.lower[j]) * i / 100000.0;
      sup = sup.cwiseMax(truth.NoiseBound(x));
    }
  }
  return sup;
}
double TruePhi(const Shipped& s, const TrueSystem& truth) {
  const Eigen::VectorXd w = s.m.disturbance->Evaluate(s.x_box.lower, s.u_box.lower);
  return std::max(0.0, (NoiseSup(s, truth) - w).maxCoeff()) + 1e-9;  // grid spacing: 1e-9 covers it
}

TEST(ShippedQuad10d, WIsCloseToTheTrueNoiseBoundAndTheClosedLoopContracts) {
  const Shipped s;
  ASSERT_EQ(s.m.system, "quad10d");
  ASSERT_EQ(s.m.disturbance->kind(), "constant");
  ASSERT_TRUE(s.m.flat_gain && s.m.flat_metric);
  const auto truth = MakeTrueSystem("quad10d");
  Rng rng(2026);
  const Eigen::VectorXd sup = NoiseSup(s, *truth);
  double worst_nominal = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::VectorXd x = s.d.x.Sample(rng), u = s.d.u.Sample(rng);
    EXPECT_TRUE((truth->NoiseBound(x).array() <= sup.array() + 1e-12).all());  // one coordinate each
    worst_nominal = std::max(worst_nominal,
                             (s.m.dynamics->Evaluate(x, u) - truth->Nominal(x, u)).cwiseAbs().maxCoeff());
  }
  // The certified phi bounds the shortfall; the data's largest residual comes within 1e-3 of it.
  EXPECT_LT(TruePhi(s, *truth), 1e-3);
  EXPECT_LT(worst_nominal, 1e-12);
  EXPECT_LT(FlatContractionC1(*s.m.flat_gain, s.m.flat_metric->p(), s.m.lambda), 0.0);
}

// One run of the true stand-in from x*(0) on a nominal that climbs, turns and tilts, the flat
// controller every 10 ms (held), RK4 steps of 1 ms; the worst ratio of |x - x*| to the box and
// of |u - u*| to the per-nominal feedback bound.
struct Worst {
  double state = 0.0, input = 0.0;
};
Worst RunStandIn(const Shipped& s, const FlatTube& tube, bool corners, Rng& rng) {
  const auto truth = MakeTrueSystem("quad10d");
  const FlatOutputs& f = *s.m.dynamics->flat_outputs();
  const TubeProjections& pr = tube.projections;
  Eigen::VectorXd xs = Eigen::VectorXd::Zero(10), x;
  xs[6] = kGravity_mps2;
  x = xs;
  const Eigen::Vector4d us(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.03, 0.03), rng.Uniform(-0.03, 0.03),
                           rng.Uniform(-0.2, 0.2));
  Eigen::VectorXd signs = Eigen::VectorXd::Ones(10), u;
  for (int k = 0; k < 10; ++k) signs[k] = rng.Uniform01() < 0.5 ? -1.0 : 1.0;
  Worst worst;
  const double h = 1e-3;
  for (int step = 0; step < 2000; ++step) {
    if (step % 10 == 0) {
      u = s.m.flat_gain->Control(xs, us, x);
      const Eigen::VectorXd widths = f.InputHalfWidths(pr.flat_input, pr.state, xs, xs, us.cwiseAbs(), s.x_box);
      worst.input = std::max(worst.input, ((u - us).cwiseAbs().array() / widths.array()).maxCoeff());
    }
    worst.state = std::max(worst.state, ((x - xs).cwiseAbs().array() / pr.state.array()).maxCoeff());
    const Eigen::VectorXd noise =
        corners ? Eigen::VectorXd(signs.cwiseProduct(truth->NoiseBound(x))) : truth->SampleNoise(x, rng);
    auto rhs = [&](const Eigen::VectorXd& y) { return Eigen::VectorXd(truth->Nominal(y, u) + noise); };
    auto nominal = [&](const Eigen::VectorXd& y) { return Eigen::VectorXd(truth->Nominal(y, us)); };
    const Eigen::VectorXd k1 = rhs(x), k2 = rhs(x + 0.5 * h * k1), k3 = rhs(x + 0.5 * h * k2), k4 = rhs(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    const Eigen::VectorXd n1 = nominal(xs), n2 = nominal(xs + 0.5 * h * n1), n3 = nominal(xs + 0.5 * h * n2),
                          n4 = nominal(xs + h * n3);
    xs += h / 6 * (n1 + 2 * n2 + 2 * n3 + n4);
    EXPECT_TRUE(s.d.x.Contains(xs)) << "the test's nominal left D_x";
  }
  return worst;
}

TEST(ShippedQuad10d, TrueStandInStaysInsideTheCertifiedBox) {
  const Shipped s;
  const auto truth = MakeTrueSystem("quad10d");
  const FlatTube tube = FlatTubeBounds(*s.m.flat_gain, *s.m.flat_metric, s.m.lambda, *s.m.disturbance,
                                       TruePhi(s, *truth), s.x_box, s.u_box, s.m.position_indices);
  // The certified position box: every axis within 0.2 m.
  for (int k = 0; k < 3; ++k) EXPECT_LE(tube.projections.state[k], 0.2) << "axis " << k;
  Rng rng(77);
  Worst all;
  for (int run = 0; run < 40; ++run) {
    const Worst w = RunStandIn(s, tube, /*corners=*/run % 2 == 0, rng);
    all.state = std::max(all.state, w.state);
    all.input = std::max(all.input, w.input);
  }
  std::printf("worst |x - x*| / box %.3g, worst |u - u*| / feedback bound %.3g\n", all.state, all.input);
  EXPECT_LE(all.state, 1.0);
  EXPECT_LE(all.input, 1.0);
  EXPECT_GT(all.state, 0.01);  // the runs move: not a vacuous comparison
}

}  // namespace
}  // namespace safed
