#include "controller/tube.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "common/error.h"
#include "models/planar_metric.h"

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
  if (!(lambda_min_m > 0))
    return fail("lambda_min(M) must be > 0, got " + std::to_string(lambda_min_m));
  if (phi < 0 || l_theta_w < 0 || delta_u < 0) {
    return fail("phi, L_Thetaw and delta_u must be >= 0");
  }
  if (!(delta_u_radius > 0)) {
    return fail("delta_u_radius must be > 0 (infinity: no limit), got " +
                std::to_string(delta_u_radius));
  }
  if (stationary && (!projections || projections->flat_input.size() == 0)) {
    return fail("a stationary tube needs its projections with flat_input");
  }
  if (projections) {
    const Eigen::Index n = projections->state.size(), m = projections->input.size();
    if (!projections->IsValid(static_cast<int>(n), static_cast<int>(m), error)) return false;
  }
  return true;
}

double MaxMNormOverBox(const Eigen::MatrixXd& m, const Eigen::VectorXd& half_widths,
                       Eigen::VectorXd* signs) {
  const Eigen::Index n = half_widths.size();
  SAFED_CHECK(m.rows() == n && m.cols() == n, "MaxMNormOverBox: M must be n x n");
  std::vector<Eigen::Index> active;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double v = half_widths[i];
    // A non-finite width (a model evaluated where it overflows) makes the term NaN, and with
    // it the tube: the planner refuses that candidate, the checker and execution report it.
    if (!std::isfinite(v)) return std::numeric_limits<double>::quiet_NaN();
    if (v < 0) {
      throw InputError(
          "disturbance half-width " + std::to_string(i) + " must be >= 0, got " + std::to_string(v),
          "tube disturbance term");
    }
    if (v > 0) active.push_back(i);
  }
  constexpr std::size_t kMaxActive = 24;
  if (active.size() > kMaxActive) {
    throw InputError(std::to_string(active.size()) +
                         " disturbed components; the exact box supremum enumerates 2^(k-1) "
                         "vertices and is limited to k <= " +
                         std::to_string(kMaxActive),
                     "tube disturbance term");
  }
  Eigen::VectorXd s = Eigen::VectorXd::Ones(n);
  if (signs) *signs = s;
  if (active.empty()) return 0.0;
  // r = M (s.v) and q = (s.v)^T M (s.v); flipping s_j changes (s.v) by -2 s_j v_j e_j.
  const Eigen::MatrixXd ms = 0.5 * (m + m.transpose());
  const Eigen::VectorXd sv0 = half_widths;
  Eigen::VectorXd r = ms * sv0;
  double q = sv0.dot(r), best = q;
  Eigen::VectorXd best_s = s;
  const std::uint64_t count = std::uint64_t{1} << (active.size() - 1);
  for (std::uint64_t k = 1; k < count; ++k) {
    // Gray code: step k flips bit ctz(k); bit b is component active[b + 1] (the first stays +).
    int bit = 0;
    while (((k >> bit) & 1u) == 0) ++bit;
    const Eigen::Index j = active[static_cast<std::size_t>(bit) + 1];
    const double delta = -2.0 * s[j] * half_widths[j];
    q += 2.0 * delta * r[j] + delta * delta * ms(j, j);
    r += delta * ms.col(j);
    s[j] = -s[j];
    if (q > best) {
      best = q;
      best_s = s;
    }
  }
  if (signs) *signs = best_s;
  // The maximiser's value afresh, free of the updates' rounding.
  const Eigen::VectorXd sv = best_s.cwiseProduct(half_widths);
  return std::sqrt(std::max(sv.dot(ms * sv), 0.0));
}

DisturbanceBox TubeDisturbanceBox(const Metric& metric, const Eigen::VectorXd& x,
                                  const Eigen::VectorXd& half_widths) {
  const std::optional<PlanarFrame> planar = metric.planar_frame();
  if (!planar) return {metric.M(x), half_widths};
  Eigen::VectorXd x0 = x;
  x0[planar->angle] = 0.0;  // M(x0) = T(0) Q T(0)^T = Q
  DisturbanceBox box{metric.M(x0), half_widths};
  const double rho = std::hypot(half_widths[planar->px], half_widths[planar->py]);
  box.half_widths[planar->px] = rho;
  box.half_widths[planar->py] = rho;
  return box;
}

double TubeDisturbanceTerm(const Metric& metric, const DisturbanceBound& w,
                           const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                           double phi) {
  const Eigen::VectorXd bound = w.Evaluate(x_star, u_star).array() + phi;
  const DisturbanceBox box = TubeDisturbanceBox(metric, x_star, bound);
  return MaxMNormOverBox(box.m, box.half_widths);
}

bool DisturbanceTermIsConstant(const Metric& metric, const DisturbanceBound& w) {
  return w.is_constant() && (metric.is_constant() || metric.planar_frame().has_value());
}

double TubeGrowthRate(const TubeConstants& c) {
  if (c.stationary) return 0.0;
  if (c.projections) return -c.lambda;
  return -c.lambda + c.l_theta_w * (1.0 + c.delta_u / std::sqrt(c.lambda_min_m));
}

std::vector<double> IntegrateTube(const std::vector<double>& times_s,
                                  const std::vector<double>& disturbance_terms, double eta0,
                                  const TubeConstants& c) {
  SAFED_CHECK(times_s.size() == disturbance_terms.size() && !times_s.empty(), "tube grid sizes");
  const double a = TubeGrowthRate(c);
  std::vector<double> eta(times_s.size());
  eta[0] = eta0;
  if (c.stationary) {
    std::fill(eta.begin(), eta.end(), eta0);
    return eta;
  }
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
  if (c.stationary) return eta0;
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
  if (c.projections) return eta * c.projections->feedback_norm;
  return c.delta_u * EuclideanRadius(eta, c.lambda_min_m);
}

double PositionRadius(double eta, const TubeConstants& c) {
  return c.projections ? eta * c.projections->position : EuclideanRadius(eta, c.lambda_min_m);
}

double StateHalfWidth(double eta, const TubeConstants& c, Eigen::Index k) {
  return c.projections ? eta * c.projections->state[k] : EuclideanRadius(eta, c.lambda_min_m);
}

double InitialEta(double eta0, const TubeConstants& c) {
  if (!c.stationary) return eta0;
  if (eta0 != 0.0) {
    throw InputError(
        "the flat controller's tube holds for runs that start on the nominal: eta0 "
        "must be 0, got " +
            std::to_string(eta0),
        "eta0");
  }
  return 1.0;
}

double StateRadius(double eta, const TubeConstants& c) {
  if (c.stationary) return eta * c.projections->state.norm();
  const double ball = EuclideanRadius(eta, c.lambda_min_m);
  return c.projections ? std::min(ball, eta * c.projections->state.norm()) : ball;
}

double InputHalfWidth(double eta, const TubeConstants& c, Eigen::Index i) {
  return c.projections ? eta * c.projections->input[i] : FeedbackBallRadius(eta, c);
}

}  // namespace safed
