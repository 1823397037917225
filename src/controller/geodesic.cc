// The only translation unit that includes Ipopt.
#include "controller/geodesic.h"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <Eigen/Cholesky>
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
        at1 += c(i, j);                                // T_j(1) = 1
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
      for (int i = 1; i < n; ++i) v[i - 1] -= 2.0 * std::cos(2.0 * k * kPi * i / n) / (4.0 * k * k - 1.0);
    }
    for (int i = 1; i < n; ++i) v[i - 1] -= std::cos(n * kPi * i / n) / (nn - 1.0);
  } else {
    (*weights)[0] = (*weights)[n] = 1.0 / nn;
    for (int k = 1; k <= (n - 1) / 2; ++k) {
      for (int i = 1; i < n; ++i) v[i - 1] -= 2.0 * std::cos(2.0 * k * kPi * i / n) / (4.0 * k * k - 1.0);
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
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(tolerance > 0)) return fail("tolerance must be positive");
  return true;
}

double Geodesic::distance() const { return std::sqrt(energy); }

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
}

Eigen::MatrixXd GeodesicSolver::StraightLine(const Eigen::VectorXd& x_star,
                                             const Eigen::VectorXd& x) const {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(x.size(), options_.degree + 1);
  c.col(0) = 0.5 * (x_star + x);
  c.col(1) = 0.5 * (x - x_star);
  return c;
}

double GeodesicSolver::Energy(const Eigen::MatrixXd& c, Eigen::MatrixXd* gradient) const {
  const Eigen::MatrixXd points = c * basis_, tangents = c * dbasis_;
  double energy = 0.0;
  if (gradient) gradient->setZero(c.rows(), c.cols());
  for (int k = 0; k < points.cols(); ++k) {
    const Eigen::VectorXd p = points.col(k), v = tangents.col(k);
    Eigen::LLT<Eigen::MatrixXd> llt(metric_.W(p));
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    const Eigen::VectorXd mv = llt.solve(v);  // M(gamma) gamma_s
    energy += weights_[k] * v.dot(mv);
    if (gradient) {
      // d/dgamma (v^T M v) = -grad_x (mv^T W(x) mv); d/dv = 2 M v.
      const Eigen::VectorXd dpoint = -metric_.QuadraticFormGradient(p, mv);
      gradient->noalias() += weights_[k] * (dpoint * basis_.col(k).transpose() +
                                            2.0 * mv * dbasis_.col(k).transpose());
    }
  }
  return energy;
}

void GeodesicSolver::Evaluate(const Eigen::MatrixXd& c, Geodesic* g) const {
  g->coefficients = c;
  g->points = c * basis_;
  g->tangents = c * dbasis_;
  g->energy = Energy(c);
}

Geodesic GeodesicSolver::Solve(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                               const Geodesic* warm_start) const {
  const int n = metric_.dim();
  SAFED_CHECK(x_star.size() == n && x.size() == n, "geodesic endpoint sizes");
  const Eigen::MatrixXd line = StraightLine(x_star, x);
  Geodesic result;
  Evaluate(line, &result);
  result.straight_line_energy = result.energy;
  result.points.col(0) = x_star;
  result.points.col(result.points.cols() - 1) = x;
  if (metric_.is_constant() || (x - x_star).norm() == 0.0) {
    result.status = GeodesicStatus::kStraightLine;
    return result;
  }

  Eigen::MatrixXd start = line;
  if (warm_start && warm_start->coefficients.rows() == n &&
      warm_start->coefficients.cols() == line.cols()) {
    start = warm_start->coefficients;
  }
  // MUMPS (Ipopt's linear solver here) is not reentrant: one Ipopt solve at a time per process.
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
  Ipopt::SmartPtr<GeodesicNlp> nlp = new GeodesicNlp(*this, n, line.cols(), x_star, x, start);
  Ipopt::ApplicationReturnStatus status = app->Initialize();
  if (status == Ipopt::Solve_Succeeded) status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(nlp));
  const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app->Statistics();
  result.iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : 0;
  const bool usable = (status == Ipopt::Solve_Succeeded ||
                       status == Ipopt::Solved_To_Acceptable_Level ||
                       status == Ipopt::Maximum_Iterations_Exceeded) &&
                      nlp->solution().size() == line.size() && nlp->solution().allFinite();
  if (usable) {
    // Make the endpoint constraints hold exactly: adjust c_0 and c_1, which enter
    // gamma(1) = sum c_j and gamma(0) = sum (-1)^j c_j with coefficients (1, 1) and (1, -1).
    Eigen::MatrixXd c = nlp->solution();
    Eigen::VectorXd at0 = Eigen::VectorXd::Zero(n), at1 = Eigen::VectorXd::Zero(n);
    for (int j = 0; j < c.cols(); ++j) {
      at0 += (j % 2 == 0 ? 1.0 : -1.0) * c.col(j);
      at1 += c.col(j);
    }
    const Eigen::VectorXd r0 = x_star - at0, r1 = x - at1;
    c.col(0) += 0.5 * (r1 + r0);
    c.col(1) += 0.5 * (r1 - r0);
    Geodesic candidate;
    Evaluate(c, &candidate);
    if (candidate.energy <= result.straight_line_energy) {
      candidate.straight_line_energy = result.straight_line_energy;
      candidate.status = GeodesicStatus::kOptimal;
      candidate.iterations = result.iterations;
      candidate.points.col(0) = x_star;
      candidate.points.col(candidate.points.cols() - 1) = x;
      candidate.message = status == Ipopt::Maximum_Iterations_Exceeded ? "iteration limit" : "";
      return candidate;
    }
    result.message = "Ipopt ended above the straight-line energy";
  } else {
    result.message = "Ipopt status " + std::to_string(static_cast<int>(status));
  }
  result.status = GeodesicStatus::kFallback;
  return result;
}

}  // namespace safed
