#include "models/flat_outputs.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kTau = 6, kRoll = 7, kPitch = 8, kYaw = 9;

// sup of |sin| and |cos| over [lo, hi] inside (-pi/2, pi/2).
double SupAbsSin(double lo, double hi) { return std::sin(std::max(std::abs(lo), std::abs(hi))); }
double SupAbsCos(double lo, double hi) {
  if (lo <= 0 && hi >= 0) return 1.0;
  return std::cos(std::min(std::abs(lo), std::abs(hi)));
}
double MaxAbs(const CoordinateBox& b, int k) {
  return std::max(std::abs(b.lower[k]), std::abs(b.upper[k]));
}

double WrapAngle(double a) { return a - 2 * kPi * std::floor((a + kPi) / (2 * kPi)); }

}  // namespace

QuadrotorFlatOutputs::QuadrotorFlatOutputs(double gravity_mps2)
    : g_(gravity_mps2), a_(Eigen::MatrixXd::Zero(10, 10)), b_(Eigen::MatrixXd::Zero(10, 4)) {
  a_.block<3, 3>(0, 3).setIdentity();
  a_.block<3, 3>(3, 6).setIdentity();
  b_.block<3, 3>(6, 0).setIdentity();
  b_(kYaw, 3) = 1.0;
}

Eigen::Matrix3d QuadrotorFlatOutputs::ThrustJacobian(double tau, double roll, double pitch) {
  const double sr = std::sin(roll), cr = std::cos(roll), sp = std::sin(pitch), cp = std::cos(pitch);
  Eigen::Matrix3d j;
  j << -sp, 0.0, -tau * cp,                    //
      cp * sr, tau * cp * cr, -tau * sp * sr,  //
      -cp * cr, tau * cp * sr, tau * sp * cr;
  return j;
}

Eigen::Matrix3d QuadrotorFlatOutputs::ThrustJacobianDerivative(double tau, double roll,
                                                               double pitch, int k) {
  const double sr = std::sin(roll), cr = std::cos(roll), sp = std::sin(pitch), cp = std::cos(pitch);
  Eigen::Matrix3d d;
  if (k == 0) {  // d/dtau
    d << 0.0, 0.0, -cp, 0.0, cp * cr, -sp * sr, 0.0, cp * sr, sp * cr;
  } else if (k == 1) {  // d/droll
    d << 0.0, 0.0, 0.0, cp * cr, -tau * cp * sr, -tau * sp * cr, cp * sr, tau * cp * cr,
        -tau * sp * sr;
  } else {  // d/dpitch
    SAFED_CHECK(k == 2, "thrust Jacobian derivative index");
    d << -cp, 0.0, tau * sp, -sp * sr, -tau * sp * cr, -tau * cp * sr, sp * cr, -tau * sp * sr,
        tau * cp * cr;
  }
  return d;
}

Eigen::VectorXd QuadrotorFlatOutputs::Z(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 10, "quadrotor flat outputs: state size");
  const double tau = x[kTau], sr = std::sin(x[kRoll]), cr = std::cos(x[kRoll]),
               sp = std::sin(x[kPitch]), cp = std::cos(x[kPitch]);
  Eigen::VectorXd z(10);
  z.head<6>() = x.head<6>();
  z[6] = -tau * sp;
  z[7] = tau * cp * sr;
  z[8] = g_ - tau * cp * cr;
  z[9] = x[kYaw];
  return z;
}

Eigen::VectorXd QuadrotorFlatOutputs::Error(const Eigen::VectorXd& x,
                                            const Eigen::VectorXd& x_star) const {
  Eigen::VectorXd e = Z(x) - Z(x_star);
  e[9] = WrapAngle(e[9]);
  return e;
}

Eigen::MatrixXd QuadrotorFlatOutputs::Dz(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 10, "quadrotor flat outputs: state size");
  Eigen::MatrixXd d = Eigen::MatrixXd::Identity(10, 10);
  d.block<3, 3>(6, 6) = ThrustJacobian(x[kTau], x[kRoll], x[kPitch]);
  return d;
}

Eigen::MatrixXd QuadrotorFlatOutputs::DzDirectional(const Eigen::VectorXd& x,
                                                    const Eigen::VectorXd& v) const {
  SAFED_CHECK(x.size() == 10 && v.size() == 10, "quadrotor flat outputs: state size");
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(10, 10);
  for (int k = 0; k < 3; ++k) {
    d.block<3, 3>(6, 6) += v[kTau + k] * ThrustJacobianDerivative(x[kTau], x[kRoll], x[kPitch], k);
  }
  return d;
}

Eigen::MatrixXd QuadrotorFlatOutputs::InputMap(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 10, "quadrotor flat outputs: state size");
  Eigen::MatrixXd n = Eigen::MatrixXd::Identity(4, 4);
  n.block<3, 3>(0, 0) = ThrustJacobian(x[kTau], x[kRoll], x[kPitch]);
  return n;
}

Eigen::VectorXd QuadrotorFlatOutputs::FlatInput(const Eigen::VectorXd& x,
                                                const Eigen::VectorXd& u) const {
  return InputMap(x) * u;
}

Eigen::VectorXd QuadrotorFlatOutputs::InputOfFlat(const Eigen::VectorXd& x,
                                                  const Eigen::VectorXd& nu) const {
  return InputMap(x).partialPivLu().solve(nu);
}

void QuadrotorFlatOutputs::CheckBox(const CoordinateBox& b) const {
  const std::string where = "flat outputs (quadrotor)";
  if (b.lower.size() != 10 || b.upper.size() != 10 || !b.lower.allFinite() ||
      !b.upper.allFinite() || (b.lower.array() > b.upper.array()).any()) {
    throw InputError("the state box must be 10 finite intervals with lower <= upper", where);
  }
  if (!(b.lower[kTau] > 0)) {
    throw InputError(
        "the thrust must stay positive on the box, lower bound " + FormatDouble(b.lower[kTau]),
        where);
  }
  for (int k : {kRoll, kPitch}) {
    if (!(MaxAbs(b, k) < kPi / 2)) {
      throw InputError(std::string(k == kRoll ? "roll" : "pitch") +
                           " must stay inside (-pi/2, pi/2) "
                           "on the box, reaches " +
                           FormatDouble(MaxAbs(b, k)),
                       where);
    }
  }
}

Eigen::MatrixXd QuadrotorFlatOutputs::DzAbsBound(const CoordinateBox& b) const {
  CheckBox(b);
  const double t = MaxAbs(b, kTau);
  const double sr = SupAbsSin(b.lower[kRoll], b.upper[kRoll]),
               cr = SupAbsCos(b.lower[kRoll], b.upper[kRoll]);
  const double sp = SupAbsSin(b.lower[kPitch], b.upper[kPitch]),
               cp = SupAbsCos(b.lower[kPitch], b.upper[kPitch]);
  Eigen::MatrixXd d = Eigen::MatrixXd::Identity(10, 10);
  d.block<3, 3>(6, 6) << sp, 0.0, t * cp,  //
      cp * sr, t * cp * cr, t * sp * sr,   //
      cp * cr, t * cp * sr, t * sp * cr;
  return d;
}

Eigen::VectorXd QuadrotorFlatOutputs::StateHalfWidths(const Eigen::VectorXd& h_z,
                                                      const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(h_z.size() == 10, "quadrotor flat outputs: half-width size");
  Eigen::VectorXd h = h_z;
  if (!(h_z[kYaw] < kPi)) {  // (E) holds for the wrapped yaw error only while it stays below pi
    throw InputError("the yaw error bound " + FormatDouble(h_z[kYaw]) + " rad reaches pi",
                     "flat tube");
  }
  const double r = h_z.segment<3>(6).norm(), tau_min = b.lower[kTau];
  if (!(r < tau_min)) {
    throw InputError("the acceleration error bound " + FormatDouble(r) +
                         " m/s^2 reaches the "
                         "smallest thrust " +
                         FormatDouble(tau_min) + ": attitude unbounded",
                     "flat tube");
  }
  const double alpha = std::asin(r / tau_min), pitch_max = MaxAbs(b, kPitch) + alpha;
  if (!(pitch_max < kPi / 2)) {
    throw InputError("the attitude error " + FormatDouble(alpha) + " rad takes the pitch to " +
                         FormatDouble(pitch_max) + " rad >= pi/2",
                     "flat tube");
  }
  h[kTau] = r;                             // |tau - tau*| <= ||a - a*||
  h[kPitch] = alpha;                       // latitude change <= arc length
  h[kRoll] = alpha / std::cos(pitch_max);  // longitude change <= arc / cos(latitude)
  return h;
}

namespace {

// Entrywise sups over an interval box of xi = (tau, roll, pitch) of |J|, |dJ/dxi_l| and |J^-1|.
// Each entry is +- tau^a f(roll) g(pitch) with f, g among 1, sin, cos (and 1 / cos pitch in
// J^-1): the sup of a product of factors of independent variables is the product of their
// sups (tau > 0 and |angles| < pi/2 on a checked box).
struct XiSups {
  double tau_max, inv_tau_min;
  double sr, cr, sp, cp, inv_cp;  // sups of |sin|, |cos| of roll and pitch, 1 / min cos pitch
};
XiSups SupsOver(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  XiSups s;
  s.tau_max = hi[0];
  s.inv_tau_min = 1.0 / lo[0];
  s.sr = SupAbsSin(lo[1], hi[1]);
  s.cr = SupAbsCos(lo[1], hi[1]);
  s.sp = SupAbsSin(lo[2], hi[2]);
  s.cp = SupAbsCos(lo[2], hi[2]);
  s.inv_cp = 1.0 / std::cos(std::max(std::abs(lo[2]), std::abs(hi[2])));
  return s;
}

// |dJ/dtau|, |dJ/droll|, |dJ/dpitch| (ThrustJacobianDerivative), entrywise sups.
std::array<Eigen::Matrix3d, 3> DerivativeSups(const XiSups& s) {
  const double t = s.tau_max;
  std::array<Eigen::Matrix3d, 3> d;
  d[0] << 0, 0, s.cp, 0, s.cr * s.cp, s.sr * s.sp, 0, s.sr * s.cp, s.cr * s.sp;
  d[1] << 0, 0, 0, s.cr * s.cp, t * s.sr * s.cp, t * s.cr * s.sp, s.sr * s.cp, t * s.cr * s.cp,
      t * s.sr * s.sp;
  d[2] << s.cp, 0, t * s.sp, s.sr * s.sp, t * s.cr * s.sp, t * s.sr * s.cp, s.cr * s.sp,
      t * s.sr * s.sp, t * s.cr * s.cp;
  return d;
}

}  // namespace

// d/dt (J(xi) u_123) = sum_l (dJ/dxi_l) xi_l' u_123 with xi' = u_123 + d_xi (the model's
// attitude and thrust integrate the first three inputs); the yaw row of N is constant.
Eigen::VectorXd QuadrotorFlatOutputs::InputMapRate(const Eigen::VectorXd& u_abs,
                                                   const Eigen::VectorXd& d_abs,
                                                   const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(u_abs.size() == 4 && d_abs.size() == 10, "quadrotor flat outputs: rate sizes");
  const std::array<Eigen::Matrix3d, 3> dj =
      DerivativeSups(SupsOver(b.lower.segment<3>(kTau), b.upper.segment<3>(kTau)));
  const Eigen::Vector3d xi_rate = u_abs.head<3>() + d_abs.segment<3>(kTau);
  Eigen::VectorXd out = Eigen::VectorXd::Zero(4);
  for (int l = 0; l < 3; ++l) out.head<3>() += xi_rate[l] * (dj[l] * u_abs.head<3>());
  return out;
}

Eigen::VectorXd QuadrotorFlatOutputs::InputHalfWidths(
    const Eigen::VectorXd& h_nu, const Eigen::VectorXd& h_x, const Eigen::VectorXd& nominal_lo,
    const Eigen::VectorXd& nominal_hi, const Eigen::VectorXd& u_abs, const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(h_nu.size() == 4 && h_x.size() == 10 && u_abs.size() == 4 &&
                  nominal_lo.size() == 10 && nominal_hi.size() == 10,
              "quadrotor flat outputs: half-width sizes");
  // Xi: the true and the nominal xi, within h_x of the nominal range and inside the box
  // (a nominal range outside the box has no bound: Xi must hold the nominal itself).
  const Eigen::Vector3d h = h_x.segment<3>(kTau);
  if ((nominal_lo.segment<3>(kTau).array() < b.lower.segment<3>(kTau).array()).any() ||
      (nominal_hi.segment<3>(kTau).array() > b.upper.segment<3>(kTau).array()).any()) {
    return Eigen::VectorXd::Constant(4, std::numeric_limits<double>::infinity());
  }
  const Eigen::Vector3d lo = (nominal_lo.segment<3>(kTau) - h).cwiseMax(b.lower.segment<3>(kTau));
  const Eigen::Vector3d hi = (nominal_hi.segment<3>(kTau) + h).cwiseMin(b.upper.segment<3>(kTau));
  if (!(lo.array() <= hi.array()).all()) {  // the nominal is outside the box: no bound
    return Eigen::VectorXd::Constant(4, std::numeric_limits<double>::infinity());
  }
  const XiSups s = SupsOver(lo, hi);
  const std::array<Eigen::Matrix3d, 3> dj_sup = DerivativeSups(s);
  const Eigen::Matrix3d &d_tau = dj_sup[0], &d_roll = dj_sup[1], &d_pitch = dj_sup[2];
  Eigen::Matrix3d j_inv;
  // J^-1 = -diag(1, 1 / (tau cos pitch), 1 / tau) [R e3, -R e2, R e1]^T, R = R_x(roll) R_y(pitch).
  j_inv << s.sp, s.sr * s.cp, s.cr * s.cp,                                  //
      0, s.cr * s.inv_tau_min * s.inv_cp, s.sr * s.inv_tau_min * s.inv_cp,  //
      s.cp * s.inv_tau_min, s.sr * s.sp * s.inv_tau_min, s.cr * s.sp * s.inv_tau_min;
  // |J(xi*) - J(xi)| <= sum_l sup |dJ/dxi_l| |dxi_l| (mean value on the segment, inside Xi).
  const Eigen::Matrix3d dj = d_tau * h[0] + d_roll * h[1] + d_pitch * h[2];
  // u - u* = J(xi)^-1 (K e + (J(xi*) - J(xi)) u*) on the first three inputs, (K e)_4 on yaw.
  const Eigen::Vector3d y = h_nu.head<3>() + dj * u_abs.head<3>();
  Eigen::VectorXd out(4);
  out.head<3>() = j_inv * y;
  out[3] = h_nu[3];
  return out;
}

double QuadrotorFlatOutputs::DzSigmaMin(const CoordinateBox& b) const {
  CheckBox(b);
  return std::min({1.0, b.lower[kTau] * std::cos(MaxAbs(b, kPitch))});
}

double QuadrotorFlatOutputs::DzSigmaMax(const CoordinateBox& b) const {
  CheckBox(b);
  return std::max(1.0, MaxAbs(b, kTau));
}

double QuadrotorFlatOutputs::FeedbackLipschitz(double k_norm, const Eigen::VectorXd& u_abs_max,
                                               const CoordinateBox& b) const {
  const double s = 1.0 / DzSigmaMin(b), t = std::max(1.0, MaxAbs(b, kTau));
  SAFED_CHECK(u_abs_max.size() == 4, "quadrotor flat outputs: input bound size");
  // ||J - J*|| <= |dtau| + t |droll| + 2 t |dpitch| <= sqrt(1 + 5 t^2) ||dxi||.
  return s * (k_norm * DzSigmaMax(b) + std::sqrt(1 + 5 * t * t) * u_abs_max.head<3>().norm());
}

// ---------------------------------------------------------------- gain
FlatFeedbackGain::FlatFeedbackGain(Eigen::MatrixXd k, const FlatOutputs& outputs,
                                   FlatSampling sampling)
    : k_(std::move(k)), outputs_(outputs), sampling_(std::move(sampling)) {
  const std::string where = "flat feedback gain";
  if (!(sampling_.control_period_s >= 0) || !std::isfinite(sampling_.control_period_s)) {
    throw InputError("the control period must be finite and >= 0 s, got " +
                         FormatDouble(sampling_.control_period_s),
                     where);
  }
  const Eigen::VectorXd& nominal = sampling_.nominal_input_abs;
  if (nominal.size() != 0 &&
      (nominal.size() != outputs_.input_dim() || !nominal.allFinite() || nominal.minCoeff() < 0)) {
    throw InputError("the nominal input bound must list " + std::to_string(outputs_.input_dim()) +
                         " finite values >= 0",
                     where);
  }
  if (k_.rows() != outputs_.input_dim() || k_.cols() != outputs_.state_dim() || !k_.allFinite()) {
    throw InputError("K must be a finite " + std::to_string(outputs_.input_dim()) + " x " +
                         std::to_string(outputs_.state_dim()) + " matrix, is " +
                         std::to_string(k_.rows()) + " x " + std::to_string(k_.cols()),
                     where);
  }
  const double abscissa =
      Eigen::EigenSolver<Eigen::MatrixXd>(ClosedLoop()).eigenvalues().real().maxCoeff();
  if (!(abscissa < 0)) {
    throw InputError("A + B K is not Hurwitz (largest real part of an eigenvalue " +
                         FormatDouble(abscissa) + ")",
                     where);
  }
}

Eigen::VectorXd FlatFeedbackGain::Control(const Eigen::VectorXd& x_star,
                                          const Eigen::VectorXd& u_star,
                                          const Eigen::VectorXd& x) const {
  const Eigen::VectorXd nu = outputs_.FlatInput(x_star, u_star) + k_ * outputs_.Error(x, x_star);
  return outputs_.InputOfFlat(x, nu);
}

// ---------------------------------------------------------------- metric
FlatMetric::FlatMetric(Eigen::MatrixXd p, const FlatOutputs& outputs)
    : p_(std::move(p)), outputs_(outputs) {
  const std::string where = "flat metric";
  const int n = outputs_.state_dim();
  if (p_.rows() != n || p_.cols() != n || !p_.allFinite() ||
      (p_ - p_.transpose()).cwiseAbs().maxCoeff() > 1e-12 * (1 + p_.cwiseAbs().maxCoeff())) {
    throw InputError(
        "P must be a finite symmetric " + std::to_string(n) + " x " + std::to_string(n) + " matrix",
        where);
  }
  Eigen::LLT<Eigen::MatrixXd> llt(p_);
  if (llt.info() != Eigen::Success) throw InputError("P must be positive definite", where);
  p_inv_ = llt.solve(Eigen::MatrixXd::Identity(n, n));
}

Eigen::MatrixXd FlatMetric::W(const Eigen::VectorXd& x) const {
  const Eigen::MatrixXd dz_inv = outputs_.Dz(x).inverse();
  return dz_inv * p_inv_ * dz_inv.transpose();
}

// dW = -Dz^-1 dDz W - W dDz^T Dz^-T.
Eigen::MatrixXd FlatMetric::WDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const {
  const Eigen::MatrixXd dz_inv = outputs_.Dz(x).inverse(), w = dz_inv * p_inv_ * dz_inv.transpose();
  const Eigen::MatrixXd t = dz_inv * outputs_.DzDirectional(x, v) * w;
  return -(t + t.transpose());
}

// d/dx_k v^T W v = -2 (Dz^-T v)^T (d_k Dz) (W v).
Eigen::VectorXd FlatMetric::QuadraticFormGradient(const Eigen::VectorXd& x,
                                                  const Eigen::VectorXd& v) const {
  const int n = dim();
  const Eigen::MatrixXd dz_inv = outputs_.Dz(x).inverse();
  const Eigen::VectorXd y = dz_inv.transpose() * v, wv = dz_inv * (p_inv_ * y);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(n);
  for (int k : outputs_.dz_inputs()) {
    grad[k] = -2.0 * y.dot(outputs_.DzDirectional(x, Eigen::VectorXd::Unit(n, k)) * wv);
  }
  return grad;
}

std::vector<int> FlatMetric::input_indices() const { return outputs_.dz_inputs(); }

}  // namespace safed
