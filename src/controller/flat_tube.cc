#include "controller/flat_tube.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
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
    throw InputError("the Lyapunov matrix P must be symmetric positive definite",
                     "impulse response");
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
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()))
             .eigenvalues()
             .maxCoeff() +
         2 * lambda;
}

}  // namespace

Eigen::MatrixXd ImpulseResponseL1(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c,
                                  const Eigen::MatrixXd& p, double lambda, double block_s,
                                  Eigen::MatrixXd* block_sum) {
  const Eigen::Index n = a.rows();
  SAFED_CHECK(a.cols() == n && c.cols() == n && p.rows() == n && p.cols() == n,
              "impulse response: dimensions");
  if (!(lambda > 0) || !std::isfinite(lambda)) {
    throw InputError("the decay rate lambda must be positive, got " + FormatDouble(lambda),
                     "impulse response");
  }
  SAFED_CHECK(block_s >= 0 && (block_s > 0) == (block_sum != nullptr), "impulse response: blocks");
  const Roots r = SymmetricRoots(p);
  const double c1 = ContractionC1(a, r, lambda);
  if (!(c1 <= 0)) {
    throw InputError("P is not a Lyapunov certificate of rate " + FormatDouble(lambda) +
                         " (largest eigenvalue of the condition " + FormatDouble(c1) + ")",
                     "impulse response");
  }
  // On each step [s_k, s_k + h]: y(s_k + t) = c^T e^{A t} v_k, v_k = e^{A s_k} e_j, is its
  // Taylor line y_k + t y'_k plus a remainder of at most ||c|| ||v_k|| (e^{||A|| t} - 1 -
  // ||A|| t), so int |y| <= int_0^h |y_k + t y'_k| dt + ||c|| ||v_k|| rho(h), and
  // max |y| <= max(|y_k|, |y_k + h y'_k|) + ||c|| ||v_k|| (e^{||A|| h} - 1 - ||A|| h).
  const double a_norm = std::max(a.operatorNorm(), 1e-12);
  const double h0 = std::min(0.01, 0.05 / a_norm);
  const long per_block = block_s > 0 ? static_cast<long>(std::ceil(block_s / h0)) : 1;
  const double h = block_s > 0 ? block_s / static_cast<double>(per_block) : h0;
  const double rho = std::max(0.0, std::expm1(a_norm * h) / a_norm - h - 0.5 * a_norm * h * h);
  const double rho_max = std::max(0.0, std::expm1(a_norm * h) - a_norm * h);
  const double horizon = std::log(1e6) / lambda;  // the tail is then <= 1e-6 value / lambda
  const long steps =
      per_block * static_cast<long>(std::ceil(horizon / h / static_cast<double>(per_block)));
  const Eigen::MatrixXd step = (a * h).exp(), ca = c * a;
  const Eigen::VectorXd c_norm = c.rowwise().norm();
  const Eigen::Index outs = c.rows();
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(n, n), sum = Eigen::MatrixXd::Zero(outs, n);
  // Block maxima M_k over [k T, (k + 1) T]; the sum T (2 M_0 + sum_k max(M_k, M_k+1)) (one M_0
  // more than the bound needs: conservative).
  Eigen::MatrixXd block_max = Eigen::MatrixXd::Zero(outs, n),
                  previous = Eigen::MatrixXd::Zero(outs, n);
  if (block_sum) block_sum->setZero(outs, n);
  for (long k = 0; k < steps; ++k) {
    const Eigen::MatrixXd y = c * phi, dy = ca * phi;
    const Eigen::MatrixXd remainder = c_norm * phi.colwise().norm();
    for (Eigen::Index j = 0; j < n; ++j) {
      for (Eigen::Index o = 0; o < outs; ++o) sum(o, j) += AbsLineIntegral(y(o, j), dy(o, j), h);
    }
    sum += remainder * rho;
    if (block_sum) {
      block_max = block_max.cwiseMax((y.cwiseAbs().cwiseMax((y + h * dy).cwiseAbs())) +
                                     remainder * rho_max);
      if ((k + 1) % per_block == 0) {
        *block_sum += block_s * (k + 1 == per_block ? Eigen::MatrixXd(2 * block_max)
                                                    : previous.cwiseMax(block_max));
        previous = block_max;
        block_max.setZero();
      }
    }
    phi = step * phi;
  }
  // The tail: |c^T e^{A s} e_j| <= ||c^T P^-1/2|| ||P^1/2 e^{A T} e_j|| e^{-lambda (s - T)}.
  const Eigen::VectorXd value_row = (c * r.inv_half).rowwise().norm();
  const Eigen::VectorXd tail_col = (r.half * phi).colwise().norm().transpose();
  const Eigen::MatrixXd tail = value_row * tail_col.transpose();
  if (block_sum) {  // the tail's blocks, from its envelope (and the last block's neighbour)
    *block_sum +=
        block_s * previous.cwiseMax(tail) + block_s * tail / -std::expm1(-lambda * block_s);
  }
  return sum + tail / lambda;
}

double FlatContractionC1(const FlatFeedbackGain& gain, const Eigen::MatrixXd& p, double lambda) {
  return ContractionC1(gain.ClosedLoop(), SymmetricRoots(p), lambda);
}

namespace {

// The hold's jerk mismatch delta (docs/tracking.md, "The zero-order hold"): with u held over
// T from t_c, delta(t) = N(x(t)) u_c - N(x*(t)) u* - K e(t) is 0 at t_c and its rate is at
// most a + |K B| |delta| with a = sup |(d/dt N(x)) u_c| + sup |(d/dt N(x*)) u*| +
// sup |K A_cl e| (the box's own output K A_cl) + |K| D, so |delta| <= T (I - T |K B|)^-1 a.
// Infinite when T |K B| is not a contraction.
Eigen::VectorXd HoldMismatch(const FlatFeedbackGain& gain, const FlatTube& t,
                             const Eigen::VectorXd& w_sup, const Eigen::VectorXd& u_nominal,
                             const CoordinateBox& x_box) {
  const FlatOutputs& f = gain.outputs();
  const int m = f.input_dim();
  const double period = gain.sampling().control_period_s;
  const Eigen::VectorXd u_held = u_nominal + t.projections.input;
  const Eigen::MatrixXd k_abs = gain.k().cwiseAbs();
  const Eigen::VectorXd a = f.InputMapRate(u_held, w_sup, x_box) +
                            f.InputMapRate(u_nominal, Eigen::VectorXd::Zero(f.state_dim()), x_box) +
                            t.feedback_rate + k_abs * t.disturbance;
  const Eigen::MatrixXd loop = period * (gain.k() * f.B()).cwiseAbs();
  if (!(Eigen::EigenSolver<Eigen::MatrixXd>(loop).eigenvalues().cwiseAbs().maxCoeff() < 1)) {
    return Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
  }
  return (Eigen::MatrixXd::Identity(m, m) - loop).partialPivLu().solve(period * a);
}

// The box of (T1) with the hold's mismatch bound `hold` added to the flat inputs' channels.
// The mismatch is a sawtooth, |delta(t)| <= r (t - t_c) with r = hold / T: over each hold
// period its integral is r T^2 / 2, so its response is at most the block sum (each period
// within two blocks of length T) times r T / 2 = hold / 2.
void BoxFromResponse(const FlatFeedbackGain& gain, const Eigen::MatrixXd& l1,
                     const Eigen::MatrixXd& blocks, const Eigen::VectorXd& hold,
                     const Eigen::VectorXd& u_nominal, const CoordinateBox& x_box, FlatTube* t) {
  const FlatOutputs& flat = gain.outputs();
  const int n = flat.state_dim(), m = flat.input_dim();
  Eigen::VectorXd h = l1 * t->disturbance;
  if (blocks.size()) h += blocks * (flat.B().cwiseAbs() * (0.5 * hold));
  t->z_half_widths = h.head(n);
  t->nu_half_widths = h.segment(n, m);
  t->feedback_rate = h.tail(m);
  TubeProjections& pr = t->projections;
  pr.flat_input = t->nu_half_widths;
  pr.state = flat.StateHalfWidths(t->z_half_widths, x_box);
  pr.input =
      flat.InputHalfWidths(t->nu_half_widths, pr.state, x_box.lower, x_box.upper, u_nominal, x_box);
}

}  // namespace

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
  Eigen::MatrixXd outputs(n + 2 * m, n);  // e, K e and K A_cl e (the hold's mismatch reads it)
  outputs << Eigen::MatrixXd::Identity(n, n), gain.k(), gain.k() * gain.ClosedLoop();
  const double period = gain.sampling().control_period_s;
  Eigen::MatrixXd blocks;
  const Eigen::MatrixXd l1 = ImpulseResponseL1(gain.ClosedLoop(), outputs, metric.p(), lambda,
                                               period, period > 0 ? &blocks : nullptr);
  const Eigen::VectorXd u_box_abs = u_box.lower.cwiseAbs().cwiseMax(u_box.upper.cwiseAbs());
  const Eigen::VectorXd& u_nominal =
      gain.sampling().nominal_input_abs.size() ? gain.sampling().nominal_input_abs : u_box_abs;
  // The hold's mismatch and the box bound each other: iterate from no mismatch (each pass
  // widens both) until the box accepts its own mismatch bound.
  Eigen::VectorXd hold = Eigen::VectorXd::Zero(m);
  BoxFromResponse(gain, l1, blocks, hold, u_nominal, x_box, &t);
  for (int it = 0; period > 0; ++it) {
    const Eigen::VectorXd next = HoldMismatch(gain, t, w_sup, u_nominal, x_box);
    if (!next.allFinite() || it == 50) {
      throw InputError("the control period " + FormatDouble(gain.sampling().control_period_s) +
                           " s is too long for the flat tube: the hold's mismatch has no bound",
                       "flat tube");
    }
    if ((next.array() <= hold.array()).all()) break;  // the box holds its own mismatch
    hold = next.cwiseMax(hold) * (1 + 1e-9) + Eigen::VectorXd::Constant(m, 1e-15);
    BoxFromResponse(gain, l1, blocks, hold, u_nominal, x_box, &t);
  }
  t.hold_mismatch = hold;
  TubeProjections& pr = t.projections;
  double pos2 = 0.0;
  for (int k : position_indices) pos2 += pr.state[k] * pr.state[k];
  pr.position = std::sqrt(pos2);
  pr.feedback_norm = pr.input.norm();
  const double s_min = flat.DzSigmaMin(x_box);
  t.lambda_min_m =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(metric.p()).eigenvalues().minCoeff() * s_min *
      s_min;
  t.delta_u = flat.FeedbackLipschitz(gain.k().operatorNorm(), u_box_abs, x_box);
  return t;
}

}  // namespace safed
