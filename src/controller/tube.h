// The tracking-tube bound (paper eqs. (trackerr), (plantrackerr), (track_dist_bound),
// (trk_bnd)), with the project's square-root departure (shared/notes/method.md):
//
//   eta' = -lambda eta + ||Theta(x*)(w(x*, u*) + phi 1)||
//          + L_Thetaw (1 + delta_u / sqrt(lambda_min(M))) eta,
//
// where eta(t) >= d(x(t), x*(t)) is a Riemannian distance, and
//   ||x1 - x2|| <= d(x1, x2) / sqrt(lambda_min(M))      (M >= lambda_min I along the geodesic)
// converts it to a Euclidean radius. The text divides by lambda_min(M) without the root, which
// is only conservative when lambda_min(M) <= 1; the root is used everywhere here.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "models/components.h"

namespace safed {

// The certified constants the tube needs.
struct TubeConstants {
  double lambda = 0.0;        // contraction rate (1/s)
  double phi = 0.0;           // verified bound on |h - hhat| - w
  double l_theta_w = 0.0;     // Lipschitz constant of Theta w
  double delta_u = 0.0;       // ||u_fb|| <= delta_u ||x - x*||
  double lambda_min_m = 0.0;  // lower bound of the eigenvalues of M over D_x
  bool IsValid(std::string* error) const;
};

// ||Theta(x*)(w(x*, u*) + phi 1)||, the disturbance term at a nominal point.
double TubeDisturbanceTerm(const Metric& metric, const DisturbanceBound& w,
                           const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                           double phi);

// The growth coefficient a = -lambda + L_Thetaw (1 + delta_u / sqrt(lambda_min_M)):
// eta' = a eta + disturbance_term.
double TubeGrowthRate(const TubeConstants& c);

// RK4 on the scalar ODE over the time grid `times_s` (increasing), the disturbance term given
// at the grid points and interpolated linearly between them (midpoints: the average).
// Returns eta at every grid point, eta[0] = eta0.
std::vector<double> IntegrateTube(const std::vector<double>& times_s,
                                  const std::vector<double>& disturbance_terms, double eta0,
                                  const TubeConstants& c);

// Closed form for a constant disturbance term b: eta(t) = (eta0 + b/a) e^{a t} - b/a
// (eta0 + b t when a = 0).
double TubeClosedForm(double eta0, double disturbance_term, double t_s, const TubeConstants& c);

// Euclidean radius that contains every x with d(x, x*) <= eta: eta / sqrt(lambda_min_M).
double EuclideanRadius(double eta, double lambda_min_m);

// Radius of the feedback ball around u*: delta_u eta / sqrt(lambda_min_M).
double FeedbackBallRadius(double eta, const TubeConstants& c);

}  // namespace safed
