// Helpers for the model-runtime tests: random networks and finite-difference checks.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <vector>

#include <filesystem>
#include "common/rng.h"

#include "models/bundle.h"
#include "models/mlp.h"
#include "tests/system_test_util.h"

namespace safed::testing {

// A random MLP with the given layer widths (sizes[0] = input) and activations (one per layer),
// weights uniform in +-1/sqrt(fan_in) like PyTorch's default initialisation.
inline Mlp RandomMlp(const std::vector<int>& sizes, const std::vector<Activation>& acts, Rng& rng) {
  std::vector<DenseLayer> layers;
  for (std::size_t k = 0; k + 1 < sizes.size(); ++k) {
    DenseLayer l;
    const double bound = 1.0 / std::sqrt(static_cast<double>(sizes[k]));
    l.weight = Eigen::MatrixXd::NullaryExpr(sizes[k + 1], sizes[k],
                                            [&]() { return rng.Uniform(-bound, bound); });
    l.bias =
        Eigen::VectorXd::NullaryExpr(sizes[k + 1], [&]() { return rng.Uniform(-bound, bound); });
    l.activation = acts[k];
    layers.push_back(std::move(l));
  }
  return Mlp(std::move(layers));
}

inline Eigen::VectorXd RandomVector(int n, double lo, double hi, Rng& rng) {
  return Eigen::VectorXd::NullaryExpr(n, [&]() { return rng.Uniform(lo, hi); });
}

// Central finite-difference Jacobian of f at x (step h per coordinate).
inline Eigen::MatrixXd NumericJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    double h = 1e-6) {
  const Eigen::VectorXd y = f(x);
  Eigen::MatrixXd jac(y.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    jac.col(i) = (f(xp) - f(xm)) / (2 * h);
  }
  return jac;
}

// Gradient-checker style comparison (Ceres gradient_checker.h): the worst entry's error
// relative to max(1, |analytic|) must not exceed `tol`; reports the worst entry.
inline ::testing::AssertionResult JacobiansAgree(const Eigen::MatrixXd& analytic,
                                                 const Eigen::MatrixXd& numeric, double tol) {
  if (analytic.rows() != numeric.rows() || analytic.cols() != numeric.cols()) {
    return ::testing::AssertionFailure() << "shape mismatch";
  }
  double worst = 0;
  Eigen::Index wi = 0, wj = 0;
  for (Eigen::Index i = 0; i < analytic.rows(); ++i) {
    for (Eigen::Index j = 0; j < analytic.cols(); ++j) {
      const double err =
          std::abs(analytic(i, j) - numeric(i, j)) / std::max(1.0, std::abs(analytic(i, j)));
      if (!(err <= worst)) {
        worst = err;
        wi = i;
        wj = j;
      }
    }
  }
  if (worst <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "worst entry (" << wi << "," << wj << "): analytic " << analytic(wi, wj) << " numeric "
         << numeric(wi, wj) << " relative error " << worst << " > " << tol;
}

// An empty folder under the test temp dir.
inline std::string FreshDir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/safed_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// A jackal-shaped bundle (n = 5, m = 2) with small random networks: f with g = [0; I],
// w >= 0, a Cholesky metric of the given states.
inline Eigen::MatrixXd JackalG() {
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
  g.bottomRows(2).setIdentity();
  return g;
}

inline void WriteJackalLike(const std::string& dir, Rng& rng,
                            std::vector<int> metric_indices = {0, 1, 2},
                            Eigen::MatrixXd g = JackalG()) {
  const NetworkConstantGDynamics dyn(
      RandomMlp({5, 16, 5}, {Activation::kReLU, Activation::kIdentity}, rng), g);
  const NetworkDisturbanceBound w(
      RandomMlp({7, 8, 5}, {Activation::kReLU, Activation::kSoftplus}, rng), 5, 2);
  const int s = static_cast<int>(metric_indices.size());
  const CholeskyNetworkMetric metric(
      RandomMlp({s, 8, 5}, {Activation::kTanh, Activation::kSoftplus}, rng),
      RandomMlp({s, 8, 10}, {Activation::kTanh, Activation::kIdentity}, rng), metric_indices, 5,
      0.05);
  testing::WriteModelBundle(dir, "jackal", dyn, w, metric, 0.3277, {{"seed", 7}});
}

}  // namespace safed::testing
