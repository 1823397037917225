// A robot's log to a dataset (docs/data.md): the log is a time series of (t, x, u), one row per
// sample at a uniform period; the dataset safed certifies on is a table of approximately
// independent (x, u, xdot) rows. FromLog estimates xdot by a Savitzky-Golay derivative (the
// least-squares polynomial of degree `order` over a centred window of `window` samples,
// differentiated at its centre; wrapped angles are unwrapped inside the window) and keeps one
// centre in `every`, so that with every >= window no two kept rows share a log sample (their
// differentiation errors come from disjoint data).
//
// The log CSV's header holds t, each of the system's states and inputs by name, optionally
// `segment` (a non-negative integer naming separate recordings, each contiguous), and nothing
// else. Within a segment t increases by the same period (to 1e-6 of it) at every row.
//
// The dependence check (the EVT bounds assume independent rows): each kept row's noise proxy is
// the largest, over states, of its window's polynomial-fit residual RMS divided by that state's
// median, computed from the window's samples alone. Its extremal index (Ferro-Segers intervals
// estimator over the exceedances of its 0.95 quantile; 1 for independent rows, below 1 when
// large values cluster, as where a robot dwells in a noisy region) and its lag-1
// autocorrelation (beside the independent band 1.96 / sqrt(pairs)) go into the manifest.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "datasets/generate.h"
#include "system/description.h"

namespace safed {

struct FromLogOptions {
  int window = 11;  // samples, odd, >= 3
  int order = 2;    // polynomial degree, 1 <= order < window
  int every = 11;   // keep one centre in this many, >= window
  // Ceres-style validation: false and a message naming the offending option.
  bool IsValid(std::string* error) const;
};

struct FromLogSummary {
  std::int64_t log_rows = 0, segments = 0, kept_rows = 0;
  double sample_period_s = 0.0;
  double extremal_index = 1.0, threshold = 0.0;
  std::int64_t exceedances = 0;
  double lag1_autocorrelation = 0.0;
  double band_95 = 0.0;  // 1.96 / sqrt(kept pairs)
};

// The Savitzky-Golay weights c_k (k = -h..h, window = 2h + 1) with xdot(t_i) ~ sum_k c_k
// y_(i+k) / period: exact for polynomials of degree <= order.
Eigen::VectorXd SavitzkyGolayDerivativeWeights(int window, int order);
// I - H, H the window's hat matrix: the fit residuals y - p(k) of the samples y.
Eigen::MatrixXd SavitzkyGolayResidualMap(int window, int order);

// Reads the log at `path` against the system and returns the dataset (CSV text with traj = the
// segment's index in order of appearance and t its time, and its manifest). Throws InputError
// naming the file, row and column of any fault, or the option.
GeneratedDataset DatasetFromLog(const std::string& path, const SystemDescription& system,
                                const FromLogOptions& options, FromLogSummary* summary);

}  // namespace safed
