// Components: dynamics Jacobians, metric derivatives and factors, orthogonality structure,
// disturbance-bound checks.
#include <gtest/gtest.h>

#include <Eigen/LU>

#include "common/error.h"
#include "datasets/systems.h"
#include "models/components.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::JacobiansAgree;
using testing::NumericJacobian;
using testing::RandomMlp;
using testing::RandomVector;

constexpr double kFdTol = 1e-6;

CholeskyNetworkMetric JackalLikeMetric(Rng& rng, double w_lb = 0.1) {
  // Jackal: W from (px, py, theta) = states 0..2, n = 5.
  Mlp diag =
      RandomMlp({3, 16, 16, 5}, {Activation::kTanh, Activation::kReLU, Activation::kSoftplus}, rng);
  Mlp off = RandomMlp({3, 16, 16, 10},
                      {Activation::kTanh, Activation::kReLU, Activation::kIdentity}, rng);
  return CholeskyNetworkMetric(std::move(diag), std::move(off), {0, 1, 2}, 5, w_lb);
}

TEST(Quad10dNominal, JacobianMatchesFiniteDifferences) {
  const Quad10dNominalDynamics dyn;
  Rng rng(1);
  const Box domain = Quad10d().data_domain();
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = domain.Sample(rng);
    EXPECT_TRUE(JacobiansAgree(
        dyn.DfDx(x), NumericJacobian([&](const Eigen::VectorXd& p) { return dyn.F(p); }, x),
        kFdTol));
  }
  // hhat(x, u) = f + g u reproduces the true system's nominal model.
  const Eigen::VectorXd x = domain.Sample(rng), u = Quad10d().input_set().Sample(rng);
  EXPECT_LT((dyn.Evaluate(x, u) - Quad10d().Nominal(x, u)).norm(), 1e-14);
}

// FInto (the planner's allocation-free drift) gives F's and the true model's bits, into a
// vector of any size; the default FInto (a network f) as well.
TEST(Quad10dNominal, FIntoIsFBitForBit) {
  const Quad10dNominalDynamics dyn;
  Rng rng(3);
  const Box domain = Quad10d().data_domain();
  Eigen::VectorXd out(3);  // the wrong size: FInto resizes it
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd x = domain.Sample(rng);
    dyn.FInto(x, &out);
    ASSERT_EQ(out.size(), 10);
    const Eigen::VectorXd f = dyn.F(x), nominal = Quad10d().Nominal(x, Eigen::VectorXd::Zero(4));
    for (int i = 0; i < 10; ++i) {
      EXPECT_EQ(out[i], f[i]) << i;
      EXPECT_EQ(out[i], nominal[i]) << i;
    }
  }
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  const NetworkConstantGDynamics net(
      RandomMlp({5, 16, 5}, {Activation::kSoftplus, Activation::kIdentity}, rng), g);
  const Eigen::VectorXd x = RandomVector(5, -1, 1, rng);
  net.FInto(x, &out);
  EXPECT_EQ(out, net.F(x));
}

TEST(NetworkDynamics, JacobianAndReshape) {
  Rng rng(2);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 32, 32, 5}, {Activation::kReLU, Activation::kReLU, Activation::kIdentity}, rng),
      g);
  const Eigen::VectorXd x = RandomVector(5, -1, 1, rng);
  EXPECT_TRUE(JacobiansAgree(
      dyn.DfDx(x), NumericJacobian([&](const Eigen::VectorXd& p) { return dyn.F(p); }, x), kFdTol));
  EXPECT_EQ(dyn.G(x), g);

  const Mlp gnet = RandomMlp({3, 8, 6}, {Activation::kTanh, Activation::kIdentity}, rng);
  const NetworkDynamics fg(RandomMlp({3, 8, 3}, {Activation::kTanh, Activation::kIdentity}, rng),
                           gnet, 2);
  const Eigen::VectorXd x3 = RandomVector(3, -1, 1, rng);
  const Eigen::VectorXd flat = gnet.Forward(x3);
  const Eigen::MatrixXd gx = fg.G(x3);
  EXPECT_EQ(gx(0, 1), flat[1]);  // row-major, as PyTorch's .view(n, m)
  EXPECT_EQ(gx(2, 0), flat[4]);
  EXPECT_THROW(NetworkDynamics(RandomMlp({3, 3}, {Activation::kIdentity}, rng), gnet, 3),
               InputError);
}

TEST(LinearDynamics, EvaluatesAndValidates) {
  Eigen::MatrixXd a(2, 2), b(2, 1);
  a << 0, 1, -2, -3;
  b << 0, 1;
  const LinearDynamics dyn(a, b, Eigen::Vector2d(0.5, 0));
  EXPECT_EQ(dyn.Evaluate(Eigen::Vector2d(1, 2), Eigen::VectorXd::Constant(1, 4)),
            Eigen::Vector2d(2.5, -4));
  EXPECT_THROW(LinearDynamics(Eigen::MatrixXd::Ones(2, 3), b, {}), InputError);
  EXPECT_THROW(LinearDynamics(a, Eigen::MatrixXd::Ones(3, 1), {}), InputError);
  Eigen::MatrixXd bad = a;
  bad(0, 0) = std::nan("");
  EXPECT_THROW(LinearDynamics(bad, b, {}), InputError);
}

TEST(CholeskyMetric, DirectionalDerivativeMatchesFiniteDifferences) {
  Rng rng(3);
  const CholeskyNetworkMetric metric = JackalLikeMetric(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -2, 2, rng), v = RandomVector(5, -1, 1, rng);
    const double h = 1e-6;
    const Eigen::MatrixXd numeric = (metric.W(x + h * v) - metric.W(x - h * v)) / (2 * h);
    EXPECT_TRUE(JacobiansAgree(metric.WDirectional(x, v), numeric, kFdTol));
  }
}

TEST(CholeskyMetric, QuadraticFormGradientMatchesFiniteDifferences) {
  Rng rng(13);
  const CholeskyNetworkMetric metric = JackalLikeMetric(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -2, 2, rng), v = RandomVector(5, -1, 1, rng);
    auto q = [&](const Eigen::VectorXd& p) {
      return Eigen::VectorXd::Constant(1, v.dot(metric.W(p) * v));
    };
    EXPECT_TRUE(JacobiansAgree(metric.QuadraticFormGradient(x, v).transpose(),
                               NumericJacobian(q, x), kFdTol));
  }
}

TEST(CholeskyMetric, BatchMatchesPointwiseAndFiniteDifferences) {
  // WBatch (one forward pass over all points) equals W point by point; the batched gradient
  // of v^T W v from the recorded pass equals QuadraticFormGradient and finite differences,
  // also for a column range (`first`). Tanh, ReLU and softplus layers as in JackalLikeMetric.
  Rng rng(14);
  const CholeskyNetworkMetric metric = JackalLikeMetric(rng);
  const Eigen::MatrixXd x =
      Eigen::MatrixXd::NullaryExpr(5, 12, [&]() { return rng.Uniform(-2, 2); });
  const Eigen::MatrixXd v =
      Eigen::MatrixXd::NullaryExpr(5, 12, [&]() { return rng.Uniform(-1, 1); });
  MetricBatch batch;
  metric.WBatch(x, &batch);
  ASSERT_EQ(batch.size(), 12);
  Eigen::MatrixXd grad, tail;
  metric.QuadraticFormGradientBatch(batch, v, &grad);
  metric.QuadraticFormGradientBatch(batch, v.rightCols(4), &tail, 8);
  for (int k = 0; k < 12; ++k) {
    const Eigen::MatrixXd w = metric.W(x.col(k));
    EXPECT_TRUE(CompareMatrices(batch.W(k), w, 1e-13 * w.cwiseAbs().maxCoeff())) << k;
    const Eigen::VectorXd pointwise = metric.QuadraticFormGradient(x.col(k), v.col(k));
    EXPECT_TRUE(CompareMatrices(grad.col(k), pointwise, 1e-13 * std::max(1.0, pointwise.norm())))
        << k;
    if (k >= 8) {
      EXPECT_EQ(tail.col(k - 8), grad.col(k)) << k;
    }
    auto q = [&](const Eigen::VectorXd& p) {
      return Eigen::VectorXd::Constant(1, v.col(k).dot(metric.W(p) * v.col(k)));
    };
    EXPECT_TRUE(JacobiansAgree(grad.col(k).transpose(), NumericJacobian(q, x.col(k)), kFdTol)) << k;
  }
  // The same batch object is reused at another size (buffers resized, results still exact).
  metric.WBatch(x.leftCols(3), &batch);
  metric.QuadraticFormGradientBatch(batch, v.leftCols(3), &grad);
  ASSERT_EQ(grad.cols(), 3);
  EXPECT_LT((grad.col(2) - metric.QuadraticFormGradient(x.col(2), v.col(2))).norm(), 1e-12);
}

TEST(ConstantMetric, BatchIsConstantWithZeroGradient) {
  const ConstantMetric metric((Eigen::MatrixXd(2, 2) << 2, 0.5, 0.5, 1).finished());
  MetricBatch batch;
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(2, 3);
  metric.WBatch(x, &batch);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(batch.W(k), metric.W(x.col(k)));
  Eigen::MatrixXd grad;
  metric.QuadraticFormGradientBatch(batch, Eigen::MatrixXd::Ones(2, 2), &grad, 1);
  EXPECT_EQ(grad, Eigen::MatrixXd::Zero(2, 2));
}

TEST(CholeskyMetric, FactorsAndEigenvalues) {
  Rng rng(4);
  const CholeskyNetworkMetric metric = JackalLikeMetric(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -2, 2, rng);
    const Eigen::MatrixXd m = metric.M(x), theta = metric.Theta(x);
    EXPECT_TRUE(CompareMatrices(theta.transpose() * theta, m, 1e-12 * m.cwiseAbs().maxCoeff()));
    EXPECT_TRUE(CompareMatrices(m * metric.W(x), Eigen::MatrixXd::Identity(5, 5), 1e-12));
    EXPECT_TRUE(theta.isUpperTriangular());
    // W >= w_lb I, so lambda_max(M) <= 1 / w_lb.
    EXPECT_LE(metric.MEigenvalues(x).maxCoeff(), 1.0 / 0.1 * (1 + 1e-12));
    EXPECT_GT(metric.MEigenvalues(x).minCoeff(), 0.0);
  }
}

TEST(CholeskyMetric, OrthogonalityStructure) {
  // The metric depends on the unactuated states only: changing an actuated state (v, omega)
  // changes no entry of W, in particular not its upper-left (n-m) block.
  Rng rng(5);
  const CholeskyNetworkMetric metric = JackalLikeMetric(rng);
  const Eigen::VectorXd x = RandomVector(5, -1, 1, rng);
  for (int actuated : {3, 4}) {
    Eigen::VectorXd y = x;
    y[actuated] += 0.7;
    EXPECT_EQ(metric.W(y).topLeftCorner(3, 3), metric.W(x).topLeftCorner(3, 3));
    Eigen::VectorXd e = Eigen::VectorXd::Zero(5);
    e[actuated] = 1;
    EXPECT_TRUE(CompareMatrices(metric.WDirectional(x, e), Eigen::MatrixXd::Zero(5, 5), 0.0));
  }
}

TEST(CholeskyMetric, ValidatesStructure) {
  Rng rng(6);
  Mlp diag = RandomMlp({3, 5}, {Activation::kSoftplus}, rng);
  Mlp off = RandomMlp({3, 10}, {Activation::kIdentity}, rng);
  EXPECT_THROW(CholeskyNetworkMetric(diag, off, {0, 1}, 5, 0.1), InputError);      // input size
  EXPECT_THROW(CholeskyNetworkMetric(diag, off, {0, 2, 1}, 5, 0.1), InputError);   // order
  EXPECT_THROW(CholeskyNetworkMetric(diag, off, {0, 1, 2}, 5, -1.0), InputError);  // w_lb
  Mlp diag_id = RandomMlp({3, 5}, {Activation::kIdentity}, rng);
  EXPECT_THROW(CholeskyNetworkMetric(diag_id, off, {0, 1, 2}, 5, 0.1), InputError);  // softplus
  EXPECT_NO_THROW(CholeskyNetworkMetric(diag, off, {0, 1, 2}, 5, 0.0));
}

TEST(ConstantMetric, FactorsAndValidation) {
  Eigen::MatrixXd w(2, 2);
  w << 2, 0.5, 0.5, 1;
  const ConstantMetric metric(w);
  const Eigen::MatrixXd theta = metric.Theta(Eigen::Vector2d::Zero());
  EXPECT_TRUE(CompareMatrices(theta.transpose() * theta, w.inverse(), 1e-14));
  EXPECT_EQ(metric.WDirectional(Eigen::Vector2d::Zero(), Eigen::Vector2d::Ones()).norm(), 0.0);
  Eigen::MatrixXd asym = w;
  asym(0, 1) = 0.7;
  EXPECT_THROW(ConstantMetric{asym}, InputError);
  Eigen::MatrixXd indef(2, 2);
  indef << 1, 2, 2, 1;
  EXPECT_THROW(ConstantMetric{indef}, InputError);
}

TEST(DisturbanceBound, NetworkIsNonNegativeByConstruction) {
  Rng rng(7);
  const NetworkDisturbanceBound w(
      RandomMlp({7, 32, 5}, {Activation::kReLU, Activation::kSoftplus}, rng), 5, 2);
  const Eigen::MatrixXd xs =
      Eigen::MatrixXd::NullaryExpr(5, 100, [&]() { return rng.Uniform(-3, 3); });
  const Eigen::MatrixXd us =
      Eigen::MatrixXd::NullaryExpr(2, 100, [&]() { return rng.Uniform(-1, 1); });
  const Eigen::MatrixXd batch = w.EvaluateBatch(xs, us);
  EXPECT_GE(batch.minCoeff(), 0.0);
  EXPECT_TRUE(CompareMatrices(batch.col(7), w.Evaluate(xs.col(7), us.col(7)), 1e-14));
  // An identity output could go negative: refused.
  EXPECT_THROW(NetworkDisturbanceBound(RandomMlp({7, 5}, {Activation::kIdentity}, rng), 5, 2),
               InputError);
  EXPECT_THROW(NetworkDisturbanceBound(RandomMlp({6, 5}, {Activation::kReLU}, rng), 5, 2),
               InputError);
  EXPECT_THROW(ConstantDisturbanceBound(Eigen::Vector2d(0.1, -0.1), 1), InputError);
}

TEST(DisturbanceBound, ConstantHasAZeroJacobianAndItsValue) {
  const ConstantDisturbanceBound w(Eigen::Vector3d(0.1, 0.2, 0.3), 2);
  const DisturbanceBound& any = w;  // through the interface the sample checks use
  Eigen::VectorXd value;
  const Eigen::MatrixXd jac =
      any.Jacobian(Eigen::Vector3d(1, -2, 3), Eigen::Vector2d(4, 5), &value);
  EXPECT_TRUE(CompareMatrices(jac, Eigen::MatrixXd::Zero(3, 5), 0.0));
  EXPECT_TRUE(CompareMatrices(value, w.b(), 0.0));
  EXPECT_NO_THROW(any.Jacobian(Eigen::Vector3d::Zero(), Eigen::Vector2d::Zero(), nullptr));
}

}  // namespace
}  // namespace safed
