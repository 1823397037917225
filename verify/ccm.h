// The contraction-metric (CCM) conditions (the paper's contraction conditions; docs/method.md):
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
#include "models/gain.h"

namespace safed {

// An orthonormal basis (n x (n - rank g)) of the null space of g^T, from a full QR of g.
Eigen::MatrixXd AnnihilatorOfG(const Eigen::MatrixXd& g);

// C1(x) for dynamics with constant g (aborts otherwise: checked once by the caller).
Eigen::MatrixXd ContractionMatrixC1(const Dynamics& dynamics, const Metric& metric, double lambda,
                                    const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp);

// The largest eigenvalue of the symmetric matrix C1(x).
double MaxEigenvalueC1(const Dynamics& dynamics, const Metric& metric, double lambda,
                       const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp);

// max_j max |entries| of g_perp^T d_{g^j} W(x) g_perp (zero to round-off when the structure
// holds by construction).
double OrthogonalityResidual(const Dynamics& dynamics, const Metric& metric,
                             const Eigen::VectorXd& x, const Eigen::MatrixXd& g_perp);

// The bounded-gain controller's closed-loop condition (docs/tracking.md, "The bounded-gain
// controller"), in dual form, on all of R^n (no g_perp projection):
//   C1cl(x) = -d_f W + (A + g K) W + W (A + g K)^T + 2 lambda W <= 0,  A = df/dx, K = K(x),
// valid as d/dt W when W does not change along the actuated directions (d_{g^j} W = 0, which
// FullOrthogonalityResidual measures). For W = T P T^T and K = K_b T^T it is
// T (A_b P + P A_b^T + g K_b P + P K_b^T g^T + 2 lambda P) T^T with A_b the body-frame Jacobian.
Eigen::MatrixXd ClosedLoopContractionMatrix(const Dynamics& dynamics, const Metric& metric,
                                            const LinearFeedbackGain& gain, double lambda,
                                            const Eigen::VectorXd& x);
double MaxEigenvalueClosedLoopC1(const Dynamics& dynamics, const Metric& metric,
                                 const LinearFeedbackGain& gain, double lambda,
                                 const Eigen::VectorXd& x);
// max_j max |entries| of d_{g^j} W(x) (zero when W depends only on unactuated states).
double FullOrthogonalityResidual(const Dynamics& dynamics, const Metric& metric,
                                 const Eigen::VectorXd& x);

}  // namespace safed
