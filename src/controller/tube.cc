#include "controller/tube.h"

#include <cmath>

#include "common/error.h"

namespace safed {

bool TubeConstants::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  const double values[] = {lambda, phi, l_theta_w, delta_u, lambda_min_m};
  for (double v : values) {
    if (!std::isfinite(v)) return fail("tube constants must be finite");
  }
  if (!(lambda > 0)) return fail("lambda must be > 0, got " + std::to_string(lambda));
  if (!(lambda_min_m > 0)) return fail("lambda_min(M) must be > 0, got " + std::to_string(lambda_min_m));
  if (phi < 0 || l_theta_w < 0 || delta_u < 0) {
    return fail("phi, L_Thetaw and delta_u must be >= 0");
  }
  return true;
}

double TubeDisturbanceTerm(const Metric& metric, const DisturbanceBound& w,
                           const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                           double phi) {
  const Eigen::VectorXd bound = w.Evaluate(x_star, u_star).array() + phi;
  return (metric.Theta(x_star) * bound).norm();
}

double TubeGrowthRate(const TubeConstants& c) {
  return -c.lambda + c.l_theta_w * (1.0 + c.delta_u / std::sqrt(c.lambda_min_m));
}

std::vector<double> IntegrateTube(const std::vector<double>& times_s,
                                  const std::vector<double>& disturbance_terms, double eta0,
                                  const TubeConstants& c) {
  SAFED_CHECK(times_s.size() == disturbance_terms.size() && !times_s.empty(),
              "tube grid sizes");
  const double a = TubeGrowthRate(c);
  std::vector<double> eta(times_s.size());
  eta[0] = eta0;
  for (std::size_t k = 0; k + 1 < times_s.size(); ++k) {
    const double h = times_s[k + 1] - times_s[k];
    SAFED_CHECK(h >= 0, "tube time grid must not decrease");
    const double b0 = disturbance_terms[k], b1 = disturbance_terms[k + 1], bm = 0.5 * (b0 + b1);
    const double y = eta[k];
    const double k1 = a * y + b0;
    const double k2 = a * (y + 0.5 * h * k1) + bm;
    const double k3 = a * (y + 0.5 * h * k2) + bm;
    const double k4 = a * (y + h * k3) + b1;
    eta[k + 1] = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return eta;
}

double TubeClosedForm(double eta0, double disturbance_term, double t_s, const TubeConstants& c) {
  const double a = TubeGrowthRate(c), b = disturbance_term;
  if (a == 0.0) return eta0 + b * t_s;
  // eta0 e^{a t} + b (e^{a t} - 1) / a, with expm1: no cancellation for small a t.
  return eta0 * std::exp(a * t_s) + b * (std::expm1(a * t_s) / a);
}

double EuclideanRadius(double eta, double lambda_min_m) {
  SAFED_CHECK(lambda_min_m > 0, "lambda_min(M) must be positive");
  return eta / std::sqrt(lambda_min_m);
}

double FeedbackBallRadius(double eta, const TubeConstants& c) {
  return c.delta_u * EuclideanRadius(eta, c.lambda_min_m);
}

}  // namespace safed
