// The rotation-invariant metric W(x) = T(theta) P T(theta)^T (models/planar_metric.h):
// derivatives against finite differences, invariance, input validation, bundle round trip.
#include <gtest/gtest.h>

#include <unistd.h>
#include <Eigen/Eigenvalues>

#include <filesystem>

#include "common/error.h"
#include "models/bundle.h"
#include "models/planar_metric.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"
#include "tests/system_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::JacobiansAgree;
using testing::NumericJacobian;
using testing::RandomMlp;
using testing::RandomVector;

Eigen::MatrixXd RandomSpd(int n, Rng& rng) {
  const Eigen::MatrixXd a =
      Eigen::MatrixXd::NullaryExpr(n, n, [&]() { return rng.Uniform(-1, 1); });
  return a * a.transpose() + Eigen::MatrixXd::Identity(n, n);
}

TEST(PlanarMetric, DerivativesMatchFiniteDifferences) {
  Rng rng(1);
  const PlanarRotationMetric metric(RandomSpd(5, rng), 0, 1, 2);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(5, -3, 3, rng), v = RandomVector(5, -1, 1, rng);
    const double h = 1e-6;
    const Eigen::MatrixXd numeric = (metric.W(x + h * v) - metric.W(x - h * v)) / (2 * h);
    EXPECT_TRUE(JacobiansAgree(metric.WDirectional(x, v), numeric, 1e-6));
    auto q = [&](const Eigen::VectorXd& p) {
      return Eigen::VectorXd::Constant(1, v.dot(metric.W(p) * v));
    };
    EXPECT_TRUE(JacobiansAgree(metric.QuadraticFormGradient(x, v).transpose(),
                               NumericJacobian(q, x), 1e-6));
  }
}

TEST(PlanarMetric, RotationInvariantWithConstantEigenvalues) {
  Rng rng(2);
  const Eigen::MatrixXd p = RandomSpd(5, rng);
  const PlanarRotationMetric metric(p, 0, 1, 2);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(5);
  EXPECT_TRUE(CompareMatrices(metric.W(x), p, 1e-15));
  const Eigen::VectorXd e0 = metric.MEigenvalues(x);
  for (double theta : {-3.0, -1.0, 0.5, 2.5}) {
    x[2] = theta;
    x[0] = rng.Uniform(-4, 4);  // W does not depend on the position
    const Eigen::MatrixXd t = metric.T(theta);
    EXPECT_TRUE(CompareMatrices(t.transpose() * t, Eigen::MatrixXd::Identity(5, 5), 1e-15));
    EXPECT_TRUE(CompareMatrices(metric.W(x), t * p * t.transpose(), 1e-14));
    EXPECT_TRUE(CompareMatrices(metric.MEigenvalues(x), e0, 1e-12));
    // S = T^T dT/dtheta.
    const double h = 1e-6;
    EXPECT_TRUE(JacobiansAgree(
        t.transpose() * (metric.T(theta + h) - metric.T(theta - h)) / (2 * h), metric.S(), 1e-8));
  }
  EXPECT_EQ(metric.input_indices(), std::vector<int>{2});
  EXPECT_FALSE(metric.is_constant());
}

TEST(PlanarMetric, RefusesBadInput) {
  Rng rng(3);
  const Eigen::MatrixXd p = RandomSpd(5, rng);
  EXPECT_THROW(PlanarRotationMetric(p, 0, 0, 2), InputError);
  EXPECT_THROW(PlanarRotationMetric(p, 0, 1, 5), InputError);
  EXPECT_THROW(PlanarRotationMetric(p, -1, 1, 2), InputError);
  EXPECT_THROW(PlanarRotationMetric(-p, 0, 1, 2), InputError);
  Eigen::MatrixXd asym = p;
  asym(0, 1) += 0.1;
  EXPECT_THROW(PlanarRotationMetric(asym, 0, 1, 2), InputError);
  Eigen::MatrixXd nan = p;
  nan(3, 3) = std::nan("");
  EXPECT_THROW(PlanarRotationMetric(nan, 0, 1, 2), InputError);
  EXPECT_THROW(PlanarRotationMetric(Eigen::MatrixXd::Identity(2, 2), 0, 1, 1), InputError);
}

TEST(PlanarMetric, BundleRoundTripIsExact) {
  Rng rng(4);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 8, 5}, {Activation::kSoftplus, Activation::kIdentity}, rng), g);
  const NetworkDisturbanceBound w(
      RandomMlp({7, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng), 5, 2);
  const PlanarRotationMetric metric(RandomSpd(5, rng), 0, 1, 2);
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("safed_planar_bundle_" + std::to_string(::getpid())))
                              .string();
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  testing::WriteModelBundle(dir, "jackal", dyn, w, metric, 0.15, nlohmann::json::object(),
                            DType::kF64);
  const ModelBundle b = LoadModelBundle(dir);
  EXPECT_EQ(b.metric->kind(), "planar_rotation");
  EXPECT_TRUE(b.orthogonality_by_construction);
  const Eigen::VectorXd x = RandomVector(5, -2, 2, rng);
  EXPECT_EQ(b.metric->W(x), metric.W(x));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace safed
