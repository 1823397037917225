// The tube of the bounded-gain controller, shaped by its metric (docs/tracking.md, "Tube
// projections" and "The disturbance term over the tube"):
//
// 1. Projections. With d(x, x*) <= eta the Riemannian distance along the geodesic gamma and any
//    output y = C x, ||C (x - x*)|| <= int ||C gamma_s|| ds <= eta sup_x ||C W(x)^{1/2}||, and
//    the feedback u_fb = int K(gamma) gamma_s ds obeys |e_i^T u_fb| <= eta sup_x ||e_i^T K(x)
//    W(x)^{1/2}||. For a constant metric and for a rotation-invariant one (W = T P T^T, K = K_b
//    T^T) the suprema are constants of P and K_b, computed here exactly:
//      state[k]   = sqrt(P_kk), or sqrt(lambda_max(P_pp)) for k in the rotating plane (px, py);
//      position   = sqrt(lambda_max(C P C^T)) for the workspace position indices C (for a
//                   rotation-invariant metric C must be (px, py) in some order);
//      input[i]   = sqrt((K_b P K_b^T)_ii);  feedback_norm = sqrt(lambda_max(K_b P K_b^T)).
// 2. The disturbance term over the tube's set. With d <= eta on a step, x lies in the box
//    B(eta) = hull(x*) +- eta state and u in u* +- eta input, so ||Theta(x)(h - hhat)|| <=
//    b(eta) = sup over |d| <= w_ub + phi of ||Theta d||, w_ub an upper bound of w over the
//    box (DisturbanceBound::UpperBoundOverBox: exact for a constant w, interval bound
//    propagation for a network), and eta' <= -lambda eta + b(eta). A step from eta_k is
//    accepted with radius r when the solution with b(r) stays <= r over the step (then the
//    true distance stays in B(r): a bootstrap, docs/tracking.md); r grows until it does.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "controller/tube.h"
#include "models/components.h"
#include "models/gain.h"

namespace safed {

// Exact projections (above). Throws InputError when the metric is neither constant nor
// rotation-invariant, when the gain's sizes differ from the metric's, or when a
// rotation-invariant metric's plane is not the position indices.
TubeProjections ExactTubeProjections(const Metric& metric, const LinearFeedbackGain& gain,
                                     const std::vector<int>& position_indices);

// b over a box: sup of ||Theta(x) d|| over x in [x_lo, x_hi], u in [u_lo, u_hi] and
// |d| <= w_ub + phi, for a constant or rotation-invariant metric (whose supremum over the
// box of disturbances does not depend on x beyond w: controller/tube.h TubeDisturbanceBox).
// NaN when w's bound is not finite.
double DisturbanceTermOverBox(const Metric& metric, const DisturbanceBound& w,
                              const Eigen::VectorXd& x_lo, const Eigen::VectorXd& x_hi,
                              const Eigen::VectorXd& u_lo, const Eigen::VectorXd& u_hi, double phi);

// One step of the tube over its set: nominal from x_a to x_b (with `bow`, per coordinate, the
// nominal's largest excursion from the chord, >= 0), nominal input u_star, over h seconds.
struct TubeStepResult {
  double eta_end = 0.0;  // eta at the step's end (infinity: no radius was accepted)
  double radius = 0.0;   // the accepted r >= eta over the whole step
  double term = 0.0;     // b(r)
  int iterations = 0;
};
// `c` must carry projections (TubeGrowthRate(c) = -lambda).
TubeStepResult TubeStepOverSet(const Metric& metric, const DisturbanceBound& w,
                               const TubeConstants& c, const Eigen::VectorXd& x_a,
                               const Eigen::VectorXd& x_b, const Eigen::VectorXd& bow,
                               const Eigen::VectorXd& u_star, double eta_start, double h);

}  // namespace safed
