// The shipped bundles with the flat-gain controller (models/quad10d, models/crazyflie;
// models/README.md) against the truth they were learned from. The model error is the noise
// plus, for the crazyflie's learned linear part, an affine function of x (the thrust term is
// the same in the model and the truth), so the true phi is at most sup over D of
// max_k (b_k + |hhat - h|_k - w_k)_+: b from the declared noise bound of datasets/systems.h
// (each b_k depends on one coordinate: a fine 1-D grid per coordinate) and the affine error's
// sup at the box's vertices. The flat-gain controller's box tube (controller/flat_tube.h),
// computed with that phi, must then hold for the true stand-in: closed-loop runs with the worst
// constant noise at the corners of its bound and with uniform noise stay inside every state's
// half-width and every input's per-nominal feedback bound, with the control held over the
// executor's 10 ms period.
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

// A shipped bundle, its truth, and the test's nominal: a start state and the half-ranges of a
// constant input that keep the nominal inside D_x for the run's 2 s.
struct Case {
  const char* system;
  std::vector<double> start, input_half_range;
  // How far the exact worst case over D may exceed w (the true phi). quad10d's model is exact,
  // so only the data's largest residual falls short of the noise bound; the crazyflie's learned
  // drag errs at the box's corners (|p| = 2 m, |v| = 1 m/s) by up to about 0.007 m/s^2 on vz,
  // where the ground effect's noise also peaks (pz = 0.3 m): measured 0.0021 on the shipped
  // bundle, a corner with too little of the data's mass for the EVT of phi to see it.
  double max_true_phi;
};
std::ostream& operator<<(std::ostream& o, const Case& c) { return o << c.system; }

struct Shipped {
  explicit Shipped(const Case& c)
      : m(LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/" + c.system)) {}
  ModelBundle m;
  TrustedDomain d{Region::FromJson(m.domain.at("x"), "x"), Region::FromJson(m.domain.at("u"), "u")};
  CoordinateBox x_box{d.x.bounding_lower(), d.x.bounding_upper()};
  CoordinateBox u_box{d.u.bounding_lower(), d.u.bounding_upper()};
};

// sup over the box of |hhat - h| per component at one input (the difference is affine in x:
// its sup is at a vertex).
Eigen::VectorXd ModelErrorSup(const Shipped& s, const TrueSystem& truth, const Eigen::VectorXd& u) {
  const Eigen::Index n = s.x_box.lower.size();
  Eigen::VectorXd sup = Eigen::VectorXd::Zero(n);
  for (long mask = 0; mask < (1L << n); ++mask) {
    Eigen::VectorXd x(n);
    for (Eigen::Index k = 0; k < n; ++k)
      x[k] = (mask >> k) & 1 ? s.x_box.upper[k] : s.x_box.lower[k];
    sup = sup.cwiseMax((s.m.dynamics->Evaluate(x, u) - truth.Nominal(x, u)).cwiseAbs());
  }
  return sup;
}

// sup over D_x of the noise bound, per component (1-D grids of 100,001 points per coordinate,
// the others at the box's centre), and the true phi of the constant w.
Eigen::VectorXd NoiseSup(const Shipped& s, const TrueSystem& truth) {
  const Eigen::Index n = s.x_box.lower.size();
  Eigen::VectorXd sup = Eigen::VectorXd::Zero(n);
  const Eigen::VectorXd centre = 0.5 * (s.x_box.lower + s.x_box.upper);
  for (Eigen::Index j = 0; j < n; ++j) {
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
  const Eigen::VectorXd error = ModelErrorSup(s, truth, 0.5 * (s.u_box.lower + s.u_box.upper));
  return std::max(0.0, (NoiseSup(s, truth) + error - w).maxCoeff()) +
         1e-9;  // grid spacing: 1e-9 covers it
}

class ShippedFlat : public ::testing::TestWithParam<Case> {};

TEST_P(ShippedFlat, WIsCloseToTheTrueNoiseBoundAndTheClosedLoopContracts) {
  const Shipped s(GetParam());
  ASSERT_EQ(s.m.system, GetParam().system);
  ASSERT_EQ(s.m.disturbance->kind(), "constant");
  ASSERT_TRUE(s.m.flat_gain && s.m.flat_metric);
  const auto truth = MakeTrueSystem(GetParam().system);
  Rng rng(2026);
  const Eigen::VectorXd sup = NoiseSup(s, *truth);
  const Eigen::VectorXd error = ModelErrorSup(s, *truth, 0.5 * (s.u_box.lower + s.u_box.upper));
  for (int i = 0; i < 20000; ++i) {
    const Eigen::VectorXd x = s.d.x.Sample(rng), u = s.d.u.Sample(rng);
    EXPECT_TRUE(
        (truth->NoiseBound(x).array() <= sup.array() + 1e-12).all());  // one coordinate each
    // The model error does not depend on u (the thrust term is exact) and is within its sup.
    EXPECT_TRUE(((s.m.dynamics->Evaluate(x, u) - truth->Nominal(x, u)).cwiseAbs().array() <=
                 error.array() + 1e-12)
                    .all());
  }
  EXPECT_LT(TruePhi(s, *truth), GetParam().max_true_phi);
  EXPECT_LT(FlatContractionC1(*s.m.flat_gain, s.m.flat_metric->p(), s.m.lambda), 0.0);
}

// One run of the true stand-in from x*(0) on a nominal that climbs, turns and tilts, the flat
// controller every 10 ms (held), RK4 steps of 1 ms; the worst ratio of |x - x*| to the box and
// of |u - u*| to the per-nominal feedback bound.
struct Worst {
  double state = 0.0, input = 0.0;
};
Worst RunStandIn(const Case& c, const Shipped& s, const FlatTube& tube, bool corners, Rng& rng) {
  const auto truth = MakeTrueSystem(c.system);
  const FlatOutputs& f = *s.m.dynamics->flat_outputs();
  const TubeProjections& pr = tube.projections;
  const Eigen::Index n = s.x_box.lower.size(), m = s.u_box.lower.size();
  Eigen::VectorXd xs = Eigen::Map<const Eigen::VectorXd>(c.start.data(), n), x = xs;
  Eigen::VectorXd us(m);
  for (Eigen::Index i = 0; i < m; ++i)
    us[i] = rng.Uniform(-c.input_half_range[i], c.input_half_range[i]);
  Eigen::VectorXd signs = Eigen::VectorXd::Ones(n), u;
  for (Eigen::Index k = 0; k < n; ++k) signs[k] = rng.Uniform01() < 0.5 ? -1.0 : 1.0;
  Worst worst;
  const double h = 1e-3;
  for (int step = 0; step < 2000; ++step) {
    if (step % 10 == 0) {
      u = s.m.flat_gain->Control(xs, us, x);
      const Eigen::VectorXd widths =
          f.InputHalfWidths(pr.flat_input, pr.state, xs, xs, us.cwiseAbs(), s.x_box);
      worst.input =
          std::max(worst.input, ((u - us).cwiseAbs().array() / widths.array()).maxCoeff());
    }
    worst.state =
        std::max(worst.state, ((x - xs).cwiseAbs().array() / pr.state.array()).maxCoeff());
    const Eigen::VectorXd noise = corners
                                      ? Eigen::VectorXd(signs.cwiseProduct(truth->NoiseBound(x)))
                                      : truth->SampleNoise(x, rng);
    auto rhs = [&](const Eigen::VectorXd& y) {
      return Eigen::VectorXd(truth->Nominal(y, u) + noise);
    };
    auto nominal = [&](const Eigen::VectorXd& y) {
      return Eigen::VectorXd(s.m.dynamics->Evaluate(y, us));
    };
    const Eigen::VectorXd k1 = rhs(x), k2 = rhs(x + 0.5 * h * k1), k3 = rhs(x + 0.5 * h * k2),
                          k4 = rhs(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    const Eigen::VectorXd n1 = nominal(xs), n2 = nominal(xs + 0.5 * h * n1),
                          n3 = nominal(xs + 0.5 * h * n2), n4 = nominal(xs + h * n3);
    xs += h / 6 * (n1 + 2 * n2 + 2 * n3 + n4);
    EXPECT_TRUE(s.d.x.Contains(xs)) << "the test's nominal left D_x";
  }
  return worst;
}

TEST_P(ShippedFlat, TrueStandInStaysInsideTheCertifiedBox) {
  const Shipped s(GetParam());
  const auto truth = MakeTrueSystem(GetParam().system);
  const FlatTube tube =
      FlatTubeBounds(*s.m.flat_gain, *s.m.flat_metric, s.m.lambda, *s.m.disturbance,
                     TruePhi(s, *truth), s.x_box, s.u_box, s.m.position_indices);
  // The certified position box: every axis within 0.2 m.
  for (int k = 0; k < 3; ++k) EXPECT_LE(tube.projections.state[k], 0.2) << "axis " << k;
  Rng rng(77);
  Worst all;
  for (int run = 0; run < 40; ++run) {
    const Worst w = RunStandIn(GetParam(), s, tube, /*corners=*/run % 2 == 0, rng);
    all.state = std::max(all.state, w.state);
    all.input = std::max(all.input, w.input);
  }
  std::printf("worst |x - x*| / box %.3g, worst |u - u*| / feedback bound %.3g\n", all.state,
              all.input);
  EXPECT_LE(all.state, 1.0);
  EXPECT_LE(all.input, 1.0);
  EXPECT_GT(all.state, 0.01);  // the runs move: not a vacuous comparison
}

INSTANTIATE_TEST_SUITE_P(
    Bundles, ShippedFlat,
    ::testing::Values(
        Case{"quad10d", {0, 0, 0, 0, 0, 0, kGravity_mps2, 0, 0, 0}, {0.3, 0.03, 0.03, 0.2}, 1e-3},
        Case{"crazyflie", {0, 0, 1, 0, 0, 0}, {0.03, 0.03, 0.1}, 5e-3}),
    [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.system); });

}  // namespace
}  // namespace safed
