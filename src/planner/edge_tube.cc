#include "planner/edge_tube.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

#include "controller/tube.h"

namespace safed::planner {

EdgeTube::EdgeTube(const PlannerContext& c) : c_(c) {
  const PlanProblem& p = c.problem;
  if (!c.tube) return;
  // With a constant metric and a constant w the term is one number (TrkErrBnd's shortcut,
  // taken once for the run).
  if (!p.tube->projections && p.model->metric->is_constant() &&
      p.model->disturbance->is_constant()) {
    constant_term_ = TubeDisturbanceTerm(*p.model->metric, *p.model->disturbance, p.start,
                                         Eigen::VectorXd::Zero(p.model->nu), p.tube->phi);
  }
  if (p.model->metric->is_constant()) metric_root_lmax_ = RootLambdaMax(p.start);
  root_lmax_.resize(c.options.substeps_per_edge + 1);
}

double EdgeTube::RootLambdaMax(const Eigen::VectorXd& x) const {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(c_.problem.model->metric->M(x),
                                                          Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(es.eigenvalues().maxCoeff(), 0.0));
}

void EdgeTube::Compute(const EdgeTrajectory& nominal, const Eigen::VectorXd& u, double eta_start,
                       std::vector<double>* eta) {
  const Eigen::Index n = nominal.x.rows();
  const PlanProblem& p = c_.problem;
  if (!c_.tube) {
    eta->assign(n, 0.0);
    return;
  }
  if (p.tube->projections) {  // the term bounded over the tube's set (tube_shape.h)
    ShapedTrkErrBnd(*p.model->metric, *p.model->disturbance, *p.tube, nominal.x, nominal.xdot, u,
                    c_.options.dt_s, eta_start, eta);
    return;
  }
  if (!constant_term_) return PerGridPoint(nominal, u, eta_start, eta);
  const double h = c_.options.dt_s / static_cast<double>(n - 1);
  eta->resize(n);
  (*eta)[0] = eta_start;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    (*eta)[k + 1] = TubeClosedForm((*eta)[k], *constant_term_, h, *p.tube);
  }
}

// TrkErrBnd's step (the larger end value of the term, the exact solution over the step) plus a
// Lipschitz margin for the term's excursion between the grid points:
//   b(y) <= b(x_k) + L_Thetaw d(y, x_k),  d(y, x_k) <= sqrt(lambda_max(M)) |y - x_k|,
// with |y - x_k| at most half the interval's chord plus its bow (the nearer end), so
//   b on [t_k, t_k+1] <= max(b_k, b_k+1) + L_Thetaw sqrt(lambda_max(M)) (L/2 + bow).
// lambda_max(M) is exact for a constant metric; for another it is the larger of its values at
// the interval's ends (an estimate: no certificate bounds M from above).
void EdgeTube::PerGridPoint(const EdgeTrajectory& e, const Eigen::VectorXd& u, double eta_start,
                            std::vector<double>* eta) {
  const PlanProblem& p = c_.problem;
  const Eigen::Index n = e.x.rows(), nx = e.x.cols();
  const double h = c_.options.dt_s / static_cast<double>(n - 1);
  terms_.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    xa_ = e.x.row(k).transpose();
    terms_[k] = TubeDisturbanceTerm(*p.model->metric, *p.model->disturbance, xa_, u, p.tube->phi);
    root_lmax_[k] = metric_root_lmax_ > 0 ? metric_root_lmax_ : RootLambdaMax(xa_);
  }
  eta->resize(n);
  (*eta)[0] = eta_start;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    double chord2 = 0.0, dv2 = 0.0;
    for (Eigen::Index i = 0; i < nx; ++i) {
      const double dc = e.x(k + 1, i) - e.x(k, i);
      const double dv = e.xdot(k + 1, i) - e.xdot(k, i);
      chord2 += dc * dc;
      dv2 += dv * dv;
    }
    const double reach = 0.5 * std::sqrt(chord2) + 0.25 * h * std::sqrt(dv2);
    const double margin = p.tube->l_theta_w * std::max(root_lmax_[k], root_lmax_[k + 1]) * reach;
    const double b = std::isfinite(terms_[k]) && std::isfinite(terms_[k + 1])
                         ? std::max(terms_[k], terms_[k + 1]) + margin
                         : std::numeric_limits<double>::quiet_NaN();
    (*eta)[k + 1] = TubeClosedForm((*eta)[k], b, h, *p.tube);
  }
}

}  // namespace safed::planner
