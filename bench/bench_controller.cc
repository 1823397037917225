// Controller step time (issue 7): geodesic (Chebyshev degree 5, 11 nodes, Ipopt with a warm
// start from the previous step) plus the min-norm feedback, along a drifting pair (x*, x), for
// a jackal-shaped model with the paper's network sizes (f: 5 -> 128-256-128 -> 5 ReLU; W from
// (px, py, theta): diag and off-diagonal nets 3 -> 256-512-256 -> 5 / 10) with random weights,
// and for a 10-state model with a constant metric (quad10d-shaped: the straight line, no
// solver). Prints the median and 99th percentile over the steps. One thread.
// Run: scripts/build bench_controller && build/bench/bench_controller [steps]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "common/rng.h"
#include "controller/feedback.h"
#include "controller/geodesic.h"
#include "models/components.h"

namespace {

using safed::Activation;

safed::Mlp Net(std::vector<int> sizes, Activation hidden, Activation out, safed::Rng& rng) {
  std::vector<safed::DenseLayer> layers;
  for (std::size_t k = 0; k + 1 < sizes.size(); ++k) {
    safed::DenseLayer l;
    const double b = 1.0 / std::sqrt(static_cast<double>(sizes[k]));
    l.weight = Eigen::MatrixXd::NullaryExpr(sizes[k + 1], sizes[k], [&]() { return rng.Uniform(-b, b); });
    l.bias = Eigen::VectorXd::NullaryExpr(sizes[k + 1], [&]() { return rng.Uniform(-b, b); });
    l.activation = k + 2 == sizes.size() ? out : hidden;
    layers.push_back(std::move(l));
  }
  return safed::Mlp(std::move(layers));
}

void Report(const char* name, std::vector<double> us, int fallbacks) {
  std::sort(us.begin(), us.end());
  const double median = us[us.size() / 2], p99 = us[static_cast<std::size_t>(0.99 * (us.size() - 1))];
  std::printf("%-40s steps %zu  median %8.1f us  p99 %8.1f us  fallbacks %d\n", name, us.size(), median, p99,
              fallbacks);
}

template <typename Step>
std::vector<double> Time(int steps, Step step) {
  std::vector<double> us;
  for (int k = 0; k < steps; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    step(k);
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  return us;
}

}  // namespace

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 300;
  safed::Rng rng(1);
  {
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
    g.bottomRows(2).setIdentity();
    const safed::NetworkConstantGDynamics dyn(Net({5, 128, 256, 128, 5}, Activation::kReLU, Activation::kIdentity, rng), g);
    const safed::CholeskyNetworkMetric metric(Net({3, 256, 512, 256, 5}, Activation::kReLU, Activation::kSoftplus, rng),
                                              Net({3, 256, 512, 256, 10}, Activation::kReLU, Activation::kIdentity, rng),
                                              {0, 1, 2}, 5, 0.1);
    const safed::GeodesicSolver solver(metric);
    Eigen::VectorXd xs(5), x(5);
    xs << 0, 0, 0, 0.8, 0;
    x = xs + Eigen::VectorXd::Constant(5, 0.05);
    const Eigen::VectorXd u = Eigen::Vector2d(0.1, -0.1);
    safed::Geodesic last;
    int fallbacks = 0;
    long iterations = 0;
    const std::vector<double> us = Time(steps, [&](int k) {
      xs[0] += 0.01;  // the pair drifts along a plan at 100 Hz
      x[0] += 0.01;
      x[2] = 0.05 * std::sin(0.1 * k);
      last = solver.Solve(xs, x, k > 0 ? &last : nullptr);
      fallbacks += last.status == safed::GeodesicStatus::kFallback;
      iterations += last.iterations;
      const safed::FeedbackResult fb = safed::MinNormFeedback(dyn, metric, last, xs, u, x, 0.33);
      if (!fb.u_fb.allFinite()) std::abort();
    });
    Report("jackal-shaped (network metric, Ipopt)", us, fallbacks);
    std::printf("  mean Ipopt iterations per step %.1f\n", static_cast<double>(iterations) / steps);
  }
  {
    const safed::ConstantMetric metric(Eigen::MatrixXd::Identity(10, 10) * 2.0);
    Eigen::MatrixXd a = Eigen::MatrixXd::NullaryExpr(10, 10, [&]() { return rng.Uniform(-1, 1); });
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(10, 4);
    b.bottomRows(4).setIdentity();
    const safed::LinearDynamics dyn(a, b, Eigen::VectorXd());
    const safed::GeodesicSolver solver(metric);
    Eigen::VectorXd xs = Eigen::VectorXd::Zero(10), x = Eigen::VectorXd::Constant(10, 0.05);
    const std::vector<double> us = Time(steps, [&](int) {
      const safed::Geodesic g = solver.Solve(xs, x);
      const safed::FeedbackResult fb = safed::MinNormFeedback(dyn, metric, g, xs, Eigen::VectorXd::Zero(4), x, 1.0);
      if (!fb.u_fb.allFinite()) std::abort();
    });
    Report("10-state constant metric (straight line)", us, 0);
  }
  return 0;
}
