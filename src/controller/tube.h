// The tracking-tube bound (the paper's tracking-error bound, docs/method.md item 7), with the
// square-root departure (docs/method.md, "Departures"):
//
//   eta' = -lambda eta + b(x*, u*) + L_Thetaw (1 + delta_u / sqrt(lambda_min(M))) eta,
//
// b the disturbance term (below: the bound of ||Theta d|| over |d| <= w + phi; the paper
// writes ||Theta(x*)(w(x*, u*) + phi 1)||), where eta(t) >= d(x(t), x*(t)) is a Riemannian
// distance, and
//   ||x1 - x2|| <= d(x1, x2) / sqrt(lambda_min(M))      (M >= lambda_min I along the geodesic)
// converts it to a Euclidean radius. The text divides by lambda_min(M) without the root, which
// is only conservative when lambda_min(M) <= 1; the root is used everywhere here.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "models/components.h"

namespace safed {

// The bounded-gain controller's tube projections per unit Riemannian distance eta
// (controller/tube_shape.h computes them exactly from the metric and the gain).
struct TubeProjections {
  Eigen::VectorXd state;  // n: |x_k - x*_k| <= eta state[k]
  double position = 0.0;  // ||(x - x*)_pos|| <= eta position (the workspace's position indices)
  Eigen::VectorXd input;  // m: |u_fb,i| <= eta input[i]
  double feedback_norm = 0.0;  // ||u_fb|| <= eta feedback_norm
  // The flat-gain controller's box tube only (else empty): |K e| <= flat_input, the feedback
  // in the flat inputs, from which FlatOutputs::InputHalfWidths bounds u - u* for a given
  // nominal range and u* (tighter than `input`, which holds for every nominal in D).
  Eigen::VectorXd flat_input;
  // Sizes n and m (flat_input: 0 or m), every value finite and >= 0 (position and
  // feedback_norm > 0).
  bool IsValid(int n, int m, std::string* error) const;
  bool operator==(const TubeProjections& o) const {
    return state == o.state && position == o.position && input == o.input &&
           feedback_norm == o.feedback_norm && flat_input == o.flat_input;
  }
};

// The certified constants the tube needs.
struct TubeConstants {
  double lambda = 0.0;        // contraction rate (1/s)
  double phi = 0.0;           // verified bound on |h - hhat| - w
  double l_theta_w = 0.0;     // Lipschitz constant of the disturbance term b
  double delta_u = 0.0;       // ||u_fb|| <= delta_u ||x - x*||
  double lambda_min_m = 0.0;  // lower bound of the eigenvalues of M over D_x
  // delta_u holds for |x - x*|_inf <= delta_u_radius only (state units; the certificate's
  // deltaURadius): a tube whose Euclidean radius eta / sqrt(lambda_min_M) exceeds it has no
  // certified feedback ball. Infinity: delta_u holds at every distance (exact constants).
  double delta_u_radius = std::numeric_limits<double>::infinity();
  // The bounded-gain controller's tube (docs/tracking.md): with projections, each output is
  // tested against its own projection, the disturbance term is bounded over the tube's box
  // (controller/tube_shape.h TubeStepOverSet) and the growth rate is -lambda (l_theta_w and
  // delta_u are not used). Without: the min-norm controller's ball tube, as above.
  std::optional<TubeProjections> projections;
  // The flat-gain controller's tube (controller/flat_tube.h): the projections are the tube
  // itself, a box that holds at every time for a run that starts on its nominal; eta is its
  // scale and stays 1 (InitialEta), the growth rate is 0 and no Riemannian ball applies
  // (StateRadius is then the box's). Requires projections.
  bool stationary = false;
  bool IsValid(std::string* error) const;
  bool operator==(const TubeConstants& o) const {
    return lambda == o.lambda && phi == o.phi && l_theta_w == o.l_theta_w && delta_u == o.delta_u &&
           lambda_min_m == o.lambda_min_m && delta_u_radius == o.delta_u_radius &&
           projections == o.projections && stationary == o.stationary;
  }
};

// sup over the box |d_k| <= half_widths_k of ||d||_M = sqrt(d^T M d), M symmetric positive
// semidefinite. A convex function attains its maximum over a box at a vertex, so this is the
// largest sqrt((s.v)^T M (s.v)) over sign vectors s; the k nonzero half-widths give 2^(k-1)
// vertices up to s -> -s, enumerated in Gray-code order (one column update each, O(2^(k-1) n)).
// NaN when a half-width is not finite; throws InputError for a negative half-width or more
// than 24 nonzero ones.
// `signs`, when given, receives a maximising sign vector (+1 where the half-width is 0).
double MaxMNormOverBox(const Eigen::MatrixXd& m, const Eigen::VectorXd& half_widths,
                       Eigen::VectorXd* signs = nullptr);

// The disturbance term at a nominal point, b(x*, u*), a bound of ||Theta(x*) d|| over every
// disturbance |d| <= v = w(x*, u*) + phi 1 (elementwise):
//   - in general the exact supremum, MaxMNormOverBox(M(x*), v);
//   - for a rotation-invariant metric M(x) = T(theta) Q T(theta)^T (models/planar_metric.h,
//     Q = P^-1) the rotation-invariant enclosure MaxMNormOverBox(Q, v') with v' = v but
//     v'_px = v'_py = ||(v_px, v_py)||: ||Theta d||^2 = (T^T d)^T Q (T^T d), and T^T d keeps
//     the other components and turns the planar pair, whose components then stay within its
//     norm. It depends on x only through w, so a constant w gives a constant b and
//     L_Thetaw = 0, where the supremum itself would turn with theta (a box does not rotate).
// Project departure (docs/method.md, "Departures from the paper's text"): the paper writes
// ||Theta(x*)(w + phi)||, the norm at the one vertex d = w + phi, which is below the supremum
// whenever M couples two disturbed
// components with a negative entry (M = [[1, -0.5], [-0.5, 1]], w = (1, 1): 1 at that vertex,
// sqrt(3) at (1, -1)), so it is not a bound of ||Theta (h - hhat)||. L_Thetaw is the
// Lipschitz constant of this scalar b (verify/samples.h), so the tube's chain
//   b(x, u) <= b(x*, u*) + L_Thetaw (d(x, x*) + ||u - u*||)
// holds as written.
struct DisturbanceBox {
  Eigen::MatrixXd m;            // the quadratic form: M(x), or Q for a rotation-invariant metric
  Eigen::VectorXd half_widths;  // v, or the enclosure v'
};
DisturbanceBox TubeDisturbanceBox(const Metric& metric, const Eigen::VectorXd& x,
                                  const Eigen::VectorXd& half_widths);
double TubeDisturbanceTerm(const Metric& metric, const DisturbanceBound& w,
                           const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                           double phi);
// True when b(x, u) is one number over the whole domain: a constant w with a constant metric,
// or with a rotation-invariant one (whose enclosure depends on x only through w).
bool DisturbanceTermIsConstant(const Metric& metric, const DisturbanceBound& w);

// The growth coefficient a = -lambda + L_Thetaw (1 + delta_u / sqrt(lambda_min_M)):
// eta' = a eta + disturbance_term; a = -lambda with projections (the term is bounded over the
// tube's set instead); 0 for a stationary tube.
double TubeGrowthRate(const TubeConstants& c);

// eta at the start of a plan from the scenario's eta0: eta0, or 1 for a stationary tube, which
// holds only for runs that start on the nominal (InputError unless eta0 is 0).
double InitialEta(double eta0, const TubeConstants& c);

// RK4 on the scalar ODE over the time grid `times_s` (increasing), the disturbance term given
// at the grid points and interpolated linearly between them (midpoints: the average).
// Returns eta at every grid point, eta[0] = eta0.
std::vector<double> IntegrateTube(const std::vector<double>& times_s,
                                  const std::vector<double>& disturbance_terms, double eta0,
                                  const TubeConstants& c);

// Closed form for a constant disturbance term b: eta(t) = (eta0 + b/a) e^{a t} - b/a
// (eta0 + b t when a = 0; eta0 for a stationary tube, as IntegrateTube).
double TubeClosedForm(double eta0, double disturbance_term, double t_s, const TubeConstants& c);

// Euclidean radius that contains every x with d(x, x*) <= eta: eta / sqrt(lambda_min_M).
double EuclideanRadius(double eta, double lambda_min_m);

// Radius of the feedback ball around u*: delta_u eta / sqrt(lambda_min_M), or eta
// feedback_norm with projections.
double FeedbackBallRadius(double eta, const TubeConstants& c);

// What each check tests, the projection where there is one, the ball otherwise:
//   PositionRadius:  ||(x - x*)_pos|| <= eta position  |  EuclideanRadius
//   StateHalfWidth:  |x_k - x*_k| <= eta state[k]      |  EuclideanRadius
//   StateRadius:     ||x - x*|| <= the smaller of EuclideanRadius and eta ||state||
//                    (eta ||state|| alone for a stationary tube)
//   InputHalfWidth:  |u_fb,i| <= eta input[i]          |  FeedbackBallRadius
double PositionRadius(double eta, const TubeConstants& c);
double StateHalfWidth(double eta, const TubeConstants& c, Eigen::Index k);
double StateRadius(double eta, const TubeConstants& c);
double InputHalfWidth(double eta, const TubeConstants& c, Eigen::Index i);

}  // namespace safed
