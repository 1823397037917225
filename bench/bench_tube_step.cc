// What the disturbance term bounded over the tube's set costs the planner (docs/tracking.md,
// "The disturbance term over the tube"), per grid step of an edge, against the rest of that
// step: one RK4 step of the shipped jackal's learned f (5 -> 128-256-128 -> 5, what the planner
// propagates) and the min-norm route's term at the nominal point. The bounded-gain step
// (TubeStepOverSet) runs interval bound propagation of a jackal-sized w on (px, py)
// (2 -> 128 -> 5, softplus, the calibration's ReLU scale layer) under a rotation-invariant
// metric, once per bootstrap iteration. Every figure is the median of 21 repetitions of
// 2,000 calls, one thread.
// Run from the repository root: build/bench/bench_tube_step [jackal_bundle_dir]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "common/rng.h"
#include "controller/tube.h"
#include "controller/tube_shape.h"
#include "models/bundle.h"
#include "models/gain.h"
#include "models/planar_metric.h"
#include "planner/propagate.h"

namespace {

double MedianMicroseconds(const std::function<void()>& f) {
  std::vector<double> us;
  for (int rep = 0; rep < 21; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < 2000; ++i) f();
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
        2000.0);
  }
  std::sort(us.begin(), us.end());
  return us[us.size() / 2];
}

safed::Mlp JackalSizedW(safed::Rng& rng) {
  std::vector<safed::DenseLayer> layers(3);
  const int sizes[] = {2, 128, 5};
  for (int k = 0; k < 2; ++k) {
    const double b = 1.0 / std::sqrt(static_cast<double>(sizes[k]));
    layers[k].weight =
        Eigen::MatrixXd::NullaryExpr(sizes[k + 1], sizes[k], [&]() { return rng.Uniform(-b, b); });
    layers[k].bias =
        Eigen::VectorXd::NullaryExpr(sizes[k + 1], [&]() { return rng.Uniform(-b, b); });
    layers[k].activation = safed::Activation::kSoftplus;
  }
  layers[2].weight = Eigen::MatrixXd::Identity(5, 5) * 0.03;  // w about 0.02, as trained
  layers[2].bias = Eigen::VectorXd::Zero(5);
  layers[2].activation = safed::Activation::kReLU;
  return safed::Mlp(std::move(layers));
}

}  // namespace

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "models/jackal";
  const safed::ModelBundle bundle = safed::LoadModelBundle(dir);
  safed::Rng rng(3);
  const safed::NetworkDisturbanceBound w(JackalSizedW(rng), 5, 2, {0, 1});
  const std::optional<safed::PlanarFrame> frame = bundle.metric->planar_frame();
  if (!frame) {
    std::fprintf(stderr, "bench_tube_step: %s has no rotation-invariant metric\n", dir.c_str());
    return 2;
  }
  const safed::PlanarRotationMetric metric(frame->p, frame->px, frame->py, frame->angle);
  const safed::LinearFeedbackGain gain(
      Eigen::MatrixXd::NullaryExpr(2, 5, [&]() { return rng.Uniform(-1, 1); }), metric);
  safed::TubeConstants c;
  c.lambda = 0.15;
  c.phi = 0.003;
  c.lambda_min_m = metric.MEigenvalues(Eigen::VectorXd::Zero(5))[0];
  c.projections = safed::ExactTubeProjections(metric, gain, {0, 1});
  const Eigen::VectorXd x0 = (Eigen::VectorXd(5) << 1.0, 0.5, 0.3, 0.8, 0.1).finished();
  const Eigen::VectorXd u = (Eigen::VectorXd(2) << 0.05, -0.02).finished();
  const double h = 0.15;  // the jackal scenario's dt_s / substeps_per_edge
  const Eigen::VectorXd x1 = safed::planner::Rk4Step(*bundle.dynamics, x0, u, h);
  const Eigen::VectorXd bow = Eigen::VectorXd::Constant(5, 1e-4);
  double sink = 0.0;
  const double rk4 =
      MedianMicroseconds([&]() { sink += safed::planner::Rk4Step(*bundle.dynamics, x0, u, h)[0]; });
  const double term =
      MedianMicroseconds([&]() { sink += safed::TubeDisturbanceTerm(metric, w, x0, u, c.phi); });
  int iterations = 0;
  const double step = MedianMicroseconds([&]() {
    const safed::TubeStepResult r = safed::TubeStepOverSet(metric, w, c, x0, x1, bow, u, 0.1, h);
    sink += r.eta_end;
    iterations = r.iterations;
  });
  std::printf("per grid step of an edge (median of 21 x 2000 calls, one thread)\n");
  std::printf("  RK4 step of the jackal's f                    %8.2f us\n", rk4);
  std::printf("  min-norm route: term at the nominal point     %8.2f us\n", term);
  std::printf("  bounded-gain route: TubeStepOverSet (%d it.)   %8.2f us\n", iterations, step);
  std::printf("  added per step / (RK4 + min-norm term)        %8.1f %%\n",
              100.0 * (step - term) / (rk4 + term));
  return sink == 12345.678 ? 1 : 0;
}
