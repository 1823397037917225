#include "verify/evt/endpoint_bound.h"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/tools/roots.hpp>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace safed::evt {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double NormalQuantile(double p) {
  return boost::math::quantile(boost::math::normal_distribution<double>(), p);
}

std::string Num(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

}  // namespace

const char* ToString(BoundMethod method) {
  switch (method) {
    case BoundMethod::kOrderStatistic:
      return "order_statistic_endpoint_profile_xi";
    case BoundMethod::kDeltaMethod:
      return "delta_method";
  }
  return "?";
}

const char* ToString(BoundStatus status) {
  switch (status) {
    case BoundStatus::kBounded:
      return "bounded";
    case BoundStatus::kUnbounded:
      return "unbounded";
  }
  return "?";
}

bool BoundOptions::IsValid(std::string* error) const {
  if (!(confidence > 0.0 && confidence < 1.0)) {
    *error = "confidence must be in (0, 1), got " + Num(confidence);
    return false;
  }
  if (num_order_statistics < 0) {
    *error = "num_order_statistics must be >= 0, got " + std::to_string(num_order_statistics);
    return false;
  }
  return true;
}

double ProfileUpperLimitXi(const std::vector<double>& maxima, const GevFitSummary& fit,
                           double confidence) {
  const double xi_hat = fit.params.xi;
  if (!(xi_hat < 0.0)) return kInf;
  const double z = NormalQuantile(confidence);
  const double target = fit.loglik - 0.5 * z * z;
  GevParams warm = fit.params;
  GevParams at_zero = fit.params;
  const double lp0 = ProfileLogLikXi(maxima, 0.0, &at_zero);
  if (lp0 >= target) return kInf;
  auto f = [&](double xi) {
    if (xi <= xi_hat) return fit.loglik - target;
    if (xi >= 0.0) return lp0 - target;
    const double lp = ProfileLogLikXi(maxima, xi, &warm);
    return (std::isfinite(lp) ? lp : -1e300) - target;
  };
  boost::uintmax_t max_iter = 60;
  const auto tol = [](double a, double b) { return std::fabs(a - b) < 1e-5; };
  const double fa = fit.loglik - target;  // > 0
  const double fb = lp0 - target;         // < 0
  const auto r = boost::math::tools::toms748_solve(f, xi_hat, 0.0, fa, fb, tol, max_iter);
  return r.second;  // upper end of the bracket: conservative
}

namespace {

// The delta-method bound of the maximum (a comparison method, see the header) into *out.
void DeltaMethodBound(const GevFitSummary& fit, double psi, BoundSummary* out) {
  if (fit.status != FitStatus::kConverged) {
    out->reason = "no interior optimum (" + std::string(ToString(fit.regime)) +
                  "): no delta-method standard error";
    return;
  }
  const double z = NormalQuantile(psi);
  const double xi_up = fit.params.xi + z * fit.se[2];
  out->xi_upper = xi_up;
  if (xi_up >= 0.0) {
    out->reason = "the Wald interval of xi reaches 0 (upper limit " + Num(xi_up) + ")";
    return;
  }
  // x_F = mu - sigma/xi; gradient (1, -1/xi, sigma/xi^2).
  const double xi = fit.params.xi, sg = fit.params.sigma;
  const double g[3] = {1.0, -1.0 / xi, sg / (xi * xi)};
  double var = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) var += g[i] * fit.covariance[i][j] * g[j];
  out->upper_bound = std::max(out->sample_maximum, out->point_endpoint + z * std::sqrt(var));
  out->status = BoundStatus::kBounded;
}

// The order-statistic bound of the maximum into *out; `sorted` holds the maxima, decreasing.
void OrderStatisticBound(const std::vector<double>& maxima, const GevFitSummary& fit,
                         const BoundOptions& options, double psi, double m,
                         const std::vector<double>& sorted, BoundSummary* out) {
  const double psi_each = 0.5 * (1.0 + psi);
  const double xi_up = ProfileUpperLimitXi(maxima, fit, psi_each);
  out->xi_upper = xi_up;
  if (!(xi_up < 0.0)) {
    out->reason = "the profile-likelihood " + Num(psi_each) +
                  " upper limit of xi reaches 0: the data cannot exclude an unbounded maximum";
    return;
  }
  const double alpha = std::max(1.0, -1.0 / xi_up);
  int k = options.num_order_statistics;
  if (k == 0) {
    k = static_cast<int>(std::lround(std::sqrt(m)));
    k = std::max(4, std::min(k, static_cast<int>(maxima.size() / 4)));
  }
  if (k >= static_cast<int>(maxima.size())) {
    throw InputError("num_order_statistics must be below the number of maxima (" +
                         std::to_string(maxima.size()) + "), got " + std::to_string(k),
                     "bound options");
  }
  const double b = -std::expm1(std::log1p(-psi_each) / k);  // 1 - (1-psi1)^(1/k)
  const double v = std::pow(b, 1.0 / alpha);
  const double ratio = v / (1.0 - v);
  out->tail_index = alpha;
  out->num_order_statistics = k;
  const double spacing = sorted[0] - sorted[static_cast<std::size_t>(k)];
  if (!(spacing > 0.0)) {
    out->reason = "the " + std::to_string(k + 1) + " largest maxima are equal: no spacing";
    return;
  }
  out->upper_bound = sorted[0] + ratio * spacing;
  out->status = BoundStatus::kBounded;
  std::ostringstream o;
  o.precision(6);
  o << "xi_up " << xi_up << " (profile, " << psi_each << "), alpha " << alpha << ", k " << k
    << ", R " << ratio;
  out->reason = o.str();
}

}  // namespace

BoundSummary UpperBoundOfMaximum(const std::vector<double>& maxima, const GevFitSummary& fit,
                                 const BoundOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "bound options");
  if (maxima.size() < 10) {
    throw InputError(
        "an end-point bound needs at least 10 maxima, got " + std::to_string(maxima.size()),
        "maxima");
  }
  BoundSummary out;
  out.confidence = options.confidence;
  out.method = ToString(options.method);
  out.upper_bound = kInf;
  out.point_endpoint = fit.params.UpperEndpoint();
  std::vector<double> sorted = maxima;
  std::sort(sorted.begin(), sorted.end(), std::greater<double>());
  out.sample_maximum = sorted[0];
  if (fit.status == FitStatus::kFailed) {
    out.reason = "the GEV fit failed (" + fit.reason + "): no bound";
    return out;
  }
  if (!(fit.params.xi < 0.0)) {
    out.reason = "fitted xi = " + Num(fit.params.xi) + " >= 0: the maximum is not bounded";
    return out;
  }
  const double psi = options.confidence;
  const double m = static_cast<double>(maxima.size());
  if (options.method == BoundMethod::kDeltaMethod) {
    DeltaMethodBound(fit, psi, &out);
    return out;
  }
  // kOrderStatistic.
  OrderStatisticBound(maxima, fit, options, psi, m, sorted, &out);
  return out;
}

BoundSummary UpperBoundOfMaximum(const std::vector<double>& maxima, const BoundOptions& options) {
  return UpperBoundOfMaximum(maxima, FitGev(maxima), options);
}

BoundSummary LowerBoundOfMinimum(const std::vector<double>& minima, const BoundOptions& options) {
  std::vector<double> neg(minima.size());
  for (std::size_t i = 0; i < minima.size(); ++i) neg[i] = -minima[i];
  BoundSummary s = UpperBoundOfMaximum(neg, options);
  s.upper_bound = -s.upper_bound;
  s.point_endpoint = -s.point_endpoint;
  s.sample_maximum = -s.sample_maximum;
  return s;
}

}  // namespace safed::evt
