#include "datasets/from_log.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "common/csv.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/dataset.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

double WrapPi(double a) { return a - 2.0 * kPi * std::floor((a + kPi) / (2.0 * kPi)); }

// The log's columns: t, then the states and inputs in the description's order, then segment
// (-1 when absent). Throws naming the first unknown, repeated or missing column.
std::vector<int> LogColumns(const std::vector<std::string>& header, const SystemDescription& d,
                            const std::string& path) {
  std::vector<std::string> wanted = {"t"};
  for (const auto& n : d.state_names()) wanted.push_back(n);
  for (const auto& n : d.input_names()) wanted.push_back(n);
  const auto unknown = [&](const std::string& name) {
    return "column '" + name + "' is not t, segment or a state or input of '" + d.name + "'";
  };
  return MatchColumns(header, wanted, {"segment"}, unknown, "of the log", path);
}

struct Segment {
  std::int64_t first = 0, rows = 0;  // table rows [first, first + rows)
};

// Splits the table into contiguous segments and checks the uniform period; returns the period.
double SplitSegments(const CsvTable& table, int t_col, int seg_col, const std::string& path,
                     std::vector<Segment>* segments) {
  std::vector<double> seen;
  for (std::size_t r = 0; r < table.num_rows; ++r) {
    const double s = seg_col >= 0 ? table.at(r, seg_col) : 0.0;
    const std::string where = path + ":" + std::to_string(r + 2);
    if (s < 0 || s != std::floor(s)) {
      throw InputError("segment must be a non-negative integer, got " + FormatDouble(s), where);
    }
    if (segments->empty() || s != seen.back()) {
      if (std::find(seen.begin(), seen.end(), s) != seen.end()) {
        throw InputError(
            "segment " + FormatDouble(s) + " resumes after another: segments must be contiguous",
            where);
      }
      seen.push_back(s);
      segments->push_back({static_cast<std::int64_t>(r), 0});
    }
    ++segments->back().rows;
  }
  const auto first = std::find_if(segments->begin(), segments->end(),
                                  [](const Segment& s) { return s.rows >= 2; });
  if (first == segments->end()) throw InputError("no segment of the log has 2 rows", path);
  const double period = table.at(first->first + 1, t_col) - table.at(first->first, t_col);
  if (!(period > 0)) {
    throw InputError("t must increase, got a step of " + FormatDouble(period),
                     path + ":" + std::to_string(first->first + 3));
  }
  for (const Segment& s : *segments) {
    for (std::int64_t r = s.first + 1; r < s.first + s.rows; ++r) {
      const double step = table.at(r, t_col) - table.at(r - 1, t_col);
      // 1e-6 of the period, plus the rounding of t itself (timestamps since an epoch).
      const double tolerance = 1e-6 * period + 8 * 2.3e-16 * std::abs(table.at(r, t_col));
      if (std::abs(step - period) > tolerance) {
        throw InputError("t steps by " + FormatDouble(step) + ", the log's period is " +
                             FormatDouble(period) + " (the log must be uniformly sampled)",
                         path + ":" + std::to_string(r + 2));
      }
    }
  }
  return period;
}

}  // namespace

bool FromLogOptions::IsValid(std::string* error) const {
  std::string ignored;
  if (error == nullptr) error = &ignored;
  if (window < 3 || window % 2 == 0 || window > 101) {
    *error = "--window must be odd and in [3, 101], got " + std::to_string(window);
  } else if (order < 1 || order > window - 2) {
    // order window - 1 interpolates: every fit residual, hence the noise proxy, would be 0.
    *error = "--order must be in [1, window - 2], got " + std::to_string(order);
  } else if (every < window) {
    *error = "--every must be >= --window (" + std::to_string(window) +
             ") so that kept rows "
             "share no log sample, got " +
             std::to_string(every);
  } else {
    return true;
  }
  return false;
}

namespace {

// V(k + h, j) = k^j for the offsets k = -h..h of a window of 2h + 1 samples.
Eigen::MatrixXd Vandermonde(int window, int order) {
  const int h = window / 2;
  Eigen::MatrixXd v(window, order + 1);
  for (int k = -h; k <= h; ++k) {
    for (int j = 0; j <= order; ++j) v(k + h, j) = std::pow(static_cast<double>(k), j);
  }
  return v;
}

}  // namespace

Eigen::VectorXd SavitzkyGolayDerivativeWeights(int window, int order) {
  const Eigen::MatrixXd v = Vandermonde(window, order);
  // The fitted polynomial's coefficients are (V^T V)^-1 V^T y; its derivative at 0 is the
  // coefficient of k^1.
  const Eigen::MatrixXd pinv = (v.transpose() * v).ldlt().solve(v.transpose());
  return pinv.row(1).transpose();
}

Eigen::MatrixXd SavitzkyGolayResidualMap(int window, int order) {
  const Eigen::MatrixXd v = Vandermonde(window, order);
  const Eigen::MatrixXd hat = v * (v.transpose() * v).ldlt().solve(v.transpose());
  return Eigen::MatrixXd::Identity(window, window) - hat;
}

namespace {

// The Ferro-Segers intervals estimator of the extremal index from the positions of the
// exceedances in each segment (inter-exceedance times within segments only).
double ExtremalIndex(const std::vector<std::vector<std::int64_t>>& times) {
  double s1 = 0.0, s2 = 0.0, t1 = 0.0, t2 = 0.0;
  std::int64_t gaps = 0, longest = 0;
  for (const auto& seg : times) {
    for (std::size_t i = 1; i < seg.size(); ++i) {
      const double t = static_cast<double>(seg[i] - seg[i - 1]);
      s1 += t;
      s2 += t * t;
      t1 += t - 1.0;
      t2 += (t - 1.0) * (t - 2.0);
      longest = std::max<std::int64_t>(longest, seg[i] - seg[i - 1]);
      ++gaps;
    }
  }
  if (gaps < 1) return 1.0;
  const double theta = longest <= 2 ? 2.0 * s1 * s1 / (static_cast<double>(gaps) * s2)
                                    : 2.0 * t1 * t1 / (static_cast<double>(gaps) * t2);
  return std::min(1.0, theta);
}

// Lag-1 autocorrelation of a series over consecutive entries of each segment (pooled mean and
// variance).
double Lag1(const std::vector<std::vector<double>>& series) {
  double sum = 0.0;
  std::int64_t n = 0;
  for (const auto& v : series) {
    for (double q : v) sum += q;
    n += static_cast<std::int64_t>(v.size());
  }
  const double mean = sum / static_cast<double>(std::max<std::int64_t>(n, 1));
  double num = 0.0, den = 0.0;
  for (const auto& v : series) {
    for (std::size_t r = 0; r < v.size(); ++r) {
      den += (v[r] - mean) * (v[r] - mean);
      if (r + 1 < v.size()) num += (v[r] - mean) * (v[r + 1] - mean);
    }
  }
  return den > 0 ? num / den : 0.0;
}

// The noise proxy of each kept row: per state the RMS residual of its window's polynomial fit
// (the window's samples only, so rows whose windows are disjoint share nothing), scaled by the
// column's median over the kept rows; the row's value is the largest scaled column (columns
// whose median is 0, noiseless states, are left out).
std::vector<std::vector<double>> NoiseProxy(const std::vector<Eigen::MatrixXd>& rms) {
  const Eigen::Index n = rms.empty() ? 0 : rms.front().cols();
  Eigen::VectorXd median(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    std::vector<double> all;
    for (const auto& m : rms) {
      for (Eigen::Index r = 0; r < m.rows(); ++r) all.push_back(m(r, k));
    }
    std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2),
                     all.end());
    median[k] = all[all.size() / 2];
  }
  std::vector<std::vector<double>> out;
  for (const auto& m : rms) {
    std::vector<double> q;
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      double v = 0.0;
      for (Eigen::Index k = 0; k < n; ++k) {
        if (median[k] > 0) v = std::max(v, m(r, k) / median[k]);
      }
      q.push_back(v);
    }
    out.push_back(q);
  }
  return out;
}

// The dependence figures of the kept rows from the windows' residual RMS (per segment).
void Dependence(const std::vector<Eigen::MatrixXd>& rms, FromLogSummary* sum) {
  const std::vector<std::vector<double>> q = NoiseProxy(rms);
  std::vector<double> all;
  std::int64_t pairs = 0;
  for (const auto& v : q) {
    all.insert(all.end(), v.begin(), v.end());
    pairs += v.empty() ? 0 : static_cast<std::int64_t>(v.size()) - 1;
  }
  std::vector<double> sorted = all;
  std::sort(sorted.begin(), sorted.end());
  const double threshold =
      sorted[static_cast<std::size_t>(0.95 * static_cast<double>(sorted.size() - 1))];
  std::vector<std::vector<std::int64_t>> times;
  for (const auto& v : q) {
    times.emplace_back();
    for (std::size_t r = 0; r < v.size(); ++r) {
      if (v[r] > threshold) {
        times.back().push_back(static_cast<std::int64_t>(r));
        ++sum->exceedances;
      }
    }
  }
  std::int64_t gaps = 0;
  for (const auto& seg : times) gaps += seg.empty() ? 0 : static_cast<std::int64_t>(seg.size()) - 1;
  if (!(threshold > 0) || gaps < 20) {
    throw CheckRefused(
        "the dependence of the kept rows cannot be measured: " + std::to_string(gaps) +
            " gaps between exceedances of the noise "
            "proxy (at least 20 needed; a longer log, or a log with noise)",
        "from-log dependence check");
  }
  sum->threshold = threshold;
  sum->extremal_index = ExtremalIndex(times);
  sum->lag1_autocorrelation = Lag1(q);
  sum->band_95 = pairs > 0 ? 1.96 / std::sqrt(static_cast<double>(pairs)) : 1.0;
}

// The manifest of a dataset made from a log (without the CSV's digest and count).
nlohmann::json LogManifest(const SystemDescription& system, const FromLogOptions& options,
                           const Eigen::VectorXd& c, const std::string& log_sha256,
                           const FromLogSummary& sum) {
  const int n = system.state_dim(), m = system.input_dim();
  nlohmann::json j;
  j["format"] = kDatasetFormat;
  j["system"] = system.name;
  j["state_dim"] = n;
  j["input_dim"] = m;
  j["state_names"] = system.state_names();
  j["input_names"] = system.input_names();
  j["columns"] = DatasetHeader(system, true);
  j["mode"] = "log";
  j["log"] = {{"sha256", log_sha256},
              {"rows", sum.log_rows},
              {"segments", sum.segments},
              {"sample_period_s", sum.sample_period_s}};
  j["differentiation"] = {{"method", "savitzky_golay"},
                          {"window", options.window},
                          {"order", options.order},
                          {"weights", std::vector<double>(c.data(), c.data() + c.size())}};
  j["subsample_every"] = options.every;
  j["sample_spacing_s"] = options.every * sum.sample_period_s;
  j["dependence"] = {
      {"proxy",
       "per kept row, the largest over states of its window's polynomial-fit residual RMS "
       "divided by that state's median"},
      {"extremal_index", sum.extremal_index},
      {"estimator", "Ferro-Segers intervals, exceedances of the proxy's 0.95 quantile"},
      {"threshold", sum.threshold},
      {"exceedances", sum.exceedances},
      {"lag1_autocorrelation", sum.lag1_autocorrelation},
      {"independent_band_95", sum.band_95}};
  return j;
}

}  // namespace

GeneratedDataset DatasetFromLog(const std::string& path, const SystemDescription& system,
                                const FromLogOptions& options, FromLogSummary* summary) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "from-log options");
  const int n = system.state_dim(), m = system.input_dim(), h = options.window / 2;
  const std::string bytes = ReadFileBytes(path);
  const CsvTable table = ParseCsv(bytes, path);
  const std::vector<int> col = LogColumns(table.header, system, path);
  std::vector<Segment> segments;
  const double period = SplitSegments(table, col[0], col[1 + n + m], path, &segments);
  const Eigen::VectorXd c = SavitzkyGolayDerivativeWeights(options.window, options.order);
  const Eigen::MatrixXd residual = SavitzkyGolayResidualMap(options.window, options.order);
  const std::vector<int> angles = system.angle_indices();

  GeneratedDataset data;
  for (const auto& name : DatasetHeader(system, true)) data.csv += name + ",";
  EndRow(&data.csv);
  std::vector<Eigen::MatrixXd> rms;  // per segment: each kept row's window-fit residual RMS
  for (std::size_t s = 0; s < segments.size(); ++s) {
    std::vector<Eigen::VectorXd> rows;
    Eigen::VectorXd y(options.window);
    for (std::int64_t i = h; i + h < segments[s].rows; i += options.every) {
      const std::int64_t r0 = segments[s].first + i;
      Eigen::VectorXd x(n), u(m), xdot = Eigen::VectorXd::Zero(n), fit_rms(n);
      for (int k = 0; k < n; ++k) x[k] = table.at(r0, col[1 + k]);
      for (int k = 0; k < m; ++k) u[k] = table.at(r0, col[1 + n + k]);
      for (int k = 0; k < n; ++k) {
        const bool angle = std::find(angles.begin(), angles.end(), k) != angles.end();
        // Differences from the centre: the weights sum to 0, so the derivative is the same, and
        // an angle is unwrapped across the window.
        for (int j = -h; j <= h; ++j) {
          const double d = table.at(r0 + j, col[1 + k]) - x[k];
          y[j + h] = angle ? WrapPi(d) : d;
        }
        xdot[k] = c.dot(y) / period;
        fit_rms[k] = std::sqrt((residual * y).squaredNorm() / options.window);
      }
      AppendRow(x, u, xdot, &data.csv);
      data.csv += std::to_string(s) + "," + FormatDouble(table.at(r0, col[0])) + ",";
      EndRow(&data.csv);
      rows.push_back(fit_rms);
      ++data.num_rows;
    }
    Eigen::MatrixXd mat(static_cast<Eigen::Index>(rows.size()), n);
    for (std::size_t r = 0; r < rows.size(); ++r)
      mat.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
    rms.push_back(mat);
  }
  if (data.num_rows < 2) {
    throw InputError("the log gives " + std::to_string(data.num_rows) + " rows at window " +
                         std::to_string(options.window) + " and every " +
                         std::to_string(options.every) + "; it needs at least 2",
                     path);
  }
  FromLogSummary& sum = *summary;
  sum = FromLogSummary{};
  sum.log_rows = static_cast<std::int64_t>(table.num_rows);
  sum.segments = static_cast<std::int64_t>(segments.size());
  sum.kept_rows = data.num_rows;
  sum.sample_period_s = period;
  Dependence(rms, &sum);

  data.manifest = LogManifest(system, options, c, Sha256Hex(bytes), sum);
  data.manifest["count"] = data.num_rows;
  data.manifest["sha256"] = Sha256Hex(data.csv);
  return data;
}

}  // namespace safed
