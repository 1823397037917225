// Geodesics between x* and x under the metric M(x) (paper Sec. IV-C; Leung & Manchester 2017,
// "Nonlinear stabilization via control contraction metrics: a pseudospectral approach").
//
// The curve gamma: [0, 1] -> R^n is a Chebyshev series of degree D in t = 2s - 1,
//   gamma(s) = sum_{j=0}^{D} c_j T_j(t),   gamma_s(s) = 2 sum_j c_j T'_j(t),
// and its energy  E = int_0^1 gamma_s^T M(gamma) gamma_s ds  is evaluated by Clenshaw-Curtis
// quadrature on K Chebyshev-Gauss-Lobatto nodes (which include both ends). The coefficients
// minimise E subject to gamma(0) = x*, gamma(1) = x. For a constant metric the straight line
// is the geodesic and no solver runs.
//
// Solvers (GeodesicOptions::method):
//   - kQuasiNewton (default): the endpoint constraints are eliminated (c_0 and c_1 are
//     functions of the interior coefficients c_2..c_D, so every iterate meets both ends
//     exactly) and BFGS runs on the interior coefficients with an Armijo backtracking line
//     search. The initial inverse Hessian is the exact one for the constant metric
//     M_bar = (M(x*) + M(x)) / 2, so the first step is a Newton step for slowly varying
//     metrics; a warm start carries the previous step's interior coefficients and BFGS matrix.
//     Every accepted step lowers E, so the result is never above its starting curve.
//     Reentrant: no lock, so certification samplers may call it from many threads.
//   - kIpopt: Ipopt on all coefficients with the two endpoint constraints (exact gradient,
//     limited-memory Hessian); the endpoints are then made exact. Serialised process-wide
//     (MUMPS, Ipopt's linear solver here, is not reentrant). Kept as a reference.
// Both start from the better of the straight line and the warm start (when given), and the
// returned curve never has more energy than the straight line: if the solver fails (a
// non-finite energy or gradient) or ends above it, the straight line is returned (status
// kFallback), an upper bound on the geodesic energy and so still safe for the controller's
// constraint. Endpoints are exact.
//
// Cost: the metric is evaluated in batches (Metric::WBatch: one matrix product per network
// layer over all nodes) and each gradient is one reverse pass over the recorded forward pass
// (Metric::QuadraticFormGradientBatch). The straight line and the warm start are evaluated in
// one batch; the ends' W are factored once per solve and reused (also by MinNormFeedback,
// through m_tangent_start / m_tangent_end).
//
// The Riemannian distance is d(x*, x) = sqrt(E) for a minimising (constant-speed) geodesic;
// for any other curve sqrt(E) >= d.
//
// Thread safety: a GeodesicSolver holds no mutable state; Solve may be called from several
// threads.
#pragma once

#include <Eigen/Core>
#include <string>

#include "models/components.h"

namespace safed {

enum class GeodesicMethod { kQuasiNewton, kIpopt };
const char* GeodesicMethodName(GeodesicMethod method);

struct GeodesicOptions {
  int degree = 5;      // D, Chebyshev degree
  int num_nodes = 11;  // K >= D + 1 Chebyshev-Gauss-Lobatto nodes
  GeodesicMethod method = GeodesicMethod::kQuasiNewton;
  int max_iterations = 20;  // accepted quasi-Newton steps (kIpopt: Ipopt's max_iter)
  // kQuasiNewton: stop when the predicted decrease of the quadratic model,
  // -g^T p / 2 with p the quasi-Newton step, is at most tolerance * E.
  // kIpopt: Ipopt's relative tolerance `tol`.
  double tolerance = 1e-6;
  bool IsValid(std::string* error) const;
};

enum class GeodesicStatus {
  kStraightLine,  // constant metric (or x = x*): the straight line is the geodesic
  kOptimal,       // the solver converged (message "") or stopped early (message says why:
                  // "iteration limit", "line search stalled") at or below the straight line
  kFallback,      // the solver failed or did not improve: the straight line is returned
};
const char* GeodesicStatusName(GeodesicStatus status);

struct Geodesic {
  Eigen::MatrixXd coefficients;  // n x (D + 1)
  Eigen::MatrixXd points;        // n x K, gamma at the nodes (s ascending, ends exact)
  Eigen::MatrixXd tangents;      // n x K, gamma_s at the nodes
  double energy = 0.0;
  double straight_line_energy = 0.0;
  GeodesicStatus status = GeodesicStatus::kStraightLine;
  int iterations = 0;
  std::string message;
  // M(x*) gamma_s(0) and M(x) gamma_s(1), from the factorisations the solver made anyway
  // (MinNormFeedback uses them instead of evaluating W at the ends again).
  Eigen::VectorXd m_tangent_start, m_tangent_end;
  // kQuasiNewton: the BFGS inverse Hessian over the interior coefficients, carried by a warm
  // start (empty otherwise).
  Eigen::MatrixXd inverse_hessian;
  double distance() const;  // sqrt(energy)
};

class GeodesicSolver {
 public:
  // The metric must outlive the solver. Throws InputError for invalid options.
  GeodesicSolver(const Metric& metric, const GeodesicOptions& options = {});

  // Geodesic from x_star (s = 0) to x (s = 1); `warm_start` (a previous geodesic of the same
  // degree, e.g. from the last control step) is a second starting curve: its interior
  // coefficients, refitted to the new ends (and, for kQuasiNewton, its BFGS matrix).
  // Throws InputError when an endpoint's size is not the metric's dimension.
  Geodesic Solve(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                 const Geodesic* warm_start = nullptr) const;

  // The energy of the curve with these coefficients (any coefficients: all K nodes are
  // evaluated, in one batch), and its gradient (n x (D+1)) if asked, from the same pass.
  // Throws InputError when the coefficients are not n x (D+1).
  double Energy(const Eigen::MatrixXd& coefficients, Eigen::MatrixXd* gradient = nullptr) const;

  const GeodesicOptions& options() const { return options_; }
  const Eigen::VectorXd& nodes_s() const { return s_; }
  const Eigen::VectorXd& weights() const { return weights_; }  // on [0, 1], sum to 1

 private:
  struct Work;  // per-solve buffers (geodesic.cc)
  Eigen::MatrixXd StraightLine(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x) const;
  // The coefficients with interior coefficients z (n x (D-1), column-major) and ends x*, x.
  Eigen::MatrixXd Expand(const Eigen::VectorXd& z, const Eigen::MatrixXd& line) const;
  // The gradient with respect to z from the gradient with respect to all coefficients.
  Eigen::VectorXd Reduce(const Eigen::MatrixXd& gradient) const;
  // Energy of `c` whose ends are the factored ones in `work`, the interior metric values
  // taken from batch columns first .. first + K - 3; fills work->mv.
  double FixedEndEnergy(const Eigen::MatrixXd& c, const MetricBatch& batch, int first,
                        Work* work) const;
  // The reduced gradient at the curve of the last FixedEndEnergy call (same batch, first).
  Eigen::VectorXd FixedEndGradient(const MetricBatch& batch, int first, const Work& work) const;
  // A starting curve: coefficients, energy, the batch columns (of Work::first) holding its
  // interior metric values, and a warm start's BFGS matrix (or null).
  struct Start {
    Eigen::MatrixXd c;
    double energy;
    int first;
    const Eigen::MatrixXd* inverse_hessian;
  };
  // Each returns the final coefficients, leaves their M gamma_s in work->mv and sets status,
  // energy, message and iterations of *result.
  Eigen::MatrixXd SolveQuasiNewton(const Eigen::MatrixXd& line, const Start& start, Work* work,
                                   Geodesic* result) const;
  Eigen::MatrixXd SolveIpopt(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                             const Eigen::MatrixXd& line, const Start& start, Work* work,
                             Geodesic* result) const;
  void Finish(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x, const Eigen::MatrixXd& c,
              const Work& work, Geodesic* g) const;

  const Metric& metric_;
  GeodesicOptions options_;
  Eigen::VectorXd s_;        // K nodes in [0, 1]
  Eigen::VectorXd weights_;  // K Clenshaw-Curtis weights for [0, 1]
  Eigen::MatrixXd basis_;    // (D+1) x K: T_j(t_k)
  Eigen::MatrixXd dbasis_;   // (D+1) x K: d/ds T_j(2 s_k - 1) = 2 T'_j(t_k)
  // (D-1) x (D-1): int (d/ds) b_i (d/ds) b_j ds by the quadrature, b_j = T_j - T_{j mod 2}
  // the interior basis; the constant-metric Hessian in z is 2 kron(q_, M).
  Eigen::MatrixXd q_;
};

// Clenshaw-Curtis nodes t_k = -cos(pi k / N), k = 0..N, and weights on [-1, 1]
// (Trefethen, Spectral Methods in MATLAB, clencurt.m). Requires N >= 1.
void ClenshawCurtis(int n_intervals, Eigen::VectorXd* nodes, Eigen::VectorXd* weights);

}  // namespace safed
