// The contraction-metric (CCM) conditions, paper eq. (contraction_conditions):
//
//   C1(x) = g_perp^T ( -d_f W(x) + df/dx W(x) + W(x) df/dx^T + 2 lambda W(x) ) g_perp  <= 0,
//   g_perp^T ( d_{g^j} W(x) + dg^j/dx W + W dg^j/dx^T ) g_perp = 0,  j = 1..m,
//
// with d_v W the directional derivative of W along v, and g_perp an orthonormal basis of the
// null space of g^T (g_perp^T g = 0). The paper's "2 overline(A)" is A + A^T. This is the one
// place C1 is computed. Only a constant g is supported (every shipped model has one); the
// orthogonality residual then reduces to g_perp^T d_{g^j} W g_perp.
#pragma once

#include <Eigen/Core>

#include "models/components.h"

namespace safed {

// An orthonormal basis (n x (n - rank g)) of the null space of g^T, from a full QR of g.
Eigen::MatrixXd AnnihilatorOfG(const Eigen::MatrixXd& g);

// C1(x) for dynamics with constant g (aborts otherwise: checked once by the caller).
Eigen::MatrixXd ContractionMatrixC1(const Dynamics& dynamics, const Metric& metric,
                                    double lambda, const Eigen::VectorXd& x,
                                    const Eigen::MatrixXd& g_perp);

// The largest eigenvalue of the symmetric matrix C1(x).
double MaxEigenvalueC1(const Dynamics& dynamics, const Metric& metric, double lambda,
                       const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp);

// max_j max |entries| of g_perp^T d_{g^j} W(x) g_perp (zero to round-off when the structure
// holds by construction).
double OrthogonalityResidual(const Dynamics& dynamics, const Metric& metric,
                             const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp);

}  // namespace safed
