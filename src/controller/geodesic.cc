// The only translation unit that includes Ipopt.
#include "controller/geodesic.h"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "common/error.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Energy minimisation over the Chebyshev coefficients with the two endpoint constraints.
class GeodesicNlp final : public Ipopt::TNLP {
 public:
  GeodesicNlp(const GeodesicSolver& solver, int n, int num_coeffs, const Eigen::VectorXd& x_star,
              const Eigen::VectorXd& x, const Eigen::MatrixXd& start)
      : solver_(solver), n_(n), p_(num_coeffs), x_star_(x_star), x_(x), start_(start) {}

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                    Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = n_ * p_;
    m = 2 * n_;
    nnz_jac_g = 2 * n_ * p_;
    nnz_h_lag = 0;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                       Ipopt::Number* g_l, Ipopt::Number* g_u) override {
    for (Ipopt::Index i = 0; i < n; ++i) {
      x_l[i] = -2e19;
      x_u[i] = 2e19;
    }
    for (int i = 0; i < n_; ++i) {
      g_l[i] = g_u[i] = x_star_[i];
      g_l[n_ + i] = g_u[n_ + i] = x_[i];
    }
    (void)m;
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z,
                          Ipopt::Number*, Ipopt::Number*, Ipopt::Index, bool init_lambda,
                          Ipopt::Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    Eigen::Map<Eigen::VectorXd>(x, n) = Eigen::Map<const Eigen::VectorXd>(start_.data(), n);
    return true;
  }

  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number& obj) override {
    Update(n, x, new_x);
    obj = energy_;
    return std::isfinite(energy_);
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x,
                   Ipopt::Number* grad) override {
    Update(n, x, new_x);
    Eigen::Map<Eigen::VectorXd>(grad, n) = Eigen::Map<const Eigen::VectorXd>(gradient_.data(), n);
    return gradient_.allFinite();
  }

  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index,
              Ipopt::Number* g) override {
    const Eigen::Map<const Eigen::MatrixXd> c(x, n_, n / n_);
    for (int i = 0; i < n_; ++i) {
      double at0 = 0.0, at1 = 0.0;
      for (int j = 0; j < p_; ++j) {
        at0 += (j % 2 == 0 ? 1.0 : -1.0) * c(i, j);  // T_j(-1) = (-1)^j
        at1 += c(i, j);                              // T_j(1) = 1
      }
      g[i] = at0;
      g[n_ + i] = at1;
    }
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index,
                  Ipopt::Index* rows, Ipopt::Index* cols, Ipopt::Number* values) override {
    int k = 0;
    for (int end = 0; end < 2; ++end) {
      for (int i = 0; i < n_; ++i) {
        for (int j = 0; j < p_; ++j, ++k) {
          if (values == nullptr) {
            rows[k] = end * n_ + i;
            cols[k] = j * n_ + i;
          } else {
            values[k] = end == 1 ? 1.0 : (j % 2 == 0 ? 1.0 : -1.0);
          }
        }
      }
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Ipopt::Index n, const Ipopt::Number* x,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    solution_ = Eigen::Map<const Eigen::MatrixXd>(x, n_, n / n_);
  }

  Ipopt::SolverReturn status() const { return status_; }
  const Eigen::MatrixXd& solution() const { return solution_; }

 private:
  // Ipopt's new_x is true only for the first callback at a new point, which may be eval_g,
  // so the cache is keyed on the point itself.
  void Update(Ipopt::Index n, const Ipopt::Number* x, bool) {
    const Eigen::Map<const Eigen::VectorXd> point(x, n);
    if (have_ && point == cached_point_) return;
    cached_point_ = point;
    energy_ = solver_.Energy(Eigen::Map<const Eigen::MatrixXd>(x, n_, n / n_), &gradient_);
    have_ = true;
  }

  const GeodesicSolver& solver_;
  int n_, p_;
  Eigen::VectorXd x_star_, x_;
  Eigen::MatrixXd start_;
  bool have_ = false;
  Eigen::VectorXd cached_point_;
  double energy_ = 0.0;
  Eigen::MatrixXd gradient_;
  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
  Eigen::MatrixXd solution_;
};

// Throws InputError unless both endpoints have the metric's n coordinates.
void CheckEndpoints(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x, int n) {
  if (x_star.size() != n || x.size() != n) {
    throw InputError("the endpoints have " + std::to_string(x_star.size()) + " and " +
                         std::to_string(x.size()) + " coordinates, the metric " + std::to_string(n),
                     "geodesic");
  }
}

// The straight line's M gamma_s and energy from the factored W(x*), or the fallback if not PD.
void StraightLineEnergy(const Eigen::LLT<Eigen::MatrixXd>& w_start, const Eigen::VectorXd& x_star,
                        const Eigen::VectorXd& x, Eigen::MatrixXd* mv, Geodesic* result) {
  if (w_start.info() != Eigen::Success) {
    mv->setConstant(std::numeric_limits<double>::quiet_NaN());
    result->energy = std::numeric_limits<double>::infinity();
    result->status = GeodesicStatus::kFallback;
    result->message = "W(x*) is not positive definite";
  } else {
    const Eigen::VectorXd e = x - x_star, me = w_start.solve(e);
    mv->colwise() = me;
    result->energy = e.dot(me);
  }
  result->straight_line_energy = result->energy;
}

// Whether the warm start can be refitted: interior columns exist, its shape matches, finite.
bool UsableWarmStart(const Geodesic* warm_start, int n, int interior_columns,
                     Eigen::Index columns) {
  return warm_start != nullptr && interior_columns > 0 && warm_start->coefficients.rows() == n &&
         warm_start->coefficients.cols() == columns && warm_start->coefficients.allFinite();
}

// The fallback when W is not positive definite at an end: M gamma_s NaN, both energies infinite.
void FallBackAtEnds(int n, int k_nodes, Eigen::MatrixXd* mv, Geodesic* result) {
  mv->setConstant(n, k_nodes, std::numeric_limits<double>::quiet_NaN());
  result->energy = result->straight_line_energy = std::numeric_limits<double>::infinity();
  result->status = GeodesicStatus::kFallback;
  result->message = "W is not positive definite at an end";
}

// The warm start's BFGS matrix when it is nf x nf and finite, else null.
const Eigen::MatrixXd* UsableInverseHessian(const Geodesic& warm_start, Eigen::Index nf) {
  if (warm_start.inverse_hessian.rows() == nf && warm_start.inverse_hessian.cols() == nf &&
      warm_start.inverse_hessian.allFinite()) {
    return &warm_start.inverse_hessian;
  }
  return nullptr;
}

// The inverse Hessian in z for the constant metric M_bar = (M(x*) + M(x)) / 2.
Eigen::MatrixXd ConstantMetricInverseHessian(const Eigen::LLT<Eigen::MatrixXd>& w_start,
                                             const Eigen::LLT<Eigen::MatrixXd>& w_end,
                                             const Eigen::MatrixXd& q, int n, int interior_columns,
                                             Eigen::Index nf) {
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd m_bar = 0.5 * (w_start.solve(eye) + w_end.solve(eye));
  const Eigen::MatrixXd q_inv = q.inverse(), m_bar_inv = m_bar.inverse();
  Eigen::MatrixXd h0(nf, nf);
  for (int a = 0; a < interior_columns; ++a) {
    for (int b = 0; b < interior_columns; ++b) {
      h0.block(a * n, b * n, n, n) = 0.5 * q_inv(a, b) * m_bar_inv;
    }
  }
  return h0;
}

// The direction p = -H g and slope g.p, H reset to h0 if not descent; false if neither is.
bool DescentDirection(const Eigen::MatrixXd& h0, const Eigen::VectorXd& g, Eigen::MatrixXd* h_inv,
                      Eigen::VectorXd* p, double* gp) {
  *p = -*h_inv * g;
  *gp = g.dot(*p);
  if (!(*gp < 0.0)) {  // not a descent direction: restart the curvature
    *h_inv = h0;
    *p = -*h_inv * g;
    *gp = g.dot(*p);
    if (!(*gp < 0.0)) return false;  // g = 0
  }
  return true;
}

// Backtracking Armijo line search from z along p; whether accepted, last trial in the outputs.
template <typename TrialEnergy>
bool LineSearch(const TrialEnergy& trial_energy, const Eigen::VectorXd& z, const Eigen::VectorXd& p,
                double energy, double gp, Eigen::VectorXd* z_trial, double* e_trial) {
  constexpr double kArmijo = 1e-4;
  constexpr int kMaxBacktracks = 30;
  double alpha = 1.0;
  *e_trial = std::numeric_limits<double>::infinity();
  bool accepted = false;
  for (int k = 0; k < kMaxBacktracks && !accepted; ++k) {
    *z_trial = z + alpha * p;
    *e_trial = trial_energy(*z_trial);
    accepted = *e_trial <= energy + kArmijo * alpha * gp;
    // Otherwise the minimiser of the quadratic through E(0), E'(0) and E(alpha), within
    // [0.1, 0.5] alpha.
    double next = 0.5 * alpha;
    if (std::isfinite(*e_trial)) {
      const double denom = 2.0 * (*e_trial - energy - gp * alpha);
      if (denom > 0) next = std::clamp(-gp * alpha * alpha / denom, 0.1 * alpha, 0.5 * alpha);
    }
    alpha = next;
  }
  return accepted;
}

// The BFGS update of the inverse Hessian with step s and gradient change y.
void BfgsUpdate(const Eigen::VectorXd& s, const Eigen::VectorXd& y, Eigen::MatrixXd* h_inv) {
  const double sy = s.dot(y);
  if (sy > 1e-12 * s.norm() * y.norm()) {
    const double rho = 1.0 / sy;
    const Eigen::VectorXd hy = *h_inv * y;
    *h_inv += (rho * rho * y.dot(hy) + rho) * s * s.transpose() -
              rho * (hy * s.transpose() + s * hy.transpose());
  }
}

}  // namespace

void ClenshawCurtis(int n_intervals, Eigen::VectorXd* nodes, Eigen::VectorXd* weights) {
  SAFED_CHECK(n_intervals >= 1, "Clenshaw-Curtis needs N >= 1");
  const int n = n_intervals;
  nodes->resize(n + 1);
  weights->setZero(n + 1);
  for (int k = 0; k <= n; ++k) (*nodes)[k] = -std::cos(kPi * k / n);
  if (n == 1) {
    *weights << 1.0, 1.0;
    return;
  }
  Eigen::VectorXd v = Eigen::VectorXd::Ones(n - 1);
  const double nn = static_cast<double>(n) * n;
  if (n % 2 == 0) {
    (*weights)[0] = (*weights)[n] = 1.0 / (nn - 1.0);
    for (int k = 1; k < n / 2; ++k) {
      for (int i = 1; i < n; ++i)
        v[i - 1] -= 2.0 * std::cos(2.0 * k * kPi * i / n) / (4.0 * k * k - 1.0);
    }
    for (int i = 1; i < n; ++i) v[i - 1] -= std::cos(n * kPi * i / n) / (nn - 1.0);
  } else {
    (*weights)[0] = (*weights)[n] = 1.0 / nn;
    for (int k = 1; k <= (n - 1) / 2; ++k) {
      for (int i = 1; i < n; ++i)
        v[i - 1] -= 2.0 * std::cos(2.0 * k * kPi * i / n) / (4.0 * k * k - 1.0);
    }
  }
  for (int i = 1; i < n; ++i) (*weights)[i] = 2.0 * v[i - 1] / n;
}

const char* GeodesicStatusName(GeodesicStatus status) {
  switch (status) {
    case GeodesicStatus::kStraightLine:
      return "straight_line";
    case GeodesicStatus::kOptimal:
      return "optimal";
    case GeodesicStatus::kFallback:
      return "fallback";
  }
  return "?";
}

const char* GeodesicMethodName(GeodesicMethod method) {
  switch (method) {
    case GeodesicMethod::kQuasiNewton:
      return "quasi_newton";
    case GeodesicMethod::kIpopt:
      return "ipopt";
  }
  return "?";
}

bool GeodesicOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (degree < 1) return fail("geodesic degree must be >= 1, got " + std::to_string(degree));
  if (num_nodes < degree + 1) {
    return fail("num_nodes must be >= degree + 1 = " + std::to_string(degree + 1) + ", got " +
                std::to_string(num_nodes));
  }
  if (max_iterations < 0) {
    return fail("max_iterations must be >= 0, got " + std::to_string(max_iterations));
  }
  if (method == GeodesicMethod::kIpopt && max_iterations < 1) {
    return fail("max_iterations must be >= 1 for Ipopt");
  }
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    return fail("tolerance must be positive and finite, got " + std::to_string(tolerance));
  }
  return true;
}

double Geodesic::distance() const { return std::sqrt(energy); }

struct GeodesicSolver::Work {
  Eigen::LLT<Eigen::MatrixXd> node, start, end;  // W at an interior node, W(x*), W(x)
  Eigen::MatrixXd tangents;                      // n x K, of the last FixedEndEnergy
  Eigen::MatrixXd mv;   // n x K: M(gamma) gamma_s at the nodes, of the last FixedEndEnergy
  MetricBatch first;    // the straight line's K nodes, then the warm start's interior
  MetricBatch iterate;  // a trial curve's K - 2 interior nodes
};

GeodesicSolver::GeodesicSolver(const Metric& metric, const GeodesicOptions& options)
    : metric_(metric), options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw InputError(error, "geodesic options");
  Eigen::VectorXd t, w;
  ClenshawCurtis(options_.num_nodes - 1, &t, &w);
  s_ = 0.5 * (t.array() + 1.0);
  weights_ = 0.5 * w;
  const int p = options_.degree + 1, k = options_.num_nodes;
  basis_.resize(p, k);
  dbasis_.resize(p, k);
  for (int node = 0; node < k; ++node) {
    // T_j by recurrence, T'_j = j U_{j-1} with U the second-kind polynomials.
    double t0 = 1.0, t1 = t[node], u0 = 1.0, u1 = 2.0 * t[node];
    for (int j = 0; j < p; ++j) {
      double tj, dtj;
      if (j == 0) {
        tj = 1.0;
        dtj = 0.0;
      } else if (j == 1) {
        tj = t[node];
        dtj = 1.0;
      } else {
        tj = 2.0 * t[node] * t1 - t0;
        t0 = t1;
        t1 = tj;
        dtj = j * u1;
        const double u2 = 2.0 * t[node] * u1 - u0;
        u0 = u1;
        u1 = u2;
      }
      basis_(j, node) = tj;
      dbasis_(j, node) = 2.0 * dtj;  // ds = dt / 2
    }
  }
  // The interior basis b_j = T_j - T_{j mod 2} (j = 2..D) vanishes at both ends; its
  // derivatives at the nodes, and their Gram matrix under the quadrature.
  if (options_.degree >= 2) {
    Eigen::MatrixXd r = dbasis_.bottomRows(p - 2);
    for (int j = 2; j < p; ++j) {
      if (j % 2 == 1) r.row(j - 2) -= dbasis_.row(1);
    }
    q_ = r * weights_.asDiagonal() * r.transpose();
  }
}

Eigen::MatrixXd GeodesicSolver::StraightLine(const Eigen::VectorXd& x_star,
                                             const Eigen::VectorXd& x) const {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(x.size(), options_.degree + 1);
  c.col(0) = 0.5 * (x_star + x);
  c.col(1) = 0.5 * (x - x_star);
  return c;
}

Eigen::MatrixXd GeodesicSolver::Expand(const Eigen::VectorXd& z,
                                       const Eigen::MatrixXd& line) const {
  const Eigen::Index n = line.rows();
  Eigen::MatrixXd c = line;
  for (int j = 2; j <= options_.degree; ++j) {
    const auto zj = z.segment((j - 2) * n, n);
    c.col(j) = zj;
    c.col(j % 2) -= zj;
  }
  return c;
}

Eigen::VectorXd GeodesicSolver::Reduce(const Eigen::MatrixXd& gradient) const {
  const Eigen::Index n = gradient.rows();
  Eigen::VectorXd g(n * (options_.degree - 1));
  for (int j = 2; j <= options_.degree; ++j) {
    g.segment((j - 2) * n, n) = gradient.col(j) - gradient.col(j % 2);
  }
  return g;
}

double GeodesicSolver::Energy(const Eigen::MatrixXd& c, Eigen::MatrixXd* gradient) const {
  if (c.rows() != metric_.dim() || c.cols() != options_.degree + 1) {
    throw InputError("the coefficients are " + std::to_string(c.rows()) + " x " +
                         std::to_string(c.cols()) + ", the solver needs " +
                         std::to_string(metric_.dim()) + " x " +
                         std::to_string(options_.degree + 1),
                     "geodesic energy");
  }
  const Eigen::MatrixXd points = c * basis_, tangents = c * dbasis_;
  MetricBatch batch;
  metric_.WBatch(points, &batch);
  Eigen::MatrixXd mv(c.rows(), points.cols());
  Eigen::LLT<Eigen::MatrixXd> llt;
  double energy = 0.0;
  for (int k = 0; k < points.cols(); ++k) {
    llt.compute(batch.W(k));
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    mv.col(k) = llt.solve(tangents.col(k));  // M(gamma) gamma_s
    energy += weights_[k] * tangents.col(k).dot(mv.col(k));
  }
  if (gradient) {
    // d/dgamma (v^T M v) = -grad_x (mv^T W(x) mv); d/dv = 2 M v.
    Eigen::MatrixXd dpoint;
    metric_.QuadraticFormGradientBatch(batch, mv, &dpoint);
    *gradient = -(dpoint * weights_.asDiagonal()) * basis_.transpose() +
                2.0 * (mv * weights_.asDiagonal()) * dbasis_.transpose();
  }
  return energy;
}

double GeodesicSolver::FixedEndEnergy(const Eigen::MatrixXd& c, const MetricBatch& batch, int first,
                                      Work* work) const {
  const int k_last = options_.num_nodes - 1;
  work->tangents.noalias() = c * dbasis_;
  work->mv.resize(c.rows(), options_.num_nodes);
  work->mv.col(0) = work->start.solve(work->tangents.col(0));
  work->mv.col(k_last) = work->end.solve(work->tangents.col(k_last));
  for (int k = 1; k < k_last; ++k) {
    work->node.compute(batch.W(first + k - 1));
    if (work->node.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    work->mv.col(k) = work->node.solve(work->tangents.col(k));
  }
  return (work->tangents.cwiseProduct(work->mv).colwise().sum() * weights_)(0, 0);
}

Eigen::VectorXd GeodesicSolver::FixedEndGradient(const MetricBatch& batch, int first,
                                                 const Work& work) const {
  // The ends do not move with the interior coefficients, so only the interior nodes'
  // positions contribute; every node's tangent does.
  const int interior = options_.num_nodes - 2;
  const auto w_int = weights_.segment(1, interior);
  Eigen::MatrixXd dpoint;
  metric_.QuadraticFormGradientBatch(batch, work.mv.middleCols(1, interior), &dpoint, first);
  const Eigen::MatrixXd gradient =
      -(dpoint * w_int.asDiagonal()) * basis_.middleCols(1, interior).transpose() +
      2.0 * (work.mv * weights_.asDiagonal()) * dbasis_.transpose();
  return Reduce(gradient);
}

void GeodesicSolver::Finish(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                            const Eigen::MatrixXd& c, const Work& work, Geodesic* g) const {
  g->coefficients = c;
  g->points = c * basis_;
  g->points.col(0) = x_star;
  g->points.col(g->points.cols() - 1) = x;
  g->tangents = c * dbasis_;
  g->m_tangent_start = work.mv.col(0);
  g->m_tangent_end = work.mv.col(work.mv.cols() - 1);
}

Geodesic GeodesicSolver::Solve(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                               const Geodesic* warm_start) const {
  const int n = metric_.dim(), k_nodes = options_.num_nodes;
  CheckEndpoints(x_star, x, n);
  const Eigen::MatrixXd line = StraightLine(x_star, x);
  Geodesic result;
  result.status = GeodesicStatus::kStraightLine;
  Work work;
  if (metric_.is_constant() || (x - x_star).norm() == 0.0) {
    // The straight line: gamma_s = x - x* at every node; E = (x - x*)^T M (x - x*).
    work.start.compute(metric_.W(x_star));
    work.mv.resize(n, k_nodes);
    StraightLineEnergy(work.start, x_star, x, &work.mv, &result);
    Finish(x_star, x, line, work, &result);
    return result;
  }

  // One batch: the straight line's K nodes (ends exact), then the warm start's interior.
  const int interior_columns = static_cast<int>(line.cols()) - 2;
  const Eigen::Index nf = static_cast<Eigen::Index>(n) * interior_columns;
  const bool warm = UsableWarmStart(warm_start, n, interior_columns, line.cols());
  Eigen::MatrixXd c_warm;
  Eigen::MatrixXd points(n, warm ? 2 * k_nodes - 2 : k_nodes);
  points.leftCols(k_nodes) = line * basis_;
  points.col(0) = x_star;
  points.col(k_nodes - 1) = x;
  if (warm) {
    const Eigen::MatrixXd interior = warm_start->coefficients.rightCols(interior_columns);
    c_warm = Expand(Eigen::Map<const Eigen::VectorXd>(interior.data(), nf), line);
    points.rightCols(k_nodes - 2) = c_warm * basis_.middleCols(1, k_nodes - 2);
  }
  metric_.WBatch(points, &work.first);
  work.start.compute(work.first.W(0));
  work.end.compute(work.first.W(k_nodes - 1));
  if (work.start.info() != Eigen::Success || work.end.info() != Eigen::Success) {
    FallBackAtEnds(n, k_nodes, &work.mv, &result);
    Finish(x_star, x, line, work, &result);
    return result;
  }
  result.straight_line_energy = FixedEndEnergy(line, work.first, 1, &work);
  const Eigen::MatrixXd mv_line = work.mv;

  // The starting curve: the straight line or the refitted warm start, whichever has less
  // energy; its metric values are batch columns start.first ...
  Start start{line, result.straight_line_energy, 1, nullptr};
  if (warm) {
    const double e_warm = FixedEndEnergy(c_warm, work.first, k_nodes, &work);
    if (e_warm < start.energy) {
      start = Start{c_warm, e_warm, k_nodes, nullptr};
    } else {
      work.mv = mv_line;
    }
    if (const Eigen::MatrixXd* h = UsableInverseHessian(*warm_start, nf)) start.inverse_hessian = h;
  }
  Eigen::MatrixXd c;
  if (!std::isfinite(start.energy)) {
    result.status = GeodesicStatus::kFallback;
    result.message = "non-finite energy on the straight line";
  } else if (interior_columns == 0) {
    c = line;  // degree 1: the straight line is the only curve
    result.status = GeodesicStatus::kOptimal;
    result.energy = start.energy;
  } else if (options_.method == GeodesicMethod::kIpopt) {
    c = SolveIpopt(x_star, x, line, start, &work, &result);
  } else {
    c = SolveQuasiNewton(line, start, &work, &result);
  }
  if (result.status == GeodesicStatus::kFallback) {
    work.mv = mv_line;
    Finish(x_star, x, line, work, &result);
    result.energy = result.straight_line_energy;
    return result;
  }
  Finish(x_star, x, c, work, &result);
  return result;
}

Eigen::MatrixXd GeodesicSolver::SolveQuasiNewton(const Eigen::MatrixXd& line, const Start& start,
                                                 Work* work, Geodesic* result) const {
  const int n = static_cast<int>(line.rows()), k_nodes = options_.num_nodes;
  const int interior_columns = static_cast<int>(line.cols()) - 2;
  const Eigen::Index nf = static_cast<Eigen::Index>(n) * interior_columns;
  result->status = GeodesicStatus::kOptimal;
  result->energy = start.energy;
  if (options_.max_iterations == 0) {
    // The cheapest sound answer: the better of the straight line and the warm start, no
    // gradient (so no reverse pass); the warm start's curvature carries on.
    result->message = "iteration limit";
    if (start.inverse_hessian != nullptr) result->inverse_hessian = *start.inverse_hessian;
    return start.c;
  }
  const Eigen::MatrixXd interior = start.c.rightCols(interior_columns);
  Eigen::VectorXd z = Eigen::Map<const Eigen::VectorXd>(interior.data(), nf);
  double energy = start.energy;
  Eigen::VectorXd g = FixedEndGradient(work->first, start.first, *work);
  if (!g.allFinite()) {
    result->status = GeodesicStatus::kFallback;
    result->message = "non-finite energy gradient";
    return line;
  }

  // Initial inverse Hessian: exact for the constant metric M_bar = (M(x*) + M(x)) / 2, whose
  // Hessian in z is 2 kron(q, M_bar); a warm start's BFGS matrix when given.
  const Eigen::MatrixXd h0 =
      ConstantMetricInverseHessian(work->start, work->end, q_, n, interior_columns, nf);
  Eigen::MatrixXd h_inv = start.inverse_hessian != nullptr ? *start.inverse_hessian : h0;

  // The energy of the curve with interior coefficients z_trial (metric values in work->iterate).
  auto trial_energy = [&](const Eigen::VectorXd& z_trial) {
    const Eigen::MatrixXd c_trial = Expand(z_trial, line);
    metric_.WBatch(c_trial * basis_.middleCols(1, k_nodes - 2), &work->iterate);
    return FixedEndEnergy(c_trial, work->iterate, 0, work);
  };
  Eigen::MatrixXd mv_best = work->mv;
  int iterations = 0;
  std::string message;
  while (true) {
    Eigen::VectorXd p;
    double gp = 0.0;
    if (!DescentDirection(h0, g, &h_inv, &p, &gp)) break;  // g = 0
    if (-0.5 * gp <= options_.tolerance * energy) break;
    if (iterations >= options_.max_iterations) {
      message = "iteration limit";
      break;
    }
    double e_trial = std::numeric_limits<double>::infinity();
    Eigen::VectorXd z_trial;
    const bool accepted = LineSearch(trial_energy, z, p, energy, gp, &z_trial, &e_trial);
    if (!accepted) {
      message = "line search stalled";
      break;
    }
    Eigen::VectorXd g_trial = FixedEndGradient(work->iterate, 0, *work);
    ++iterations;
    z.swap(z_trial);
    energy = e_trial;
    mv_best = work->mv;
    if (!g_trial.allFinite()) {
      message = "non-finite gradient";
      break;
    }
    // BFGS update of the inverse Hessian (skipped without positive curvature along the step).
    const Eigen::VectorXd s = z - z_trial, y = g_trial - g;
    BfgsUpdate(s, y, &h_inv);
    g.swap(g_trial);
  }
  work->mv = mv_best;
  result->status = GeodesicStatus::kOptimal;
  result->energy = energy;
  result->iterations = iterations;
  result->message = message;
  result->inverse_hessian = h_inv;
  return Expand(z, line);
}

Eigen::MatrixXd GeodesicSolver::SolveIpopt(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                                           const Eigen::MatrixXd& line, const Start& start,
                                           Work* work, Geodesic* result) const {
  const int n = static_cast<int>(line.rows()), k_nodes = options_.num_nodes;
  Ipopt::ApplicationReturnStatus status;
  Ipopt::SmartPtr<GeodesicNlp> nlp;
  {
    // MUMPS (Ipopt's linear solver here) is not reentrant: one Ipopt solve at a time.
    static std::mutex ipopt_mutex;
    std::lock_guard<std::mutex> lock(ipopt_mutex);
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    // Never read an ipopt.opt from the working directory: results must not depend on it.
    app->Options()->SetStringValue("option_file_name", "");
    app->Options()->SetIntegerValue("print_level", 0);
    app->Options()->SetStringValue("sb", "yes");
    app->Options()->SetStringValue("hessian_approximation", "limited-memory");
    app->Options()->SetIntegerValue("max_iter", options_.max_iterations);
    app->Options()->SetNumericValue("tol", options_.tolerance);
    app->Options()->SetStringValue("jac_c_constant", "yes");
    nlp = new GeodesicNlp(*this, n, static_cast<int>(line.cols()), x_star, x, start.c);
    status = app->Initialize();
    if (status == Ipopt::Solve_Succeeded)
      status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(nlp));
    const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app->Statistics();
    result->iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : 0;
  }
  const bool usable =
      (status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level ||
       status == Ipopt::Maximum_Iterations_Exceeded) &&
      nlp->solution().size() == line.size() && nlp->solution().allFinite();
  if (!usable) {
    result->status = GeodesicStatus::kFallback;
    result->message = "Ipopt status " + std::to_string(static_cast<int>(status));
    return line;
  }
  // Refit the ends exactly (c_0 and c_1 from the interior coefficients) and evaluate.
  const Eigen::MatrixXd& solution = nlp->solution();
  const Eigen::MatrixXd c =
      Expand(Eigen::Map<const Eigen::VectorXd>(solution.rightCols(line.cols() - 2).data(),
                                               n * (line.cols() - 2)),
             line);
  metric_.WBatch(c * basis_.middleCols(1, k_nodes - 2), &work->iterate);
  const double energy = FixedEndEnergy(c, work->iterate, 0, work);
  if (!(energy <= result->straight_line_energy)) {
    result->status = GeodesicStatus::kFallback;
    result->message = "Ipopt ended above the straight-line energy";
    return line;
  }
  result->status = GeodesicStatus::kOptimal;
  result->energy = energy;
  result->message = status == Ipopt::Maximum_Iterations_Exceeded ? "iteration limit" : "";
  return c;
}

}  // namespace safed
