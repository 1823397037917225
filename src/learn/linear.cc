// Linear least squares for xdot = A x + B u + c (crazyflie's learned dynamics), exact.
#include <Eigen/QR>

#include "common/error.h"
#include "learn/learn.h"

namespace safed::learn {

LinearFit FitLinearLeastSquares(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                                const Eigen::MatrixXd& xdot, const std::string& where) {
  const Eigen::Index rows = x.rows();
  const Eigen::Index n = x.cols(), m = u.cols();
  SAFED_CHECK(u.rows() == rows && xdot.rows() == rows && xdot.cols() >= 1, "shapes");
  const Eigen::Index p = n + m + 1;
  if (rows < p) {
    throw InputError("too few rows for linear least squares (" + std::to_string(rows) +
                         " rows, need at least " + std::to_string(p) + ")",
                     where);
  }
  Eigen::MatrixXd design(rows, p);
  design << x, u, Eigen::VectorXd::Ones(rows);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  if (qr.rank() < p) {
    throw InputError("degenerate data: the design matrix [x u 1] has rank " +
                         std::to_string(qr.rank()) + " < " + std::to_string(p),
                     where);
  }
  const Eigen::MatrixXd theta = qr.solve(xdot);  // p x n
  LinearFit fit;
  fit.a = theta.topRows(n).transpose();
  fit.b = theta.middleRows(n, m).transpose();
  fit.c = theta.bottomRows(1).transpose();
  const Eigen::MatrixXd residual = design * theta - xdot;
  fit.rms_residual = std::sqrt(residual.squaredNorm() / static_cast<double>(residual.size()));
  return fit;
}

}  // namespace safed::learn
