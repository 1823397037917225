// The flat-gain controller's design (learn.h, "flat-gain controller"; docs/tracking.md,
// "Flat coordinates").
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <string>

#include "common/error.h"
#include "common/file_io.h"
#include "controller/flat_tube.h"
#include "learn/learn.h"

namespace safed::learn {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double Binomial(int r, int k) {
  double c = 1.0;
  for (int i = 1; i <= k; ++i) c = c * (r - k + i) / i;
  return c;
}

// nu_i = -sum_k C(r, k) omega_i^(r - k) z_(chain_i, k): every pole of chain i at -omega_i.
Eigen::MatrixXd ChainGain(const FlatOutputs& f, const std::vector<double>& omegas) {
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(f.input_dim(), f.state_dim());
  const std::vector<std::vector<int>> chains = f.chains();
  for (std::size_t i = 0; i < chains.size(); ++i) {
    const int r = static_cast<int>(chains[i].size());
    for (int j = 0; j < r; ++j)
      k(static_cast<Eigen::Index>(i), chains[i][j]) = -Binomial(r, j) * std::pow(omegas[i], r - j);
  }
  return k;
}

// P with A^T P + P A = -I (A Hurwitz), by the Kronecker form of the Lyapunov equation.
Eigen::MatrixXd Lyapunov(const Eigen::MatrixXd& a) {
  const Eigen::Index n = a.rows();
  const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      l.block(i * n, j * n, n, n) += id(i, j) * a.transpose();  // I (x) A^T
      l.block(i * n, j * n, n, n) += a(j, i) * id;              // A^T (x) I
    }
  }
  const Eigen::VectorXd vec_p =
      l.partialPivLu().solve(-Eigen::Map<const Eigen::VectorXd>(id.data(), n * n));
  const Eigen::MatrixXd p = Eigen::Map<const Eigen::MatrixXd>(vec_p.data(), n, n);
  return 0.5 * (p + p.transpose());
}

struct Candidate {
  Eigen::MatrixXd k, p;
  double lambda = 0.0, ratio = kInf;
  TubeProjections projections;
  Eigen::VectorXd z_half_widths, nu_half_widths, disturbance, design_input, hold_mismatch;
};

double Ratio(const Eigen::VectorXd& value, const Eigen::VectorXd& target) {
  double r = 0.0;
  for (Eigen::Index i = 0; i < value.size(); ++i) {
    if (target[i] > 0) r = std::max(r, value[i] / target[i]);
  }
  return r;
}

double MeanRatio(const Eigen::VectorXd& value, const Eigen::VectorXd& target) {
  double sum = 0.0;
  int count = 0;
  for (Eigen::Index i = 0; i < value.size(); ++i) {
    if (target[i] > 0) sum += value[i] / target[i], ++count;
  }
  return count ? sum / count : 0.0;
}

Candidate Evaluate(const FlatOutputs& f, const DisturbanceBound& w, const CoordinateBox& xb,
                   const CoordinateBox& ub, const std::vector<int>& pos, const FlatGainOptions& o,
                   const std::vector<double>& omegas) {
  Candidate c;
  c.k = ChainGain(f, omegas);
  try {
    const FlatFeedbackGain gain(c.k, f, {o.control_period_s, o.nominal_input_abs});
    c.p = Lyapunov(gain.ClosedLoop());
    const double lmax =
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(c.p).eigenvalues().maxCoeff();
    c.lambda = o.lambda_fraction / (2.0 * lmax);
    const FlatMetric metric(c.p, f);
    const FlatTube tube = FlatTubeBounds(gain, metric, c.lambda, w, o.design_phi, xb, ub, pos);
    c.projections = tube.projections;
    c.z_half_widths = tube.z_half_widths;
    c.nu_half_widths = tube.nu_half_widths;
    c.disturbance = tube.disturbance;
    c.hold_mismatch = tube.hold_mismatch;
    const Eigen::VectorXd centre = 0.5 * (xb.lower + xb.upper);
    c.design_input = f.InputHalfWidths(tube.nu_half_widths, tube.projections.state, centre, centre,
                                       o.nominal_input_abs, xb);
    // The largest ratio, ties (and near-ties) broken by the mean: a design that meets the
    // binding target also keeps the other outputs small.
    c.ratio = std::max(Ratio(c.projections.state, o.state_targets),
                       Ratio(c.design_input, o.input_targets)) +
              0.1 * 0.5 *
                  (MeanRatio(c.projections.state, o.state_targets) +
                   MeanRatio(c.design_input, o.input_targets));
  } catch (const InputError&) {
    c.ratio = kInf;  // not Hurwitz, or an attitude the tube cannot bound: not a candidate
  }
  return c;
}

}  // namespace

bool FlatGainOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (rates_per_s.empty()) return fail("rates_per_s must list at least one rate");
  for (double r : rates_per_s) {
    if (!(r > 0) || !std::isfinite(r))
      return fail("rates_per_s must be > 0, got " + FormatDouble(r));
  }
  if (!(design_phi >= 0) || !std::isfinite(design_phi)) return fail("design_phi must be >= 0");
  if (!(control_period_s > 0) || !std::isfinite(control_period_s))
    return fail("control_period_s must be > 0");
  if (!(lambda_fraction > 0 && lambda_fraction < 1))
    return fail("lambda_fraction must be in (0, 1)");
  if (sweeps < 1) return fail("sweeps must be >= 1");
  if (!(state_targets.array() >= 0).all() || !(input_targets.array() >= 0).all() ||
      !(nominal_input_abs.array() >= 0).all()) {
    return fail("targets must be >= 0");
  }
  return true;
}

FlatGainDesign DesignFlatGain(const FlatOutputs& f, const DisturbanceBound& w,
                              const CoordinateBox& xb, const CoordinateBox& ub,
                              const std::vector<int>& pos, const FlatGainOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw InputError(why, "flat_gain options");
  if (o.state_targets.size() != f.state_dim() || o.input_targets.size() != f.input_dim() ||
      o.nominal_input_abs.size() != f.input_dim()) {
    throw InputError("state_targets needs " + std::to_string(f.state_dim()) +
                         " values, input_targets and "
                         "nominal_input_abs " +
                         std::to_string(f.input_dim()),
                     "flat_gain options");
  }
  const std::size_t chains = f.chains().size();
  std::vector<double> omegas(chains, o.rates_per_s[o.rates_per_s.size() / 2]);
  Candidate best = Evaluate(f, w, xb, ub, pos, o, omegas);
  nlohmann::json trace = nlohmann::json::array();
  for (int sweep = 0; sweep < o.sweeps; ++sweep) {
    for (std::size_t i = 0; i < chains; ++i) {
      for (double r : o.rates_per_s) {
        std::vector<double> trial = omegas;
        trial[i] = r;
        Candidate c = Evaluate(f, w, xb, ub, pos, o, trial);
        if (c.ratio < best.ratio) {
          best = std::move(c);
          omegas = trial;
        }
      }
    }
    trace.push_back({{"sweep", sweep}, {"omegas_per_s", omegas}, {"max_ratio", best.ratio}});
  }
  if (!std::isfinite(best.ratio)) {
    throw InputError("no candidate rate gives a finite flat tube on the trusted box",
                     "flat_gain options");
  }
  FlatGainDesign d;
  d.k = best.k;
  d.p = best.p;
  d.lambda = best.lambda;
  d.max_ratio = best.ratio;
  d.omegas_per_s = omegas;
  d.control_period_s = o.control_period_s;
  d.nominal_input_abs = o.nominal_input_abs;
  auto vec = [](const Eigen::VectorXd& v) {
    return std::vector<double>(v.data(), v.data() + v.size());
  };
  d.info = {{"method", "pole placement per integrator chain, coordinate descent on the box tube"},
            {"omegas_per_s", omegas},
            {"max_ratio", best.ratio},
            {"lambda", best.lambda},
            {"design_phi", o.design_phi},
            {"state_half_widths", vec(best.projections.state)},
            {"input_half_widths", vec(best.projections.input)},
            {"input_half_widths_at_design_nominal", vec(best.design_input)},
            {"flat_half_widths", vec(best.z_half_widths)},
            {"flat_input_half_widths", vec(best.nu_half_widths)},
            {"flat_disturbance", vec(best.disturbance)},
            {"hold_mismatch", vec(best.hold_mismatch)},
            {"sweeps", trace}};
  return d;
}

}  // namespace safed::learn
