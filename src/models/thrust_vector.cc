#include "models/thrust_vector.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "common/file_io.h"
#include "physics/quadrotor.h"

namespace safed {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kHalfPi = 1.57079632679489661923;

void CheckParameters(const Eigen::MatrixXd& a_v, const Eigen::VectorXd& c_v, double g) {
  const std::string where = "thrust-vector dynamics";
  if (a_v.rows() != 3 || a_v.cols() != 6 || !a_v.allFinite()) {
    throw InputError("A_v must be a finite 3 x 6 matrix, is " + std::to_string(a_v.rows()) + " x " +
                         std::to_string(a_v.cols()),
                     where);
  }
  if (c_v.size() != 3 || !c_v.allFinite()) throw InputError("c_v must be 3 finite values", where);
  if (!(g > 0) || !std::isfinite(g))
    throw InputError("gravity must be finite and > 0, got " + FormatDouble(g), where);
}

}  // namespace

// ------------------------------------------------------------------------------ dynamics
ThrustVectorDynamics::ThrustVectorDynamics(Eigen::MatrixXd a_v, Eigen::VectorXd c_v,
                                           double gravity_mps2)
    : a_v_(std::move(a_v)), c_v_(std::move(c_v)), g_(gravity_mps2) {
  CheckParameters(a_v_, c_v_, g_);
  flat_ = std::make_unique<ThrustVectorFlatOutputs>(a_v_, c_v_, g_);
}
ThrustVectorDynamics::~ThrustVectorDynamics() = default;

const FlatOutputs* ThrustVectorDynamics::flat_outputs() const { return flat_.get(); }

Eigen::Vector3d ThrustVectorDynamics::Thrust(const Eigen::VectorXd& u, double g) {
  SAFED_CHECK(u.size() == 3, "thrust-vector input size");
  return ThrustAcceleration(u, g);
}

Eigen::VectorXd ThrustVectorDynamics::Evaluate(const Eigen::VectorXd& x,
                                               const Eigen::VectorXd& u) const {
  SAFED_CHECK(x.size() == 6 && u.size() == 3, "thrust-vector dynamics: sizes");
  Eigen::VectorXd xdot(6);
  xdot.head<3>() = x.tail<3>();
  xdot.tail<3>() = Thrust(u, g_) + a_v_ * x + c_v_;
  return xdot;
}

Eigen::VectorXd ThrustVectorDynamics::F(const Eigen::VectorXd& x) const {
  return Evaluate(x, Eigen::VectorXd::Zero(3));
}

Eigen::MatrixXd ThrustVectorDynamics::G(const Eigen::VectorXd&) const {
  SAFED_CHECK(false, "the thrust-vector model is not control-affine: it has no g(x)");
  return {};
}

Eigen::MatrixXd ThrustVectorDynamics::DfDx(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 6, "thrust-vector dynamics: state size");
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(6, 6);
  j.block<3, 3>(0, 3).setIdentity();
  j.bottomRows<3>() = a_v_;
  return j;
}

// -------------------------------------------------------------------------- flat outputs
ThrustVectorFlatOutputs::ThrustVectorFlatOutputs(Eigen::MatrixXd a_v, Eigen::VectorXd c_v,
                                                 double gravity_mps2)
    : a_v_(std::move(a_v)),
      c_v_(std::move(c_v)),
      g_(gravity_mps2),
      a_(Eigen::MatrixXd::Zero(6, 6)),
      b_(Eigen::MatrixXd::Zero(6, 3)) {
  CheckParameters(a_v_, c_v_, g_);
  a_.block<3, 3>(0, 3).setIdentity();
  b_.bottomRows<3>().setIdentity();
}

Eigen::MatrixXd ThrustVectorFlatOutputs::Dz(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 6, "thrust-vector flat outputs: state size");
  return Eigen::MatrixXd::Identity(6, 6);
}

Eigen::MatrixXd ThrustVectorFlatOutputs::DzDirectional(const Eigen::VectorXd& x,
                                                       const Eigen::VectorXd& v) const {
  SAFED_CHECK(x.size() == 6 && v.size() == 6, "thrust-vector flat outputs: state size");
  return Eigen::MatrixXd::Zero(6, 6);
}

Eigen::VectorXd ThrustVectorFlatOutputs::FlatInput(const Eigen::VectorXd& x,
                                                   const Eigen::VectorXd& u) const {
  SAFED_CHECK(x.size() == 6, "thrust-vector flat outputs: state size");
  return ThrustVectorDynamics::Thrust(u, g_) + a_v_ * x + c_v_;
}

Eigen::VectorXd ThrustVectorFlatOutputs::InputOfFlat(const Eigen::VectorXd& x,
                                                     const Eigen::VectorXd& nu) const {
  SAFED_CHECK(x.size() == 6 && nu.size() == 3, "thrust-vector flat outputs: sizes");
  Eigen::Vector3d t = nu - a_v_ * x - c_v_;
  t[2] += g_;
  const double norm = t.norm();
  Eigen::VectorXd u(3);
  u << -std::asin(std::clamp(t[1] / norm, -1.0, 1.0)), std::atan2(t[0], t[2]), norm - g_;
  return u;
}

void ThrustVectorFlatOutputs::CheckBox(const CoordinateBox& b) const {
  if (b.lower.size() != 6 || b.upper.size() != 6 || !b.lower.allFinite() || !b.upper.allFinite() ||
      (b.lower.array() > b.upper.array()).any()) {
    throw InputError("the state box must be 6 finite intervals with lower <= upper",
                     "flat outputs (thrust vector)");
  }
}

Eigen::MatrixXd ThrustVectorFlatOutputs::DzAbsBound(const CoordinateBox& b) const {
  CheckBox(b);
  return Eigen::MatrixXd::Identity(6, 6);
}

Eigen::VectorXd ThrustVectorFlatOutputs::StateHalfWidths(const Eigen::VectorXd& h_z,
                                                         const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(h_z.size() == 6, "thrust-vector flat outputs: half-width size");
  return h_z;
}

Eigen::Vector3d ThrustVectorFlatOutputs::ThrustAbsBound(const Eigen::VectorXd& u_abs) const {
  const double s = g_ + u_abs[2];
  if (!(u_abs[0] < kHalfPi && u_abs[1] < kHalfPi && u_abs[2] < g_)) {  // the thrust may point down
    return {s, s, s + g_};
  }
  return {s * std::sin(std::min(u_abs[1], kHalfPi)), s * std::sin(std::min(u_abs[0], kHalfPi)),
          std::max(u_abs[2], g_ - SmallestVerticalThrust(u_abs))};
}

double ThrustVectorFlatOutputs::SmallestVerticalThrust(const Eigen::VectorXd& u_abs) const {
  if (!(u_abs[0] < kHalfPi && u_abs[1] < kHalfPi && u_abs[2] < g_)) return 0.0;
  return (g_ - u_abs[2]) * std::cos(u_abs[0]) * std::cos(u_abs[1]);
}

Eigen::VectorXd ThrustVectorFlatOutputs::InputHalfWidths(
    const Eigen::VectorXd& h_nu, const Eigen::VectorXd& h_x, const Eigen::VectorXd& nominal_lo,
    const Eigen::VectorXd& nominal_hi, const Eigen::VectorXd& u_abs, const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(h_nu.size() == 3 && h_x.size() == 6 && u_abs.size() == 3 && nominal_lo.size() == 6 &&
                  nominal_hi.size() == 6,
              "thrust-vector flat outputs: half-width sizes");
  const Eigen::Vector3d delta = h_nu + a_v_.cwiseAbs() * h_x;  // |K e - A_v (x - x*)|
  const double d = delta.norm();
  // The nominal's t* = (g + a*) b(u*): |t*| >= g - a_max, sqrt(t_x^2 + t_z^2) = |t*| cos roll*,
  // t_z* >= (g - a_max) cos roll_max cos pitch_max; each is 1-Lipschitz in t.
  const double vertical = SmallestVerticalThrust(u_abs) - delta[2];
  const double radius = g_ - u_abs[2] - d, meridian = (g_ - u_abs[2]) * std::cos(u_abs[0]) - d;
  if (!(vertical > 0 && radius > 0 && meridian > 0)) return Eigen::VectorXd::Constant(3, kInf);
  Eigen::VectorXd out(3);
  out << d / radius, d / meridian, d;
  return out;
}

Eigen::VectorXd ThrustVectorFlatOutputs::InputMapRate(const Eigen::VectorXd& u_abs,
                                                      const Eigen::VectorXd& d_abs,
                                                      const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(u_abs.size() == 3 && d_abs.size() == 6, "thrust-vector flat outputs: rate sizes");
  const Eigen::VectorXd x_abs = b.lower.cwiseAbs().cwiseMax(b.upper.cwiseAbs());
  const Eigen::MatrixXd a_abs = a_v_.cwiseAbs();
  Eigen::VectorXd xdot(6);
  xdot.head<3>() = x_abs.tail<3>();
  xdot.tail<3>() = ThrustAbsBound(u_abs) + a_abs * x_abs + c_v_.cwiseAbs();
  return a_abs * (xdot + d_abs);
}

double ThrustVectorFlatOutputs::FeedbackLipschitz(double k_norm, const Eigen::VectorXd& u_abs_max,
                                                  const CoordinateBox& b) const {
  CheckBox(b);
  SAFED_CHECK(u_abs_max.size() == 3, "thrust-vector flat outputs: input bound size");
  const double m = SmallestVerticalThrust(u_abs_max);
  if (!(m > 0)) return kInf;
  const double a_norm = Eigen::MatrixXd(a_v_).operatorNorm();
  return std::sqrt(1.0 + 2.0 / (m * m)) * (k_norm + a_norm);
}

}  // namespace safed
