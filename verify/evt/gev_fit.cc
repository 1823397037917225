// The only translation unit that includes Ceres.
#include "verify/evt/gev_fit.h"

#include <ceres/first_order_function.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>
#include <glog/logging.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

#include "common/error.h"

namespace safed::evt {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kXiMin = -1.0;           // the fit is restricted to xi >= -1 (header)
constexpr std::size_t kSubsample = 2000;  // large samples start from a subsample's fit
constexpr int kConfirmedRuns = 2;         // independent confirmed optima before stopping

struct Standardised {
  std::vector<double> z;  // (x - center) / scale
  double center = 0.0, scale = 1.0, min = 0.0, max = 0.0;
};

Standardised Standardise(const std::vector<double>& x) {
  Standardised s;
  const double n = static_cast<double>(x.size());
  s.center = std::accumulate(x.begin(), x.end(), 0.0) / n;
  double ss = 0.0;
  for (double v : x) ss += (v - s.center) * (v - s.center);
  s.scale = std::sqrt(ss / n);
  s.z.resize(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) s.z[i] = (x[i] - s.center) / s.scale;
  s.min = *std::min_element(s.z.begin(), s.z.end());
  s.max = *std::max_element(s.z.begin(), s.z.end());
  return s;
}

bool Feasible(const std::vector<double>& z, const GevParams& p) {
  if (!(p.sigma > 0.0)) return false;
  for (double v : z) {
    if (!(1.0 + p.xi * (v - p.mu) / p.sigma > 0.0)) return false;
  }
  return true;
}

// Moment-matched start for a given xi on standardised data (mean 0, variance 1), moved inside
// the support when the data reach beyond the matched end point.
GevParams MomentStart(const Standardised& s, double xi) {
  GevParams p;
  p.xi = xi;
  if (std::fabs(xi) < 1e-8) {
    p.sigma = std::sqrt(6.0) / M_PI;
    p.mu = -0.5772156649015329 * p.sigma;
  } else {
    const double g1 = std::tgamma(1.0 - xi), g2 = std::tgamma(1.0 - 2.0 * xi);
    p.sigma = std::fabs(xi) / std::sqrt(std::max(g2 - g1 * g1, 1e-12));
    p.mu = -p.sigma * (g1 - 1.0) / xi;
  }
  const double margin = 0.1 * (s.max - s.min) / std::sqrt(static_cast<double>(s.z.size()));
  if (xi < 0.0 && p.UpperEndpoint() <= s.max) p.mu = s.max + margin + p.sigma / xi;
  if (xi > 0.0 && p.mu - p.sigma / xi >= s.min) p.mu = s.min - margin + p.sigma / xi;
  return p;
}

// Probability-weighted-moment start (Hosking, Wallis and Wood 1985, with their k = -xi), moved
// inside the support like the moment starts; usually within sampling error of the optimum, so
// that Newton needs a few steps from it. xi is kept in [-0.95, 0.9], where the formulas hold.
GevParams PwmStart(const Standardised& s) {
  std::vector<double> z = s.z;
  std::sort(z.begin(), z.end());
  const double n = static_cast<double>(z.size());
  double b0 = 0.0, b1 = 0.0, b2 = 0.0;
  for (std::size_t j = 0; j < z.size(); ++j) {
    const double r = static_cast<double>(j);
    b0 += z[j];
    b1 += r / (n - 1.0) * z[j];
    b2 += r * (r - 1.0) / ((n - 1.0) * (n - 2.0)) * z[j];
  }
  b0 /= n, b1 /= n, b2 /= n;
  const double c = (2.0 * b1 - b0) / (3.0 * b2 - b0) - std::log(2.0) / std::log(3.0);
  const double k = std::clamp(7.8590 * c + 2.9554 * c * c, -0.9, 0.95);
  GevParams p;
  p.xi = -k;
  if (std::fabs(k) < 1e-8) return MomentStart(s, 0.0);
  const double g = std::tgamma(1.0 + k);
  p.sigma = (2.0 * b1 - b0) * k / (g * (1.0 - std::pow(2.0, -k)));
  p.mu = b0 + p.sigma * (g - 1.0) / k;
  const double margin = 0.1 * (s.max - s.min) / std::sqrt(n);
  if (p.xi < 0.0 && p.UpperEndpoint() <= s.max) p.mu = s.max + margin + p.sigma / p.xi;
  if (p.xi > 0.0 && p.mu - p.sigma / p.xi >= s.min) p.mu = s.min - margin + p.sigma / p.xi;
  return p;
}

// Ceres objective in (mu, log sigma, xi) on standardised data, scaled by 1/m.
// Stops a BFGS run once it is within kFaceMargin of the face xi = -1: there BFGS only crawls
// along the support barrier, and the Newton polish (end-point form) and the face's closed-form
// optimum decide between an interior optimum near the face and the face itself.
constexpr double kFaceMargin = 0.02;
class StopNearFace final : public ceres::IterationCallback {
 public:
  explicit StopNearFace(const double* x) : x_(x) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    return x_[2] < kXiMin + kFaceMargin ? ceres::SOLVER_TERMINATE_SUCCESSFULLY
                                        : ceres::SOLVER_CONTINUE;
  }

 private:
  const double* x_;
};

class GevObjective final : public ceres::FirstOrderFunction {
 public:
  explicit GevObjective(const std::vector<double>* z) : z_(z) {}
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    if (!(x[2] >= kXiMin) || !std::isfinite(x[1]) || x[1] > 50.0 || x[1] < -50.0) return false;
    GevParams p{x[0], std::exp(x[1]), x[2]};
    double f;
    Vec3 g;
    if (!GevNegLogLik(*z_, p, &f, gradient ? &g : nullptr, nullptr)) return false;
    const double inv_m = 1.0 / static_cast<double>(z_->size());
    *cost = f * inv_m;
    if (gradient) {
      gradient[0] = g[0] * inv_m;
      gradient[1] = g[1] * p.sigma * inv_m;
      gradient[2] = g[2] * inv_m;
    }
    return true;
  }
  int NumParameters() const override { return 3; }

 private:
  const std::vector<double>* z_;
};

// The coordinates v Newton steps in: (mu, sigma, xi), or the end-point form (see below).
struct NewtonCoordinates {
  bool endpoint;
  double zmax;
  // The coordinates v of the parameters q.
  Eigen::Vector3d ToV(const GevParams& q) const {
    return endpoint ? Eigen::Vector3d(std::log(q.UpperEndpoint() - zmax), q.sigma, q.xi)
                    : Eigen::Vector3d(q.mu, q.sigma, q.xi);
  }
  // Sets *q to the parameters of the coordinates v; false when v has none or xi < -1.
  bool FromV(const Eigen::Vector3d& v, GevParams* q) const {
    if (endpoint) {
      if (!(v(2) < 0.0) || !(v(1) > 0.0) || !(v(0) < 700.0)) return false;
      *q = GevParams{zmax + std::exp(v(0)) + v(1) / v(2), v(1), v(2)};
    } else {
      *q = GevParams{v(0), v(1), v(2)};
    }
    return q->xi >= kXiMin;
  }
};

// Gradient and Hessian in the coordinates v, with identity rows and columns for held ones.
void ReducedDerivatives(const Vec3& g, const Mat3& h, const NewtonCoordinates& coords,
                        const GevParams& p, const std::array<bool, 3>& free,
                        Eigen::Vector3d* gv_out, Eigen::Matrix3d* hm_out) {
  Eigen::Vector3d gv(g[0], g[1], g[2]);
  Eigen::Matrix3d hm;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) hm(i, j) = h[i][j];
  if (coords.endpoint) {
    const double e = std::exp(coords.ToV(p)(0)), xi = p.xi, sg = p.sigma;
    Eigen::Matrix3d J = Eigen::Matrix3d::Identity();
    J(0, 0) = e;
    J(0, 1) = 1.0 / xi;
    J(0, 2) = -sg / (xi * xi);
    const double g_mu = gv(0);
    gv = J.transpose() * gv;
    hm = J.transpose() * hm * J;
    hm(0, 0) += g_mu * e;
    hm(1, 2) += g_mu * (-1.0 / (xi * xi));
    hm(2, 1) += g_mu * (-1.0 / (xi * xi));
    hm(2, 2) += g_mu * (2.0 * sg / (xi * xi * xi));
  }
  for (int i = 0; i < 3; ++i) {
    if (!free[i]) {
      gv(i) = 0.0;
      hm.row(i).setZero();
      hm.col(i).setZero();
      hm(i, i) = 1.0;
    }
  }
  *gv_out = gv;
  *hm_out = hm;
}

// The Levenberg-damped Newton step of the reduced gradient gv and Hessian hm.
Eigen::Vector3d DampedNewtonStep(const Eigen::Vector3d& gv, const Eigen::Matrix3d& hm) {
  // Levenberg damping until the (reduced) Hessian is positive definite.
  Eigen::Vector3d step = -gv;  // gradient step unless the damped Newton step exists
  double lambda = 0.0;
  for (int tries = 0; tries < 60; ++tries) {
    Eigen::Matrix3d hd = hm;
    hd.diagonal().array() += lambda;
    Eigen::LLT<Eigen::Matrix3d> llt(hd);
    if (llt.info() == Eigen::Success) {
      step = -llt.solve(gv);
      break;
    }
    lambda = lambda == 0.0 ? 1e-6 * (1.0 + hm.diagonal().cwiseAbs().maxCoeff()) : lambda * 10;
  }
  return step;
}

// Takes the Newton step from v0 when it is feasible and f grows by no more than rounding.
void TakeFinalNewtonStep(const std::vector<double>& z, const NewtonCoordinates& coords,
                         const Eigen::Vector3d& v0, const Eigen::Vector3d& step, double m,
                         GevParams* p, double* f, Vec3* g, Mat3* h) {
  GevParams q;
  double fq;
  Vec3 gq;
  Mat3 hq;
  if (coords.FromV(v0 + step, &q) && GevNegLogLik(z, q, &fq, &gq, &hq) && fq <= *f + 1e-9 * m) {
    *p = q;
    *f = fq;
    *g = gq;
    *h = hq;
  }
}

// Armijo backtracking from v0 along `step` inside the support; returns whether it moved.
bool BacktrackingLineSearch(const std::vector<double>& z, const NewtonCoordinates& coords,
                            const Eigen::Vector3d& v0, const Eigen::Vector3d& step,
                            const Eigen::Vector3d& gv, GevParams* p, double* f, Vec3* g, Mat3* h,
                            bool* have_derivatives) {
  double t = 1.0;
  for (int ls = 0; ls < 60; ++ls, t *= 0.5) {
    GevParams q;
    if (!coords.FromV(v0 + t * step, &q)) continue;
    double fq;
    Vec3 gq;
    Mat3 hq;
    // The full step usually succeeds: evaluate its derivatives in the same pass.
    const bool full = ls == 0;
    if (!GevNegLogLik(z, q, &fq, full ? &gq : nullptr, full ? &hq : nullptr)) continue;
    if (fq <= *f + 1e-4 * t * gv.dot(step)) {
      *p = q;
      *f = fq;
      if (full) {
        *g = gq;
        *h = hq;
        *have_derivatives = true;
      }
      return true;
    }
  }
  return false;
}

// Damped Newton on the parameters flagged in `free` (the others are held), inside the
// support and xi >= -1. Returns the final nll (+inf when the start is infeasible).
// Parameterisation: (mu, sigma, xi) directly; or, when the start has xi < kEndpointBelow, the
// end-point form v = (log(x_F - max z), sigma, xi) with mu = max z + e^v0 + sigma/xi, in which
// the support constraint of the largest maximum is automatic and Newton does not crawl along
// the barrier it makes near xi = -1. Gradient and Hessian are transformed by the chain rule:
// g' = J^T g, H' = J^T H J + g_mu Hess(mu), J = d(mu, sigma, xi)/dv.
// Stops when the Newton decrement falls below kDecrementPerMaximum * m (after that step).
constexpr double kEndpointBelow = -0.25;
constexpr double kDecrementPerMaximum = 1e-12;

// With `near` given, also stops (and sets *reached) once every parameter is within
// kSameOptimum of it: a confirming run that has entered the basin of an optimum already found.
constexpr double kSameOptimum = 1e-3;  // standardised units (the data have variance 1); the
                                       // parameters' standard errors are about 1/sqrt(m)
double NewtonMinimise(const std::vector<double>& z, const std::array<bool, 3>& free, GevParams* p,
                      int max_iterations = 100, Vec3* g_out = nullptr, Mat3* h_out = nullptr,
                      const GevParams* near = nullptr, bool* reached = nullptr) {
  double f;
  Vec3 g;
  Mat3 h;
  if (!GevNegLogLik(z, *p, &f, &g, &h)) return kInf;
  const double m = static_cast<double>(z.size());
  const bool endpoint = p->xi < kEndpointBelow;
  const double zmax = *std::max_element(z.begin(), z.end());
  const NewtonCoordinates coords{endpoint, zmax};
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::Vector3d gv;
    Eigen::Matrix3d hm;
    ReducedDerivatives(g, h, coords, *p, free, &gv, &hm);
    if (gv.cwiseAbs().maxCoeff() < 1e-12 * m) break;
    const Eigen::Vector3d step = DampedNewtonStep(gv, hm);
    const double decrement = -0.5 * gv.dot(step);
    const Eigen::Vector3d v0 = coords.ToV(*p);
    if (decrement >= 0.0 && decrement < kDecrementPerMaximum * m) {
      // Converged to where f's rounding hides further decrease: take the Newton step (the
      // quadratic model is exact to far below this scale) and stop.
      TakeFinalNewtonStep(z, coords, v0, step, m, p, &f, &g, &h);
      break;
    }
    // Backtracking line search (Armijo) inside the support.
    const double f_before = f;
    bool have_derivatives = false;
    if (!BacktrackingLineSearch(z, coords, v0, step, gv, p, &f, &g, &h, &have_derivatives)) break;
    if (near != nullptr && std::fabs(p->mu - near->mu) < kSameOptimum &&
        std::fabs(p->sigma - near->sigma) < kSameOptimum &&
        std::fabs(p->xi - near->xi) < kSameOptimum) {
      *reached = true;
      break;
    }
    if (!have_derivatives) GevNegLogLik(z, *p, &f, &g, &h);
    // No decrease above rounding (e.g. pinned on xi = -1 with the gradient pointing out).
    if (!(f_before - f > 1e-15 * std::fabs(f))) break;
  }
  if (g_out != nullptr) *g_out = g;
  if (h_out != nullptr) *h_out = h;
  return f;
}

// nll on the face xi = -1 (closed form): x_F = max, sigma = mean(x_F - z).
double BoundaryNll(const Standardised& s, GevParams* p) {
  double mean_gap = 0.0;
  for (double v : s.z) mean_gap += s.max - v;
  mean_gap /= static_cast<double>(s.z.size());
  p->xi = -1.0;
  p->sigma = mean_gap;
  p->mu = s.max - mean_gap;
  return static_cast<double>(s.z.size()) * (std::log(mean_gap) + 1.0);
}

// A run's end confirms an optimum: interior with a vanishing gradient, or pinned on the face
// xi = -1 without beating the face's closed-form optimum.
bool ConfirmedRun(const GevParams& p, const Vec3& g, double f, double m, double boundary_nll,
                  const GevFitOptions& options) {
  if (p.xi > kXiMin + 1e-9) {
    return std::max({std::fabs(g[0]), std::fabs(g[1]), std::fabs(g[2])}) / m <
           options.confirm_gradient_tolerance;
  }
  return p.xi < kXiMin + 1e-6 && f >= boundary_nll - 1e-9 * m;
}

GevParams ToData(const Standardised& s, const GevParams& p) {
  return GevParams{s.center + s.scale * p.mu, s.scale * p.sigma, p.xi};
}

void CheckInput(const std::vector<double>& maxima) {
  if (maxima.size() < 3) {
    throw InputError("a GEV fit needs at least 3 maxima, got " + std::to_string(maxima.size()),
                     "maxima");
  }
  for (double v : maxima) {
    if (!std::isfinite(v)) throw InputError("maxima must be finite", "maxima");
  }
  const auto [lo, hi] = std::minmax_element(maxima.begin(), maxima.end());
  if (*lo == *hi) throw InputError("all maxima are equal (" + std::to_string(*lo) + ")", "maxima");
}

}  // namespace

bool GevFitOptions::IsValid(std::string* error) const {
  if (max_iterations < 1) {
    *error = "max_iterations must be >= 1, got " + std::to_string(max_iterations);
    return false;
  }
  if (!(confirm_gradient_tolerance > 0.0)) {
    *error =
        "confirm_gradient_tolerance must be > 0, got " + std::to_string(confirm_gradient_tolerance);
    return false;
  }
  return true;
}

const char* ToString(FitStatus status) {
  switch (status) {
    case FitStatus::kConverged:
      return "converged";
    case FitStatus::kBoundary:
      return "boundary";
    case FitStatus::kFailed:
      return "failed";
  }
  return "?";
}

const char* ToString(FitRegime regime) {
  switch (regime) {
    case FitRegime::kRegular:
      return "regular";
    case FitRegime::kNonRegular:
      return "nonregular";
    case FitRegime::kBoundary:
      return "boundary";
  }
  return "?";
}

std::string GevFitSummary::BriefReport() const {
  std::ostringstream o;
  o.precision(8);
  o << "GEV fit " << ToString(status) << " (" << ToString(regime) << "): mu=" << params.mu
    << " sigma=" << params.sigma << " xi=" << params.xi << " loglik=" << loglik
    << " |grad|=" << max_scaled_gradient << " starts=" << num_starts
    << " iterations=" << num_solver_iterations;
  if (!reason.empty()) o << "; " << reason;
  return o.str();
}

void QuietSolverWarnings() {
  if (FLAGS_minloglevel < google::GLOG_ERROR) FLAGS_minloglevel = google::GLOG_ERROR;
}

namespace {

// The BFGS options shared by every start.
ceres::GradientProblemSolver::Options BfgsOptions(const GevFitOptions& options) {
  ceres::GradientProblemSolver::Options ceres_options;
  ceres_options.line_search_direction_type = ceres::BFGS;
  ceres_options.max_num_iterations = options.max_iterations;
  // Loose: damped Newton on the analytic Hessian finishes from where BFGS stops.
  ceres_options.function_tolerance = 1e-7;
  ceres_options.gradient_tolerance = 1e-6;
  ceres_options.parameter_tolerance = 1e-8;
  ceres_options.logging_type = ceres::SILENT;
  return ceres_options;
}

// Appends a large sample's subsample fit to *starts when feasible; returns whether it did.
bool AppendSubsampleStart(const std::vector<double>& maxima, const Standardised& s,
                          const GevFitOptions& options, std::vector<GevParams>* starts) {
  bool from_subsample = false;
  if (s.z.size() > 2 * kSubsample) {
    std::vector<double> sub;
    const std::size_t stride = s.z.size() / kSubsample;
    for (std::size_t i = 0; i < s.z.size(); i += stride) sub.push_back(maxima[i]);
    const GevFitSummary sub_fit = FitGev(sub, options);
    if (sub_fit.status != FitStatus::kFailed) {
      const GevParams p = sub_fit.params;
      GevParams q{(p.mu - s.center) / s.scale, p.sigma / s.scale, p.xi};
      double f;
      if (GevNegLogLik(s.z, q, &f, nullptr, nullptr)) {
        from_subsample = true;
        starts->push_back(q);
      }
    }
  }
  return from_subsample;
}

// Appends the feasible probability-weighted-moment and moment starts to *starts.
void AppendMomentStarts(const Standardised& s, bool from_subsample,
                        std::vector<GevParams>* starts) {
  std::vector<GevParams> candidates;
  if (!from_subsample && s.z.size() >= 3) candidates.push_back(PwmStart(s));
  for (const double xi0 : {0.0, -0.3, -0.7, 0.3}) candidates.push_back(MomentStart(s, xi0));
  for (const GevParams& start : candidates) {
    if (Feasible(s.z, start)) starts->push_back(start);
  }
}

// The best optimum: nll, parameters, and gradient and Hessian there (from the Newton polish).
struct BestOptimum {
  double nll = kInf;
  GevParams params;
  Vec3 g{};
  Mat3 h{};
};

// One BFGS run from *p (stopped near the face xi = -1) into *p; adds its iterations to *out.
void RunBfgs(const ceres::GradientProblemSolver::Options& ceres_options,
             const ceres::GradientProblem& problem, GevParams* p, GevFitSummary* out) {
  double x[3] = {p->mu, std::log(p->sigma), p->xi};
  StopNearFace stop(x);
  ceres::GradientProblemSolver::Options run_options = ceres_options;
  run_options.update_state_every_iteration = true;
  run_options.callbacks.push_back(&stop);
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(run_options, problem, x, &summary);
  out->num_solver_iterations += static_cast<int>(summary.iterations.size());
  *p = GevParams{x[0], std::exp(x[1]), x[2]};
}

// Minimises from the starts until enough runs confirm an optimum; returns the best one.
BestOptimum MinimiseFromStarts(const Standardised& s, const std::vector<GevParams>& starts,
                               bool from_subsample, double boundary_nll,
                               const GevFitOptions& options,
                               const ceres::GradientProblemSolver::Options& ceres_options,
                               const ceres::GradientProblem& problem, GevFitSummary* out) {
  const double m = static_cast<double>(s.z.size());
  BestOptimum best;
  int confirmed_runs = 0;
  // A subsample's optimum (itself found by Ceres) goes straight to the Newton polish.
  const int wanted_runs = from_subsample ? 1 : kConfirmedRuns;
  for (std::size_t i = 0; i < starts.size(); ++i) {
    if (confirmed_runs >= wanted_runs) break;
    ++out->num_starts;
    GevParams p = starts[i];
    Vec3 g;
    Mat3 h;
    // Damped Newton from the start first (a few Hessian passes); BFGS only when it ends at
    // neither a confirmed interior optimum nor the face's optimum.
    GevParams newton = p;
    bool same_as_best = false;
    double f = NewtonMinimise(s.z, {true, true, true}, &newton, 100, &g, &h,
                              std::isfinite(best.nll) ? &best.params : nullptr, &same_as_best);
    if (same_as_best) {  // the basin of the optimum already found: it is confirmed again
      ++confirmed_runs;
      continue;
    }
    const bool newton_done =
        std::isfinite(f) && ConfirmedRun(newton, g, f, m, boundary_nll, options);
    if (newton_done) {
      p = newton;
    } else if (!(from_subsample && i == 0)) {
      RunBfgs(ceres_options, problem, &p, out);
    }
    if (!newton_done) f = NewtonMinimise(s.z, {true, true, true}, &p, 100, &g, &h);
    if (!std::isfinite(f)) continue;
    if (ConfirmedRun(p, g, f, m, boundary_nll, options)) ++confirmed_runs;
    if (f < best.nll) {
      best.nll = f;
      best.params = p;
      best.g = g;
      best.h = h;
    }
  }
  return best;
}

// Whether `best` is a confirmed interior optimum; sets its diagnostics and covariance in *out.
bool ConfirmInteriorOptimum(const Standardised& s, const BestOptimum& best,
                            const GevFitOptions& options, GevFitSummary* out) {
  const double m = static_cast<double>(s.z.size());
  bool interior_ok = false;
  if (std::isfinite(best.nll)) {
    const Vec3& g = best.g;
    const Mat3& h = best.h;
    if (best.params.xi > kXiMin + 1e-9) {
      Eigen::Matrix3d hm;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) hm(i, j) = h[i][j];
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(hm);
      out->min_information_eigenvalue = eig.eigenvalues()(0) / m;
      out->max_scaled_gradient = std::max({std::fabs(g[0]), std::fabs(g[1]), std::fabs(g[2])}) / m;
      interior_ok = out->min_information_eigenvalue > 0.0 &&
                    out->max_scaled_gradient < options.confirm_gradient_tolerance;
      if (interior_ok) {
        const Eigen::Matrix3d cov = hm.inverse();
        // Back to data units: mu and sigma scale with s.scale, xi does not.
        const double d[3] = {s.scale, s.scale, 1.0};
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) out->covariance[i][j] = cov(i, j) * d[i] * d[j];
        for (int i = 0; i < 3; ++i) out->se[i] = std::sqrt(out->covariance[i][i]);
      }
    }
  }
  return interior_ok;
}

// Sets *out to the boundary solution on the face xi = -1.
void SetBoundaryResult(const Standardised& s, const GevParams& boundary, double boundary_nll,
                       double log_scale, GevFitSummary* out) {
  out->status = FitStatus::kBoundary;
  out->regime = FitRegime::kBoundary;
  out->params = ToData(s, boundary);
  out->loglik = -boundary_nll - log_scale;
  out->se = {kNaN, kNaN, kNaN};
  for (auto& row : out->covariance) row = {kNaN, kNaN, kNaN};
  out->reason =
      "the likelihood restricted to xi >= -1 is maximised on xi = -1 (end point at the "
      "sample maximum); standard errors are not defined";
}

// Sets *out to a failed fit at the best optimum found (not confirmed).
void SetFailedResult(const Standardised& s, const BestOptimum& best, double log_scale,
                     GevFitSummary* out) {
  out->status = FitStatus::kFailed;
  out->params = ToData(s, best.params);
  out->loglik = -best.nll - log_scale;
  out->se = {kNaN, kNaN, kNaN};
  for (auto& row : out->covariance) row = {kNaN, kNaN, kNaN};
  std::ostringstream o;
  o << "optimum not confirmed: scaled gradient " << out->max_scaled_gradient
    << ", smallest information eigenvalue " << out->min_information_eigenvalue;
  out->reason = o.str();
}

}  // namespace

GevFitSummary FitGev(const std::vector<double>& maxima, const GevFitOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "GevFitOptions");
  CheckInput(maxima);
  const Standardised s = Standardise(maxima);
  const double m = static_cast<double>(s.z.size());

  GevFitSummary out;
  const ceres::GradientProblemSolver::Options ceres_options = BfgsOptions(options);
  // The problem owns its function; one problem serves every start.
  ceres::GradientProblem problem(new GevObjective(&s.z));

  // Starts, best likelihood first. Large samples: the fit of a strided subsample of
  // kSubsample maxima comes first (it is within sampling error of the optimum).
  std::vector<GevParams> starts;
  const bool from_subsample = AppendSubsampleStart(maxima, s, options, &starts);
  // Then the probability-weighted-moment start (without a subsample's) and the moment starts,
  // tried in this order: each is a different region of the parameters, so the confirming run
  // starts away from the first one.
  AppendMomentStarts(s, from_subsample, &starts);

  GevParams boundary;
  const double boundary_nll = BoundaryNll(s, &boundary);

  // Minimise from the starts in order until `kConfirmedRuns` confirmed optima are found (or
  // the starts run out); keep the best. A run that ends pinned on the face xi = -1 without
  // beating the face's closed-form optimum confirms the boundary solution.
  const BestOptimum best = MinimiseFromStarts(s, starts, from_subsample, boundary_nll, options,
                                              ceres_options, problem, &out);

  const bool interior_ok = ConfirmInteriorOptimum(s, best, options, &out);
  const double log_scale = m * std::log(s.scale);
  if (interior_ok && best.nll <= boundary_nll) {
    out.status = FitStatus::kConverged;
    out.params = ToData(s, best.params);
    out.loglik = -best.nll - log_scale;
    out.regime = best.params.xi > -0.5 ? FitRegime::kRegular : FitRegime::kNonRegular;
    if (out.regime == FitRegime::kNonRegular) {
      out.reason = "xi <= -1/2: non-regular, standard errors and Wald intervals unreliable";
    }
    return out;
  }
  if (boundary_nll <= best.nll || !std::isfinite(best.nll)) {  // a tie is the boundary's too
    SetBoundaryResult(s, boundary, boundary_nll, log_scale, &out);
    return out;
  }
  SetFailedResult(s, best, log_scale, &out);
  return out;
}

double ProfileLogLikXi(const std::vector<double>& maxima, double xi, GevParams* params) {
  const Standardised s = Standardise(maxima);
  const double m = static_cast<double>(s.z.size());
  const double log_scale = m * std::log(s.scale);
  if (xi <= kXiMin) {
    GevParams b;
    const double nll = BoundaryNll(s, &b);
    *params = ToData(s, b);
    return xi < kXiMin ? kInf : -nll - log_scale;
  }
  GevParams p{(params->mu - s.center) / s.scale, params->sigma / s.scale, xi};
  if (!Feasible(s.z, p)) p = MomentStart(s, xi);
  if (!Feasible(s.z, p)) return -kInf;
  const double nll = NewtonMinimise(s.z, {true, true, false}, &p);
  if (!std::isfinite(nll)) return -kInf;
  *params = ToData(s, p);
  return -nll - log_scale;
}

}  // namespace safed::evt
