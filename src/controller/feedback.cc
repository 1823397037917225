#include "controller/feedback.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "common/error.h"

namespace safed {

FeedbackResult MinNormFeedback(const Dynamics& dynamics, const Metric& metric,
                               const Geodesic& geodesic, const Eigen::VectorXd& x_star,
                               const Eigen::VectorXd& u_star, const Eigen::VectorXd& x,
                               double lambda) {
  const int n = dynamics.state_dim(), m = dynamics.input_dim();
  SAFED_CHECK(x.size() == n && x_star.size() == n && u_star.size() == m, "feedback sizes");
  SAFED_CHECK(geodesic.tangents.rows() == n && geodesic.tangents.cols() >= 2, "geodesic shape");
  FeedbackResult r;
  r.u_fb = Eigen::VectorXd::Zero(m);
  r.energy = geodesic.energy;
  const Eigen::VectorXd ts0 = geodesic.tangents.col(0);
  const Eigen::VectorXd ts1 = geodesic.tangents.col(geodesic.tangents.cols() - 1);
  // M(x) gamma_s(1) and M(x*) gamma_s(0): from the geodesic solver's factorisations when it
  // recorded them, otherwise by solving with W.
  Eigen::VectorXd m1, m0;
  if (geodesic.m_tangent_end.size() == n && geodesic.m_tangent_start.size() == n) {
    m1 = geodesic.m_tangent_end;
    m0 = geodesic.m_tangent_start;
  } else {
    const Eigen::LLT<Eigen::MatrixXd> llt1(metric.W(x)), llt0(metric.W(x_star));
    if (llt1.info() != Eigen::Success || llt0.info() != Eigen::Success) {
      r.feasible = false;  // W not positive definite: no valid correction
      return r;
    }
    m1 = llt1.solve(ts1);
    m0 = llt0.solve(ts0);
  }
  if (!m1.allFinite() || !m0.allFinite()) {
    r.feasible = false;  // W not positive definite at an end (the solver's fallback says so)
    return r;
  }
  if (!std::isfinite(geodesic.energy)) {
    r.feasible = false;  // W not positive definite inside the curve: no energy to decrease
    return r;
  }
  const Eigen::MatrixXd g = dynamics.G(x);
  const Eigen::VectorXd a = 2.0 * g.transpose() * m1;
  const double b = -2.0 * lambda * geodesic.energy - 2.0 * m1.dot(dynamics.Evaluate(x, u_star)) +
                   2.0 * m0.dot(dynamics.Evaluate(x_star, u_star));
  r.slack = b;
  if (b >= 0.0) return r;
  const double a2 = a.squaredNorm();
  if (a2 == 0.0) {
    r.feasible = false;
    return r;
  }
  r.u_fb = (b / a2) * a;
  if (!r.u_fb.allFinite()) {
    r.u_fb.setZero();
    r.feasible = false;
    return r;
  }
  r.constraint_active = true;
  return r;
}

FeedbackResult LinearGainFeedback(const LinearFeedbackGain& gain, const Geodesic& geodesic,
                                  const Eigen::VectorXd& weights) {
  const int n = gain.state_dim(), m = gain.input_dim();
  SAFED_CHECK(geodesic.points.rows() == n && geodesic.tangents.rows() == n &&
                  geodesic.points.cols() == weights.size() &&
                  geodesic.tangents.cols() == weights.size(),
              "linear gain feedback: geodesic shape");
  FeedbackResult r;
  r.u_fb = Eigen::VectorXd::Zero(m);
  r.energy = geodesic.energy;
  if (!geodesic.points.allFinite() || !geodesic.tangents.allFinite()) {
    r.feasible = false;
    return r;
  }
  for (Eigen::Index k = 0; k < weights.size(); ++k) {
    r.u_fb += weights[k] * (gain.K(geodesic.points.col(k)) * geodesic.tangents.col(k));
  }
  r.constraint_active = r.u_fb.squaredNorm() > 0.0;
  return r;
}

}  // namespace safed
