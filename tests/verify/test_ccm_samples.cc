// CCM conditions and the samplers of the five constants.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <limits>
#include <string>

#include "common/error.h"
#include "controller/tube.h"
#include "models/gain.h"
#include "models/planar_metric.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"
#include "tests/verify/verify_test_util.h"
#include "verify/ccm.h"
#include "verify/samples.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::RandomMlp;
using testing::RandomVector;

using testing::DoubleIntegratorBundle;

TrustedDomain BoxDomain(int n, int m, double half_width) {
  return {Region::MakeBox(Eigen::VectorXd::Constant(n, -half_width),
                          Eigen::VectorXd::Constant(n, half_width)),
          Region::MakeBox(Eigen::VectorXd::Constant(m, -1), Eigen::VectorXd::Constant(m, 1))};
}

TEST(Ccm, AnnihilatorIsAnOrthonormalNullSpaceBasis) {
  Rng rng(1);
  const Eigen::MatrixXd g =
      Eigen::MatrixXd::NullaryExpr(6, 3, [&]() { return rng.Uniform(-1, 1); });
  const Eigen::MatrixXd gp = AnnihilatorOfG(g);
  ASSERT_EQ(gp.cols(), 3);
  EXPECT_TRUE(
      CompareMatrices(gp.transpose() * g, Eigen::MatrixXd::Zero(gp.cols(), g.cols()), 1e-14));
  EXPECT_TRUE(CompareMatrices(gp.transpose() * gp, Eigen::MatrixXd::Identity(3, 3), 1e-14));
}

TEST(Ccm, LinearConstantMetricHasTheClosedFormC1) {
  const ModelBundle b = DoubleIntegratorBundle();
  const Eigen::MatrixXd gp = AnnihilatorOfG(b.dynamics->G(Eigen::Vector2d::Zero()));
  EXPECT_NEAR(MaxEigenvalueC1(*b.dynamics, *b.metric, b.lambda, Eigen::Vector2d(0.3, 2), gp), -1.0,
              1e-14);
}

TEST(Ccm, C1MatchesAnIndependentAssemblyWithFiniteDifferences) {
  Rng rng(2);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 16, 5}, {Activation::kTanh, Activation::kIdentity}, rng), g);
  const CholeskyNetworkMetric metric(
      RandomMlp({3, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 16, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 2}, 5, 0.1);
  const Eigen::MatrixXd gp = AnnihilatorOfG(g);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -1, 1, rng);
    const double h = 1e-6;
    const Eigen::VectorXd f = dyn.F(x);
    const Eigen::MatrixXd dfw = (metric.W(x + h * f) - metric.W(x - h * f)) / (2 * h);
    Eigen::MatrixXd dfdx(5, 5);
    for (int i = 0; i < 5; ++i) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(5);
      e[i] = h;
      dfdx.col(i) = (dyn.F(x + e) - dyn.F(x - e)) / (2 * h);
    }
    const Eigen::MatrixXd w = metric.W(x);
    const Eigen::MatrixXd expected =
        gp.transpose() * (-dfw + dfdx * w + w * dfdx.transpose() + 2 * 0.5 * w) * gp;
    EXPECT_TRUE(CompareMatrices(ContractionMatrixC1(dyn, metric, 0.5, x, gp), expected, 1e-6));
    // The structure makes the orthogonality residual vanish exactly.
    EXPECT_EQ(OrthogonalityResidual(dyn, metric, x, gp), 0.0);
  }
  // A metric of an actuated state breaks it (the check can fail).
  const CholeskyNetworkMetric bad(
      RandomMlp({3, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 8, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 3}, 5, 0.1);
  EXPECT_GT(OrthogonalityResidual(dyn, bad, RandomVector(5, -1, 1, rng), gp), 1e-6);
}

// delta_u's pairs follow delta_u_radius alone, not L_Thetaw's pair_radius: on the shipped
// jackal (nonlinear f, rotation-invariant metric, so the ratio changes with the distance) the
// same seed gives the same samples when only pair_radius changes, other samples when
// delta_u_radius does.
TEST(Samples, DeltaUPairsFollowDeltaURadius) {
  const ModelBundle b = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/jackal");
  const TrustedDomain d{Region::FromJson(b.domain["x"], "x"), Region::FromJson(b.domain["u"], "u")};
  SamplingOptions o;
  o.seed = 5;
  o.pair_radius = 0.05;
  o.delta_u_radius = 0.3;
  const std::vector<double> wide = SampleDeltaU(b, d, 100, o);
  o.pair_radius = 0.3;
  EXPECT_EQ(SampleDeltaU(b, d, 100, o), wide);
  o.delta_u_radius = 0.05;
  EXPECT_NE(SampleDeltaU(b, d, 100, o), wide);
  o.delta_u_radius = std::numeric_limits<double>::infinity();
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("delta_u_radius must be finite and > 0"), std::string::npos) << error;
}

// C1 at the vertices of D_x: on the shipped jackal (a box D_x of 5 states), the 32 corners in
// bit order, each equal to MaxEigenvalueC1 there, enumerated here independently by recursion.
void Corners(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, int i, Eigen::VectorXd x,
             std::vector<Eigen::VectorXd>* out) {
  if (i < 0) {
    out->push_back(x);
    return;
  }
  // The highest coordinate varies slowest, as bit i of the vertex index.
  x[i] = lower[i];
  Corners(lower, upper, i - 1, x, out);
  x[i] = upper[i];
  Corners(lower, upper, i - 1, x, out);
}

TEST(Samples, C1AtVerticesIsC1AtEveryCornerOfD) {
  const ModelBundle b = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/jackal");
  const TrustedDomain d{Region::FromJson(b.domain["x"], "x"), Region::FromJson(b.domain["u"], "u")};
  ASSERT_FALSE(b.gain);  // the min-norm controller's condition
  std::vector<Eigen::VectorXd> corners;
  Corners(d.x.bounding_lower(), d.x.bounding_upper(), b.nx - 1, Eigen::VectorXd(b.nx), &corners);
  const std::vector<double> values = C1AtVertices(b, d);
  ASSERT_EQ(values.size(), corners.size());
  const Eigen::MatrixXd g_perp = AnnihilatorOfG(b.dynamics->G(Eigen::VectorXd::Zero(b.nx)));
  for (std::size_t k = 0; k < corners.size(); ++k) {
    EXPECT_EQ(values[k], MaxEigenvalueC1(*b.dynamics, *b.metric, b.lambda, corners[k], g_perp))
        << k;
  }
  // A model whose C1 is the same everywhere: each of the 4 vertices gives it.
  const std::vector<double> flat = C1AtVertices(DoubleIntegratorBundle(), BoxDomain(2, 1, 2.0));
  ASSERT_EQ(flat.size(), 4u);
  for (double c1 : flat) {
    EXPECT_NEAR(c1, -1.0, 1e-14);
  }
}

TEST(Samples, IdenticalForAnyThreadCount) {
  const ModelBundle b = DoubleIntegratorBundle();
  const TrustedDomain d = BoxDomain(2, 1, 2.0);
  SamplingOptions o;
  o.seed = 42;
  o.num_threads = 1;
  const std::vector<double> one = SampleDeltaU(b, d, 200, o);
  o.num_threads = 3;
  EXPECT_EQ(SampleDeltaU(b, d, 200, o), one);
  o.seed = 43;
  EXPECT_NE(SampleDeltaU(b, d, 200, o), one);
}

TEST(Samples, WorkerExceptionsPropagateAfterJoin) {
  EXPECT_THROW(ParallelSamples(100, 1, 1, 3,
                               [](Rng& rng) -> double {
                                 if (rng.Uniform01() < 0.05) throw InputError("boom", "test");
                                 return 0.0;
                               }),
               InputError);
}

// The pairs of delta_u: within the radius in the sup norm, inside D, never the centre, and
// filling the cube (a draw within 10 % of its face in 1,000: each draw misses that shell with
// probability below 0.85, so all miss it with probability below 0.85^1000), also at a centre
// near D's corner, where most of the cube lies outside D.
TEST(Samples, NearbyPointsStayWithinTheRadiusAndInsideTheDomain) {
  const Region box = Region::MakeBox(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1));
  Rng rng(3);
  for (const Eigen::Vector2d& c : {Eigen::Vector2d(0, 0), Eigen::Vector2d(0.95, -0.97)}) {
    for (double r : {0.05, 0.3}) {
      double widest = 0;
      for (int i = 0; i < 1000; ++i) {
        const Eigen::VectorXd p = NearbyPoint(box, c, r, rng);
        const double d = (p - c).cwiseAbs().maxCoeff();
        EXPECT_LE(d, r);
        EXPECT_GT(d, 0.0);
        EXPECT_TRUE(box.Contains(p));
        widest = std::max(widest, d);
      }
      EXPECT_GT(widest, 0.9 * r) << c.transpose() << " r " << r;
    }
  }
}

TEST(Samples, PairsInABoxWithAPinnedCoordinate) {
  // x2 pinned (lower == upper): pairs vary the other coordinate only, and sampling ends.
  const ModelBundle b = DoubleIntegratorBundle();
  const TrustedDomain d{
      Region::MakeBox(Eigen::Vector2d(-1, 0.5), Eigen::Vector2d(1, 0.5)),
      Region::MakeBox(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))};
  SamplingOptions o;
  EXPECT_EQ(SampleDeltaU(b, d, 50, o).size(), 50u);
}

TEST(Samples, ConstantsOfTheDoubleIntegrator) {
  const ModelBundle b = DoubleIntegratorBundle();
  const TrustedDomain d = BoxDomain(2, 1, 2.0);
  SamplingOptions o;
  o.seed = 7;
  for (double c1 : SampleC1(b, d, 100, o)) EXPECT_NEAR(c1, -1.0, 1e-14);
  // lambda_min(M) = 1 / lambda_max(W) for a constant metric.
  const double exact =
      1.0 / Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(b.metric->W(Eigen::Vector2d::Zero()))
                .eigenvalues()
                .maxCoeff();
  for (double l : SampleLambdaMinM(b, d, 100, o)) EXPECT_NEAR(l, exact, 1e-14);
  // Theta w is constant: every Lipschitz slope is 0.
  for (double s : SampleLThetaW(b, d, 100, o)) EXPECT_EQ(s, 0.0);
  // The feedback is bounded by a finite multiple of the error and is sometimes active.
  const std::vector<double> du = SampleDeltaU(b, d, 500, o);
  EXPECT_GT(*std::max_element(du.begin(), du.end()), 0.0);
  for (double r : du) EXPECT_TRUE(std::isfinite(r) && r >= 0);
  EXPECT_EQ(MaxOrthogonalityResidual(b, d, 50, o), 0.0);
}

TEST(Samples, PhiFromValidationDataInsideTheDomain) {
  const ModelBundle b = DoubleIntegratorBundle();
  const TrustedDomain d = BoxDomain(2, 1, 1.0);
  Dataset v;
  v.source = "synthetic";
  Rng rng(5);
  const int rows = 400;
  v.x.resize(rows, 2);
  v.u.resize(rows, 1);
  v.xdot.resize(rows, 2);
  for (int r = 0; r < rows; ++r) {
    const Eigen::VectorXd x = RandomVector(2, -1.5, 1.5, rng), u = RandomVector(1, -1, 1, rng);
    // True noise within the model's w: |noise_k| <= w_k, so Z <= 0.
    const Eigen::Vector2d noise(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.02, 0.02));
    v.x.row(r) = x.transpose();
    v.u.row(r) = u.transpose();
    v.xdot.row(r) = (b.dynamics->Evaluate(x, u) + noise).transpose();
  }
  const PhiSamples s = SamplePhi(b, v, d);
  EXPECT_GT(s.rows_outside_domain, 0);
  EXPECT_EQ(s.values.size() + s.rows_outside_domain, static_cast<std::size_t>(rows));
  for (double z : s.values) EXPECT_LE(z, 1e-15);
  EXPECT_GT(*std::max_element(s.values.begin(), s.values.end()), -0.002);
  EXPECT_THROW(SamplePhi(b, v, BoxDomain(3, 1, 1.0)), InputError);
}

// A jackal-shaped case: a random f network with g = [0; I_2] and a rotation-invariant metric
// with a random P (in that order from `rng`).
struct PlanarCcmCase {
  explicit PlanarCcmCase(Rng& rng)
      : g(JackalG()),
        dyn(RandomMlp({5, 16, 5}, {Activation::kSoftplus, Activation::kIdentity}, rng), g),
        p(RandomPd(rng)),
        metric(p, 0, 1, 2) {}
  static Eigen::MatrixXd JackalG() {
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
    g.bottomRows(2).setIdentity();
    return g;
  }
  static Eigen::MatrixXd RandomPd(Rng& rng) {
    const Eigen::MatrixXd a =
        Eigen::MatrixXd::NullaryExpr(5, 5, [&]() { return rng.Uniform(-1, 1); });
    return a * a.transpose() + Eigen::MatrixXd::Identity(5, 5);
  }
  Eigen::MatrixXd g;
  NetworkConstantGDynamics dyn;
  Eigen::MatrixXd p;
  PlanarRotationMetric metric;
};

// models/planar_metric.h: C1(x) has the eigenvalues of the body-frame LMI
// g_perp^T (A' P + P A'^T + 2 lambda P) g_perp with A' = T^T (df/dx) T - theta_dot S, for any
// f (here a random network), which is what the SDP of src/learn constrains.
TEST(Ccm, PlanarMetricC1EqualsTheBodyFrameInequality) {
  Rng rng(21);
  const PlanarCcmCase k(rng);
  const Eigen::MatrixXd &g = k.g, &p = k.p;
  const NetworkConstantGDynamics& dyn = k.dyn;
  const PlanarRotationMetric& metric = k.metric;
  const Eigen::MatrixXd gp = AnnihilatorOfG(g);
  const double lambda = 0.3;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -3, 3, rng);
    const Eigen::MatrixXd ab = metric.BodyJacobian(x, dyn.DfDx(x), dyn.F(x)[2]);
    const Eigen::MatrixXd body =
        gp.transpose() * (ab * p + p * ab.transpose() + 2 * lambda * p) * gp;
    const double expected =
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(body).eigenvalues().maxCoeff();
    EXPECT_NEAR(MaxEigenvalueC1(dyn, metric, lambda, x, gp), expected,
                1e-10 * std::max(1.0, std::abs(expected)));
  }
}

// The closed-loop condition: the body-frame matrix conjugated by T (eigenvalues equal), and
// its -d_f W term against central differences of W along f.
TEST(Ccm, ClosedLoopC1EqualsTheBodyFrameInequalityAndFiniteDifferences) {
  Rng rng(22);
  const PlanarCcmCase k(rng);
  const Eigen::MatrixXd &g = k.g, &p = k.p;
  const NetworkConstantGDynamics& dyn = k.dyn;
  const PlanarRotationMetric& metric = k.metric;
  const Eigen::MatrixXd kb =
      Eigen::MatrixXd::NullaryExpr(2, 5, [&]() { return rng.Uniform(-2, 2); });
  const LinearFeedbackGain gain(kb, metric);
  const double lambda = 0.3;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -3, 3, rng);
    const Eigen::MatrixXd ab = metric.BodyJacobian(x, dyn.DfDx(x), dyn.F(x)[2]);
    const Eigen::MatrixXd body = ab * p + p * ab.transpose() + g * kb * p +
                                 p * kb.transpose() * g.transpose() + 2 * lambda * p;
    const Eigen::MatrixXd t = metric.T(x[2]);
    const Eigen::MatrixXd c = ClosedLoopContractionMatrix(dyn, metric, gain, lambda, x);
    EXPECT_TRUE(CompareMatrices(c, t * body * t.transpose(),
                                1e-10 * std::max(1.0, body.cwiseAbs().maxCoeff())));
    // Independent assembly: W's derivative along f by central differences.
    const double h = 1e-6;
    const Eigen::VectorXd f = dyn.F(x);
    const Eigen::MatrixXd wdot = (metric.W(x + h * f) - metric.W(x - h * f)) / (2 * h);
    const Eigen::MatrixXd acl = dyn.DfDx(x) + g * gain.K(x), w = metric.W(x);
    const Eigen::MatrixXd fd = -wdot + acl * w + w * acl.transpose() + 2 * lambda * w;
    EXPECT_TRUE(CompareMatrices(c, fd, 1e-6 * std::max(1.0, fd.cwiseAbs().maxCoeff())));
    EXPECT_NEAR(MaxEigenvalueClosedLoopC1(dyn, metric, gain, lambda, x),
                Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(body).eigenvalues().maxCoeff(),
                1e-9);
    EXPECT_EQ(FullOrthogonalityResidual(dyn, metric, x), 0.0);  // W depends on theta only
  }
}

// A jackal-shaped synthetic bundle: network f with g = [0; I], a rotation-invariant metric
// with a random P, and the given w.
ModelBundle PlanarBundle(Rng& rng, std::unique_ptr<DisturbanceBound> w) {
  ModelBundle b;
  b.dir = "synthetic";
  b.system = "jackal";
  b.nx = 5;
  b.nu = 2;
  b.lambda = 0.1;
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  b.dynamics = std::make_unique<NetworkConstantGDynamics>(
      RandomMlp({5, 8, 5}, {Activation::kTanh, Activation::kIdentity}, rng), g);
  b.disturbance = std::move(w);
  const Eigen::MatrixXd a =
      Eigen::MatrixXd::NullaryExpr(5, 5, [&]() { return rng.Uniform(-1, 1); });
  b.metric = std::make_unique<PlanarRotationMetric>(
      a * a.transpose() + Eigen::MatrixXd::Identity(5, 5), 0, 1, 2);
  return b;
}

// The local Lipschitz sampler of L_Thetaw (constant and rotation-invariant metrics) against
// finite differences: at each sampled (x, u) the constant is the dual norm of the gradient of
// b(x, u) = TubeDisturbanceTerm (the box supremum, with phi), max(sqrt(g_x^T W g_x), ||g_u||)
// for the length ||Theta dx|| + ||du|| (factor-free: ||Theta^-T g||^2 = g^T M^-1 g). The
// gradient by central differences of b; the points are the sampler's own (sample i uses
// Rng(StreamSeed(seed, stream, i))).
void ExpectLocalLipschitzMatchesFiniteDifferences(const ModelBundle& b, const TrustedDomain& d,
                                                  double phi) {
  ASSERT_TRUE(LThetaWIsLocal(b));
  SamplingOptions so;
  so.seed = 6;
  so.phi = phi;
  const int count = 20;
  const std::vector<double> local = SampleLThetaW(b, d, count, so);
  auto term = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
    return TubeDisturbanceTerm(*b.metric, *b.disturbance, x, u, phi);
  };
  for (int i = 0; i < count; ++i) {
    Rng r(StreamSeed(so.seed, static_cast<std::uint64_t>(ConstantStream::kLThetaW),
                     static_cast<std::uint64_t>(i)));
    const Eigen::VectorXd x = d.x.Sample(r), u = d.u.Sample(r);
    const double h = 1e-6;
    Eigen::VectorXd gx(b.nx), gu(b.nu);
    for (int k = 0; k < b.nx; ++k) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(b.nx);
      e[k] = h;
      gx[k] = (term(x + e, u) - term(x - e, u)) / (2 * h);
    }
    for (int k = 0; k < b.nu; ++k) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(b.nu);
      e[k] = h;
      gu[k] = (term(x, u + e) - term(x, u - e)) / (2 * h);
    }
    const double expected = std::max(std::sqrt(gx.dot(b.metric->W(x) * gx)), gu.norm());
    const double l = local[static_cast<std::size_t>(i)];
    EXPECT_NEAR(l, expected, 1e-6 * (1 + expected)) << "sample " << i;
    EXPECT_GT(expected, 0.0);
    // Independently of that formula: the constant bounds every finite-difference slope of b
    // against the length sqrt(dx^T M dx) + ||du||, and the steepest of many approaches it.
    Rng dirs(100 + static_cast<std::uint64_t>(i));
    const Eigen::MatrixXd m = b.metric->M(x);
    double steepest = 0.0;
    for (int k = 0; k < 3000; ++k) {
      Eigen::VectorXd dx = RandomVector(b.nx, -1, 1, dirs), du = RandomVector(b.nu, -1, 1, dirs);
      if (k % 2 == 0)
        du.setZero();
      else
        dx.setZero();
      const double length = std::sqrt(dx.dot(m * dx)) + du.norm();
      const double slope =
          std::abs(term(x + h * dx, u + h * du) - term(x - h * dx, u - h * du)) / (2 * h * length);
      EXPECT_LE(slope, l * (1 + 1e-5) + 1e-9) << "sample " << i;
      steepest = std::max(steepest, slope);
    }
    EXPECT_GT(steepest, 0.9 * l) << "sample " << i;
  }
}

TEST(Samples, LocalLipschitzUnderAConstantMetricMatchesFiniteDifferences) {
  ModelBundle b = DoubleIntegratorBundle();
  Rng rng(31);
  b.disturbance = std::make_unique<NetworkDisturbanceBound>(
      RandomMlp({3, 8, 2}, {Activation::kTanh, Activation::kSoftplus}, rng), 2, 1);
  ExpectLocalLipschitzMatchesFiniteDifferences(b, BoxDomain(2, 1, 2.0), 0.0);
  ExpectLocalLipschitzMatchesFiniteDifferences(b, BoxDomain(2, 1, 2.0), 0.3);
}

TEST(Samples, LocalLipschitzUnderAPlanarMetricMatchesFiniteDifferences) {
  Rng rng(32);
  const ModelBundle b = PlanarBundle(
      rng, std::make_unique<NetworkDisturbanceBound>(
               RandomMlp({7, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2));
  ExpectLocalLipschitzMatchesFiniteDifferences(b, BoxDomain(5, 2, 2.0), 0.0);
  ExpectLocalLipschitzMatchesFiniteDifferences(b, BoxDomain(5, 2, 2.0), 0.05);
}

// A constant w under a rotation-invariant metric: the enclosure does not turn with theta,
// so b is the same at every state and L_Thetaw is 0 (the box supremum itself would turn).
// The planar pair undisturbed (w_px = w_py = 0 everywhere, phi = 0): the enclosure's norm is
// 0 and not differentiable there, and the sampler falls back to the bound
// sqrt(2) ||U|| max(||J_w,x Theta^-1||, ||J_w,u||); it must still bound every slope of b.
TEST(Samples, LocalLipschitzFallbackBoundsTheSlopes) {
  Rng rng(34);
  DenseLayer hidden, out;
  hidden.weight = Eigen::MatrixXd::NullaryExpr(8, 7, [&]() { return rng.Uniform(-1, 1); });
  hidden.bias = Eigen::VectorXd::NullaryExpr(8, [&]() { return rng.Uniform(-1, 1); });
  hidden.activation = Activation::kTanh;
  out.weight = Eigen::MatrixXd::NullaryExpr(5, 8, [&]() { return rng.Uniform(-1, 1); });
  out.weight.topRows(2).setZero();  // px, py: relu(-1) = 0 at every point
  out.bias = Eigen::VectorXd::Constant(5, 3.0);
  out.bias.head(2).setConstant(-1.0);
  out.activation = Activation::kReLU;
  const ModelBundle b =
      PlanarBundle(rng, std::make_unique<NetworkDisturbanceBound>(Mlp({hidden, out}), 5, 2));
  const TrustedDomain d = BoxDomain(5, 2, 2.0);
  SamplingOptions so;
  so.seed = 8;
  const std::vector<double> local = SampleLThetaW(b, d, 10, so);
  auto term = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
    return TubeDisturbanceTerm(*b.metric, *b.disturbance, x, u, 0.0);
  };
  for (int i = 0; i < 10; ++i) {
    Rng r(StreamSeed(so.seed, static_cast<std::uint64_t>(ConstantStream::kLThetaW),
                     static_cast<std::uint64_t>(i)));
    const Eigen::VectorXd x = d.x.Sample(r), u = d.u.Sample(r);
    ASSERT_EQ(b.disturbance->Evaluate(x, u).head(2).norm(), 0.0);
    const Eigen::MatrixXd m = b.metric->M(x);
    double steepest = 0.0;
    for (int k = 0; k < 2000; ++k) {
      Eigen::VectorXd dx = RandomVector(5, -1, 1, rng), du = RandomVector(2, -1, 1, rng);
      if (k % 2 == 0)
        du.setZero();
      else
        dx.setZero();
      const double h = 1e-6, length = std::sqrt(dx.dot(m * dx)) + du.norm();
      const double slope =
          std::abs(term(x + h * dx, u + h * du) - term(x - h * dx, u - h * du)) / (2 * h * length);
      EXPECT_LE(slope, local[static_cast<std::size_t>(i)] * (1 + 1e-6)) << "sample " << i;
      steepest = std::max(steepest, slope);
    }
    EXPECT_GT(steepest, 0.0);  // b does vary: the bound is not vacuous
  }
}

TEST(Samples, ConstantBoundUnderAPlanarMetricHasAConstantTerm) {
  Rng rng(33);
  Eigen::VectorXd w(5);
  w << 0.1, 0.05, 0.2, 0.01, 0.02;
  const ModelBundle b = PlanarBundle(rng, std::make_unique<ConstantDisturbanceBound>(w, 2));
  SamplingOptions so;
  so.phi = 0.01;
  for (double l : SampleLThetaW(b, BoxDomain(5, 2, 2.0), 50, so)) EXPECT_EQ(l, 0.0);
  const double b0 = TubeDisturbanceTerm(*b.metric, *b.disturbance, Eigen::VectorXd::Zero(5),
                                        Eigen::Vector2d::Zero(), so.phi);
  for (int k = 0; k < 50; ++k) {
    const Eigen::VectorXd x = RandomVector(5, -3, 3, rng);
    EXPECT_NEAR(TubeDisturbanceTerm(*b.metric, *b.disturbance, x, Eigen::Vector2d::Zero(), so.phi),
                b0, 1e-12 * b0);
    // The enclosure bounds the box's exact supremum at every heading.
    EXPECT_LE(MaxMNormOverBox(b.metric->M(x), (w.array() + so.phi).matrix()), b0 * (1 + 1e-12));
  }
}

}  // namespace
}  // namespace safed
