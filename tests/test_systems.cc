// The true systems: nominal dynamics against values computed independently (Python's math
// module, with the formulas of docs/systems.md), the declared noise bound respected
// and reached on 10^5 samples, and the rollout simulator.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "common/error.h"
#include "datasets/rollout.h"
#include "datasets/systems.h"

namespace safed {
namespace {

constexpr double kTol = 1e-12;

Eigen::VectorXd Vec(std::initializer_list<double> v) {
  return Eigen::Map<const Eigen::VectorXd>(v.begin(), v.size());
}

TEST(Quad10d, NominalMatchesHandComputedValues) {
  const Quad10d quad;
  const Eigen::VectorXd x = Vec({1, 2, 3, 0.1, 0.2, 0.3, 10, 0.1, 0.2, 0.5});
  const Eigen::VectorXd u = Vec({1, 0.5, -0.5, 0.2});
  const Eigen::VectorXd xdot = quad.Nominal(x, u);
  ASSERT_EQ(xdot.size(), 10);
  EXPECT_NEAR(xdot[0], 0.1, kTol);
  EXPECT_NEAR(xdot[1], 0.2, kTol);
  EXPECT_NEAR(xdot[2], 0.3, kTol);
  EXPECT_NEAR(xdot[3], -1.9866933079506122, kTol);
  EXPECT_NEAR(xdot[4], 0.9784339500725571, kTol);
  EXPECT_NEAR(xdot[5], 0.05829672798184227, kTol);
  EXPECT_NEAR(xdot[6], 1.0, kTol);
  EXPECT_NEAR(xdot[7], 0.5, kTol);
  EXPECT_NEAR(xdot[8], -0.5, kTol);
  EXPECT_NEAR(xdot[9], 0.2, kTol);
  const Eigen::VectorXd b = quad.NoiseBound(x);
  const double expected_b[10] = {0.01,
                                 0.01,
                                 0.01,
                                 0.04207354924039483,
                                 0.02080734182735712,
                                 0.007056000402993361,
                                 0.038081477762255886,
                                 0.06965029156946181,
                                 0.013906853155654287,
                                 0.0};
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(b[i], expected_b[i], kTol) << i;
  EXPECT_TRUE(quad.nominal_known());
}

TEST(Quad10d, HoverIsAnEquilibrium) {
  const Quad10d quad;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(10);
  x[6] = kGravity_mps2;
  EXPECT_LT(quad.Nominal(x, Eigen::VectorXd::Zero(4)).norm(), kTol);
}

TEST(Jackal, NominalOnSmoothFloorAndRoughPatch) {
  const Jackal jackal(JackalTerrain::kMixed);
  const Eigen::VectorXd u = Vec({0.3, -0.2});
  const Eigen::VectorXd rough = jackal.Nominal(Vec({-2, -1, 0.5, 1.0, 0.4}), u);
  EXPECT_NEAR(rough[0], 0.7459451776068168, kTol);
  EXPECT_NEAR(rough[1], 0.40751170781357254, kTol);
  EXPECT_NEAR(rough[2], 0.32000000000000006, kTol);
  EXPECT_EQ(rough[3], 0.3);
  EXPECT_EQ(rough[4], -0.2);
  const Eigen::VectorXd smooth = jackal.Nominal(Vec({1, 1, 0.5, 1.0, 0.4}), u);
  EXPECT_NEAR(smooth[0], 0.8512550850336615, kTol);
  EXPECT_NEAR(smooth[1], 0.4650427724460769, kTol);
  EXPECT_NEAR(smooth[2], 0.37200000000000005, kTol);
  EXPECT_EQ(jackal.NoiseBound(Vec({-2, -1, 0, 1, 0}))[2], 0.30);
  EXPECT_EQ(jackal.NoiseBound(Vec({1, 1, 0, 1, 0}))[2], 0.02);
  // Patch edges are inside; terrains other than mixed ignore the position.
  EXPECT_TRUE(jackal.IsRough(-2.5, 0.3));
  EXPECT_FALSE(jackal.IsRough(-1.2, 0.0));
  EXPECT_FALSE(Jackal(JackalTerrain::kSmooth).IsRough(-2, -1));
  EXPECT_TRUE(Jackal(JackalTerrain::kRough).IsRough(3, 3));
}

TEST(Crazyflie, NominalMatchesHandComputedValues) {
  const Crazyflie cf;
  const Eigen::VectorXd x = Vec({0.5, -0.5, 0.3, 0.4, -0.2, 0.1});
  const Eigen::VectorXd xdot = cf.Nominal(x, Vec({0.1, -0.2, 1.5}));
  EXPECT_NEAR(xdot[0], 0.4, kTol);
  EXPECT_NEAR(xdot[3], -2.319724739807689, kTol);
  EXPECT_NEAR(xdot[4], -1.0871159422756265, kTol);
  EXPECT_NEAR(xdot[5], 1.1961764006525397, kTol);
  EXPECT_NEAR(cf.NoiseBound(x)[5], 0.12529855297805054, kTol);
}

TEST(Toy1d, NominalMatchesHandComputedValues) {
  const Toy1d toy;
  EXPECT_NEAR(toy.Nominal(Vec({1.2}), Vec({0.3}))[0], 0.6320390859672262, kTol);
  EXPECT_NEAR(toy.NoiseBound(Vec({1.2}))[0], 0.19607714463172926, kTol);
}

TEST(Registry, KnowsTheFourSystemsAndRejectsOthers) {
  for (const auto& name : TrueSystemNames()) EXPECT_EQ(MakeTrueSystem(name)->name(), name);
  try {
    MakeTrueSystem("segway");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("unknown system 'segway'"), std::string::npos);
  }
  EXPECT_THROW(ParseJackalTerrain("muddy", "--terrain"), InputError);
}

// Samples 10^5 uniform (x, u) in the data domain; every deviation |xdot - h| must be within
// b(x), and the bound must be reached: the largest deviation relative to b(x) is >= 0.95 and
// the largest absolute deviation is >= 95 % of the largest sampled bound. (For a uniform
// noise, P(max of 10^5 ratios < 0.95) = 0.95^(10^5) ~ 0: a failure means a loose bound.)
void CheckNoiseBound(const TrueSystem& system, std::uint64_t seed) {
  constexpr int kSamples = 100000;
  const int n = system.state_dim();
  Rng rng(seed);
  const Box domain = system.data_domain(), inputs = system.input_set();
  Eigen::VectorXd max_ratio = Eigen::VectorXd::Zero(n), max_dev = Eigen::VectorXd::Zero(n),
                  max_b = Eigen::VectorXd::Zero(n);
  for (int s = 0; s < kSamples; ++s) {
    const Eigen::VectorXd x = domain.Sample(rng), u = inputs.Sample(rng);
    const Eigen::VectorXd dev = (system.SampleXdot(x, u, rng) - system.Nominal(x, u)).cwiseAbs();
    const Eigen::VectorXd b = system.NoiseBound(x);
    for (int k = 0; k < n; ++k) {
      ASSERT_GE(b[k], 0.0);
      // Exact arithmetic: xdot = h + eps, |eps| <= b; the subtraction may round by one ulp.
      ASSERT_LE(dev[k], b[k] * (1 + 1e-12) + 1e-15) << system.name() << " component " << k;
      if (b[k] > 0) max_ratio[k] = std::max(max_ratio[k], dev[k] / b[k]);
      max_dev[k] = std::max(max_dev[k], dev[k]);
      max_b[k] = std::max(max_b[k], b[k]);
    }
  }
  for (int k = 0; k < n; ++k) {
    if (max_b[k] == 0.0) {
      EXPECT_EQ(max_dev[k], 0.0) << system.name() << " noiseless component " << k;
      continue;
    }
    EXPECT_GE(max_ratio[k], 0.95) << system.name() << " component " << k;
    EXPECT_GE(max_dev[k], 0.95 * max_b[k]) << system.name() << " component " << k;
  }
}

TEST(NoiseBound, Toy1d) { CheckNoiseBound(Toy1d(), 1); }
TEST(NoiseBound, Quad10d) { CheckNoiseBound(Quad10d(), 2); }
TEST(NoiseBound, Crazyflie) { CheckNoiseBound(Crazyflie(), 3); }
TEST(NoiseBound, JackalMixed) { CheckNoiseBound(Jackal(JackalTerrain::kMixed), 4); }
TEST(NoiseBound, JackalSmooth) { CheckNoiseBound(Jackal(JackalTerrain::kSmooth), 5); }
TEST(NoiseBound, JackalRough) { CheckNoiseBound(Jackal(JackalTerrain::kRough), 6); }

TEST(Rollout, StepIsFourthOrder) {
  // One RK4 step of toy1d (noise held at zero) against a fine reference: the local error is
  // O(dt^5), so halving dt divides it by about 32.
  const Toy1d toy;
  const Eigen::VectorXd x0 = Vec({0.7}), u = Vec({0.2}), zero = Vec({0.0});
  auto error = [&](double dt) {
    Eigen::VectorXd fine = x0;
    for (int i = 0; i < 1000; ++i) fine = StepHeldNoise(toy, fine, u, zero, dt / 1000);
    return std::abs(StepHeldNoise(toy, x0, u, zero, dt)[0] - fine[0]);
  };
  const double ratio = error(0.2) / error(0.1);
  EXPECT_GT(ratio, 24.0);
  EXPECT_LT(ratio, 40.0);
}

TEST(Rollout, ConstantVelocityIsExact) {
  // Positions under constant velocity and hover thrust move exactly by v dt.
  const Quad10d quad;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(10);
  x.segment<3>(3) << 0.5, -0.25, 0.0;
  x[6] = kGravity_mps2;
  const Eigen::VectorXd next =
      StepHeldNoise(quad, x, Eigen::VectorXd::Zero(4), Eigen::VectorXd::Zero(10), 0.1);
  EXPECT_NEAR(next[0], 0.05, kTol);
  EXPECT_NEAR(next[1], -0.025, kTol);
  EXPECT_NEAR(next[5], 0.0, kTol);
}

TEST(Rollout, RecordsHeldNoiseWithinBoundAndRejectsBadInput) {
  const Crazyflie cf;
  Rng rng(9);
  Eigen::MatrixXd controls = Eigen::MatrixXd::Zero(50, 3);
  const Eigen::VectorXd x0 = Vec({0, 0, 1, 0, 0, 0});
  const Rollout r = SimulateRollout(cf, x0, controls, 0.02, rng);
  ASSERT_EQ(r.states.rows(), 51);
  ASSERT_EQ(r.xdots.rows(), 50);
  for (int k = 0; k < 50; ++k) {
    const Eigen::VectorXd x = r.states.row(k).transpose();
    const Eigen::VectorXd dev =
        (r.xdots.row(k).transpose() - cf.Nominal(x, Eigen::VectorXd::Zero(3))).cwiseAbs();
    EXPECT_TRUE((dev.array() <= cf.NoiseBound(x).array() * (1 + 1e-12)).all()) << k;
  }
  // Same seed, same rollout.
  Rng rng2(9);
  EXPECT_EQ(SimulateRollout(cf, x0, controls, 0.02, rng2).states, r.states);
  EXPECT_THROW(SimulateRollout(cf, Vec({0, 0}), controls, 0.02, rng), InputError);
  EXPECT_THROW(SimulateRollout(cf, x0, Eigen::MatrixXd::Zero(5, 2), 0.02, rng), InputError);
  EXPECT_THROW(SimulateRollout(cf, x0, controls, 0.0, rng), InputError);
}

}  // namespace
}  // namespace safed
