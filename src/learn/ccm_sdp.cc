// The constant CCM for linear dynamics (crazyflie): for linear f and constant g, W constant,
// the contraction condition is one matrix inequality, uniform in x:
//   C1 = g_perp^T (A W + W A^T + 2 lambda W) g_perp  <=  -margin I,   I <= W <= cond_max I.
// (W's scale is free, the inequality being homogeneous in W, so W >= I loses nothing.)
// For a fixed lambda this is a convex semidefinite feasibility problem; the largest feasible
// lambda is found by bisection. Each feasibility problem is solved by Ipopt on a Cholesky
// parameterisation of the three positive semidefinite slacks,
//   W - I = P P^T,   cond_max I - W = Q Q^T,   -C1(W) - t I = R R^T,
// maximising t (capped at 10 margin); lambda is feasible when the returned W, checked again
// in Eigen (eigenvalues of C1 and of W), satisfies the inequality with margin / 2 to spare.
// This is the only translation unit that includes Ipopt here. MUMPS (Ipopt's linear solver)
// is not reentrant: solves are serialised by a process-wide mutex.
#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>

#include "common/error.h"
#include "learn/learn.h"
#include "verify/ccm.h"

namespace safed::learn {
namespace {

int Tri(int n) { return n * (n + 1) / 2; }

// Lower-triangular packing, row by row: (0,0), (1,0), (1,1), (2,0), ...
Eigen::MatrixXd UnpackLower(const double* v, int n) {
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n, n);
  int k = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) l(i, j) = v[k++];
  return l;
}
void PackLower(const Eigen::MatrixXd& s, double* out) {
  int k = 0;
  for (int i = 0; i < s.rows(); ++i)
    for (int j = 0; j <= i; ++j) out[k++] = s(i, j);
}
Eigen::MatrixXd Symmetric(const double* v, int n) {
  Eigen::MatrixXd l = UnpackLower(v, n);
  Eigen::MatrixXd s = l + l.transpose();
  s.diagonal() = l.diagonal();
  return s;
}

class CcmNlp final : public Ipopt::TNLP {
 public:
  CcmNlp(const Eigen::MatrixXd& a, const Eigen::MatrixXd& gp, double lambda,
         const ConstantCcmOptions& opt)
      : a_(a), gp_(gp), lambda_(lambda), opt_(opt), n_(static_cast<int>(a.rows())),
        p_(static_cast<int>(gp.cols())) {
    nv_ = 3 * Tri(n_) + 1 + Tri(p_);
    nc_ = 2 * Tri(n_) + Tri(p_);
  }

  Eigen::MatrixXd C1(const Eigen::MatrixXd& w) const {
    const Eigen::MatrixXd aw = a_ * w;
    return gp_.transpose() * (aw + aw.transpose() + 2.0 * lambda_ * w) * gp_;
  }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                    Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = nv_;
    m = nc_;
    nnz_jac_g = nv_ * nc_;
    nnz_h_lag = 0;
    index_style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                       Ipopt::Number* g_l, Ipopt::Number* g_u) override {
    for (Ipopt::Index i = 0; i < n; ++i) {
      x_l[i] = -1e19;
      x_u[i] = 1e19;
    }
    x_l[TIndex()] = -1e6;
    x_u[TIndex()] = 10.0 * opt_.margin;
    for (Ipopt::Index i = 0; i < m; ++i) g_l[i] = g_u[i] = 0.0;
    return true;
  }
  bool get_starting_point(Ipopt::Index, bool, Ipopt::Number* x, bool, Ipopt::Number*,
                          Ipopt::Number*, Ipopt::Index, bool, Ipopt::Number*) override {
    const double mid = 0.5 * (1.0 + opt_.cond_max);
    const Eigen::MatrixXd w = mid * Eigen::MatrixXd::Identity(n_, n_);
    const Eigen::MatrixXd p = std::sqrt(mid - 1.0) * Eigen::MatrixXd::Identity(n_, n_);
    const Eigen::MatrixXd q = std::sqrt(opt_.cond_max - mid) * Eigen::MatrixXd::Identity(n_, n_);
    const Eigen::MatrixXd neg_c = -C1(w);
    const double t = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(neg_c).eigenvalues()(0) - 1.0;
    const Eigen::MatrixXd s = neg_c - t * Eigen::MatrixXd::Identity(p_, p_);
    const Eigen::MatrixXd r = s.llt().matrixL();
    PackLower(w, x);
    PackLower(p, x + Tri(n_));
    PackLower(q, x + 2 * Tri(n_));
    x[TIndex()] = std::min(t, 10.0 * opt_.margin);
    PackLower(r, x + TIndex() + 1);
    return true;
  }
  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& obj) override {
    obj = -x[TIndex()];
    return true;
  }
  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number*, bool, Ipopt::Number* grad) override {
    for (Ipopt::Index i = 0; i < n; ++i) grad[i] = 0.0;
    grad[TIndex()] = -1.0;
    return true;
  }
  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index,
              Ipopt::Number* g) override {
    Constraints(x, g);
    return true;
  }
  // The constraints are quadratic, so central differences are exact up to round-off.
  bool eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Index,
                  Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    if (values == nullptr) {
      int k = 0;
      for (int i = 0; i < nc_; ++i)
        for (int j = 0; j < nv_; ++j) {
          rows[k] = i;
          cols[k] = j;
          ++k;
        }
      return true;
    }
    std::vector<double> xp(x, x + nv_), gp(nc_), gm(nc_);
    for (int j = 0; j < nv_; ++j) {
      const double h = 1e-4 * std::max(1.0, std::abs(x[j]));
      xp[j] = x[j] + h;
      Constraints(xp.data(), gp.data());
      xp[j] = x[j] - h;
      Constraints(xp.data(), gm.data());
      xp[j] = x[j];
      for (int i = 0; i < nc_; ++i) values[i * nv_ + j] = (gp[i] - gm[i]) / (2.0 * h);
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index, const Ipopt::Number* x,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    w_ = Symmetric(x, n_);
    t_ = x[TIndex()];
  }

  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
  Eigen::MatrixXd w_;
  double t_ = 0.0;

 private:
  int TIndex() const { return 3 * Tri(n_); }
  void Constraints(const double* x, double* g) const {
    const Eigen::MatrixXd w = Symmetric(x, n_);
    const Eigen::MatrixXd p = UnpackLower(x + Tri(n_), n_);
    const Eigen::MatrixXd q = UnpackLower(x + 2 * Tri(n_), n_);
    const double t = x[TIndex()];
    const Eigen::MatrixXd r = UnpackLower(x + TIndex() + 1, p_);
    const Eigen::MatrixXd id = Eigen::MatrixXd::Identity(n_, n_);
    PackLower(w - id - p * p.transpose(), g);
    PackLower(opt_.cond_max * id - w - q * q.transpose(), g + Tri(n_));
    PackLower(-C1(w) - t * Eigen::MatrixXd::Identity(p_, p_) - r * r.transpose(),
              g + 2 * Tri(n_));
  }

  Eigen::MatrixXd a_, gp_;
  double lambda_;
  ConstantCcmOptions opt_;
  int n_, p_, nv_ = 0, nc_ = 0;
};

struct Attempt {
  bool ok = false;
  Eigen::MatrixXd w;
  double max_eig = 0.0, eig_min = 0.0, eig_max = 0.0, t = 0.0;
  std::string status;
};

Attempt TryLambda(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& gp,
                  double lambda, const ConstantCcmOptions& opt) {
  static std::mutex ipopt_mutex;
  std::lock_guard<std::mutex> lock(ipopt_mutex);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetStringValue("hessian_approximation", "limited-memory");
  app->Options()->SetIntegerValue("max_iter", opt.max_iterations);
  app->Options()->SetNumericValue("tol", 1e-9);
  Ipopt::SmartPtr<CcmNlp> nlp = new CcmNlp(a, gp, lambda, opt);
  Ipopt::ApplicationReturnStatus status = app->Initialize();
  if (status == Ipopt::Solve_Succeeded) status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(nlp));
  Attempt at;
  at.status = std::to_string(static_cast<int>(status));
  if (nlp->w_.size() == 0) return at;
  // Evidence recomputed from W alone: the eigenvalues of C1 (verify/ccm.h) and of W.
  at.w = 0.5 * (nlp->w_ + nlp->w_.transpose());
  at.t = nlp->t_;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(at.w);
  at.eig_min = es.eigenvalues()(0);
  at.eig_max = es.eigenvalues()(at.w.rows() - 1);
  if (!(at.eig_min > 0.0)) return at;
  const LinearDynamics dyn(a, b, Eigen::VectorXd::Zero(a.rows()));
  const ConstantMetric metric(at.w);
  at.max_eig = MaxEigenvalueC1(dyn, metric, lambda, Eigen::VectorXd::Zero(a.rows()), gp);
  at.ok = std::isfinite(at.max_eig) && at.max_eig <= -0.5 * opt.margin &&
          at.eig_max / at.eig_min <= 1.01 * opt.cond_max;
  return at;
}

}  // namespace

ConstantCcmResult SolveConstantCcm(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                   const ConstantCcmOptions& opt) {
  SAFED_CHECK(a.rows() == a.cols() && b.rows() == a.rows(), "shapes");
  SAFED_CHECK(opt.cond_max > 1.0 && opt.margin > 0.0 && opt.lambda_upper > 0.0, "options");
  const Eigen::MatrixXd gp = AnnihilatorOfG(b);
  ConstantCcmResult result;
  if (gp.cols() == 0) {  // fully actuated: C1 is empty, any lambda holds; cap at the bracket
    result.feasible = true;
    result.w = Eigen::MatrixXd::Identity(a.rows(), a.cols());
    result.lambda = opt.lambda_upper;
    result.w_eig_min = result.w_eig_max = 1.0;
    result.max_eig_c1 = -std::numeric_limits<double>::infinity();
    result.log.push_back("g_perp is empty (fully actuated): lambda set to the bracket's top");
    return result;
  }
  double lo = 0.0, hi = opt.lambda_upper;
  auto record = [&](double lambda, const Attempt& at) {
    ++result.solves;
    char line[256];
    std::snprintf(line, sizeof line,
                  "lambda %.6g: %s (ipopt status %s, t %.4g, max eig C1 %.6g, eig W [%.4g, %.4g])",
                  lambda, at.ok ? "feasible" : "infeasible", at.status.c_str(), at.t, at.max_eig,
                  at.eig_min, at.eig_max);
    result.log.push_back(line);
    if (at.ok) {
      result.feasible = true;
      result.lambda = lambda;
      result.w = at.w;
      result.max_eig_c1 = at.max_eig;
      result.w_eig_min = at.eig_min;
      result.w_eig_max = at.eig_max;
    }
  };
  const Attempt top = TryLambda(a, b, gp, hi, opt);
  record(hi, top);
  if (!top.ok) {
    result.lambda_infeasible = hi;
    while (hi - lo > opt.lambda_tol) {
      const double mid = 0.5 * (lo + hi);
      const Attempt at = TryLambda(a, b, gp, mid, opt);
      record(mid, at);
      if (at.ok) {
        lo = mid;
      } else {
        hi = mid;
        result.lambda_infeasible = mid;
      }
    }
  }
  result.lambda_max_feasible = result.lambda;
  if (result.feasible && opt.lambda_fraction < 1.0) {
    const double used = opt.lambda_fraction * result.lambda_max_feasible;
    const ConstantCcmResult best = result;
    const Attempt at = TryLambda(a, b, gp, used, opt);
    record(used, at);
    if (!at.ok) {  // cannot happen for a convex problem; keep the bisection's W if it does
      const auto log = result.log;
      result = best;
      result.log = log;
      result.log.push_back("re-solve at the reduced rate failed: keeping the bisection's W");
    }
    result.lambda_max_feasible = best.lambda_max_feasible;
  }
  return result;
}

}  // namespace safed::learn
