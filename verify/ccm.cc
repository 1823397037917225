#include "verify/ccm.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>

#include "common/error.h"

namespace safed {

Eigen::MatrixXd AnnihilatorOfG(const Eigen::MatrixXd& g) {
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(g);
  const Eigen::Index rank = qr.rank();
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(g.rows(), g.rows());
  return q.rightCols(g.rows() - rank);
}

Eigen::MatrixXd ContractionMatrixC1(const Dynamics& dynamics, const Metric& metric, double lambda,
                                    const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp) {
  SAFED_CHECK(dynamics.g_is_constant(), "C1 needs a constant g");
  const Eigen::MatrixXd w = metric.W(x);
  const Eigen::MatrixXd a = dynamics.DfDx(x) * w;
  const Eigen::MatrixXd inner =
      -metric.WDirectional(x, dynamics.F(x)) + a + a.transpose() + 2.0 * lambda * w;
  const Eigen::MatrixXd c1 = g_perp.transpose() * inner * g_perp;
  return 0.5 * (c1 + c1.transpose());
}

double MaxEigenvalueC1(const Dynamics& dynamics, const Metric& metric, double lambda,
                       const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp) {
  const Eigen::MatrixXd c1 = ContractionMatrixC1(dynamics, metric, lambda, x, g_perp);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(c1, Eigen::EigenvaluesOnly);
  return es.eigenvalues().maxCoeff();
}

double OrthogonalityResidual(const Dynamics& dynamics, const Metric& metric,
                             const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp) {
  SAFED_CHECK(dynamics.g_is_constant(), "orthogonality residual needs a constant g");
  const Eigen::MatrixXd g = dynamics.G(x);
  double worst = 0.0;
  for (Eigen::Index j = 0; j < g.cols(); ++j) {
    const Eigen::MatrixXd r = g_perp.transpose() * metric.WDirectional(x, g.col(j)) * g_perp;
    worst = std::max(worst, r.cwiseAbs().maxCoeff());
  }
  return worst;
}

Eigen::MatrixXd ClosedLoopContractionMatrix(const Dynamics& dynamics, const Metric& metric,
                                            const LinearFeedbackGain& gain, double lambda,
                                            const Eigen::VectorXd& x) {
  SAFED_CHECK(dynamics.g_is_constant(), "the closed-loop condition needs a constant g");
  const Eigen::MatrixXd w = metric.W(x);
  const Eigen::MatrixXd acl = dynamics.DfDx(x) + dynamics.G(x) * gain.K(x);
  const Eigen::MatrixXd aw = acl * w;
  const Eigen::MatrixXd c =
      -metric.WDirectional(x, dynamics.F(x)) + aw + aw.transpose() + 2.0 * lambda * w;
  return 0.5 * (c + c.transpose());
}

double MaxEigenvalueClosedLoopC1(const Dynamics& dynamics, const Metric& metric,
                                 const LinearFeedbackGain& gain, double lambda,
                                 const Eigen::VectorXd& x) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(
      ClosedLoopContractionMatrix(dynamics, metric, gain, lambda, x), Eigen::EigenvaluesOnly);
  return es.eigenvalues().maxCoeff();
}

double FullOrthogonalityResidual(const Dynamics& dynamics, const Metric& metric,
                                 const Eigen::VectorXd& x) {
  const Eigen::MatrixXd g = dynamics.G(x);
  double worst = 0.0;
  for (Eigen::Index j = 0; j < g.cols(); ++j) {
    worst = std::max(worst, metric.WDirectional(x, g.col(j)).cwiseAbs().maxCoeff());
  }
  return worst;
}

}  // namespace safed
