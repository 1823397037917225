#include "planner/propagate.h"

#include "controller/tube_shape.h"

#include <cmath>
#include <limits>

#include <algorithm>

#include "common/error.h"

namespace safed::planner {

namespace {

void CheckDimensions(const Dynamics& d, const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
  SAFED_CHECK(x.size() == d.state_dim() && u.size() == d.input_dim(), "integration dimensions");
}

// e sized for `substeps` steps of n states (reallocated only when its shape differs).
void ResizeEdge(int substeps, Eigen::Index n, EdgeTrajectory* e) {
  if (e->x.rows() != substeps + 1 || e->x.cols() != n) e->x.resize(substeps + 1, n);
  if (e->xdot.rows() != substeps + 1 || e->xdot.cols() != n) e->xdot.resize(substeps + 1, n);
}

}  // namespace

Rk4Integrator::Rk4Integrator(const Dynamics& dynamics, NetworkKernel kernel)
    : d_(dynamics),
      kernel_(kernel),
      linear_(dynamics.as_linear()),
      constant_g_(dynamics.g_is_constant()) {
  const int n = d_.state_dim();
  if (constant_g_) g_ = d_.G(Eigen::VectorXd::Zero(n));
  gu_.resize(n);
  cgu_.resize(n);
  k2_.resize(n);
  k3_.resize(n);
  k4_.resize(n);
  tmp_.resize(n);
  x_.resize(n);
  k_.resize(n);
}

void Rk4Integrator::SetInput(const Eigen::VectorXd& u) {
  SAFED_CHECK(u.size() == d_.input_dim(), "integration input dimension");
  u_ = u;
  if (constant_g_) {
    gu_.noalias() = g_ * u_;
    if (linear_) cgu_ = linear_->c() + gu_;
  }
}

void Rk4Integrator::Evaluate(const Eigen::VectorXd& x, Eigen::VectorXd* out) {
  if (linear_) {
    // (A x + c) + B u, in the order F(x) + G u adds them.
    out->noalias() = linear_->a() * x;
    *out += linear_->c();
    *out += gu_;
  } else if (constant_g_) {
    d_.FIntoKernel(x, out, kernel_);
    *out += gu_;
  } else {
    *out = d_.Evaluate(x, u_);
  }
}

void Rk4Integrator::FreeDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  SAFED_CHECK(constant_g_, "FreeDrift needs a constant g");
  if (linear_) {
    out->noalias() = linear_->a() * x;
    *out += linear_->c();
  } else {
    d_.FIntoKernel(x, out, kernel_);
  }
}

void Rk4Integrator::Step(const Eigen::VectorXd& x, const Eigen::VectorXd& k1, double h,
                         Eigen::VectorXd* out) {
  tmp_ = x + 0.5 * h * k1;
  Evaluate(tmp_, &k2_);
  tmp_ = x + 0.5 * h * k2_;
  Evaluate(tmp_, &k3_);
  tmp_ = x + h * k3_;
  Evaluate(tmp_, &k4_);
  out->noalias() = x + h / 6.0 * (k1 + 2.0 * k2_ + 2.0 * k3_ + k4_);
}

bool Rk4Integrator::Integrate(const Eigen::VectorXd& x0, const Eigen::VectorXd& u, double dt_s,
                              int substeps, EdgeTrajectory* e, const Eigen::VectorXd* f0,
                              bool end_derivative,
                              const std::function<bool(const Eigen::VectorXd&)>* stop) {
  SAFED_CHECK(!f0 || (constant_g_ && f0->size() == x0.size()), "Integrate: f0 needs a constant g");
  SAFED_CHECK(substeps >= 1 && dt_s > 0, "edge integration needs dt_s > 0 and substeps >= 1");
  CheckDimensions(d_, x0, u);
  SetInput(u);
  const double h = dt_s / substeps;
  ResizeEdge(substeps, x0.size(), e);
  x_ = x0;
  e->x.row(0) = x_.transpose();
  for (int k = 0; k < substeps; ++k) {
    if (k == 0 && f0) {
      k_ = *f0;
      k_ += gu_;
    } else {
      Evaluate(x_, &k_);
    }
    e->xdot.row(k) = k_.transpose();
    Step(x_, k_, h, &tmp_);  // tmp_ is free again once Step has formed its last stage
    x_.swap(tmp_);
    e->x.row(k + 1) = x_.transpose();
    if (stop && (*stop)(x_)) return true;
  }
  if (!end_derivative) return false;
  Evaluate(x_, &k_);
  e->xdot.row(substeps) = k_.transpose();
  return false;
}

void Rk4Integrator::EvaluateColumns(const Eigen::MatrixXd& x, Eigen::MatrixXd* out) {
  d_.FColumnsIntoKernel(x, out, kernel_);
  for (Eigen::Index c = 0; c < x.cols(); ++c) out->col(c) += gus_.col(c);
}

void Rk4Integrator::IntegrateColumns(const Eigen::VectorXd& x0,
                                     const std::vector<const Eigen::VectorXd*>& us, double dt_s,
                                     int substeps, const std::vector<EdgeTrajectory*>& edges,
                                     const Eigen::VectorXd* f0,
                                     const std::function<bool(const Eigen::VectorXd&)>* stop,
                                     std::vector<char>* stopped) {
  SAFED_CHECK(us.size() == edges.size(), "IntegrateColumns: one edge per input");
  SAFED_CHECK(!stop || stopped, "IntegrateColumns: stop needs a stopped vector");
  SAFED_CHECK(substeps >= 1 && dt_s > 0, "edge integration needs dt_s > 0 and substeps >= 1");
  if (stopped) stopped->assign(us.size(), 0);
  SAFED_CHECK((f0 != nullptr) == constant_g_, "IntegrateColumns: f0 exactly for a constant g");
  // One input at a time unless the model evaluates columns together (a network f).
  if (linear_ || !constant_g_ || !d_.evaluates_columns_together()) {
    for (std::size_t c = 0; c < us.size(); ++c) {
      const bool hit = Integrate(x0, *us[c], dt_s, substeps, edges[c], f0,
                                 /*end_derivative=*/false, stop);
      if (stopped) (*stopped)[c] = hit;
    }
    return;
  }
  const Eigen::Index n = x0.size();
  SAFED_CHECK(f0->size() == n, "IntegrateColumns: f0 has the state's size");
  live_.clear();
  gus_.resize(n, static_cast<Eigen::Index>(us.size()));
  for (std::size_t c = 0; c < us.size(); ++c) {
    CheckDimensions(d_, x0, *us[c]);
    SetInput(*us[c]);  // g u by SetInput's arithmetic
    gus_.col(static_cast<Eigen::Index>(c)) = gu_;
    live_.push_back(static_cast<Eigen::Index>(c));
    ResizeEdge(substeps, n, edges[c]);
    edges[c]->x.row(0) = x0.transpose();
  }
  const double h = dt_s / substeps;
  xs_ = x0.replicate(1, gus_.cols());
  for (int k = 0; k < substeps && !live_.empty(); ++k) {
    if (k == 0) {
      ks_ = f0->replicate(1, gus_.cols());
      ks_ += gus_;
    } else {
      EvaluateColumns(xs_, &ks_);
    }
    tmps_ = xs_ + 0.5 * h * ks_;  // Step's stages, column by column
    EvaluateColumns(tmps_, &k2s_);
    tmps_ = xs_ + 0.5 * h * k2s_;
    EvaluateColumns(tmps_, &k3s_);
    tmps_ = xs_ + h * k3s_;
    EvaluateColumns(tmps_, &k4s_);
    tmps_ = xs_ + h / 6.0 * (ks_ + 2.0 * k2s_ + 2.0 * k3s_ + k4s_);
    xs_.swap(tmps_);
    Eigen::Index kept = 0;
    for (Eigen::Index j = 0; j < xs_.cols(); ++j) {
      const std::size_t c = static_cast<std::size_t>(live_[static_cast<std::size_t>(j)]);
      edges[c]->xdot.row(k) = ks_.col(j).transpose();
      edges[c]->x.row(k + 1) = xs_.col(j).transpose();
      if (stop) {
        x_ = xs_.col(j);
        (*stopped)[c] = (*stop)(x_);
        if ((*stopped)[c]) continue;
      }
      if (kept != j) {  // close the gap: later columns move left, their bits unchanged
        xs_.col(kept) = xs_.col(j);
        gus_.col(kept) = gus_.col(j);
        live_[static_cast<std::size_t>(kept)] = live_[static_cast<std::size_t>(j)];
      }
      ++kept;
    }
    if (kept != xs_.cols()) {
      xs_.conservativeResize(n, kept);
      gus_.conservativeResize(n, kept);
      live_.resize(static_cast<std::size_t>(kept));
    }
  }
}

void Rk4Integrator::EndDerivative(const Eigen::VectorXd& u, EdgeTrajectory* e) {
  const Eigen::Index last = e->x.rows() - 1;
  SetInput(u);
  x_ = e->x.row(last).transpose();
  Evaluate(x_, &k_);
  e->xdot.row(last) = k_.transpose();
}

Eigen::VectorXd Rk4Step(const Dynamics& dynamics, const Eigen::VectorXd& x,
                        const Eigen::VectorXd& u, double h_s, const Eigen::VectorXd* k1) {
  CheckDimensions(dynamics, x, u);
  Rk4Integrator rk4(dynamics);
  rk4.SetInput(u);
  Eigen::VectorXd first, out(x.size());
  if (!k1) {
    rk4.Evaluate(x, &first);
    k1 = &first;
  }
  rk4.Step(x, *k1, h_s, &out);
  return out;
}

EdgeTrajectory IntegrateLearnedDyn(const Dynamics& dynamics, const Eigen::VectorXd& x0,
                                   const Eigen::VectorXd& u, double dt_s, int substeps) {
  Rk4Integrator rk4(dynamics);
  EdgeTrajectory e;
  rk4.Integrate(x0, u, dt_s, substeps, &e);
  return e;
}

void ShapedTrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                     const TubeConstants& constants, const Eigen::MatrixXd& x,
                     const Eigen::MatrixXd& xdot, const Eigen::VectorXd& u, double dt_s,
                     double eta0, std::vector<double>* eta) {
  const Eigen::Index n = x.rows();
  SAFED_CHECK(n >= 2 && xdot.rows() == n && xdot.cols() == x.cols() && constants.projections,
              "the shaped tube needs two grid points, the nominal's xdot and projections");
  const double h = dt_s / static_cast<double>(n - 1);
  eta->resize(n);
  (*eta)[0] = eta0;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    const Eigen::VectorXd bow = 0.25 * h * (xdot.row(k + 1) - xdot.row(k)).cwiseAbs().transpose();
    (*eta)[k + 1] = TubeStepOverSet(metric, w, constants, x.row(k).transpose(),
                                    x.row(k + 1).transpose(), bow, u, (*eta)[k], h)
                        .eta_end;
  }
}

std::vector<double> TrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                              const TubeConstants& constants, const Eigen::MatrixXd& x,
                              const Eigen::VectorXd& u, double dt_s, double eta0,
                              const Eigen::MatrixXd* xdot) {
  const Eigen::Index n = x.rows();
  SAFED_CHECK(n >= 2, "a tube needs at least two grid points");
  if (constants.projections) {
    SAFED_CHECK(xdot != nullptr, "the shaped tube needs the nominal's xdot");
    std::vector<double> eta;
    ShapedTrkErrBnd(metric, w, constants, x, *xdot, u, dt_s, eta0, &eta);
    return eta;
  }
  // With a constant metric and a constant w the disturbance term is the same everywhere.
  const bool constant_term = metric.is_constant() && w.is_constant();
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
