#include "planner/propagate.h"

#include <cmath>
#include <limits>

#include <algorithm>

#include "common/error.h"

namespace safed::planner {

namespace {

// hhat(x, u) = f(x) + g(x) u, with g(x) u computed once when g is constant.
class MeanDynamics {
 public:
  MeanDynamics(const Dynamics& d, const Eigen::VectorXd& x0, const Eigen::VectorXd& u)
      : d_(d), u_(u), constant_g_(d.g_is_constant()) {
    if (constant_g_) gu_ = d.G(x0) * u;
  }
  Eigen::VectorXd operator()(const Eigen::VectorXd& x) const {
    return constant_g_ ? Eigen::VectorXd(d_.F(x) + gu_) : d_.Evaluate(x, u_);
  }

 private:
  const Dynamics& d_;
  const Eigen::VectorXd& u_;
  bool constant_g_;
  Eigen::VectorXd gu_;
};

Eigen::VectorXd Step(const MeanDynamics& hhat, const Eigen::VectorXd& x, const Eigen::VectorXd& k1,
                     double h) {
  const Eigen::VectorXd k2 = hhat(x + 0.5 * h * k1);
  const Eigen::VectorXd k3 = hhat(x + 0.5 * h * k2);
  const Eigen::VectorXd k4 = hhat(x + h * k3);
  return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void CheckDimensions(const Dynamics& d, const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
  SAFED_CHECK(x.size() == d.state_dim() && u.size() == d.input_dim(), "integration dimensions");
}

}  // namespace

Eigen::VectorXd Rk4Step(const Dynamics& dynamics, const Eigen::VectorXd& x,
                        const Eigen::VectorXd& u, double h_s, const Eigen::VectorXd* k1) {
  CheckDimensions(dynamics, x, u);
  const MeanDynamics hhat(dynamics, x, u);
  return Step(hhat, x, k1 ? *k1 : hhat(x), h_s);
}

EdgeTrajectory IntegrateLearnedDyn(const Dynamics& dynamics, const Eigen::VectorXd& x0,
                                   const Eigen::VectorXd& u, double dt_s, int substeps) {
  SAFED_CHECK(substeps >= 1 && dt_s > 0, "edge integration needs dt_s > 0 and substeps >= 1");
  CheckDimensions(dynamics, x0, u);
  const MeanDynamics hhat(dynamics, x0, u);
  const double h = dt_s / substeps;
  EdgeTrajectory e;
  e.x.resize(substeps + 1, x0.size());
  e.xdot.resize(substeps + 1, x0.size());
  Eigen::VectorXd x = x0;
  e.x.row(0) = x.transpose();
  for (int k = 0; k < substeps; ++k) {
    const Eigen::VectorXd k1 = hhat(x);
    e.xdot.row(k) = k1.transpose();
    x = Step(hhat, x, k1, h);
    e.x.row(k + 1) = x.transpose();
  }
  e.xdot.row(substeps) = hhat(x).transpose();
  return e;
}

std::vector<double> TrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                              const TubeConstants& constants, const Eigen::MatrixXd& x,
                              const Eigen::VectorXd& u, double dt_s, double eta0) {
  const Eigen::Index n = x.rows();
  SAFED_CHECK(n >= 2, "a tube needs at least two grid points");
  // With a constant metric and a constant w the disturbance term is the same everywhere.
  const bool constant_term = metric.is_constant() && w.kind() == "constant";
  std::vector<double> terms(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    terms[k] = constant_term && k > 0
                   ? terms[0]
                   : TubeDisturbanceTerm(metric, w, x.row(k).transpose(), u, constants.phi);
  }
  // Each step holds the larger end value b and takes the exact solution of eta' = a eta + b
  // over it (TubeClosedForm; RK4 would drop the (a h)^4 b h / 120 term and understate a
  // tube that starts at 0 or grows). A non-finite term makes the tube non-finite (never
  // silently replaced: std::max drops NaN).
  const double h = dt_s / static_cast<double>(n - 1);
  std::vector<double> eta(n);
  eta[0] = eta0;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    const double b = std::isfinite(terms[k]) && std::isfinite(terms[k + 1])
                         ? std::max(terms[k], terms[k + 1])
                         : std::numeric_limits<double>::quiet_NaN();
    eta[k + 1] = TubeClosedForm(eta[k], b, h, constants);
  }
  return eta;
}

}  // namespace safed::planner
