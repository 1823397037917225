// GEV maximum likelihood (Coles 2001, sec. 3.3.2: log-likelihood eq. 3.7, Gumbel eq. 3.8;
// standard errors from the inverse observed information, eq. 3.10 with the observed
// information matrix in place of I_E).
//
// Method: the maxima are standardised (mean 0, sd 1). Starts, in this order: the
// probability-weighted-moment estimate (Hosking, Wallis and Wood 1985) and moment-matched ones
// (xi = 0 (Gumbel), -0.3, -0.7 and 0.3). From each, damped Newton on the analytic Hessian (for
// xi < -1/4 in the end-point form (log(x_F - max z), sigma, xi), in which the support
// constraint of the largest maximum is automatic) runs first; where it ends at neither a
// confirmed interior optimum nor the face xi = -1, Ceres' GradientProblemSolver (BFGS, Wolfe
// line search, analytic gradient, parameters (mu, log sigma, xi), at most `max_iterations`)
// minimises the negative log-likelihood and Newton finishes. Runs continue until two confirm an
// optimum: scaled gradient below `confirm_gradient_tolerance` and observed information positive
// definite (a run that comes within 1e-3 of an optimum already found confirms it). The best
// optimum is kept and back-transformed to the data's units. Above 4,000 maxima the fit of a
// strided 2,000-maximum subsample is the start and Newton alone finishes on the full data (the
// moment starts are the fallback).
//
// Non-regular region (Smith 1985, "Maximum likelihood estimation in a class of nonregular
// cases"; Coles 2001, sec. 3.3.2):
//   - xi > -1/2: regular; the usual asymptotics (normal MLE, chi-squared profiles) hold.
//   - -1 < xi <= -1/2: the MLE exists but the end point estimate is super-efficient and its
//     Wald and profile intervals are unreliable; reported with regime kNonRegular.
//   - xi < -1: the likelihood is unbounded (it tends to +infinity as the end point approaches
//     the sample maximum), so no MLE exists. The fit is restricted to xi >= -1. On the face
//     xi = -1 the likelihood is maximised in closed form by x_F = max z_i,
//     sigma = mean(x_F - z_i), nll = m (log sigma + 1); when that beats every interior optimum
//     the result has regime kBoundary (standard errors NaN: not defined there).
//
// Thread safety: the functions are reentrant; nothing is shared between calls.
#pragma once

#include <string>
#include <vector>

#include "verify/evt/gev.h"

namespace safed::evt {

struct GevFitOptions {
  int max_iterations = 25;                   // per start, Ceres BFGS (Newton finishes)
  double confirm_gradient_tolerance = 1e-5;  // max |d nll / d theta| per maximum, standardised
  bool IsValid(std::string* error) const;
};

enum class FitStatus {
  kConverged,  // an interior optimum, gradient ~ 0, observed information positive definite
  kBoundary,   // the restricted MLE lies on xi = -1 (see above)
  kFailed,     // no start converged to a confirmed optimum (reason says why)
};

enum class FitRegime { kRegular, kNonRegular, kBoundary };

const char* ToString(FitStatus status);
const char* ToString(FitRegime regime);

struct GevFitSummary {
  FitStatus status = FitStatus::kFailed;
  FitRegime regime = FitRegime::kRegular;
  std::string reason;
  GevParams params;
  double loglik = 0.0;                    // log-likelihood at params, data units
  Vec3 se{};                              // (mu, sigma, xi) standard errors; NaN when not defined
  Mat3 covariance{};                      // inverse observed information; NaN when not defined
  double max_scaled_gradient = 0;         // at the optimum, standardised units, per maximum
  double min_information_eigenvalue = 0;  // of the observed information (standardised)
  int num_starts = 0;                     // starts tried
  int num_solver_iterations = 0;          // Ceres iterations, all starts
  std::string BriefReport() const;
};

// Fits the GEV to `maxima` (m >= 3, not all equal; otherwise InputError).
// For applications (the CLI's main): Ceres reports BFGS numerical hiccups
// through glog warnings, which FitGev expects near the support boundary and handles (restarts,
// Newton polish); this raises glog's threshold to errors. It changes process-wide state, so no
// library function calls it.
void QuietSolverWarnings();

GevFitSummary FitGev(const std::vector<double>& maxima, const GevFitOptions& options = {});

// Profile log-likelihood of xi (Coles 2001, sec. 2.6.6): max over (mu, sigma) with xi fixed.
// `params` holds the start and receives the maximiser. Returns -infinity when no feasible
// maximiser was found.
double ProfileLogLikXi(const std::vector<double>& maxima, double xi, GevParams* params);

}  // namespace safed::evt
