// The bounded-gain design's trade-off on a trained bundle (docs/tracking.md, "Synthesis"):
// for each turn-rate range |omega| <= Omega of the trusted box and each position target, the
// SDP's steady extents (position, v, omega, the two feedback inputs) and the room they leave
// the nominal inside D_x and D_u. Uses the bundle's f and w; the design disturbance is the
// median of w over positions uniform on D_x plus design_phi.
//
// Usage: gain_design_tradeoff BUNDLE_DIR [design_phi [target_fraction [w0,..,w4 [Omegas
//        [position_targets]]]]]
// target_fraction: the v, omega and input targets as that fraction of their D half-widths
// (default 0.5); w replaces the design disturbance ("-" keeps it); Omegas and position targets
// are comma lists (default 0.6,1.25 and 0.4,1.0).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/rng.h"
#include "learn/learn.h"
#include "models/bundle.h"

namespace {

using safed::learn::BoundedGainOptions;
using safed::learn::BoundedGainResult;

std::vector<double> ParseList(std::string list) {
  std::vector<double> out;
  while (!list.empty()) {
    const std::size_t comma = list.find(',');
    out.push_back(std::stod(list.substr(0, comma)));
    list = comma == std::string::npos ? "" : list.substr(comma + 1);
  }
  return out;
}

Eigen::VectorXd MedianW(const safed::ModelBundle& b, const safed::Box& dx, double phi) {
  safed::Rng rng(5);
  const int count = 4001;
  std::vector<std::vector<double>> per(b.nx);
  for (int i = 0; i < count; ++i) {
    const Eigen::VectorXd w = b.disturbance->Evaluate(dx.Sample(rng), Eigen::VectorXd::Zero(b.nu));
    for (int k = 0; k < b.nx; ++k) per[k].push_back(w[k]);
  }
  Eigen::VectorXd out(b.nx);
  for (int k = 0; k < b.nx; ++k) {
    std::nth_element(per[k].begin(), per[k].begin() + count / 2, per[k].end());
    out[k] = per[k][count / 2] + phi;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s BUNDLE_DIR [design_phi]\n", argv[0]);
    return 2;
  }
  const safed::ModelBundle b = safed::LoadModelBundle(argv[1]);
  const double phi = argc > 2 ? std::stod(argv[2]) : 0.003;
  safed::Box data;
  data.lower = (Eigen::VectorXd(5) << -4.2, -3.1, -M_PI, 0.3, -1.25).finished();
  data.upper = (Eigen::VectorXd(5) << 3.2, 3.1, M_PI, 1.2, 1.25).finished();
  Eigen::VectorXd w = MedianW(b, data, phi);
  const double fraction = argc > 3 ? std::stod(argv[3]) : 0.5;
  if (argc > 4 && std::string(argv[4]) != "-") {
    const std::vector<double> given = ParseList(argv[4]);
    if (given.size() != 5) {
      std::fprintf(stderr, "w needs 5 values, got %zu\n", given.size());
      return 2;
    }
    for (int k = 0; k < 5; ++k) w[k] = given[k];
  }
  const std::vector<double> omegas = ParseList(argc > 5 ? argv[5] : "0.6,1.25");
  const std::vector<double> pos_targets = ParseList(argc > 6 ? argv[6] : "0.4,1.0");
  std::printf("design disturbance (median w + %g): %g %g %g %g %g\n", phi, w[0], w[1], w[2], w[3],
              w[4]);
  std::printf("%6s %6s %6s | %7s %7s %7s %7s %7s | %8s %8s %8s %8s | %6s\n", "Omega", "pos_t",
              "lambda", "pos", "v", "omega", "a", "alpha", "v*room", "w*room", "a*room", "al*room",
              "ratio");
  for (double omega : omegas) {
    for (double pos_target : pos_targets) {
      safed::Box dx = data;
      dx.lower[4] = -omega;
      dx.upper[4] = omega;
      BoundedGainOptions o;
      o.disturbance = w;
      // Targets: the position as given; v, omega and the inputs half of their D half-widths.
      o.groups = {{"position", {0, 1}, pos_target},
                  {"v", {3}, fraction * 0.45},
                  {"omega", {4}, fraction * omega}};
      o.input_targets = (Eigen::VectorXd(2) << fraction * 0.6, fraction * 0.8).finished();
      o.sdp.lambda_lo = 0.03;
      o.sdp.lambda_hi = 1.0;
      o.sdp.lambda_grid = 8;
      o.sdp.refine_iterations = 6;
      o.check_points = 2000;
      o.rounds = 4;
      const BoundedGainResult r = safed::learn::TrainBoundedGainCcm(*b.dynamics, dx, o);
      if (!r.metric) {
        std::printf("%6.2f %6.2f infeasible\n", omega, pos_target);
        continue;
      }
      const auto& e = r.sdp.evaluation;
      const double v = e.group_extents[1], om = e.group_extents[2];
      const double a = e.input_extents[0], al = e.input_extents[1];
      std::printf(
          "%6.2f %6.2f %6.3f | %7.3f %7.3f %7.3f %7.3f %7.3f | %8.3f %8.3f %8.3f %8.3f | %6.2f\n",
          omega, pos_target, r.lambda, e.group_extents[0], v, om, a, al, 0.45 - v, omega - om,
          0.6 - a, 0.8 - al, e.max_ratio);
      std::fflush(stdout);
    }
  }
  return 0;
}
