// A dual metric invariant under planar rigid motions (the special Euclidean group SE(2)):
//
//   W(x) = T(theta) P T(theta)^T,   theta = x[angle_index],
//
// with P a constant symmetric positive definite matrix and T(theta) the rotation by theta in
// the plane of the coordinates (px_index, py_index), the identity elsewhere. For a robot whose
// dynamics commute with rotations and translations of its pose (a wheeled robot on a floor:
// the jackal), the contraction condition (verify/ccm.h) at x becomes one
// about body-frame quantities,
//
//   T^T C1full(x) T = A'(x) P + P A'(x)^T + 2 lambda P,   A'(x) = T^T (df/dx) T - theta_dot S,
//
// S = T^T dT/dtheta (the 90-degree rotation generator in the position plane), because
// d/dt W = theta_dot T (S P + P S^T) T^T along the flow. Conjugation by the orthogonal T keeps
// eigenvalues, so C1(x) has the eigenvalues of g_perp^T (A' P + P A'^T + 2 lambda P) g_perp
// (when T maps the unactuated block onto itself), a condition that is linear in P: a constant
// P is found by semidefinite programming over sampled A' (src/learn). M = T P^-1 T^T has the
// eigenvalues of P^-1 at every x. The orthogonality condition holds by construction when the
// three indices are unactuated states (checked when a bundle loads).
// Project choice, not the paper's (which learns W with networks): see models/README.md.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "models/components.h"

namespace safed {

class PlanarRotationMetric final : public Metric {
 public:
  void Accept(MetricVisitor& visitor) const override { visitor.Visit(*this); }
  // Throws InputError unless p is square, finite, symmetric and positive definite, and the
  // three indices are distinct and inside it.
  PlanarRotationMetric(Eigen::MatrixXd p, int px_index, int py_index, int angle_index);

  std::string kind() const override { return "planar_rotation"; }
  int dim() const override { return static_cast<int>(p_.rows()); }
  Eigen::MatrixXd W(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd WDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override;
  Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd& x,
                                        const Eigen::VectorXd& v) const override;
  bool is_constant() const override { return false; }
  std::vector<int> input_indices() const override { return {angle_}; }
  std::optional<PlanarFrame> planar_frame() const override {
    return PlanarFrame{px_, py_, angle_, p_};
  }

  // T(theta) (n x n, orthogonal) and S = T^T dT/dtheta (constant, skew).
  Eigen::MatrixXd T(double theta) const;
  Eigen::MatrixXd S() const;
  // A'(x) = T^T A T - theta_dot S for a state Jacobian A = df/dx at x and theta_dot = f(x)[angle].
  Eigen::MatrixXd BodyJacobian(const Eigen::VectorXd& x, const Eigen::MatrixXd& a,
                               double theta_dot) const;

  const Eigen::MatrixXd& p() const { return p_; }
  int px_index() const { return px_; }
  int py_index() const { return py_; }
  int angle_index() const { return angle_; }

 private:
  Eigen::MatrixXd p_;
  int px_, py_, angle_;
};

}  // namespace safed
