// The bounded-gain controller and its shaped tube (docs/tracking.md): the feedback law, the
// exact projections against brute force over the tube's set, the disturbance term over a box
// against sampling, and the tube step over its set.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <vector>

#include "common/error.h"
#include "common/rng.h"
#include "controller/ccm_controller.h"
#include "controller/feedback.h"
#include "controller/geodesic.h"
#include "controller/tube_shape.h"
#include "models/gain.h"
#include "models/planar_metric.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::RandomMlp;

Eigen::MatrixXd RandomSpd(int n, Rng& rng) {
  Eigen::MatrixXd a(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) a(i, j) = rng.Uniform(-1.0, 1.0);
  return a * a.transpose() + 0.2 * Eigen::MatrixXd::Identity(n, n);
}

Eigen::MatrixXd RandomMatrix(int r, int c, Rng& rng) {
  Eigen::MatrixXd a(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) a(i, j) = rng.Uniform(-2.0, 2.0);
  return a;
}

Eigen::VectorXd RandomState(int n, Rng& rng, double scale = 1.0) {
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x[i] = rng.Uniform(-scale, scale);
  return x;
}

Eigen::MatrixXd SymmetricRoot(const Eigen::MatrixXd& s) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(s);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
         es.eigenvectors().transpose();
}

// Points of the tube {x : d(x, x*) <= 1} at the level of one tangent: delta = W(x)^{1/2} z,
// |z| <= 1 (the Riemannian unit ball at x). Every output's excursion over these, at every x,
// must be within the projection constant, and the largest over many is close to it.
TEST(TubeProjections, BoundEveryTangentOfTheUnitBallAndAreAttained) {
  Rng rng(11);
  const PlanarRotationMetric metric(RandomSpd(5, rng), 0, 1, 2);
  const LinearFeedbackGain gain(RandomMatrix(2, 5, rng), metric);
  const TubeProjections p = ExactTubeProjections(metric, gain, {0, 1});
  Eigen::VectorXd worst_state = Eigen::VectorXd::Zero(5), worst_input = Eigen::VectorXd::Zero(2);
  double worst_pos = 0.0, worst_fb = 0.0, att_pos = 0.0, att_fb = 0.0;
  Eigen::VectorXd att_state = Eigen::VectorXd::Zero(5), att_input = Eigen::VectorXd::Zero(2);
  for (int s = 0; s < 20000; ++s) {
    const Eigen::VectorXd x = RandomState(5, rng, 3.5);
    Eigen::VectorXd z = RandomState(5, rng);
    z /= std::max(z.norm(), 1.0);
    if (s % 2 == 0) z.normalize();
    const Eigen::VectorXd delta = SymmetricRoot(metric.W(x)) * z;
    const Eigen::VectorXd fb = gain.K(x) * delta;
    worst_state = worst_state.cwiseMax(delta.cwiseAbs());
    worst_input = worst_input.cwiseMax(fb.cwiseAbs());
    worst_pos = std::max(worst_pos, delta.head(2).norm());
    worst_fb = std::max(worst_fb, fb.norm());
    // The best z at this x: ||C W(x)^{1/2}|| (largest singular value), a sample of the sup.
    const Eigen::MatrixXd root = SymmetricRoot(metric.W(x)), kr = gain.K(x) * root;
    for (int k = 0; k < 5; ++k) att_state[k] = std::max(att_state[k], root.row(k).norm());
    for (int i = 0; i < 2; ++i) att_input[i] = std::max(att_input[i], kr.row(i).norm());
    att_pos =
        std::max(att_pos, Eigen::JacobiSVD<Eigen::MatrixXd>(root.topRows(2)).singularValues()[0]);
    att_fb = std::max(att_fb, Eigen::JacobiSVD<Eigen::MatrixXd>(kr).singularValues()[0]);
  }
  const double tol = 1e-12;
  for (int k = 0; k < 5; ++k) {
    EXPECT_LE(worst_state[k], p.state[k] * (1 + tol)) << k;
    EXPECT_LE(att_state[k], p.state[k] * (1 + tol)) << k;
    EXPECT_GE(att_state[k], 0.999 * p.state[k]) << k;  // attained up to the sampling of x
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_LE(worst_input[i], p.input[i] * (1 + tol)) << i;
    EXPECT_NEAR(att_input[i], p.input[i], 1e-9) << i;  // the same at every x
  }
  EXPECT_LE(worst_pos, p.position * (1 + tol));
  EXPECT_NEAR(att_pos, p.position, 1e-9);
  EXPECT_LE(worst_fb, p.feedback_norm * (1 + tol));
  EXPECT_NEAR(att_fb, p.feedback_norm, 1e-9);
  // The paper's ball is the special case 1 / sqrt(lambda_min(M)) for every state.
  const double ball = 1.0 / std::sqrt(metric.MEigenvalues(Eigen::VectorXd::Zero(5))[0]);
  EXPECT_LE(p.state.maxCoeff(), ball * (1 + tol));
}

TEST(TubeProjections, ConstantMetricAnyPositionIndices) {
  Rng rng(12);
  const ConstantMetric metric(RandomSpd(4, rng));
  const LinearFeedbackGain gain(RandomMatrix(1, 4, rng), metric);
  const TubeProjections p = ExactTubeProjections(metric, gain, {0, 2});
  const Eigen::MatrixXd w = metric.W(Eigen::VectorXd::Zero(4));
  Eigen::Matrix2d c;
  c << w(0, 0), w(0, 2), w(2, 0), w(2, 2);
  EXPECT_NEAR(p.position,
              std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(c).eigenvalues()[1]), 1e-14);
  EXPECT_NEAR(p.input[0], std::sqrt((gain.k_body() * w * gain.k_body().transpose())(0, 0)), 1e-14);
}

TEST(TubeProjections, RefusesWhatItCannotBoundExactly) {
  Rng rng(13);
  const PlanarRotationMetric planar(RandomSpd(5, rng), 0, 1, 2);
  const LinearFeedbackGain gain(RandomMatrix(2, 5, rng), planar);
  EXPECT_THROW(ExactTubeProjections(planar, gain, {0, 3}), InputError);  // not the plane
  EXPECT_THROW(ExactTubeProjections(planar, gain, {0, 7}), InputError);
  const CholeskyNetworkMetric net(
      RandomMlp({3, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({3, 8, 10}, {Activation::kTanh, Activation::kIdentity}, rng), {0, 1, 2}, 5, 0.1);
  EXPECT_THROW(LinearFeedbackGain(RandomMatrix(2, 5, rng), net), InputError);
  EXPECT_THROW(LinearFeedbackGain(RandomMatrix(2, 4, rng), planar), InputError);
}

// The whole chain with the controller's own curve: for x near x*, the geodesic's energy E,
// the Euclidean error of every output within sqrt(E) times its projection, and the feedback
// (by the curve's quadrature) within sqrt(E) times the input projections.
TEST(LinearGainFeedback, OutputsWithinProjectionsOfTheCurvesLength) {
  Rng rng(14);
  const PlanarRotationMetric metric(RandomSpd(5, rng), 0, 1, 2);
  const LinearFeedbackGain gain(RandomMatrix(2, 5, rng), metric);
  const TubeProjections p = ExactTubeProjections(metric, gain, {0, 1});
  const GeodesicSolver solver(metric);
  for (int s = 0; s < 300; ++s) {
    const Eigen::VectorXd xs = RandomState(5, rng, 2.0), x = xs + RandomState(5, rng, 0.8);
    const Geodesic g = solver.Solve(xs, x);
    const FeedbackResult fb = LinearGainFeedback(gain, g, solver.weights());
    ASSERT_TRUE(fb.feasible);
    const double eta = std::sqrt(g.energy) * (1 + 1e-12);
    const Eigen::VectorXd e = x - xs;
    for (int k = 0; k < 5; ++k) EXPECT_LE(std::abs(e[k]), eta * p.state[k]) << s << " " << k;
    EXPECT_LE(e.head(2).norm(), eta * p.position) << s;
    for (int i = 0; i < 2; ++i) EXPECT_LE(std::abs(fb.u_fb[i]), eta * p.input[i]) << s << " " << i;
    EXPECT_LE(fb.u_fb.norm(), eta * p.feedback_norm) << s;
  }
}

TEST(LinearGainFeedback, IsTheLinearLawForAConstantMetric) {
  Rng rng(15);
  const ConstantMetric metric(RandomSpd(4, rng));
  const LinearFeedbackGain gain(RandomMatrix(2, 4, rng), metric);
  const GeodesicSolver solver(metric);
  const Eigen::VectorXd xs = RandomState(4, rng), x = RandomState(4, rng);
  const FeedbackResult fb = LinearGainFeedback(gain, solver.Solve(xs, x), solver.weights());
  EXPECT_TRUE(CompareMatrices(fb.u_fb, gain.k_body() * (x - xs), 1e-12));
}

TEST(LinearGainFeedback, ControllerUsesTheGainAndChecksItsSize) {
  Rng rng(16);
  const ConstantMetric metric(RandomSpd(2, rng));
  const LinearDynamics dyn(Eigen::Matrix2d::Zero(), (Eigen::MatrixXd(2, 1) << 0, 1).finished(),
                           Eigen::Vector2d::Zero());
  const LinearFeedbackGain gain((Eigen::MatrixXd(1, 2) << -1.0, -2.0).finished(), metric);
  CcmController c(dyn, metric, &gain, 0.5);
  const ControlStep step = c.Compute(Eigen::Vector2d(0, 0), Eigen::VectorXd::Constant(1, 0.3),
                                     Eigen::Vector2d(0.1, -0.2));
  EXPECT_NEAR(step.u[0], 0.3 + (-1.0 * 0.1 + -2.0 * -0.2), 1e-12);
  const LinearFeedbackGain wide((Eigen::MatrixXd(2, 2) << 1, 0, 0, 1).finished(), metric);
  EXPECT_THROW(CcmController(dyn, metric, &wide, 0.5), InputError);
}

// w(x, u) = net(px, py) >= 0 (softplus output): the term over a box is at least every sampled
// ||Theta(x) d|| with x, u in the box and d at the vertices of |d| <= w(x, u) + phi.
// Under a constant metric the vertex supremum is exact for a fixed w, so the sampled terms come
// within a few percent of the bound only if w's rise over the box is in it.
void ExpectTermBoundsSamples(const Metric& metric, Rng& rng, double* tightness) {
  const NetworkDisturbanceBound w(
      RandomMlp({2, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2, {0, 1});
  const double phi = 0.01;
  *tightness = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd c = RandomState(5, rng, 2.0), r = RandomState(5, rng).cwiseAbs();
    const Eigen::VectorXd cu = RandomState(2, rng), ru = 0.1 * RandomState(2, rng).cwiseAbs();
    const double b = DisturbanceTermOverBox(metric, w, c - r, c + r, cu - ru, cu + ru, phi);
    double sampled = 0.0;
    for (int s = 0; s < 400; ++s) {
      Eigen::VectorXd x = c, u = cu;
      for (int i = 0; i < 5; ++i) x[i] += r[i] * rng.Uniform(-1.0, 1.0);
      for (int i = 0; i < 2; ++i) u[i] += ru[i] * rng.Uniform(-1.0, 1.0);
      const Eigen::VectorXd v = w.Evaluate(x, u).array() + phi;
      const Eigen::MatrixXd theta = metric.Theta(x);
      for (int bits = 0; bits < 32; ++bits) {
        Eigen::VectorXd d = v;
        for (int i = 0; i < 5; ++i) d[i] *= (bits >> i) & 1 ? -1.0 : 1.0;
        sampled = std::max(sampled, (theta * d).norm());
      }
    }
    EXPECT_LE(sampled, b * (1 + 1e-12)) << trial;
    *tightness = std::max(*tightness, sampled / b);
  }
}

TEST(DisturbanceTermOverBox, BoundsSampledTermsOverTheBox) {
  Rng rng(17);
  double tight = 0.0;
  ExpectTermBoundsSamples(PlanarRotationMetric(RandomSpd(5, rng), 0, 1, 2), rng, &tight);
  ExpectTermBoundsSamples(ConstantMetric(RandomSpd(5, rng)), rng, &tight);
  EXPECT_GT(tight, 0.75);  // near the samples (interval propagation over a small net, and sampling)
  // w at the box's centre is not a bound: some sample exceeds the term built from it.
  const ConstantMetric metric(RandomSpd(5, rng));
  const NetworkDisturbanceBound w(
      RandomMlp({2, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2, {0, 1});
  const Eigen::VectorXd c = Eigen::VectorXd::Zero(5), r = Eigen::VectorXd::Ones(5);
  const Eigen::Vector2d u = Eigen::Vector2d::Zero();
  const double over_box = DisturbanceTermOverBox(metric, w, c - r, c + r, u, u, 0.0);
  const DisturbanceBox centre = TubeDisturbanceBox(metric, c, w.Evaluate(c, u));
  EXPECT_GT(over_box, MaxMNormOverBox(centre.m, centre.half_widths) * 1.01);
}

TubeConstants ShapedConstants(const Metric& metric, const LinearFeedbackGain& gain, double lambda) {
  TubeConstants c;
  c.lambda = lambda;
  c.phi = 0.002;
  c.lambda_min_m = metric.MEigenvalues(Eigen::VectorXd::Zero(metric.dim()))[0];
  c.projections = ExactTubeProjections(metric, gain, {0, 1});
  return c;
}

TEST(TubeStepOverSet, ConstantTermIsTheClosedForm) {
  Rng rng(18);
  const PlanarRotationMetric metric(RandomSpd(5, rng), 0, 1, 2);
  const LinearFeedbackGain gain(RandomMatrix(2, 5, rng), metric);
  const ConstantDisturbanceBound w((Eigen::VectorXd(5) << 0.01, 0.01, 0.02, 0, 0).finished(), 2);
  const TubeConstants c = ShapedConstants(metric, gain, 0.4);
  const Eigen::VectorXd xa = RandomState(5, rng), xb = xa, bow = Eigen::VectorXd::Zero(5);
  const double b = TubeDisturbanceTerm(metric, w, xa, Eigen::Vector2d::Zero(), c.phi);
  for (double eta0 : {0.0, 0.01, 1.0}) {
    const TubeStepResult r =
        TubeStepOverSet(metric, w, c, xa, xb, bow, Eigen::Vector2d::Zero(), eta0, 0.1);
    EXPECT_NEAR(r.eta_end, TubeClosedForm(eta0, b, 0.1, c), 1e-15 + 1e-13 * eta0);
    EXPECT_GE(r.radius, std::max(eta0, r.eta_end));
    EXPECT_EQ(r.term, b);
  }
}

// A rotation-invariant metric, a random gain and a w network on the position that grows
// with it (random, from the seed), with the shaped tube's constants at lambda 0.3.
struct GrowingWCase {
  explicit GrowingWCase(std::uint64_t seed) : rng(seed) {}
  Rng rng;
  const PlanarRotationMetric metric{RandomSpd(5, rng), 0, 1, 2};
  const LinearFeedbackGain gain{RandomMatrix(2, 5, rng), metric};
  const NetworkDisturbanceBound w{
      RandomMlp({2, 16, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2, {0, 1}};
  const TubeConstants c = ShapedConstants(metric, gain, 0.3);
};

// A w that grows with position: the accepted radius covers the step, its term is the bound
// over that radius's box, and the tube grows faster where w is larger.
TEST(TubeStepOverSet, AcceptedRadiusCoversTheStepAndTheTermItsBox) {
  GrowingWCase g(19);
  Rng& rng = g.rng;
  const PlanarRotationMetric& metric = g.metric;
  const NetworkDisturbanceBound& w = g.w;
  const TubeConstants& c = g.c;
  const TubeProjections& p = *c.projections;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd xa = RandomState(5, rng, 2.0), xb = xa + 0.05 * RandomState(5, rng);
    const Eigen::VectorXd bow = 0.001 * RandomState(5, rng).cwiseAbs();
    const Eigen::Vector2d u = RandomState(2, rng);
    const double eta0 = rng.Uniform(0.0, 0.5), h = 0.05;
    const TubeStepResult r = TubeStepOverSet(metric, w, c, xa, xb, bow, u, eta0, h);
    ASSERT_TRUE(std::isfinite(r.eta_end));
    EXPECT_LE(std::max(eta0, r.eta_end), r.radius);
    const Eigen::VectorXd lo = xa.cwiseMin(xb) - bow - r.radius * p.state;
    const Eigen::VectorXd hi = xa.cwiseMax(xb) + bow + r.radius * p.state;
    EXPECT_EQ(r.term, DisturbanceTermOverBox(metric, w, lo, hi, u - r.radius * p.input,
                                             u + r.radius * p.input, c.phi));
    EXPECT_NEAR(r.eta_end, TubeClosedForm(eta0, r.term, h, c), 1e-14);
  }
}

// The worst case the bootstrap must cover: a distance that grows at -lambda d + b(d), b the
// term over the box of radius d itself, integrated on a fine grid (each substep's term at the
// radius it ends with, found by fixed-point iteration: an upper solution). The accepted step
// is never below it, and its largest value covers the fine path.
TEST(TubeStepOverSet, CoversTheFineWorstCaseWithAGrowingW) {
  GrowingWCase g(20);
  Rng& rng = g.rng;
  const PlanarRotationMetric& metric = g.metric;
  const NetworkDisturbanceBound& w = g.w;
  const TubeConstants& c = g.c;
  const TubeProjections& p = *c.projections;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd xa = RandomState(5, rng, 2.0), xb = xa;  // a point: no chord
    const Eigen::VectorXd bow = Eigen::VectorXd::Zero(5);
    const Eigen::Vector2d u = Eigen::Vector2d::Zero();
    const double eta0 = rng.Uniform(0.0, 0.3), h = 0.5;
    const TubeStepResult r = TubeStepOverSet(metric, w, c, xa, xb, bow, u, eta0, h);
    ASSERT_TRUE(std::isfinite(r.eta_end));
    auto term = [&](double d) {
      return DisturbanceTermOverBox(metric, w, xa - d * p.state, xa + d * p.state, u - d * p.input,
                                    u + d * p.input, c.phi);
    };
    const int steps = 2000;
    const double dt = h / steps, decay = std::exp(-c.lambda * dt);
    double d = eta0, largest = eta0;
    for (int j = 0; j < steps; ++j) {
      double next = d;
      for (int it = 0; it < 50; ++it) {
        const double b = term(std::max(d, next));
        next = b / c.lambda + (d - b / c.lambda) * decay;
      }
      d = next;
      largest = std::max(largest, d);
    }
    EXPECT_GE(r.eta_end, d * (1 - 1e-9)) << trial;
    EXPECT_GE(std::max(eta0, r.eta_end), largest * (1 - 1e-9)) << trial;
  }
}

// w = 100 |px|: the term grows faster than the radius, no radius is ever accepted and the
// tube is infinite (the planner refuses such an edge).
TEST(TubeStepOverSet, ARunawayTermGivesAnInfiniteTube) {
  const ConstantMetric metric(Eigen::MatrixXd::Identity(2, 2));
  const LinearFeedbackGain gain((Eigen::MatrixXd(1, 2) << -1.0, -1.0).finished(), metric);
  DenseLayer l1, l2;
  l1.weight = (Eigen::MatrixXd(2, 1) << 100.0, -100.0).finished();
  l1.bias = Eigen::VectorXd::Zero(2);
  l1.activation = Activation::kReLU;
  l2.weight = (Eigen::MatrixXd(2, 2) << 1.0, 1.0, 1.0, 1.0).finished();
  l2.bias = Eigen::VectorXd::Zero(2);
  l2.activation = Activation::kReLU;
  const NetworkDisturbanceBound w(Mlp({l1, l2}), 2, 1, {0});
  TubeConstants c;
  c.lambda = 0.1;
  c.lambda_min_m = 1.0;
  c.projections = ExactTubeProjections(metric, gain, {0});
  const Eigen::Vector2d x(0.0, 0.0);
  const TubeStepResult r = TubeStepOverSet(metric, w, c, x, x, Eigen::Vector2d::Zero(),
                                           Eigen::VectorXd::Zero(1), 0.1, 1.0);
  EXPECT_TRUE(std::isinf(r.eta_end));
}

}  // namespace
}  // namespace safed
