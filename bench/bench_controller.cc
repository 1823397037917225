// Controller step time: one CcmController::Compute = the geodesic (Chebyshev degree
// 5, 11 Clenshaw-Curtis nodes, warm-started from the previous step) plus the min-norm
// feedback, along a pair (x*, x) drifting at 100 Hz. Models:
//   - jackal, the shipped bundle (models/jackal: f 5 -> 128-256-128 -> 5 and the
//     rotation-invariant metric of models/planar_metric.h), and its f with a Cholesky network
//     metric 3 -> 64-64 -> 5 / 10 (random weights);
//   - jackal-shaped with the paper's network sizes (f as above; W diag and off-diagonal nets
//     3 -> 256-512-256 -> 5 / 10, ReLU) and random weights: the quasi-Newton default, and
//     a coarser curve (degree 3 on 5 nodes), no solver iterations at all (the better of the
//     straight line and the warm start: the cheapest sound upper bound), and Ipopt (the former
//     solver, tolerance 1e-7, up to 40 iterations) for comparison;
//   - quad10d: the known nominal model with a constant metric (the straight line, no solver),
//     and with a network metric of the paper's jackal sizes on (vx, vy, vz) (3 -> 256-512-256
//     -> 10 / 45), random weights.
// Prints the median and 99th percentile over the steps, the mean solver iterations, the
// geodesic fallbacks, and the mean ratio of the energy to the straight line's. One thread.
// Run from the repository root: build/bench/bench_controller [steps] [jackal_bundle_dir]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "common/rng.h"
#include "controller/ccm_controller.h"
#include "models/bundle.h"
#include "models/components.h"

namespace {

using safed::Activation;

safed::Mlp Net(std::vector<int> sizes, Activation hidden, Activation out, safed::Rng& rng) {
  std::vector<safed::DenseLayer> layers;
  for (std::size_t k = 0; k + 1 < sizes.size(); ++k) {
    safed::DenseLayer l;
    const double b = 1.0 / std::sqrt(static_cast<double>(sizes[k]));
    l.weight =
        Eigen::MatrixXd::NullaryExpr(sizes[k + 1], sizes[k], [&]() { return rng.Uniform(-b, b); });
    l.bias = Eigen::VectorXd::NullaryExpr(sizes[k + 1], [&]() { return rng.Uniform(-b, b); });
    l.activation = k + 2 == sizes.size() ? out : hidden;
    layers.push_back(std::move(l));
  }
  return safed::Mlp(std::move(layers));
}

// Nominal and actual state at step k (100 Hz).
using Pair = std::function<void(int k, Eigen::VectorXd* x_star, Eigen::VectorXd* x)>;

void Run(const char* name, const safed::Dynamics& dyn, const safed::Metric& metric, double lambda,
         const safed::CcmControllerOptions& options, int steps, const Pair& pair) {
  safed::CcmController controller(dyn, metric, lambda, options);
  const Eigen::VectorXd u_star = Eigen::VectorXd::Constant(dyn.input_dim(), 0.1);
  std::vector<double> us;
  int fallbacks = 0;
  long iterations = 0;
  double ratio = 0.0;
  Eigen::VectorXd xs, x;
  for (int k = 0; k < steps; ++k) {
    pair(k, &xs, &x);
    const auto t0 = std::chrono::steady_clock::now();
    const safed::ControlStep step = controller.Compute(xs, u_star, x);
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    if (!step.u.allFinite()) std::abort();
    fallbacks += step.geodesic_status == safed::GeodesicStatus::kFallback;
    iterations += step.geodesic_iterations;
    const double line = controller.last_geodesic().straight_line_energy;
    ratio += line > 0 ? step.energy / line : 1.0;
    if (std::getenv("SAFED_BENCH_TRACE")) {
      std::printf("  step %d  %.1f us  iterations %d  %s\n", k, us.back(), step.geodesic_iterations,
                  controller.last_geodesic().message.c_str());
    }
  }
  std::sort(us.begin(), us.end());
  const double median = us[us.size() / 2],
               p99 = us[static_cast<std::size_t>(0.99 * (us.size() - 1))];
  std::printf(
      "%-52s median %8.1f us  p99 %8.1f us  iterations %4.1f  fallbacks %d  E/E_line %.4f\n", name,
      median, p99, static_cast<double>(iterations) / steps, fallbacks, ratio / steps);
}

}  // namespace

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 300;
  const std::string jackal_dir = argc > 2 ? argv[2] : "models/jackal";
  std::printf("controller step (geodesic + feedback), %d steps at 100 Hz\n", steps);
  safed::Rng rng(1);
  safed::CcmControllerOptions quasi_newton;
  safed::CcmControllerOptions ipopt;
  ipopt.geodesic.method = safed::GeodesicMethod::kIpopt;
  ipopt.geodesic.tolerance = 1e-7;
  ipopt.geodesic.max_iterations = 40;

  // The jackal pair: x* drives along px at 1 m/s, x is off by ~0.05-0.1 with a turning heading.
  const Pair jackal = [](int k, Eigen::VectorXd* xs, Eigen::VectorXd* x) {
    xs->resize(5);
    *xs << -3.0 + 0.01 * k, 0.2 * std::sin(0.01 * k), 0.1 * std::cos(0.01 * k), 0.8, 0.1;
    *x = *xs + Eigen::VectorXd::Constant(5, 0.05);
    (*x)[2] += 0.05 * std::sin(0.1 * k);
    (*x)[1] += 0.03 * std::cos(0.07 * k);
  };
  {
    const safed::ModelBundle bundle = safed::LoadModelBundle(jackal_dir);
    const std::string name = "jackal, shipped bundle (" + bundle.metric->kind() + " metric)";
    Run(name.c_str(), *bundle.dynamics, *bundle.metric, bundle.lambda, quasi_newton, steps, jackal);
    // The shipped f with a Cholesky network metric of the size the bundle first had
    // (3 -> 64-64 -> 5 / 10), random weights.
    const safed::CholeskyNetworkMetric metric(
        Net({3, 64, 64, 5}, Activation::kReLU, Activation::kSoftplus, rng),
        Net({3, 64, 64, 10}, Activation::kReLU, Activation::kIdentity, rng), {0, 1, 2}, 5, 0.1);
    Run("jackal, shipped f, W nets 64-64", *bundle.dynamics, metric, 0.33, quasi_newton, steps,
        jackal);
  }
  {
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
    g.bottomRows(2).setIdentity();
    const safed::NetworkConstantGDynamics dyn(
        Net({5, 128, 256, 128, 5}, Activation::kReLU, Activation::kIdentity, rng), g);
    const safed::CholeskyNetworkMetric metric(
        Net({3, 256, 512, 256, 5}, Activation::kReLU, Activation::kSoftplus, rng),
        Net({3, 256, 512, 256, 10}, Activation::kReLU, Activation::kIdentity, rng), {0, 1, 2}, 5,
        0.1);
    Run("jackal-shaped, paper sizes (W nets 256-512-256)", dyn, metric, 0.33, quasi_newton, steps,
        jackal);
    safed::CcmControllerOptions coarse = quasi_newton;
    coarse.geodesic.degree = 3;
    coarse.geodesic.num_nodes = 5;
    Run("  same, degree 3 on 5 nodes", dyn, metric, 0.33, coarse, steps, jackal);
    safed::CcmControllerOptions no_iterations = quasi_newton;
    no_iterations.geodesic.max_iterations = 0;
    Run("  same, no iterations (best of line, warm start)", dyn, metric, 0.33, no_iterations, steps,
        jackal);
    Run("  same, Ipopt (tol 1e-7, <= 40 iterations)", dyn, metric, 0.33, ipopt,
        std::min(steps, 100), jackal);
  }
  const Pair quad = [](int k, Eigen::VectorXd* xs, Eigen::VectorXd* x) {
    xs->setZero(10);
    (*xs)[0] = 0.01 * k;
    (*xs)[3] = 1.0;
    (*xs)[6] = 9.81;
    *x = *xs + Eigen::VectorXd::Constant(10, 0.05);
    (*x)[4] += 0.05 * std::sin(0.1 * k);
    (*x)[5] += 0.03 * std::cos(0.07 * k);
  };
  const safed::Quad10dNominalDynamics quad10d;
  {
    const safed::ConstantMetric metric(Eigen::MatrixXd::Identity(10, 10) * 2.0);
    Run("quad10d, constant metric (straight line)", quad10d, metric, 1.29, quasi_newton, steps,
        quad);
  }
  {
    const safed::CholeskyNetworkMetric metric(
        Net({3, 256, 512, 256, 10}, Activation::kReLU, Activation::kSoftplus, rng),
        Net({3, 256, 512, 256, 45}, Activation::kReLU, Activation::kIdentity, rng), {3, 4, 5}, 10,
        0.1);
    Run("quad10d, network metric on v (256-512-256)", quad10d, metric, 1.29, quasi_newton, steps,
        quad);
  }
  return 0;
}
