// Geodesics between x* and x under the metric M(x) (paper Sec. IV-C; Leung & Manchester 2017,
// "Nonlinear stabilization via control contraction metrics: a pseudospectral approach").
//
// The curve gamma: [0, 1] -> R^n is a Chebyshev series of degree D in t = 2s - 1,
//   gamma(s) = sum_{j=0}^{D} c_j T_j(t),   gamma_s(s) = 2 sum_j c_j T'_j(t),
// and its energy  E = int_0^1 gamma_s^T M(gamma) gamma_s ds  is evaluated by Clenshaw-Curtis
// quadrature on K Chebyshev-Gauss-Lobatto nodes (which include both ends). The coefficients
// minimise E subject to gamma(0) = x*, gamma(1) = x, solved by Ipopt with the exact gradient
// (limited-memory Hessian), from the straight line or a warm start. For a constant metric the
// straight line is the geodesic and no solver runs. The returned curve never has more energy
// than the straight line: if Ipopt fails or ends above it, the straight line is returned
// (status kFallback), which is an upper bound on the geodesic energy and so still safe for the
// controller's constraint. Endpoints are exact.
//
// The Riemannian distance is d(x*, x) = sqrt(E) for a minimising (constant-speed) geodesic;
// for any other curve sqrt(E) >= d.
//
// Thread safety: a GeodesicSolver holds no mutable state; Solve may be called from several
// threads, but the Ipopt solves themselves are serialised process-wide (MUMPS, Ipopt's linear
// solver here, is not reentrant).
#pragma once

#include <Eigen/Core>
#include <string>

#include "models/components.h"

namespace safed {

struct GeodesicOptions {
  int degree = 5;        // D, Chebyshev degree
  int num_nodes = 11;    // K >= D + 1 Chebyshev-Gauss-Lobatto nodes
  int max_iterations = 40;
  double tolerance = 1e-7;  // Ipopt's relative tolerance
  bool IsValid(std::string* error) const;
};

enum class GeodesicStatus {
  kStraightLine,  // constant metric: the straight line is the geodesic
  kOptimal,       // Ipopt converged (or reached its iteration limit) below the straight line
  kFallback,      // Ipopt failed or did not improve: the straight line is returned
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
  double distance() const;  // sqrt(energy)
};

class GeodesicSolver {
 public:
  // The metric must outlive the solver. Throws InputError for invalid options.
  GeodesicSolver(const Metric& metric, const GeodesicOptions& options = {});

  // Geodesic from x_star (s = 0) to x (s = 1); `warm_start` (a previous geodesic of the same
  // degree, e.g. from the last control step) seeds Ipopt when given.
  Geodesic Solve(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x,
                 const Geodesic* warm_start = nullptr) const;

  // The energy of the curve with these coefficients, and its gradient (n x (D+1)) if asked.
  double Energy(const Eigen::MatrixXd& coefficients, Eigen::MatrixXd* gradient = nullptr) const;

  const Eigen::VectorXd& nodes_s() const { return s_; }
  const Eigen::VectorXd& weights() const { return weights_; }  // on [0, 1], sum to 1

 private:
  void Evaluate(const Eigen::MatrixXd& c, Geodesic* g) const;
  Eigen::MatrixXd StraightLine(const Eigen::VectorXd& x_star, const Eigen::VectorXd& x) const;

  const Metric& metric_;
  GeodesicOptions options_;
  Eigen::VectorXd s_;        // K nodes in [0, 1]
  Eigen::VectorXd weights_;  // K Clenshaw-Curtis weights for [0, 1]
  Eigen::MatrixXd basis_;    // (D+1) x K: T_j(t_k)
  Eigen::MatrixXd dbasis_;   // (D+1) x K: d/ds T_j(2 s_k - 1) = 2 T'_j(t_k)
};

// Clenshaw-Curtis nodes t_k = -cos(pi k / N), k = 0..N, and weights on [-1, 1]
// (Trefethen, Spectral Methods in MATLAB, clencurt.m). Requires N >= 1.
void ClenshawCurtis(int n_intervals, Eigen::VectorXd* nodes, Eigen::VectorXd* weights);

}  // namespace safed
