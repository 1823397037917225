// Paper Figure 1 on toy1d (docs/systems.md "toy1d"): data from the true system, a
// learned model, the verified band hhat +- (w + phi) inside D, and the pairwise slopes of the
// model error that make the Lipschitz constant unbounded.
//
// There is no toy1d bundle and this module has no libtorch, so the model is fitted here, in
// closed form, and says so in its outputs:
//   - hhat(x, u) = sum_j a_j relu(x - k_j) + a_0 + beta u, a linear spline in x on
//     `num_knots` knots k_j spread evenly over the data domain (the first at its lower end, so
//     the first feature is x - k_0 there): a one-hidden-layer ReLU network with fixed first
//     layer, output layer and beta by least squares (Eigen column-pivoting QR) on the training
//     rows;
//   - w(x) = c_0 + c_1 |x| (affine in |x|, c_1 >= 0): least squares of the absolute training
//     residuals on (1, |x|), then c_0 raised until w covers `w_coverage` of the training
//     residuals (the hinge's role: exceedances of w must be common for phi's batch maxima).
// D = the data domain x U (uniform data covers it). phi: the psi-confidence EVT bound
// (verify/evt/endpoint_bound.h UpperBoundOfMaximum, the certifier's method) of
// Z = |xdot - hhat| - w over the validation rows in D, in `phi_batches` batches, with the
// certifier's bootstrap goodness-of-fit p-value reported (p >= 0.05 to certify). The
// Lipschitz baseline: slopes |e_i - e_j| / (|x_i - x_j| + |u_i - u_j|) of the model error
// e = xdot - hhat over `lipschitz_pairs` validation pairs (half at random, half a row and its
// nearest row among 32 on each side in x order, so the distances span the data's spacing),
// batch maxima of 100 (pairs shuffled by construction: alternating kinds), GEV fit: xi > 0
// (no finite end point) is the figure's point.
// Outputs in OUT: train.csv, validation.csv (with manifests), results.json (format
// "safed-toy1d-figure/1"), report.html (inline SVG). Seeds: StreamSeed(seed, stream, 0) for
// the training ('train'), validation ('valid') and pair ('pairs') draws, recorded.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace safed::experiment {

struct Toy1dFigureOptions {
  std::uint64_t seed = 1;
  std::int64_t training_rows = 2000;
  std::int64_t validation_rows = 2000;
  int num_knots = 12;
  double w_coverage = 0.95;
  double confidence = 0.99;              // psi
  int phi_batches = 50;                  // N_s for phi (N_b = floor(rows / N_s))
  std::int64_t lipschitz_pairs = 20000;  // batches of 100
  int figure_points = 1500;              // data points and slopes drawn
  bool progress = true;
  bool IsValid(std::string* error) const;
};

struct Toy1dFigureSummary {
  nlohmann::json results;
  std::string results_path, report_path;
  std::string BriefReport() const;
};

// Throws InputError for invalid options or an unwritable folder.
Toy1dFigureSummary RunToy1dFigure(const std::string& out_dir, const Toy1dFigureOptions& options);

}  // namespace safed::experiment
