#include "experiment/toy1d_figure.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "common/error.h"
#include "common/file_io.h"
#include "common/numbers.h"
#include "common/progress.h"
#include "common/rng.h"
#include "common/sha256.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/true_system.h"
#include "reports/svg.h"
#include "verify/evt/endpoint_bound.h"
#include "verify/evt/gev.h"
#include "verify/evt/gev_fit.h"
#include "verify/evt/gof.h"

namespace safed::experiment {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr std::uint64_t kTrainStream = 0x747261696eull;  // "train"
constexpr std::uint64_t kValidStream = 0x76616c6964ull;  // "valid"
constexpr std::uint64_t kPairStream = 0x7061697273ull;   // "pairs"
constexpr std::size_t kLipschitzBatch = 100;             // as the certifier's baseline

struct SplineModel {
  std::vector<double> knots;
  Eigen::VectorXd a;  // one per knot, then the constant
  double beta = 0.0;
  double c0 = 0.0, c1 = 0.0;  // w = c0 + c1 |x|
  double F(double x) const {  // the x part: sum_j a_j relu(x - k_j) + a_0
    double f = a[static_cast<Eigen::Index>(knots.size())];
    for (std::size_t j = 0; j < knots.size(); ++j)
      f += a[static_cast<Eigen::Index>(j)] * std::max(0.0, x - knots[j]);
    return f;
  }
  double H(double x, double u) const { return F(x) + beta * u; }
  double W(double x) const { return c0 + c1 * std::abs(x); }
};

Eigen::MatrixXd Features(const SplineModel& m, const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
  const Eigen::Index n = x.size(), k = static_cast<Eigen::Index>(m.knots.size());
  Eigen::MatrixXd z(n, k + 2);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < k; ++j)
      z(i, j) = std::max(0.0, x[i] - m.knots[static_cast<std::size_t>(j)]);
    z(i, k) = 1.0;
    z(i, k + 1) = u[i];
  }
  return z;
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(
      v.size() - 1,
      static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - (q > 0 ? 1 : 0));
  return v[i];
}

Dataset Generate(const TrueSystem& system, std::int64_t rows, std::uint64_t seed,
                 const std::string& path) {
  GenerateOptions g;
  g.system = system.name();
  g.num_samples = rows;
  g.seed = seed;
  g.mode = SampleMode::kUniform;
  WriteDataset(GenerateDataset(system, g), path);
  return ReadDataset(path, system.description());
}

// Creates the output folder; throws InputError when it cannot be created or is unwritable.
void CreateOutputFolder(const std::string& out) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out)) {
    throw InputError("cannot create the output folder (" +
                         (ec ? ec.message() : std::string("not a folder")) + ")",
                     out);
  }
  CheckWritablePath(out + "/results.json");
}

// The run's seeds: StreamSeed(seed, stream, 0) for each stream.
struct Toy1dSeeds {
  std::uint64_t train, valid, pair;
};

// The two data sets, and D = xs x us (the data box).
struct Toy1dData {
  const Dataset& train;
  const Dataset& valid;
  const Box& xs;
  const Box& us;
};

// The fitted model, and its residuals r = |xdot - hhat| on the training rows.
struct FittedModel {
  SplineModel m;
  Eigen::VectorXd r;
};

// The model (least squares on the spline features) and w, fitted on the training rows.
FittedModel FitModel(const Dataset& train, const Box& xs, const Toy1dFigureOptions& o) {
  // The model: least squares on the spline features.
  SplineModel m;
  for (int j = 0; j < o.num_knots; ++j)
    m.knots.push_back(xs.lower[0] + (xs.upper[0] - xs.lower[0]) * j / o.num_knots);
  const Eigen::MatrixXd z = Features(m, train.x.col(0), train.u.col(0));
  const Eigen::VectorXd theta = z.colPivHouseholderQr().solve(train.xdot.col(0));
  m.a = theta.head(o.num_knots + 1);
  m.beta = theta[o.num_knots + 1];
  // w = c0 + c1 |x|: least squares of |r| on (1, |x|), c1 >= 0, then c0 raised to the coverage.
  const Eigen::VectorXd r = (train.xdot.col(0) - z * theta).cwiseAbs();
  {
    Eigen::MatrixXd y(r.size(), 2);
    y.col(0).setOnes();
    y.col(1) = train.x.col(0).cwiseAbs();
    const Eigen::Vector2d c = y.colPivHouseholderQr().solve(r);
    m.c1 = std::max(0.0, c[1]);
    std::vector<double> excess;
    for (Eigen::Index i = 0; i < r.size(); ++i)
      excess.push_back(r[i] - m.c1 * std::abs(train.x(i, 0)));
    m.c0 = std::max(0.0, Quantile(excess, o.w_coverage));
  }
  return {m, r};
}

// The model's error xdot - hhat on every validation row, and Z = |error| - w on those in D.
struct ValidationErrors {
  std::vector<double> zvals, err;
  std::vector<Eigen::Index> rows_in_d;
};

// The model's errors on the validation rows.
ValidationErrors ErrorsOnValidation(const SplineModel& m, const Dataset& valid, const Box& xs,
                                    const Box& us) {
  ValidationErrors errors;
  std::vector<double>& zvals = errors.zvals;
  std::vector<double>& err = errors.err;
  std::vector<Eigen::Index>& rows_in_d = errors.rows_in_d;
  for (Eigen::Index i = 0; i < valid.size(); ++i) {
    const double x = valid.x(i, 0), u = valid.u(i, 0);
    const double e = valid.xdot(i, 0) - m.H(x, u);
    err.push_back(e);
    if (xs.Contains(valid.x.row(i).transpose()) && us.Contains(valid.u.row(i).transpose())) {
      zvals.push_back(std::abs(e) - m.W(x));
      rows_in_d.push_back(i);
    }
  }
  return errors;
}

// phi (infinite unless certified) and its results member.
struct PhiBound {
  double phi = std::numeric_limits<double>::infinity();
  json results;
};

// The EVT bound of the batch maxima of Z; certified only when bounded and the fit passes.
PhiBound BoundPhi(const std::vector<double>& zvals, const Toy1dFigureOptions& o) {
  PhiBound bound;
  double& phi = bound.phi;
  const std::size_t batch = zvals.size() / static_cast<std::size_t>(o.phi_batches);
  if (batch < 1)
    throw InputError(
        "too few validation rows inside D for " + std::to_string(o.phi_batches) + " batches",
        "validation rows");
  const evt::BatchMaxima bm = evt::ComputeBatchMaxima(zvals, batch);
  const evt::GevFitSummary fit = evt::FitGev(bm.maxima);
  evt::BoundOptions bo;
  bo.confidence = o.confidence;
  const evt::BoundSummary b = evt::UpperBoundOfMaximum(bm.maxima, fit, bo);
  const evt::GofSummary gof = evt::GevGoodnessOfFit(bm.maxima, fit);
  const bool bounded = b.status == evt::BoundStatus::kBounded && gof.gating_pvalue >= 0.05;
  if (bounded) phi = std::max(0.0, b.upper_bound);
  bound.results = {
      {"bound", FiniteOrNull(bounded ? phi : std::numeric_limits<double>::infinity())},
      {"raw_bound", FiniteOrNull(b.upper_bound)},
      {"certified", bounded},
      {"reason",
       bounded ? ""
               : (b.status == evt::BoundStatus::kBounded ? "goodness of fit rejected" : b.reason)},
      {"xi", FiniteOrNull(fit.params.xi)},
      {"mu", FiniteOrNull(fit.params.mu)},
      {"sigma", FiniteOrNull(fit.params.sigma)},
      {"gof_pvalue", FiniteOrNull(gof.gating_pvalue)},
      {"sample_maximum", FiniteOrNull(b.sample_maximum)},
      {"num_batches", static_cast<int>(bm.maxima.size())},
      {"batch_size", static_cast<int>(batch)},
      {"confidence", o.confidence},
      {"method", b.method},
      {"note",
       "phi = max(bound, 0) as the certifier does; certified only with the bootstrap p >= 0.05"}};
  return bound;
}

// Slopes of the model error between validation pairs, and each pair's distance.
struct PairSlopes {
  std::vector<double> slopes, pair_distance;
};

// o.lipschitz_pairs pairs of validation rows (Rng seeded with `pair_seed`) and their slopes.
PairSlopes SamplePairSlopes(const Dataset& valid, const std::vector<double>& err,
                            std::uint64_t pair_seed, const Toy1dFigureOptions& o) {
  PairSlopes pairs;
  std::vector<double>& slopes = pairs.slopes;
  std::vector<double>& pair_distance = pairs.pair_distance;
  // Half the pairs at random, half a row and its nearest row (L1 in (x, u)) among the
  // `kNeighbourWindow` rows on each side in x order, so that the distances reach down to the
  // data's spacing, where the slopes grow without bound.
  constexpr Eigen::Index kNeighbourWindow = 32;
  std::vector<Eigen::Index> by_x(static_cast<std::size_t>(valid.size()));
  for (Eigen::Index i = 0; i < valid.size(); ++i) by_x[static_cast<std::size_t>(i)] = i;
  std::sort(by_x.begin(), by_x.end(),
            [&](Eigen::Index a, Eigen::Index b) { return valid.x(a, 0) < valid.x(b, 0); });
  auto dist = [&](Eigen::Index i, Eigen::Index j) {
    return std::abs(valid.x(i, 0) - valid.x(j, 0)) + std::abs(valid.u(i, 0) - valid.u(j, 0));
  };
  Rng rng(pair_seed);
  const std::uint64_t n = static_cast<std::uint64_t>(valid.size());
  while (static_cast<std::int64_t>(slopes.size()) < o.lipschitz_pairs) {
    const bool neighbour = slopes.size() % 2 == 1;
    const Eigen::Index pos = static_cast<Eigen::Index>(rng.UniformIndex(n));
    const Eigen::Index i = by_x[static_cast<std::size_t>(pos)];
    Eigen::Index j = static_cast<Eigen::Index>(rng.UniformIndex(n));
    if (neighbour) {
      double best = INFINITY;
      for (Eigen::Index q = std::max<Eigen::Index>(0, pos - kNeighbourWindow);
           q <= std::min<Eigen::Index>(valid.size() - 1, pos + kNeighbourWindow); ++q) {
        const Eigen::Index c = by_x[static_cast<std::size_t>(q)];
        if (c != i && dist(i, c) < best) best = dist(i, c), j = c;
      }
    }
    const double d = dist(i, j);
    if (i == j || !(d > 0)) continue;
    slopes.push_back(std::abs(err[static_cast<std::size_t>(i)] - err[static_cast<std::size_t>(j)]) /
                     d);
    pair_distance.push_back(d);
  }
  return pairs;
}

// The Lipschitz baseline's results member: the EVT bound of the slopes' batch maxima.
json BoundLipschitzConstant(const std::vector<double>& slopes, double confidence) {
  const evt::BatchMaxima bm = evt::ComputeBatchMaxima(slopes, kLipschitzBatch);
  const evt::GevFitSummary fit = evt::FitGev(bm.maxima);
  evt::BoundOptions bo;
  bo.confidence = confidence;
  const evt::BoundSummary b = evt::UpperBoundOfMaximum(bm.maxima, fit, bo);
  const bool finite = b.status == evt::BoundStatus::kBounded;
  return {{"xi", FiniteOrNull(fit.params.xi)},
          {"finite", finite},
          {"bound", FiniteOrNull(finite ? b.upper_bound : INFINITY)},
          {"reason", finite ? "" : b.reason},
          {"num_pairs", static_cast<int>(slopes.size())},
          {"batch_size", static_cast<int>(kLipschitzBatch)},
          {"largest_slope", FiniteOrNull(*std::max_element(slopes.begin(), slopes.end()))}};
}

// On a grid of D's x range at u = 0: hhat with its band +- (w + phi), and the true h +- b.
struct BandGrid {
  std::vector<double> gx, gf, gup, glo, gtrue, gtrue_up, gtrue_lo;
  double max_excess_true = -INFINITY;  // how the band compares with the true noise bound on D
};

// The band and the true noise bound on the grid, for the figure and the comparison.
BandGrid BandOnGrid(const SplineModel& m, const TrueSystem& system, const Box& xs, double phi) {
  BandGrid g;
  double& max_excess_true = g.max_excess_true;
  const int grid = 601;
  for (int k = 0; k < grid; ++k) {
    const double x = xs.lower[0] + (xs.upper[0] - xs.lower[0]) * k / (grid - 1);
    const Eigen::VectorXd xv = Eigen::VectorXd::Constant(1, x), u0 = Eigen::VectorXd::Zero(1);
    const double f = m.H(x, 0.0), band = m.W(x) + (std::isfinite(phi) ? phi : 0.0);
    const double h = system.Nominal(xv, u0)[0], b = system.NoiseBound(xv)[0];
    g.gx.push_back(x);
    g.gf.push_back(f);
    g.gup.push_back(f + band);
    g.glo.push_back(f - band);
    g.gtrue.push_back(h);
    g.gtrue_up.push_back(h + b);
    g.gtrue_lo.push_back(h - b);
    max_excess_true = std::max({max_excess_true, (h + b) - (f + band), (f - band) - (h - b)});
  }
  return g;
}

// results.json.
json Toy1dResultsJson(const std::string& out, const Toy1dFigureOptions& o, const Toy1dSeeds& seeds,
                      const Toy1dData& data, const FittedModel& fit, const ValidationErrors& errors,
                      const json& phi_json, const json& lip, double max_excess_true) {
  const SplineModel& m = fit.m;
  const Eigen::VectorXd& r = fit.r;
  const Box& xs = data.xs;
  const Box& us = data.us;
  json knots = m.knots, coeffs = json::array();
  for (Eigen::Index i = 0; i < m.a.size(); ++i) coeffs.push_back(m.a[i]);
  return {
      {"format", "safed-toy1d-figure/1"},
      {"system", "toy1d"},
      {"figure",
       "paper Figure 1: data, learned model, verified band w + phi inside D, pairwise slopes"},
      {"model",
       {{"kind",
         "linear spline in x plus beta u (a one-hidden-layer ReLU network with fixed knots), least "
         "squares"},
        {"why",
         "no toy1d bundle exists and this build has no libtorch: fitted here in closed form"},
        {"knots", knots},
        {"coefficients", coeffs},
        {"beta", m.beta},
        {"training_rows", data.train.size()},
        {"training_rms_error", std::sqrt(r.squaredNorm() / static_cast<double>(r.size()))}}},
      {"w",
       {{"kind", "c0 + c1 |x|"}, {"c0", m.c0}, {"c1", m.c1}, {"coverage_target", o.w_coverage}}},
      {"domain",
       {{"x", {xs.lower[0], xs.upper[0]}},
        {"u", {us.lower[0], us.upper[0]}},
        {"kind", "the data domain box"}}},
      {"phi", phi_json},
      {"lipschitz_baseline", lip},
      {"band_vs_true_noise_bound",
       {{"max_true_outside_band_at_u0", FiniteOrNull(max_excess_true)},
        {"note",
         "> 0 where the true h +- b leaves the verified band hhat +- (w + phi) at u = 0 on a grid "
         "of D"}}},
      {"validation",
       {{"rows", data.valid.size()},
        {"rows_in_domain", static_cast<int>(errors.rows_in_d.size())},
        {"sha256", Sha256HexOfFile(out + "/validation.csv")}}},
      {"seeds",
       {{"experiment", std::to_string(o.seed)},
        {"training", std::to_string(seeds.train)},
        {"validation", std::to_string(seeds.valid)},
        {"pairs", std::to_string(seeds.pair)}}}};
}

// The figure of the data (u removed by the model's beta), hhat, the verified band and the true
// h +- b.
reports::PlotSpec DataAndBandPlot(const Dataset& valid, const SplineModel& m, const BandGrid& g,
                                  double phi, const Box& xs, const Toy1dFigureOptions& o) {
  reports::PlotSpec fig{"toy1d: data (u removed by the model's beta), hhat and the verified band",
                        "x",
                        "xdot - beta u",
                        640,
                        420,
                        {},
                        {}};
  std::vector<double> dx, dy;
  const Eigen::Index step = std::max<Eigen::Index>(1, valid.size() / o.figure_points);
  for (Eigen::Index i = 0; i < valid.size(); i += step) {
    dx.push_back(valid.x(i, 0));
    dy.push_back(valid.xdot(i, 0) - m.beta * valid.u(i, 0));
  }
  fig.series.push_back({dx, dy, "#1f77b4", false, false, "validation data"});
  fig.series.push_back({g.gx, g.gtrue_up, "#999999", true, false, "true h + b"});
  fig.series.push_back({g.gx, g.gtrue_lo, "#999999", true, false, "true h - b"});
  fig.series.push_back({g.gx, g.gf, "#ff7f0e", true, false, "hhat(x, 0)"});
  if (std::isfinite(phi)) {
    fig.series.push_back({g.gx, g.gup, "#d62728", true, false, "hhat + w + phi"});
    fig.series.push_back({g.gx, g.glo, "#d62728", true, false, "hhat - w - phi"});
  }
  fig.vertical_lines = {xs.lower[0], xs.upper[0]};
  return fig;
}

// The figure of the pairwise slopes against the pairs' distances (log-log).
reports::PlotSpec SlopePlot(const PairSlopes& pairs, const Toy1dFigureOptions& o) {
  const std::vector<double>& slopes = pairs.slopes;
  reports::PlotSpec sl{"pairwise slopes of the model error",
                       "log10 |x - x'| + |u - u'|",
                       "log10 slope",
                       520,
                       420,
                       {},
                       {}};
  std::vector<double> lx, ly;
  const std::size_t step =
      std::max<std::size_t>(1, slopes.size() / static_cast<std::size_t>(o.figure_points));
  for (std::size_t i = 0; i < slopes.size(); i += step) {
    if (slopes[i] > 0) {
      lx.push_back(std::log10(pairs.pair_distance[i]));
      ly.push_back(std::log10(slopes[i]));
    }
  }
  sl.series.push_back({lx, ly, "#1f77b4", false, false, "slopes"});
  return sl;
}

// report.html: the model, both figures, the table of phi and the Lipschitz baseline, the seeds.
std::string ReportHtml(const Toy1dFigureOptions& o, const Toy1dSeeds& seeds, const json& results,
                       const json& phi_json, const json& lip, const reports::PlotSpec& fig,
                       const reports::PlotSpec& sl) {
  auto t = [](const json& j) {
    return j.is_number() ? reports::HtmlEscape(FormatDouble(j.get<double>()))
                         : std::string("&infin;");
  };
  std::string h =
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>safed toy1d "
      "figure</title><style>body{font-family:sans-serif;"
      "margin:2em;max-width:1250px}.row{display:flex;flex-wrap:wrap;gap:8px}td,th{border:1px solid "
      "#999;padding:3px 6px;"
      "font-size:13px}table{border-collapse:collapse}.note{color:#555;font-size:12px}</style></"
      "head><body>"
      "<h1>toy1d: the paper's Figure 1</h1><p>xdot = -0.5 x + sin(x) + u + eps, |eps| &le; 0.05 + "
      "0.15 |sin(1.5 x)| "
      "(docs/systems.md). Model: " +
      reports::HtmlEscape(results["model"]["kind"].get<std::string>()) + "; " +
      reports::HtmlEscape(results["model"]["why"].get<std::string>()) +
      ". w = " + t(results["w"]["c0"]) + " + " + t(results["w"]["c1"]) +
      " |x|. D = [-3, 3] x [-1, 1] (dashed red lines: its x range).</p><div class=\"row\">" +
      reports::RenderPlot(fig) + reports::RenderPlot(sl) + "</div>";
  h +=
      "<table><tr><th>quantity</th><th>value</th></tr><tr><td>phi (psi = " + t(json(o.confidence)) +
      ")</td><td>" + t(phi_json["bound"]) +
      (phi_json["certified"].get<bool>()
           ? ""
           : " (" + reports::HtmlEscape(phi_json["reason"].get<std::string>()) + ")") +
      "</td></tr><tr><td>phi fit xi, bootstrap p</td><td>" + t(phi_json["xi"]) + ", " +
      t(phi_json["gof_pvalue"]) + "</td></tr><tr><td>Lipschitz baseline xi</td><td>" +
      t(lip["xi"]) + "</td></tr><tr><td>Lipschitz constant</td><td>" +
      (lip["finite"].get<bool>()
           ? t(lip["bound"])
           : "no finite bound: " + reports::HtmlEscape(lip["reason"].get<std::string>())) +
      "</td></tr><tr><td>largest sampled slope</td><td>" + t(lip["largest_slope"]) +
      "</td></tr></table>";
  h += "<p class=\"note\">Seeds: experiment " + reports::HtmlEscape(std::to_string(o.seed)) +
       ", training " + std::to_string(seeds.train) + ", validation " + std::to_string(seeds.valid) +
       ", pairs " + std::to_string(seeds.pair) +
       ". Slopes shrink the denominator without shrinking the noise difference, so they grow "
       "without bound as pairs get "
       "closer: the fitted shape xi &gt; 0 leaves no finite end point.</p></body></html>\n";
  return h;
}

}  // namespace

bool Toy1dFigureOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (training_rows < 10)
    return fail("training rows must be >= 10, got " + std::to_string(training_rows));
  if (num_knots < 2) return fail("knots must be >= 2, got " + std::to_string(num_knots));
  if (!(w_coverage > 0 && w_coverage < 1))
    return fail("w coverage must be in (0, 1), got " + std::to_string(w_coverage));
  if (!(confidence > 0 && confidence < 1))
    return fail("confidence must be in (0, 1), got " + std::to_string(confidence));
  if (phi_batches < 10)
    return fail("phi batches must be >= 10, got " + std::to_string(phi_batches));
  if (validation_rows < 2 * phi_batches) {
    return fail("validation rows must be >= 2 x phi batches (" + std::to_string(2 * phi_batches) +
                "), got " + std::to_string(validation_rows));
  }
  if (lipschitz_pairs < static_cast<std::int64_t>(10 * kLipschitzBatch)) {
    return fail("Lipschitz pairs must be >= 1000, got " + std::to_string(lipschitz_pairs));
  }
  if (figure_points < 10)
    return fail("figure points must be >= 10, got " + std::to_string(figure_points));
  return true;
}

std::string Toy1dFigureSummary::BriefReport() const {
  std::string s = "toy1d (paper Figure 1): ";
  const json& phi = results["phi"];
  s += "phi " +
       (phi["bound"].is_number() ? FormatDouble(phi["bound"].get<double>())
                                 : std::string("unbounded")) +
       " (xi " + (phi["xi"].is_number() ? FormatDouble(phi["xi"].get<double>()) : "-") +
       "); Lipschitz baseline xi " +
       (results["lipschitz_baseline"]["xi"].is_number()
            ? FormatDouble(results["lipschitz_baseline"]["xi"].get<double>())
            : "-") +
       ", " +
       (results["lipschitz_baseline"]["finite"].get<bool>() ? "finite" : "no finite constant") +
       "\n";
  return s + "wrote " + results_path + ", " + report_path + "\n";
}

Toy1dFigureSummary RunToy1dFigure(const std::string& out, const Toy1dFigureOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "toy1d options");
  CreateOutputFolder(out);
  const std::unique_ptr<TrueSystem> system = MakeTrueSystem("toy1d");
  const Toy1dSeeds seeds{StreamSeed(o.seed, kTrainStream, 0), StreamSeed(o.seed, kValidStream, 0),
                         StreamSeed(o.seed, kPairStream, 0)};
  Progress progress("toy1d figure", 4, o.progress);
  const Dataset train = Generate(*system, o.training_rows, seeds.train, out + "/train.csv");
  const Dataset valid = Generate(*system, o.validation_rows, seeds.valid, out + "/validation.csv");
  progress.Update(1);
  const Box xs = system->data_domain(), us = system->input_set();

  // The model and w, fitted on the training rows.
  const FittedModel fit = FitModel(train, xs, o);
  progress.Update(2);

  // phi: EVT bound of Z = |xdot - hhat| - w over the validation rows in D (D = the data box).
  const ValidationErrors errors = ErrorsOnValidation(fit.m, valid, xs, us);
  const PhiBound phi_bound = BoundPhi(errors.zvals, o);
  progress.Update(3);

  // The Lipschitz baseline: slopes of the model error between validation pairs.
  const PairSlopes pairs = SamplePairSlopes(valid, errors.err, seeds.pair, o);
  const json lip = BoundLipschitzConstant(pairs.slopes, o.confidence);
  progress.Update(4);
  progress.Finish();

  // Results.
  const BandGrid grid = BandOnGrid(fit.m, *system, xs, phi_bound.phi);
  const Toy1dData data{train, valid, xs, us};
  const json results = Toy1dResultsJson(out, o, seeds, data, fit, errors, phi_bound.results, lip,
                                        grid.max_excess_true);

  // The report: data and band; slopes against pair distance.
  const reports::PlotSpec fig = DataAndBandPlot(valid, fit.m, grid, phi_bound.phi, xs, o);
  const reports::PlotSpec sl = SlopePlot(pairs, o);
  const std::string h = ReportHtml(o, seeds, results, phi_bound.results, lip, fig, sl);

  Toy1dFigureSummary s;
  s.results = results;
  s.results_path = out + "/results.json";
  s.report_path = out + "/report.html";
  WriteFileAtomic(s.results_path, results.dump(1) + "\n");
  WriteFileAtomic(s.report_path, h);
  return s;
}

}  // namespace safed::experiment
