#include "physics/quadrotor.h"

#include <cmath>

namespace safed {

void QuadrotorNominalDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out) {
  const double tau = x[6], roll = x[7], pitch = x[8];
  Eigen::VectorXd& xdot = *out;
  xdot.segment<3>(0) = x.segment<3>(3);
  xdot[3] = -tau * std::sin(pitch);
  xdot[4] = tau * std::cos(pitch) * std::sin(roll);
  xdot[5] = kGravity_mps2 - tau * std::cos(pitch) * std::cos(roll);
  xdot.segment<4>(6).setZero();
}

Eigen::MatrixXd QuadrotorNominalStateJacobian(const Eigen::VectorXd& x) {
  const double tau = x[6], sr = std::sin(x[7]), cr = std::cos(x[7]), sp = std::sin(x[8]),
               cp = std::cos(x[8]);
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(10, 10);
  jac.block<3, 3>(0, 3).setIdentity();
  // v_dot = g e3 - tau [sp, -cp sr, cp cr]; columns tau (6), roll (7), pitch (8).
  jac(3, 6) = -sp;
  jac(3, 8) = -tau * cp;
  jac(4, 6) = cp * sr;
  jac(4, 7) = tau * cp * cr;
  jac(4, 8) = -tau * sp * sr;
  jac(5, 6) = -cp * cr;
  jac(5, 7) = tau * cp * sr;
  jac(5, 8) = tau * sp * cr;
  return jac;
}

Eigen::Vector3d ThrustAcceleration(const Eigen::VectorXd& u, double g) {
  const double s = g + u[2], cr = std::cos(u[0]);
  return {s * cr * std::sin(u[1]), -s * std::sin(u[0]), s * cr * std::cos(u[1]) - g};
}

}  // namespace safed
