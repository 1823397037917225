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

// Variables: [W (Tri n), P (Tri n), Q (Tri n), t, R_0 (Tri p), ..., R_{N-1}]; constraint
// blocks: 0: W - I - P P^T, 1: cond_max I - W - Q Q^T, 2 + i: -C1_i(W) - t I - R_i R_i^T.
// Each block depends on W and its own slack factor (and t), so the Jacobian is sparse; it is
// formed by central differences block by block, exact up to round-off because every
// constraint is quadratic in the variables.
class CcmNlp final : public Ipopt::TNLP {
 public:
  CcmNlp(const std::vector<Eigen::MatrixXd>& a_set, const Eigen::MatrixXd& gp, double lambda,
         const ConstantCcmOptions& opt)
      : a_set_(a_set),
        gp_(gp),
        lambda_(lambda),
        opt_(opt),
        n_(static_cast<int>(gp.rows())),
        p_(static_cast<int>(gp.cols())),
        na_(static_cast<int>(a_set.size())) {
    nv_ = 3 * Tri(n_) + 1 + na_ * Tri(p_);
    nc_ = 2 * Tri(n_) + na_ * Tri(p_);
    for (int b = 0; b < 2 + na_; ++b) {
      std::vector<int> vars;
      for (int k = 0; k < Tri(n_); ++k) vars.push_back(k);  // W
      const int own = b == 0 ? Tri(n_) : b == 1 ? 2 * Tri(n_) : TIndex() + 1 + (b - 2) * Tri(p_);
      if (b >= 2) vars.push_back(TIndex());
      for (int k = 0; k < BlockSize(b == 0 || b == 1 ? 0 : 1); ++k) vars.push_back(own + k);
      deps_.push_back(vars);
    }
  }

  Eigen::MatrixXd C1(const Eigen::MatrixXd& w, int i) const {
    const Eigen::MatrixXd aw = a_set_[static_cast<std::size_t>(i)] * w;
    return gp_.transpose() * (aw + aw.transpose() + 2.0 * lambda_ * w) * gp_;
  }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                    Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = nv_;
    m = nc_;
    nnz_jac_g = 0;
    for (int b = 0; b < 2 + na_; ++b) {
      nnz_jac_g += static_cast<Ipopt::Index>(deps_[static_cast<std::size_t>(b)].size()) *
                   BlockSize(b < 2 ? 0 : 1);
    }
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
    double t = std::numeric_limits<double>::infinity();
    for (int i = 0; i < na_; ++i) {
      const Eigen::MatrixXd neg_c = -C1(w, i);
      t = std::min(t, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(neg_c).eigenvalues()(0) - 1.0);
    }
    PackLower(w, x);
    PackLower(p, x + Tri(n_));
    PackLower(q, x + 2 * Tri(n_));
    x[TIndex()] = std::min(t, 10.0 * opt_.margin);
    for (int i = 0; i < na_; ++i) {
      const Eigen::MatrixXd s = -C1(w, i) - x[TIndex()] * Eigen::MatrixXd::Identity(p_, p_);
      const Eigen::MatrixXd r = s.llt().matrixL();
      PackLower(r, x + TIndex() + 1 + i * Tri(p_));
    }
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
  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Number* g) override {
    for (int b = 0; b < 2 + na_; ++b) Block(b, x, g + BlockOffset(b));
    return true;
  }
  bool eval_jac_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Index,
                  Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    int k = 0;
    if (values == nullptr) {
      for (int b = 0; b < 2 + na_; ++b)
        for (int var : deps_[static_cast<std::size_t>(b)])
          for (int r = 0; r < BlockSize(b < 2 ? 0 : 1); ++r) {
            rows[k] = BlockOffset(b) + r;
            cols[k] = var;
            ++k;
          }
      return true;
    }
    std::vector<double> xp(x, x + nv_), gp(static_cast<std::size_t>(Tri(n_))),
        gm(static_cast<std::size_t>(Tri(n_)));
    for (int b = 0; b < 2 + na_; ++b) {
      const int rows_b = BlockSize(b < 2 ? 0 : 1);
      for (int var : deps_[static_cast<std::size_t>(b)]) {
        const double h = 1e-4 * std::max(1.0, std::abs(x[var]));
        xp[static_cast<std::size_t>(var)] = x[var] + h;
        Block(b, xp.data(), gp.data());
        xp[static_cast<std::size_t>(var)] = x[var] - h;
        Block(b, xp.data(), gm.data());
        xp[static_cast<std::size_t>(var)] = x[var];
        for (int r = 0; r < rows_b; ++r)
          values[k++] =
              (gp[static_cast<std::size_t>(r)] - gm[static_cast<std::size_t>(r)]) / (2.0 * h);
      }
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
  // kind 0: an n x n block (W bounds), kind 1: a p x p block (an LMI).
  int BlockSize(int kind) const { return kind == 0 ? Tri(n_) : Tri(p_); }
  int BlockOffset(int b) const { return b < 2 ? b * Tri(n_) : 2 * Tri(n_) + (b - 2) * Tri(p_); }
  void Block(int b, const double* x, double* g) const {
    const Eigen::MatrixXd w = Symmetric(x, n_);
    if (b == 0) {
      const Eigen::MatrixXd p = UnpackLower(x + Tri(n_), n_);
      PackLower(w - Eigen::MatrixXd::Identity(n_, n_) - p * p.transpose(), g);
    } else if (b == 1) {
      const Eigen::MatrixXd q = UnpackLower(x + 2 * Tri(n_), n_);
      PackLower(opt_.cond_max * Eigen::MatrixXd::Identity(n_, n_) - w - q * q.transpose(), g);
    } else {
      const double t = x[TIndex()];
      const Eigen::MatrixXd r = UnpackLower(x + TIndex() + 1 + (b - 2) * Tri(p_), p_);
      PackLower(-C1(w, b - 2) - t * Eigen::MatrixXd::Identity(p_, p_) - r * r.transpose(), g);
    }
  }

  std::vector<Eigen::MatrixXd> a_set_;
  Eigen::MatrixXd gp_;
  double lambda_;
  ConstantCcmOptions opt_;
  int n_, p_, na_, nv_ = 0, nc_ = 0;
  std::vector<std::vector<int>> deps_;  // variables each constraint block depends on
};

struct Attempt {
  bool ok = false;
  Eigen::MatrixXd w;
  double max_eig = 0.0, eig_min = 0.0, eig_max = 0.0, t = 0.0;
  std::string status;
};

Attempt TryLambda(const std::vector<Eigen::MatrixXd>& a_set, const Eigen::MatrixXd& b,
                  const Eigen::MatrixXd& gp, double lambda, const ConstantCcmOptions& opt) {
  static std::mutex ipopt_mutex;
  std::lock_guard<std::mutex> lock(ipopt_mutex);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetStringValue("hessian_approximation", "limited-memory");
  app->Options()->SetIntegerValue("max_iter", opt.max_iterations);
  app->Options()->SetNumericValue("tol", 1e-9);
  Ipopt::SmartPtr<CcmNlp> nlp = new CcmNlp(a_set, gp, lambda, opt);
  Ipopt::ApplicationReturnStatus status = app->Initialize();
  if (status == Ipopt::Solve_Succeeded)
    status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(nlp));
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
  const ConstantMetric metric(at.w);
  at.max_eig = -std::numeric_limits<double>::infinity();
  for (const Eigen::MatrixXd& a : a_set) {
    const LinearDynamics dyn(a, b, Eigen::VectorXd::Zero(a.rows()));
    at.max_eig = std::max(
        at.max_eig, MaxEigenvalueC1(dyn, metric, lambda, Eigen::VectorXd::Zero(a.rows()), gp));
  }
  at.ok = std::isfinite(at.max_eig) && at.max_eig <= -0.5 * opt.margin &&
          at.eig_max / at.eig_min <= 1.01 * opt.cond_max;
  return at;
}

}  // namespace

ConstantCcmResult SolveConstantCcm(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                   const ConstantCcmOptions& opt) {
  return SolveRobustConstantCcm({a}, b, opt);
}

ConstantCcmResult SolveRobustConstantCcm(const std::vector<Eigen::MatrixXd>& a_set,
                                         const Eigen::MatrixXd& b, const ConstantCcmOptions& opt) {
  SAFED_CHECK(!a_set.empty(), "an empty set of state matrices");
  for (const Eigen::MatrixXd& a : a_set) {
    SAFED_CHECK(a.rows() == a.cols() && b.rows() == a.rows() && a.allFinite(), "shapes");
  }
  const Eigen::MatrixXd& a = a_set.front();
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
  const Attempt top = TryLambda(a_set, b, gp, hi, opt);
  record(hi, top);
  if (!top.ok) {
    result.lambda_infeasible = hi;
    while (hi - lo > opt.lambda_tol) {
      const double mid = 0.5 * (lo + hi);
      const Attempt at = TryLambda(a_set, b, gp, mid, opt);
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
    const Attempt at = TryLambda(a_set, b, gp, used, opt);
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
