#include "models/planar_metric.h"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "common/error.h"

namespace safed {

PlanarRotationMetric::PlanarRotationMetric(Eigen::MatrixXd p, int px_index, int py_index,
                                           int angle_index)
    : p_(std::move(p)), px_(px_index), py_(py_index), angle_(angle_index) {
  const std::string where = "planar_rotation metric";
  if (p_.rows() < 3 || p_.rows() != p_.cols() || !p_.allFinite()) {
    throw InputError("P must be a finite square matrix of size >= 3, is " +
                         std::to_string(p_.rows()) + " x " + std::to_string(p_.cols()),
                     where);
  }
  const int n = static_cast<int>(p_.rows());
  for (int i : {px_, py_, angle_}) {
    if (i < 0 || i >= n) {
      throw InputError(
          "index " + std::to_string(i) + " is outside the state (size " + std::to_string(n) + ")",
          where);
    }
  }
  if (px_ == py_ || px_ == angle_ || py_ == angle_) {
    throw InputError("the position indices " + std::to_string(px_) + ", " + std::to_string(py_) +
                         " and the angle index " + std::to_string(angle_) + " must differ",
                     where);
  }
  const double asym = (p_ - p_.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-12 * std::max(1.0, p_.cwiseAbs().maxCoeff())) {
    throw InputError("P is not symmetric (largest |P - P^T| = " + std::to_string(asym) + ")",
                     where);
  }
  p_ = 0.5 * (p_ + p_.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(p_, Eigen::EigenvaluesOnly);
  if (!(es.eigenvalues()[0] > 0)) {
    throw InputError("P is not positive definite (smallest eigenvalue " +
                         std::to_string(es.eigenvalues()[0]) + ")",
                     where);
  }
}

Eigen::MatrixXd PlanarFrame::T(const Eigen::VectorXd& x, int n) const {
  SAFED_CHECK(x.size() == n && angle >= 0 && angle < n, "planar frame: state size");
  Eigen::MatrixXd t = Eigen::MatrixXd::Identity(n, n);
  const double c = std::cos(x[angle]), s = std::sin(x[angle]);
  t(px, px) = c;
  t(px, py) = -s;
  t(py, px) = s;
  t(py, py) = c;
  return t;
}

Eigen::MatrixXd PlanarRotationMetric::T(double theta) const {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(dim());
  x[angle_] = theta;
  return PlanarFrame{px_, py_, angle_, Eigen::MatrixXd()}.T(x, dim());
}

Eigen::MatrixXd PlanarRotationMetric::S() const {
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(dim(), dim());
  s(px_, py_) = -1.0;
  s(py_, px_) = 1.0;
  return s;
}

Eigen::MatrixXd PlanarRotationMetric::W(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == dim(), "planar metric: state size");
  const Eigen::MatrixXd t = T(x[angle_]);
  return t * p_ * t.transpose();
}

// dW/dtheta = T (S P + P S^T) T^T (dT/dtheta = T S).
Eigen::MatrixXd PlanarRotationMetric::WDirectional(const Eigen::VectorXd& x,
                                                   const Eigen::VectorXd& v) const {
  SAFED_CHECK(x.size() == dim() && v.size() == dim(), "planar metric: sizes");
  const Eigen::MatrixXd t = T(x[angle_]);
  const Eigen::MatrixXd sp = S() * p_;
  return v[angle_] * (t * (sp + sp.transpose()) * t.transpose());
}

Eigen::VectorXd PlanarRotationMetric::QuadraticFormGradient(const Eigen::VectorXd& x,
                                                            const Eigen::VectorXd& v) const {
  SAFED_CHECK(x.size() == dim() && v.size() == dim(), "planar metric: sizes");
  const Eigen::MatrixXd t = T(x[angle_]);
  const Eigen::VectorXd b = t.transpose() * v;  // body-frame v
  Eigen::VectorXd g = Eigen::VectorXd::Zero(dim());
  g[angle_] = 2.0 * b.dot(S() * (p_ * b));  // v^T T (S P + P S^T) T^T v
  return g;
}

Eigen::MatrixXd PlanarRotationMetric::BodyJacobian(const Eigen::VectorXd& x,
                                                   const Eigen::MatrixXd& a,
                                                   double theta_dot) const {
  SAFED_CHECK(a.rows() == dim() && a.cols() == dim(), "planar metric: Jacobian size");
  const Eigen::MatrixXd t = T(x[angle_]);
  return t.transpose() * a * t - theta_dot * S();
}

}  // namespace safed
