// The training driver behind `safed train` (src/learn/train.h). No libtorch here: the
// networks are trained in torch_train.cc behind learn.h's Eigen interface.
#include <unistd.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "common/sha256.h"
#include "common/strict_parse.h"
#include "datasets/dataset.h"
#include "datasets/systems.h"
#include "datasets/true_system.h"
#include "domain/domain.h"
#include "learn/learn.h"
#include "learn/train.h"

#include "controller/flat_tube.h"
#include "models/bundle.h"
#include "models/planar_metric.h"
#include "models/thrust_vector.h"
#include "verify/ccm.h"

namespace safed::learn {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr Eigen::Index kMinRows = 50;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Per-epoch progress: a redrawn line on a terminal, a plain line every 10 % otherwise.
class EpochPrinter {
 public:
  EpochPrinter(std::string label, bool quiet)
      : label_(std::move(label)),
        quiet_(quiet),
        tty_(isatty(STDERR_FILENO) == 1),
        start_(Clock::now()) {}
  void operator()(int epoch, int total, const std::vector<std::pair<std::string, double>>& t) {
    if (quiet_ || total <= 0) return;
    const int decile = epoch * 10 / total;
    if (!tty_ && decile == last_decile_ && epoch != 1) return;
    last_decile_ = decile;
    const double elapsed = Seconds(start_);
    const double eta = elapsed / epoch * (total - epoch);
    std::string terms;
    for (const auto& [name, value] : t) {
      char buf[64];
      std::snprintf(buf, sizeof buf, " %s %.4g", name.c_str(), value);
      terms += buf;
    }
    const int width = 24, filled = width * epoch / total;
    std::fprintf(stderr, "%s%-10s [%s%s] epoch %d/%d%s  ETA %.0fs%s", tty_ ? "\r" : "",
                 label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), epoch, total, terms.c_str(), eta,
                 tty_ ? "\033[K" : "\n");
    if (tty_ && epoch == total) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

 private:
  std::string label_;
  bool quiet_, tty_;
  Clock::time_point start_;
  int last_decile_ = -1;
};

void Say(bool quiet, const std::string& line) {
  if (!quiet) std::fprintf(stderr, "safed train: %s\n", line.c_str());
}

MlpSpec Spec(const json& j, const char* hidden_key = "hidden") {
  MlpSpec s;
  s.hidden = j.at(hidden_key).get<std::vector<int>>();
  s.activation = j.at("activation").get<std::string>();
  return s;
}

FitOptions Fit(const json& j, std::uint64_t seed, bool quiet, const std::string& label) {
  FitOptions o;
  o.epochs = j.at("epochs").get<int>();
  o.lr = j.at("lr").get<double>();
  o.batch_size = j.at("batch_size").get<int>();
  o.seed = seed;
  o.quiet = quiet;
  o.label = label;
  return o;
}

Dataset Read(const std::string& path, const TrueSystem& system, const std::string& option) {
  Dataset d = ReadDataset(path, system.description());
  if (d.size() < kMinRows) {
    throw InputError("too few rows (" + std::to_string(d.size()) + ", need at least " +
                         std::to_string(kMinRows) + ")",
                     path + " (" + option + ")");
  }
  return d;
}

// Elementwise |xdot - hhat(x, u)|, N x n.
Eigen::MatrixXd AbsResidual(const Dynamics& dyn, const Dataset& d) {
  Eigen::MatrixXd r(d.size(), d.x.cols());
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    const Eigen::VectorXd x = d.x.row(i).transpose(), u = d.u.row(i).transpose();
    r.row(i) = (d.xdot.row(i).transpose() - dyn.Evaluate(x, u)).cwiseAbs().transpose();
  }
  return r;
}

// Fraction of rows with |xdot - hhat| <= w in every component, and per component.
json HingeCoverage(const Dynamics& dyn, const DisturbanceBound& w, const Dataset& d,
                   const std::string& name) {
  const Eigen::Index n = d.x.cols();
  Eigen::VectorXd per(n);
  per.setZero();
  Eigen::Index all = 0;
  double max_excess = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    const Eigen::VectorXd x = d.x.row(i).transpose(), u = d.u.row(i).transpose();
    const Eigen::VectorXd r = (d.xdot.row(i).transpose() - dyn.Evaluate(x, u)).cwiseAbs();
    const Eigen::VectorXd wb = w.Evaluate(x, u);
    bool ok = true;
    for (Eigen::Index k = 0; k < n; ++k) {
      if (r[k] <= wb[k])
        per[k] += 1.0;
      else
        ok = false;
      max_excess = std::max(max_excess, r[k] - wb[k]);
    }
    if (ok) ++all;
  }
  per /= static_cast<double>(d.size());
  return {{"data", name},
          {"rows", d.size()},
          {"fraction_all_components", static_cast<double>(all) / static_cast<double>(d.size())},
          {"fraction_per_component", std::vector<double>(per.data(), per.data() + n)},
          {"max_excess", max_excess}};
}

// hhat - h (true nominal) on 10^4 uniform points of the data domain x U.
json NominalError(const Dynamics& dyn, const TrueSystem& sys, std::uint64_t seed) {
  Rng rng(seed);
  const Box dx = sys.data_domain(), du = sys.input_set();
  const int n = sys.state_dim();
  Eigen::VectorXd sq = Eigen::VectorXd::Zero(n), mx = Eigen::VectorXd::Zero(n);
  const int count = 10000;
  for (int i = 0; i < count; ++i) {
    const Eigen::VectorXd x = dx.Sample(rng), u = du.Sample(rng);
    const Eigen::VectorXd e = (dyn.Evaluate(x, u) - sys.Nominal(x, u)).cwiseAbs();
    sq += e.cwiseAbs2();
    mx = mx.cwiseMax(e);
  }
  const Eigen::VectorXd rms = (sq / count).cwiseSqrt();
  return {{"points", count},
          {"sampled_in", "data domain x U, uniform"},
          {"rms_per_component", std::vector<double>(rms.data(), rms.data() + n)},
          {"max_per_component", std::vector<double>(mx.data(), mx.data() + n)}};
}

// Fraction of `count` uniform points of the box with lambda_max(C1) < 0, the largest value
// seen, and the extreme eigenvalues of M.
// The bounded-gain controller's closed-loop condition when `gain` is given, the CCM's otherwise.
json C1Quality(const Dynamics& dyn, const Metric& metric, const LinearFeedbackGain* gain,
               double lambda, const Box& box, int count, std::uint64_t seed) {
  Rng rng(seed);
  const Eigen::MatrixXd gp = AnnihilatorOfG(dyn.G(box.lower));
  int negative = 0;
  double worst = -std::numeric_limits<double>::infinity();
  double m_min = std::numeric_limits<double>::infinity(), m_max = 0.0;
  for (int i = 0; i < count; ++i) {
    const Eigen::VectorXd x = box.Sample(rng);
    const double e = gain ? MaxEigenvalueClosedLoopC1(dyn, metric, *gain, lambda, x)
                          : MaxEigenvalueC1(dyn, metric, lambda, x, gp);
    if (e < 0.0) ++negative;
    worst = std::max(worst, e);
    const Eigen::VectorXd me = metric.MEigenvalues(x);
    m_min = std::min(m_min, me[0]);
    m_max = std::max(m_max, me[me.size() - 1]);
    if (metric.is_constant() && dyn.as_linear() != nullptr && i == 0) {
      count = 1;  // constant metric, linear dynamics: C1 is the same at every x
      break;
    }
  }
  return {{"points", count},
          {"sampled_in", "D_x (its box), uniform"},
          {"fraction_negative", static_cast<double>(negative) / count},
          {"max_eig_c1", worst},
          {"lambda", lambda},
          {"M_eig_min", m_min},
          {"M_eig_max", m_max}};
}

// The columns `idx` of [x u] (all when empty), one row per sample.
Eigen::MatrixXd SelectColumns(const Dataset& d, const std::vector<int>& idx) {
  Eigen::MatrixXd xu(d.size(), d.x.cols() + d.u.cols());
  xu << d.x, d.u;
  if (idx.empty()) return xu;
  Eigen::MatrixXd out(d.size(), static_cast<Eigen::Index>(idx.size()));
  for (std::size_t j = 0; j < idx.size(); ++j) {
    if (idx[j] >= xu.cols()) {
      throw InputError("w_inputs: " + std::to_string(idx[j]) + " is not a column of [x; u]",
                       "config: field 'w_inputs'");
    }
    out.col(static_cast<Eigen::Index>(j)) = xu.col(idx[j]);
  }
  return out;
}

// The disturbance the bounded-gain design is shaped against: per component the `quantile`
// of w over the rows (most of them away from where w rises), plus design_phi (phi's guess).
Eigen::VectorXd DesignDisturbance(const DisturbanceBound& w, const Dataset& rows, double quantile,
                                  double phi) {
  const Eigen::Index n = rows.x.cols();
  if (rows.size() == 0) throw InputError("no rows inside D to shape the tube on", "bounded_gain");
  std::vector<std::vector<double>> per(n);
  for (Eigen::Index i = 0; i < rows.size(); ++i) {
    const Eigen::VectorXd v = w.Evaluate(rows.x.row(i).transpose(), rows.u.row(i).transpose());
    for (Eigen::Index k = 0; k < n; ++k) per[k].push_back(v[k]);
  }
  Eigen::VectorXd out(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    std::vector<double>& p = per[k];
    const std::size_t at = std::min(p.size() - 1, static_cast<std::size_t>(quantile * p.size()));
    std::nth_element(p.begin(), p.begin() + at, p.end());
    out[k] = p[at] + phi;
  }
  return out;
}

// A config list of numbers (checked by the config's rules) as a vector.
Eigen::VectorXd JsonVector(const json& j) {
  const std::vector<double> v = j.get<std::vector<double>>();
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// The bounded-gain SDP's options from the config block (targets 0: none).
BoundedGainOptions GainOptions(const json& bg, const Eigen::VectorXd& design, std::uint64_t seed) {
  BoundedGainOptions o;
  o.disturbance = design;
  std::vector<int> pos;
  for (const json& i : bg.at("position_indices")) pos.push_back(i.get<int>());
  o.groups.push_back({"position", pos, bg.at("position_target").get<double>()});
  const json& st = bg.at("state_targets");
  for (std::size_t k = 0; k < st.size(); ++k) {
    if (st[k].get<double>() > 0) {
      o.groups.push_back(
          {"state " + std::to_string(k), {static_cast<int>(k)}, st[k].get<double>()});
    }
  }
  o.input_targets = JsonVector(bg.at("input_targets"));
  o.planar = true;
  o.sdp.lambda_lo = bg.at("lambda_lo").get<double>();
  o.sdp.lambda_hi = bg.at("lambda_hi").get<double>();
  o.sdp.lambda_grid = bg.at("lambda_grid").get<int>();
  o.sdp.refine_iterations = bg.at("refine_iterations").get<int>();
  o.initial_points = bg.at("initial_points").get<int>();
  o.check_points = bg.at("check_points").get<int>();
  o.add_per_round = bg.at("add_per_round").get<int>();
  o.rounds = bg.at("rounds").get<int>();
  o.seed = seed;
  return o;
}

json BoxDomain(const Box& dx, const Box& du) {
  return {{"x", Region::MakeBox(dx.lower, dx.upper).ToJson()},
          {"u", Region::MakeBox(du.lower, du.upper).ToJson()}};
}

// The neural CCM's options from a config block (the jackal's "ccm", quad10d's "neural_ccm").
NeuralCcmOptions NeuralOptions(const json& cc, std::uint64_t seed) {
  NeuralCcmOptions no;
  no.diag = Spec(cc, "diag_hidden");
  no.offdiag = Spec(cc, "offdiag_hidden");
  no.lambda_net = Spec(cc, "lambda_hidden");
  no.w_lb = cc.at("w_lb").get<double>();
  no.tau = cc.at("tau").get<double>();
  no.alpha1 = cc.at("alpha1").get<double>();
  no.alpha2 = cc.at("alpha2").get<double>();
  no.alpha3 = cc.at("alpha3").get<double>();
  no.lambda_cap = cc.at("lambda_cap").get<double>();
  no.lambda_fixed = cc.at("lambda_fixed").get<double>();
  no.epochs = cc.at("epochs").get<int>();
  no.points_per_epoch = cc.at("points_per_epoch").get<int>();
  no.batch_size = cc.at("batch_size").get<int>();
  no.lr = cc.at("lr").get<double>();
  no.seed = seed;
  return no;
}

// The paper's neural CCM for `dynamics` (constant g) with W a function of the states `idx`
// (unactuated: orthogonality by construction), trained on uniform points of `box` with the
// options of config block `cc`; *lambda receives its rate.
std::unique_ptr<Metric> TrainNeuralMetric(const Dynamics& dynamics, const std::vector<int>& idx,
                                          const Box& box, const json& cc, const TrainRequest& req,
                                          double* lambda) {
  const NeuralCcmOptions no = NeuralOptions(cc, req.seed + 1);
  EpochPrinter cp("W (CCM)", req.quiet);
  NeuralCcmResult ncr =
      TrainNeuralCcm(dynamics, dynamics.G(box.lower), idx, box.lower, box.upper, no, std::ref(cp));
  *lambda = ncr.lambda;
  return std::make_unique<CholeskyNetworkMetric>(std::move(ncr.diag), std::move(ncr.offdiag), idx,
                                                 dynamics.state_dim(), no.w_lb);
}

// The constant-CCM SDP's options from a config block (the crazyflie's "ccm", and the robust
// SDP's below).
ConstantCcmOptions SdpOptions(const json& cc) {
  ConstantCcmOptions co;
  co.cond_max = cc.at("cond_max").get<double>();
  co.margin = cc.at("margin").get<double>();
  co.lambda_upper = cc.at("lambda_upper").get<double>();
  co.lambda_tol = cc.at("lambda_tol").get<double>();
  co.max_iterations = cc.at("max_iterations").get<int>();
  co.lambda_fraction = cc.at("lambda_fraction").get<double>();
  return co;
}

// The robust SDP and its cutting planes (planar metric, or constant metric of quad10d).
PlanarCcmOptions RobustCcmOptions(const json& pj, std::uint64_t seed) {
  PlanarCcmOptions po;
  po.sdp = SdpOptions(pj);
  po.initial_points = pj.at("initial_points").get<int>();
  po.check_points = pj.at("check_points").get<int>();
  po.add_per_round = pj.at("add_per_round").get<int>();
  po.rounds = pj.at("rounds").get<int>();
  po.seed = seed;
  return po;
}

// Coordinate k of the trusted box b is non-empty and inside the data domain (InputError at
// the config block `field` otherwise).
void CheckTrustedCoordinate(const Box& b, const Box& data, Eigen::Index k,
                            const std::string& field) {
  if (!(b.lower[k] < b.upper[k]) || b.lower[k] < data.lower[k] || b.upper[k] > data.upper[k]) {
    throw InputError("trusted box [" + FormatDouble(b.lower[k]) + ", " + FormatDouble(b.upper[k]) +
                         "] of state " + std::to_string(k) +
                         " is empty or leaves the data domain [" + FormatDouble(data.lower[k]) +
                         ", " + FormatDouble(data.upper[k]) + "]",
                     "config: field '" + field + "'");
  }
}

// quad10d's trusted state box: the data domain with thrust (index 6) and roll, pitch (7, 8)
// narrowed to the configured near-hover envelope, which must lie inside the data domain.
Box Quad10dTrustedBox(const json& dj, const Box& data) {
  Box b = data;
  const double g = kGravity_mps2;
  b.lower[6] = dj.at("thrust_min_over_g").get<double>() * g;
  b.upper[6] = dj.at("thrust_max_over_g").get<double>() * g;
  const double tilt = dj.at("max_tilt_rad").get<double>();
  for (int k : {7, 8}) {
    b.lower[k] = -tilt;
    b.upper[k] = tilt;
  }
  for (int k : {6, 7, 8}) {
    CheckTrustedCoordinate(b, data, k, "domain");
  }
  return b;
}

// A trusted state box {"x_lower": [...], "x_upper": [...]} inside the data domain.
Box TrustedBoxFromConfig(const json& dj, const Box& data, const std::string& field) {
  Box b = data;
  const json& lo = dj.at("x_lower");
  const json& hi = dj.at("x_upper");
  if (lo.size() != static_cast<std::size_t>(data.lower.size()) || hi.size() != lo.size()) {
    throw InputError("x_lower and x_upper need " + std::to_string(data.lower.size()) + " entries",
                     "config: field '" + field + "'");
  }
  for (Eigen::Index k = 0; k < data.lower.size(); ++k) {
    b.lower[k] = lo[static_cast<std::size_t>(k)].get<double>();
    b.upper[k] = hi[static_cast<std::size_t>(k)].get<double>();
    CheckTrustedCoordinate(b, data, k, field);
  }
  return b;
}

// The thrust-vector model (models/thrust_vector.h): the thrust direction and gravity known,
// A_v and c_v by least squares on v' - T(u), exact.
std::unique_ptr<Dynamics> FitThrustVector(const Dataset& train, const std::string& where,
                                          json* quality) {
  Eigen::MatrixXd target(train.size(), 3);
  for (Eigen::Index i = 0; i < train.size(); ++i) {
    target.row(i) =
        train.xdot.row(i).tail<3>() -
        ThrustVectorDynamics::Thrust(train.u.row(i).transpose(), kGravity_mps2).transpose();
  }
  const LinearFit fit =
      FitLinearLeastSquares(train.x, Eigen::MatrixXd(train.size(), 0), target, where);
  (*quality)["least_squares_rms_residual"] = fit.rms_residual;
  (*quality)["dynamics"] =
      "thrust_vector: p' = v and T(u) known; A_v, c_v by least squares on v' - T(u)";
  return std::make_unique<ThrustVectorDynamics>(fit.a, fit.c, kGravity_mps2);
}

// Rows of d inside the box dx x du.
Dataset RowsInside(const Dataset& d, const Box& dx, const Box& du) {
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    if (dx.Contains(d.x.row(i).transpose()) && du.Contains(d.u.row(i).transpose()))
      keep.push_back(i);
  }
  Dataset out = d;
  out.x.resize(static_cast<Eigen::Index>(keep.size()), d.x.cols());
  out.u.resize(static_cast<Eigen::Index>(keep.size()), d.u.cols());
  out.xdot.resize(static_cast<Eigen::Index>(keep.size()), d.xdot.cols());
  out.traj.clear();
  if (d.has_rollout_columns) out.t_s.resize(static_cast<Eigen::Index>(keep.size()));
  for (std::size_t j = 0; j < keep.size(); ++j) {
    const auto r = static_cast<Eigen::Index>(j);
    out.x.row(r) = d.x.row(keep[j]);
    out.u.row(r) = d.u.row(keep[j]);
    out.xdot.row(r) = d.xdot.row(keep[j]);
    if (d.has_rollout_columns) {
      out.traj.push_back(d.traj[static_cast<std::size_t>(keep[j])]);
      out.t_s[r] = d.t_s[keep[j]];
    }
  }
  return out;
}

// Union of balls around (a deterministic subset of) the training points, radii by the
// 90th-percentile rule against the validation data.
json BallDomain(const Dataset& train, const Dataset& val, int max_centers, std::uint64_t seed,
                json& info) {
  const Eigen::Index n = train.size();
  std::vector<Eigen::Index> pick(n);
  for (Eigen::Index i = 0; i < n; ++i) pick[i] = i;
  Rng rng(seed);
  for (Eigen::Index i = n - 1; i > 0; --i) {  // Fisher-Yates, portable
    std::swap(pick[i],
              pick[static_cast<Eigen::Index>(rng.UniformIndex(static_cast<std::uint64_t>(i) + 1))]);
  }
  const Eigen::Index k = std::min<Eigen::Index>(n, max_centers);
  Eigen::MatrixXd cx(k, train.x.cols()), cu(k, train.u.cols());
  for (Eigen::Index i = 0; i < k; ++i) {
    cx.row(i) = train.x.row(pick[i]);
    cu.row(i) = train.u.row(pick[i]);
  }
  const double rx = PercentileRadius(cx, val.x), ru = PercentileRadius(cu, val.u);
  info = {{"kind", "ball_union"},
          {"centers", k},
          {"r_x", rx},
          {"r_u", ru},
          {"rule", "90th percentile of validation-to-nearest-centre distance"}};
  return {{"x", Region::MakeBallUnion(cx, rx).ToJson()},
          {"u", Region::MakeBallUnion(cu, ru).ToJson()}};
}

json FileInfo(const std::string& path, const Dataset& d) {
  return {{"name", fs::path(path).filename().string()},
          {"sha256", Sha256HexOfFile(path)},
          {"rows", d.size()}};
}

// Writes into a fresh temporary sibling of `out`, then renames it into place (an existing
// bundle at `out` is replaced only after the new one is complete).
void WriteBundleAtomically(const std::string& out,
                           const std::function<void(const std::string&)>& write) {
  const fs::path target = fs::absolute(out).lexically_normal();
  const fs::path parent = target.parent_path();
  if (!fs::is_directory(parent)) {
    throw InputError("parent folder does not exist", out + " (--out)");
  }
  if (fs::exists(target) && !fs::is_directory(target)) {
    throw InputError("exists and is not a folder", out + " (--out)");
  }
  if (fs::is_directory(target) && !fs::is_empty(target) && !fs::exists(target / "model.json")) {
    throw InputError(
        "folder exists, is not empty and holds no model bundle (refusing to replace it)",
        out + " (--out)");
  }
  const std::string stem = target.filename().string();
  fs::path tmp = parent / ("." + stem + ".tmp-" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directory(tmp, ec);
  if (ec) throw InputError("cannot create temporary folder (" + ec.message() + ")", tmp.string());
  try {
    write(tmp.string());
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  fs::path old;
  if (fs::exists(target)) {
    old = parent / ("." + stem + ".old-" + std::to_string(::getpid()));
    fs::remove_all(old, ec);
    fs::rename(target, old, ec);
    if (ec) {
      fs::remove_all(tmp, ec);
      throw InputError("cannot move the existing bundle aside (" + ec.message() + ")", out);
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, target);
    fs::remove_all(tmp);
    throw InputError("cannot rename the new bundle into place (" + ec.message() + ")", out);
  }
  if (!old.empty()) fs::remove_all(old, ec);
}

// Split calibration (conformal-style): scale each component of w by
//   c_k = max(1, q-quantile of |r_k| / w_k over the calibration rows),
// q = 1 - (1 - coverage) / n (Bonferroni over the n components, so that all components hold
// together on at least `coverage` of the calibration rows). The scaling is appended to the
// network as Linear(n, n) with weight diag(c), bias 0, then ReLU (exact: its input is
// positive), so the bundle's w is still an nn.Sequential with a non-negative output.
Mlp CalibrateW(const Mlp& w, const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
               const Eigen::MatrixXd& abs_r, double coverage, json& info) {
  const Eigen::Index rows = x.rows(), n = abs_r.cols();
  Eigen::VectorXd c = Eigen::VectorXd::Ones(n);
  if (rows > 0) {
    Eigen::MatrixXd xu(rows, x.cols() + u.cols());
    xu << x, u;
    const Eigen::MatrixXd wv = w.ForwardBatch(xu.transpose()).transpose();
    const double q = 1.0 - (1.0 - coverage) / static_cast<double>(n);
    // The conformal order statistic: the ceil((N + 1) q)-th smallest ratio (the largest if
    // that exceeds N).
    const Eigen::Index k = std::min<Eigen::Index>(
        rows, static_cast<Eigen::Index>(std::ceil((static_cast<double>(rows) + 1.0) * q)));
    for (Eigen::Index j = 0; j < n; ++j) {
      std::vector<double> ratio(rows);
      for (Eigen::Index i = 0; i < rows; ++i) ratio[i] = abs_r(i, j) / wv(i, j);
      std::nth_element(ratio.begin(), ratio.begin() + (k - 1), ratio.end());
      c[j] = std::max(1.0, ratio[k - 1]);
    }
  }
  info = {{"calibration_rows", rows},
          {"coverage_target", coverage},
          {"factors", std::vector<double>(c.data(), c.data() + n)}};
  std::vector<DenseLayer> layers = w.layers();
  DenseLayer scale;
  scale.weight = c.asDiagonal();
  scale.bias = Eigen::VectorXd::Zero(n);
  scale.activation = Activation::kReLU;
  layers.push_back(std::move(scale));
  return Mlp(std::move(layers), "calibrated w");
}

// The flat_gain config block on the trusted box x U, against w (learn.h DesignFlatGain).
FlatGainDesign DesignFlat(const FlatOutputs& flat, const DisturbanceBound& w, const Box& dx,
                          const Box& du, const json& fj, std::vector<int>* positions) {
  FlatGainOptions o;
  o.rates_per_s = fj.at("rates_per_s").get<std::vector<double>>();
  o.state_targets = JsonVector(fj.at("state_targets"));
  o.input_targets = JsonVector(fj.at("input_targets"));
  o.nominal_input_abs = JsonVector(fj.at("nominal_input_abs"));
  o.design_phi = fj.at("design_phi").get<double>();
  o.control_period_s = fj.at("control_period_s").get<double>();
  o.lambda_fraction = fj.at("lambda_fraction").get<double>();
  o.sweeps = fj.at("sweeps").get<int>();
  *positions = fj.at("position_indices").get<std::vector<int>>();
  for (int i : *positions) {
    if (i >= flat.state_dim()) {
      throw InputError("position index " + std::to_string(i) + " is not a state",
                       "config: field 'flat_gain.position_indices'");
    }
  }
  try {
    return DesignFlatGain(flat, w, {dx.lower, dx.upper}, {du.lower, du.upper}, *positions, o);
  } catch (const InputError& e) {
    throw InputError(e.problem(), "config: field 'flat_gain'");
  }
}

json ReadConfig(const TrainRequest& req) {
  json user;
  if (!req.config_path.empty()) {
    const std::string text = ReadFileBytes(req.config_path);
    user = ParseStrictJsonOrThrow(text, req.config_path);
  }
  return MergeTrainConfig(req.system, user, req.config_path.empty() ? "config" : req.config_path);
}

// The model kinds of fixed shape: the thrust-vector model has 6 states and 3 inputs, the known
// nominal model (the quadrotor) 10 and 4; a network f with g = [0; I] needs fewer inputs than
// states.
void RequireDimensions(const std::string& kind, int n, int m) {
  const auto fail = [&](const std::string& shape) {
    throw InputError("dynamics '" + kind + "' " + shape + "; the system has " + std::to_string(n) +
                         " states and " + std::to_string(m) + " inputs",
                     "config: field 'dynamics'");
  };
  if (kind == "thrust_vector" && (n != 6 || m != 3)) fail("has 6 states and 3 inputs");
  if (kind == "known_nominal" && (n != 10 || m != 4))
    fail("(the quadrotor's) has 10 states and 4 inputs");
  if (kind == "network_f_constant_g" && !(m < n))
    fail("(g = [0; I]) needs fewer inputs than states");
}

}  // namespace

namespace {
nlohmann::json Train(const TrainRequest& req);
}  // namespace

// A config that names a dynamics kind (or w kind) without the sections its recipe reads is
// caller data: an InputError naming the missing member, not an internal failure.
nlohmann::json RunTraining(const TrainRequest& req) {
  try {
    return Train(req);
  } catch (const nlohmann::json::out_of_range& e) {
    throw InputError(std::string("the configuration lacks what its dynamics and w kinds need (") +
                         e.what() + ")",
                     "config");
  } catch (const nlohmann::json::type_error& e) {
    throw InputError(std::string("a configuration value has the wrong type (") + e.what() + ")",
                     "config");
  }
}

namespace {

// The inputs of one training run: the request, its merged config, the system and its data.
struct TrainInputs {
  const TrainRequest& req;
  const json& config;
  const TrueSystem& sys;
  const Dataset& train;
  const Dataset* dist;   // the disturbance data, when given
  const Dataset* val;    // the validation data, when given
  const Dataset& wdata;  // the rows w is fitted on: the disturbance data, else the training data
  int n, m;              // the system's state and input dimensions
};

// What a training run builds step by step: the model's parts and the figures it reports.
struct TrainState {
  json quality, provenance, timings;
  std::vector<std::string> solver_log;
  std::unique_ptr<Dynamics> dynamics;
  std::unique_ptr<Metric> metric;
  double lambda = 0.0;
  Box trusted_x;  // the trusted state box the controller is designed and checked on
  std::unique_ptr<DisturbanceBound> wbound;
  // The controller's gain, when the design has one (flat gain or bounded gain).
  std::unique_ptr<LinearFeedbackGain> gain;
  std::unique_ptr<FlatFeedbackGain> flat_gain;
  std::vector<int> gain_positions;
};

// Records the tool, seed, configuration and data files of the run in s->provenance.
void RecordProvenance(const TrainInputs& in, TrainState* s) {
  const TrainRequest& req = in.req;
  s->provenance["tool"] = "safed train";
  s->provenance["seed"] = std::to_string(req.seed);
  s->provenance["config"] = in.config;
  s->provenance["training_data"] = FileInfo(req.data, in.train);
  if (in.dist) s->provenance["disturbance_data"] = FileInfo(req.disturbance_data, *in.dist);
  if (in.val) s->provenance["validation_data"] = FileInfo(req.validation_data, *in.val);
}

// The "thrust_vector" recipe: the thrust-vector model by least squares on the configured
// trusted box; its metric must be "flat_gain".
void FitThrustVectorModel(const TrainInputs& in, TrainState* s) {
  // The model its physics needs; the flat-gain controller is designed against w, below.
  const auto t = Clock::now();
  s->dynamics = FitThrustVector(in.train, in.req.data, &s->quality);
  s->timings["least_squares_s"] = Seconds(t);
  s->trusted_x = TrustedBoxFromConfig(in.config.at("domain"), s->trusted_x, "domain");
  if (in.config.at("metric") != "flat_gain") {
    throw InputError(
        "thrust_vector dynamics are not control-affine: the metric must be "
        "\"flat_gain\", got " +
            in.config.at("metric").dump(),
        "config: field 'metric'");
  }
}

// The "linear" recipe: A, B, c by least squares and the constant CCM of the min-norm
// controller (bisection on lambda).
void FitLinearModel(const TrainInputs& in, TrainState* s) {
  const TrainRequest& req = in.req;
  const Dataset& train = in.train;
  if (in.config.at("metric") != "constant") {
    throw InputError(
        "linear dynamics come with the constant CCM of the min-norm controller: the "
        "metric must be \"constant\", got " +
            in.config.at("metric").dump(),
        "config: field 'metric'");
  }
  auto t = Clock::now();
  const LinearFit fit = FitLinearLeastSquares(train.x, train.u, train.xdot, req.data);
  s->dynamics = std::make_unique<LinearDynamics>(fit.a, fit.b, fit.c);
  s->timings["least_squares_s"] = Seconds(t);
  s->quality["least_squares_rms_residual"] = fit.rms_residual;
  Say(req.quiet, "least squares: A, B, c fitted, rms residual " + FormatDouble(fit.rms_residual));
  t = Clock::now();
  const ConstantCcmOptions co = SdpOptions(in.config.at("ccm"));
  const ConstantCcmResult ccm = SolveConstantCcm(fit.a, fit.b, co);
  s->timings["ccm_s"] = Seconds(t);
  for (const std::string& line : ccm.log) Say(req.quiet, "ccm: " + line);
  if (!ccm.feasible) {
    throw CheckRefused("no constant CCM found for the learned linear model (no lambda in (0, " +
                           FormatDouble(co.lambda_upper) + "] feasible)",
                       req.data);
  }
  s->metric = std::make_unique<ConstantMetric>(ccm.w);
  s->lambda = ccm.lambda;
  s->quality["ccm_solver"] = {{"method", "bisection on lambda; Ipopt on Cholesky-factored slacks"},
                              {"lambda", ccm.lambda},
                              {"lambda_max_feasible", ccm.lambda_max_feasible},
                              {"lambda_fraction", co.lambda_fraction},
                              {"lambda_first_infeasible", ccm.lambda_infeasible},
                              {"max_eig_c1", ccm.max_eig_c1},
                              {"W_eig_min", ccm.w_eig_min},
                              {"W_eig_max", ccm.w_eig_max},
                              {"cond_max", co.cond_max},
                              {"margin", co.margin},
                              {"solves", ccm.solves}};
  // The per-step log (Ipopt statuses of rejected steps can differ between runs at the last
  // digits, through the threaded linear algebra) goes to the summary, not into model.json.
  s->solver_log = ccm.log;
}

// The "known_nominal" recipe: the quadrotor's nominal model on its near-hover trusted box,
// with a neural or constant CCM ("flat_gain": designed against w, below).
void KnownNominalModel(const TrainInputs& in, TrainState* s) {
  const TrainRequest& req = in.req;
  const json& config = in.config;
  // The known nominal model (nothing to train) and a constant CCM over the trusted box.
  s->dynamics = std::make_unique<Quad10dNominalDynamics>();
  s->trusted_x = Quad10dTrustedBox(config.at("domain"), in.sys.data_domain());
  auto t = Clock::now();
  const std::string kind = config.at("metric").get<std::string>();
  if (kind == "neural") {
    // The paper's neural CCM on the known nominal model: W(vx, vy, vz) (g = [0; I_4]) over
    // the trusted box.
    s->metric = TrainNeuralMetric(*s->dynamics, {3, 4, 5}, s->trusted_x, config.at("neural_ccm"),
                                  req, &s->lambda);
    s->timings["ccm_s"] = Seconds(t);
  } else if (kind == "constant") {
    const PlanarCcmOptions po = RobustCcmOptions(config.at("ccm"), req.seed + 1);
    ConstantCcmTrainResult cr = TrainRobustConstantCcm(*s->dynamics, s->trusted_x, po);
    s->timings["ccm_s"] = Seconds(t);
    s->quality["ccm_solver"] = cr.info;
    if (!cr.metric) {
      throw InputError("no constant CCM on " + std::to_string(cr.states) +
                           " sampled states of the trusted box (cond_max " +
                           FormatDouble(po.sdp.cond_max) + ")",
                       "config: field 'ccm'");
    }
    Say(req.quiet, "ccm: constant W, lambda " + FormatDouble(cr.lambda) + " on " +
                       std::to_string(cr.states) + " states");
    s->solver_log = cr.log;
    s->metric = std::move(cr.metric);
    s->lambda = cr.lambda;
  } else if (kind != "flat_gain") {  // flat_gain: designed against w, below
    throw InputError(
        "the known nominal model's metric must be \"flat_gain\", \"constant\" (SDP) or "
        "\"neural\", got \"" +
            kind + "\"",
        "config: field 'metric'");
  }
}

// The "network_f_constant_g" recipe: f a network (MSE) with g = [0; I], and a planar (SDP)
// or neural CCM ("planar_gain": metric and gain designed against w, below).
void NetworkFModel(const TrainInputs& in, TrainState* s) {
  const TrainRequest& req = in.req;
  const json& config = in.config;
  const Dataset& train = in.train;
  const int n = in.n, m = in.m;
  const std::string kind = config.at("metric").get<std::string>();
  if (kind != "planar" && kind != "neural" && kind != "planar_gain") {
    throw InputError(
        "a network f's metric must be \"planar\" (SDP), \"planar_gain\" (metric and "
        "gain by SDP) or \"neural\", got \"" +
            kind + "\"",
        "config: field 'metric'");
  }
  auto t = Clock::now();
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(n, m);
  g.bottomRows(m).setIdentity();
  const Eigen::MatrixXd target = train.xdot - train.u * g.transpose();
  const json& fc = config.at("f");
  EpochPrinter fp("f (MSE)", req.quiet);
  double f_repro = 0.0;
  FitOptions fo = Fit(fc, req.seed, req.quiet, "f");
  fo.reproduction_error = &f_repro;
  Mlp f = TrainMeanNetwork(train.x, target, Spec(fc), fo, std::ref(fp));
  s->timings["f_s"] = Seconds(t);
  s->quality["f_reproduction_max_abs"] = f_repro;
  t = Clock::now();
  s->dynamics = std::make_unique<NetworkConstantGDynamics>(f, g);
  if (kind == "planar_gain") {
    s->trusted_x = TrustedBoxFromConfig(config.at("bounded_gain"), s->trusted_x, "bounded_gain");
    // Designed against w, after it (below).
  } else if (kind == "planar") {
    const PlanarCcmOptions po = RobustCcmOptions(config.at("planar_ccm"), req.seed + 1);
    PlanarCcmResult pc = TrainPlanarCcm(*s->dynamics, in.sys.data_domain(), po);
    s->timings["ccm_s"] = Seconds(t);
    s->quality["ccm_solver"] = pc.info;
    if (!pc.metric) {
      throw InputError("the planar CCM is infeasible on " + std::to_string(pc.states) +
                           " sampled states (cond_max " + FormatDouble(po.sdp.cond_max) + ")",
                       "planar_ccm");
    }
    s->solver_log = pc.log;
    s->metric = std::move(pc.metric);
    s->lambda = pc.lambda;
  } else {
    s->metric = TrainNeuralMetric(*s->dynamics, {0, 1, 2}, in.sys.data_domain(), config.at("ccm"),
                                  req, &s->lambda);
    s->timings["ccm_s"] = Seconds(t);
  }
}

// The dynamics (and the metric, for the recipes that train one before w) by the recipe of
// `dynamics_kind`.
void FitDynamicsAndMetric(const TrainInputs& in, const std::string& dynamics_kind, TrainState* s) {
  if (dynamics_kind == "thrust_vector") {
    FitThrustVectorModel(in, s);
  } else if (dynamics_kind == "linear") {
    FitLinearModel(in, s);
  } else if (dynamics_kind == "known_nominal") {
    KnownNominalModel(in, s);
  } else {  // network_f_constant_g (config.cc accepts no other kind)
    NetworkFModel(in, s);
  }
}

// A constant w from the largest residuals inside the trusted domain (config "w_constant").
void FitConstantW(const TrainInputs& in, TrainState* s) {
  // Constant w: per component (1 + margin) times the largest |xdot - hhat| over the w rows
  // inside D (the minimiser of the hinge term alone is that maximum), at least the floor.
  // Why both: yaw's row is exact, and without a floor its w would be rounding noise on which
  // Z of the phi EVT sits; without the margin each component's w falls short of its noise
  // bound by a different sliver, and Z's upper tail is a mixture of those components (the
  // GEV fit of the batch maxima is rejected). With it every component's excess ends below
  // 0 and phi's EVT verifies that.
  auto t = Clock::now();
  const Dataset in_d = RowsInside(in.wdata, s->trusted_x, in.sys.input_set());
  if (in_d.size() < kMinRows) {
    throw InputError("too few rows inside the trusted domain (" + std::to_string(in_d.size()) +
                         ", need at least " + std::to_string(kMinRows) + ")",
                     (in.dist ? in.req.disturbance_data : in.req.data));
  }
  const json& wc = in.config.at("w_constant");
  const Eigen::VectorXd wb = ((1.0 + wc.at("margin").get<double>()) *
                              AbsResidual(*s->dynamics, in_d).colwise().maxCoeff().transpose())
                                 .cwiseMax(wc.at("floor").get<double>());
  s->wbound = std::make_unique<ConstantDisturbanceBound>(wb, in.m);
  s->timings["w_s"] = Seconds(t);
  s->quality["w_constant"] = {{"rows_in_domain", in_d.size()},
                              {"floor", wc.at("floor").get<double>()},
                              {"margin", wc.at("margin").get<double>()},
                              {"w", std::vector<double>(wb.data(), wb.data() + wb.size())}};
}

// Shuffles the rows of `wdata` (whole trajectories for rollout data, single rows otherwise)
// with Rng(seed) into *order, fitting rows first; returns the number of calibration rows at
// the back (groups taken from the back until at least target_cal rows).
Eigen::Index SplitForCalibration(const Dataset& wdata, Eigen::Index target_cal, std::uint64_t seed,
                                 std::vector<Eigen::Index>* order) {
  Eigen::Index n_cal = 0;
  std::vector<std::vector<Eigen::Index>> groups;
  if (wdata.has_rollout_columns) {
    std::map<std::int64_t, std::size_t> index;
    for (Eigen::Index i = 0; i < wdata.size(); ++i) {
      auto [it, fresh] = index.emplace(wdata.traj[i], groups.size());
      if (fresh) groups.emplace_back();
      groups[it->second].push_back(i);
    }
  } else {
    for (Eigen::Index i = 0; i < wdata.size(); ++i) groups.push_back({i});
  }
  Rng rng(seed);
  for (std::size_t i = groups.size() - 1; i > 0; --i) {
    std::swap(groups[i], groups[static_cast<std::size_t>(rng.UniformIndex(i + 1))]);
  }
  // Calibration groups from the back until target_cal rows; fitting rows first in `order`.
  std::size_t split = groups.size();
  while (split > 1 && n_cal < target_cal)
    n_cal += static_cast<Eigen::Index>(groups[--split].size());
  for (const auto& grp : groups) order->insert(order->end(), grp.begin(), grp.end());
  return n_cal;
}

// A network w by hinge loss (config "w") on the selected inputs `w_inputs`, fitted on part of
// the rows and calibrated on the rest (CalibrateW).
void FitNetworkW(const TrainInputs& in, const std::vector<int>& w_inputs, TrainState* s) {
  const TrainRequest& req = in.req;
  const Dataset& wdata = in.wdata;
  // Disturbance bound w by hinge loss on |xdot - hhat|.
  auto t = Clock::now();
  const json& wc = in.config.at("w");
  EpochPrinter wp("w (hinge)", req.quiet);
  double w_repro = 0.0;
  FitOptions wo = Fit(wc, req.seed + 2, req.quiet, "w");
  wo.reproduction_error = &w_repro;
  const Eigen::MatrixXd abs_r = AbsResidual(*s->dynamics, wdata);
  // Deterministic split into fitting and calibration rows. Rollout data is split by whole
  // trajectories (rows of one trajectory are correlated; calibration rows must be
  // independent of the fitting rows); uniform data by rows.
  const Eigen::Index target_cal = static_cast<Eigen::Index>(
      std::floor(wc.at("calibration_fraction").get<double>() * static_cast<double>(wdata.size())));
  std::vector<Eigen::Index> order;
  const Eigen::Index n_cal = SplitForCalibration(wdata, target_cal, req.seed + 6, &order);
  auto rows_of = [&](const Eigen::MatrixXd& m, Eigen::Index from, Eigen::Index to) {
    Eigen::MatrixXd out(to - from, m.cols());
    for (Eigen::Index i = from; i < to; ++i) out.row(i - from) = m.row(order[i]);
    return out;
  };
  const Eigen::Index n_fit = wdata.size() - n_cal;
  // w's inputs: the selected columns of [x; u] (config "w_inputs"), all when absent.
  const Eigen::MatrixXd features = SelectColumns(wdata, w_inputs);
  const Eigen::MatrixXd none(wdata.size(), 0);
  Mlp wfit = TrainDisturbanceNetwork(rows_of(features, 0, n_fit), rows_of(none, 0, n_fit),
                                     rows_of(abs_r, 0, n_fit), Spec(wc),
                                     wc.at("size_penalty").get<double>(), wo, std::ref(wp));
  json calibration;
  Mlp wnet = CalibrateW(wfit, rows_of(features, n_fit, wdata.size()),
                        rows_of(none, n_fit, wdata.size()), rows_of(abs_r, n_fit, wdata.size()),
                        wc.at("calibration_coverage").get<double>(), calibration);
  s->quality["w_calibration"] = calibration;
  s->timings["w_s"] = Seconds(t);
  s->quality["w_reproduction_max_abs"] = w_repro;
  s->wbound = std::make_unique<NetworkDisturbanceBound>(std::move(wnet), in.n, in.m, w_inputs);
}

// The disturbance bound w: constant (config "w_kind") or a network on the config's
// "w_inputs".
void FitDisturbanceBound(const TrainInputs& in, TrainState* s) {
  std::vector<int> w_inputs;
  if (in.config.contains("w_inputs")) {
    for (const json& i : in.config.at("w_inputs")) w_inputs.push_back(i.get<int>());
  }
  const bool constant_w = in.config.value("w_kind", std::string("network")) == "constant";
  if (constant_w) {
    FitConstantW(in, s);
  } else {
    FitNetworkW(in, w_inputs, s);
  }
}

// The flat-gain design against w (config "flat_gain"): the flat metric, its gain and rate.
void DesignFlatGainController(const TrainInputs& in, TrainState* s) {
  const auto t = Clock::now();
  const FlatGainDesign d =
      DesignFlat(*s->dynamics->flat_outputs(), *s->wbound, s->trusted_x, in.sys.input_set(),
                 in.config.at("flat_gain"), &s->gain_positions);
  s->timings["ccm_s"] = Seconds(t);
  s->quality["ccm_solver"] = d.info;
  Say(in.req.quiet, "flat gain: poles per chain " + nlohmann::json(d.omegas_per_s).dump() +
                        ", lambda " + FormatDouble(d.lambda) + ", largest tube / target " +
                        FormatDouble(d.max_ratio));
  s->metric = std::make_unique<FlatMetric>(d.p, *s->dynamics->flat_outputs());
  s->flat_gain = std::make_unique<FlatFeedbackGain>(
      d.k, *s->dynamics->flat_outputs(), FlatSampling{d.control_period_s, d.nominal_input_abs});
  s->lambda = d.lambda;
  s->quality["c1"] = {{"method", "exact: one constant matrix in the flat coordinates"},
                      {"max_eig_c1", FlatContractionC1(*s->flat_gain, d.p, s->lambda)}};
}

// The bounded-gain design against w (config "bounded_gain"): metric, gain and rate by one SDP.
void DesignBoundedGainController(const TrainInputs& in, TrainState* s) {
  const auto t = Clock::now();
  const json& bg = in.config.at("bounded_gain");
  const Eigen::VectorXd design =
      DesignDisturbance(*s->wbound, RowsInside(in.wdata, s->trusted_x, in.sys.input_set()),
                        bg.at("design_quantile").get<double>(), bg.at("design_phi").get<double>());
  const BoundedGainOptions go = GainOptions(bg, design, in.req.seed + 7);
  BoundedGainResult r = TrainBoundedGainCcm(*s->dynamics, s->trusted_x, go);
  s->timings["ccm_s"] = Seconds(t);
  s->quality["ccm_solver"] = r.info;
  if (!r.metric) {
    throw InputError("no bounded-gain design on " + std::to_string(r.states) +
                         " sampled states: " + r.sdp.summary.message,
                     "config: field 'bounded_gain'");
  }
  // Certified at a fraction of the design rate: the closed-loop condition then holds with
  // the margin 2 (1 - fraction) lambda W on the design's states, room for the EVT bound.
  s->lambda = bg.at("lambda_fraction").get<double>() * r.lambda;
  s->solver_log = r.log;
  Say(in.req.quiet, "bounded gain: lambda " + FormatDouble(s->lambda) + " (design " +
                        FormatDouble(r.lambda) + "), largest steady extent / target " +
                        FormatDouble(r.sdp.evaluation.max_ratio) + " on " +
                        std::to_string(r.states) + " states");
  s->metric = std::move(r.metric);
  s->gain = std::make_unique<LinearFeedbackGain>(r.gain->k_body(), *s->metric);
  for (const json& i : bg.at("position_indices")) s->gain_positions.push_back(i.get<int>());
}

// The quality figures of the trained model: hinge coverage of w, the nominal model's error
// and the contraction condition C1 (unless the flat gain reported it exactly).
void RecordQuality(const TrainInputs& in, TrainState* s) {
  // Hinge coverage on the rows inside D (w is a claim about D only; for the crazyflie's ball
  // domain, rows of its data box).
  const Box& du = in.sys.input_set();
  s->quality["hinge_training"] = HingeCoverage(
      *s->dynamics, *s->wbound, RowsInside(in.wdata, s->trusted_x, du), "training (w), rows in D");
  if (in.val) {
    s->quality["hinge_validation"] = HingeCoverage(
        *s->dynamics, *s->wbound, RowsInside(*in.val, s->trusted_x, du), "validation, rows in D");
  }
  s->quality["nominal_error"] = NominalError(*s->dynamics, in.sys, in.req.seed + 3);
  const auto t_c1 = Clock::now();
  if (!s->flat_gain) {
    s->quality["c1"] = C1Quality(*s->dynamics, *s->metric, s->gain.get(), s->lambda, s->trusted_x,
                                 100000, in.req.seed + 4);
  }
  s->timings["c1_check_s"] = Seconds(t_c1);
}

// The bundle's domain D: a union of balls for linear dynamics with validation data, the
// trusted box x U otherwise; *domain_info describes it.
json ModelDomain(const TrainInputs& in, const std::string& dynamics_kind, const Box& trusted_x,
                 json* domain_info) {
  json domain;
  if (dynamics_kind == "linear" && in.val) {
    domain = BallDomain(in.train, *in.val, in.config.at("domain").at("max_centers").get<int>(),
                        in.req.seed + 5, *domain_info);
  } else {
    domain = BoxDomain(trusted_x, in.sys.input_set());
    *domain_info = {{"kind", "box"},
                    {"note", dynamics_kind == "known_nominal"
                                 ? "the near-hover part of the data domain (config 'domain') x U"
                             : trusted_x.lower != in.sys.data_domain().lower ||
                                     trusted_x.upper != in.sys.data_domain().upper
                                 ? "the data domain narrowed by the config x U"
                                 : "the system's data domain x U"}};
  }
  return domain;
}

nlohmann::json Train(const TrainRequest& req) {
  const auto t0 = Clock::now();
  if (!TrainSupported(req.system)) DefaultTrainConfig(req.system);  // throws, naming it
  const json config = ReadConfig(req);
  const std::unique_ptr<TrueSystem> sys =
      MakeTrueSystem(req.system, JackalTerrain::kSmooth);  // terrain: for the jackal's f only
  const Dataset train = Read(req.data, *sys, "--data");
  std::optional<Dataset> dist, val;
  if (!req.disturbance_data.empty()) dist = Read(req.disturbance_data, *sys, "--disturbance-data");
  if (!req.validation_data.empty()) val = Read(req.validation_data, *sys, "--validation-data");
  if (fs::exists(req.out_dir) && !fs::is_directory(req.out_dir)) {
    throw InputError("exists and is not a folder", req.out_dir + " (--out)");
  }
  const TrainInputs in{req,
                       config,
                       *sys,
                       train,
                       dist ? &*dist : nullptr,
                       val ? &*val : nullptr,
                       dist ? *dist : train,
                       sys->state_dim(),
                       sys->input_dim()};
  TrainState s;
  RecordProvenance(in, &s);
  s.trusted_x = sys->data_domain();  // D_x when it is a box (all but the crazyflie's balls)

  // The recipe follows the model's kind (config "dynamics"; each system's default names its
  // own), not the system's name.
  const std::string dynamics_kind = config.at("dynamics").get<std::string>();
  RequireDimensions(dynamics_kind, in.n, in.m);
  FitDynamicsAndMetric(in, dynamics_kind, &s);

  FitDisturbanceBound(in, &s);

  // The flat-gain controller on the dynamics' flat outputs (docs/tracking.md).
  if (!s.metric && s.dynamics->flat_outputs()) DesignFlatGainController(in, &s);
  // The bounded-gain controller: metric and gain by one SDP against w (docs/tracking.md).
  if (!s.metric) DesignBoundedGainController(in, &s);

  // Quality figures.
  RecordQuality(in, &s);

  json domain_info;
  const json domain = ModelDomain(in, dynamics_kind, s.trusted_x, &domain_info);
  s.quality["domain"] = domain_info;
  // Timings go to the summary only, not into model.json: the bundle's bytes depend on the
  // data, configuration and seed alone (deterministic training).
  s.provenance["quality"] = s.quality;

  WriteBundleAtomically(req.out_dir, [&](const std::string& dir) {
    WriteModelBundle(dir, sys->description(), *s.dynamics, *s.wbound, *s.metric, s.lambda,
                     s.provenance, DType::kF64, domain,
                     {s.gain.get(), s.flat_gain.get(), s.gain_positions});
    LoadModelBundle(dir);  // everything written must load
  });
  Say(req.quiet, "bundle written to " + req.out_dir);
  s.timings["total_s"] = Seconds(t0);
  s.quality["timings"] = s.timings;
  if (!s.solver_log.empty()) s.quality["ccm_solver"]["log"] = s.solver_log;
  return std::move(s.quality);
}

}  // namespace

}  // namespace safed::learn
