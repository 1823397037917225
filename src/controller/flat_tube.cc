#include "controller/flat_tube.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

// P^1/2 and P^-1/2 (symmetric roots) of a symmetric positive definite P.
struct Roots {
  Eigen::MatrixXd half, inv_half;
};
Roots SymmetricRoots(const Eigen::MatrixXd& p) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(p);
  if (es.info() != Eigen::Success || !(es.eigenvalues().minCoeff() > 0)) {
    throw InputError("the Lyapunov matrix P must be symmetric positive definite", "impulse response");
  }
  const Eigen::VectorXd s = es.eigenvalues().cwiseSqrt();
  return {es.eigenvectors() * s.asDiagonal() * es.eigenvectors().transpose(),
          es.eigenvectors() * s.cwiseInverse().asDiagonal() * es.eigenvectors().transpose()};
}

// int_0^h |y0 + t d| dt, exactly.
double AbsLineIntegral(double y0, double d, double h) {
  const double y1 = y0 + h * d;
  if ((y0 >= 0) == (y1 >= 0)) return 0.5 * h * std::abs(y0 + y1);
  const double t0 = -y0 / d;  // the root, inside (0, h)
  return 0.5 * (std::abs(y0) * t0 + std::abs(y1) * (h - t0));
}

double ContractionC1(const Eigen::MatrixXd& a, const Roots& r, double lambda) {
  const Eigen::MatrixXd s = r.inv_half * a.transpose() * r.half + r.half * a * r.inv_half;
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose())).eigenvalues().maxCoeff() +
         2 * lambda;
}

}  // namespace

Eigen::MatrixXd ImpulseResponseL1(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c,
                                  const Eigen::MatrixXd& p, double lambda) {
  const Eigen::Index n = a.rows();
  SAFED_CHECK(a.cols() == n && c.cols() == n && p.rows() == n && p.cols() == n,
              "impulse response: dimensions");
  if (!(lambda > 0) || !std::isfinite(lambda)) {
    throw InputError("the decay rate lambda must be positive, got " + FormatDouble(lambda),
                     "impulse response");
  }
  const Roots r = SymmetricRoots(p);
  const double c1 = ContractionC1(a, r, lambda);
  if (!(c1 <= 0)) {
    throw InputError("P is not a Lyapunov certificate of rate " + FormatDouble(lambda) +
                         " (largest eigenvalue of the condition " + FormatDouble(c1) + ")",
                     "impulse response");
  }
  // On each step [s_k, s_k + h]: y(s_k + t) = c^T e^{A t} v_k, v_k = e^{A s_k} e_j, is its
  // Taylor line y_k + t y'_k plus a remainder of at most ||c|| ||v_k|| (e^{||A|| t} - 1 -
  // ||A|| t), so int |y| <= int_0^h |y_k + t y'_k| dt + ||c|| ||v_k|| rho(h).
  const double a_norm = std::max(a.operatorNorm(), 1e-12);
  const double h = std::min(0.01, 0.05 / a_norm);
  const double rho = std::expm1(a_norm * h) / a_norm - h - 0.5 * a_norm * h * h;
  const double horizon = std::log(1e6) / lambda;  // the tail is then <= 1e-6 value / lambda
  const long steps = static_cast<long>(std::ceil(horizon / h));
  const Eigen::MatrixXd step = (a * h).exp(), ca = c * a;
  const Eigen::VectorXd c_norm = c.rowwise().norm();
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(n, n), sum = Eigen::MatrixXd::Zero(c.rows(), n);
  for (long k = 0; k < steps; ++k) {
    const Eigen::MatrixXd y = c * phi, dy = ca * phi;
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index o = 0; o < c.rows(); ++o) sum(o, j) += AbsLineIntegral(y(o, j), dy(o, j), h);
    }
    sum += (c_norm * phi.colwise().norm()) * rho;
    phi = step * phi;
  }
  // The tail: |c^T e^{A s} e_j| <= ||c^T P^-1/2|| ||P^1/2 e^{A T} e_j|| e^{-lambda (s - T)}.
  const Eigen::VectorXd value_row = (c * r.inv_half).rowwise().norm();
  const Eigen::VectorXd tail_col = (r.half * phi).colwise().norm().transpose();
  return sum + (value_row * tail_col.transpose()) / lambda;
}

double FlatContractionC1(const FlatFeedbackGain& gain, const Eigen::MatrixXd& p, double lambda) {
  return ContractionC1(gain.ClosedLoop(), SymmetricRoots(p), lambda);
}

FlatTube FlatTubeBounds(const FlatFeedbackGain& gain, const FlatMetric& metric, double lambda,
                        const DisturbanceBound& w, double phi, const CoordinateBox& x_box,
                        const CoordinateBox& u_box, const std::vector<int>& position_indices) {
  const FlatOutputs& flat = gain.outputs();
  const int n = flat.state_dim(), m = flat.input_dim();
  flat.CheckBox(x_box);
  if (!(phi >= 0) || !std::isfinite(phi)) {
    throw InputError("phi must be finite and >= 0, got " + FormatDouble(phi), "flat tube");
  }
  FlatTube t;
  const Eigen::VectorXd w_sup =
      w.UpperBoundOverBox(x_box.lower, x_box.upper, u_box.lower, u_box.upper).array() + phi;
  t.disturbance = flat.DzAbsBound(x_box) * w_sup;
  Eigen::MatrixXd outputs(n + m, n);
  outputs << Eigen::MatrixXd::Identity(n, n), gain.k();
  const Eigen::VectorXd h = ImpulseResponseL1(gain.ClosedLoop(), outputs, metric.p(), lambda) * t.disturbance;
  t.z_half_widths = h.head(n);
  t.nu_half_widths = h.tail(m);
  const Eigen::VectorXd u_abs_max = u_box.lower.cwiseAbs().cwiseMax(u_box.upper.cwiseAbs());
  TubeProjections& pr = t.projections;
  pr.state = flat.StateHalfWidths(t.z_half_widths, x_box);
  pr.flat_input = t.nu_half_widths;
  pr.input = flat.InputHalfWidths(t.nu_half_widths, pr.state, x_box.lower, x_box.upper, u_abs_max, x_box);
  double pos2 = 0.0;
  for (int k : position_indices) pos2 += pr.state[k] * pr.state[k];
  pr.position = std::sqrt(pos2);
  pr.feedback_norm = pr.input.norm();
  const double s_min = flat.DzSigmaMin(x_box);
  t.lambda_min_m = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(metric.p()).eigenvalues().minCoeff() *
                   s_min * s_min;
  t.delta_u = flat.FeedbackLipschitz(gain.k().operatorNorm(), u_abs_max, x_box);
  return t;
}

}  // namespace safed
