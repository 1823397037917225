// The CCM min-norm feedback (paper Sec. IV-C; Singh et al. ICRA 2017, eq. (40)).
//
// With gamma the geodesic from x* (s = 0) to x (s = 1) and E its energy, the executed control
// u = u* + u_fb must make E decay at rate 2 lambda:
//   2 gamma_s(1)^T M(x) (f(x) + g(x)(u* + u_fb)) - 2 gamma_s(0)^T M(x*) (f(x*) + g(x*) u*)
//       <= -2 lambda E.
// This is one linear constraint a^T u_fb <= b with a = 2 g(x)^T M(x) gamma_s(1); the smallest
// u_fb satisfying it is 0 when b >= 0 and (b / |a|^2) a otherwise. If a = 0 and b < 0 no
// correction helps (the CCM conditions fail at x); the result says so.
// M(x) gamma_s(1) and M(x*) gamma_s(0) come from the geodesic when its solver recorded them
// (Geodesic::m_tangent_end / m_tangent_start: no second evaluation of W at the ends), so the
// geodesic must be the one from x_star to x; a geodesic without them (sizes 0) makes this
// function factor W(x) and W(x*) itself.
#pragma once

#include <Eigen/Core>

#include "controller/geodesic.h"
#include "models/components.h"
#include "models/gain.h"

namespace safed {

struct FeedbackResult {
  Eigen::VectorXd u_fb;            // m
  bool constraint_active = false;  // u_fb != 0 was needed
  bool feasible = true;            // false: a = 0 and b < 0, or W not positive definite
  double energy = 0.0;             // E of the curve used
  double slack = 0.0;              // b: >= 0 means u_fb = 0 already satisfies the constraint
};

FeedbackResult MinNormFeedback(const Dynamics& dynamics, const Metric& metric,
                               const Geodesic& geodesic, const Eigen::VectorXd& x_star,
                               const Eigen::VectorXd& u_star, const Eigen::VectorXd& x,
                               double lambda);

// The bounded-gain controller's feedback (models/gain.h; docs/tracking.md, "The bounded-gain
// controller"): u_fb = int_0^1 K(gamma(s)) gamma_s(s) ds by the geodesic's Clenshaw-Curtis
// rule (`weights` on [0, 1], positive, summing to 1, at the geodesic's nodes), which is
// K_b (x - x*) exactly for a constant metric (the straight line). Since the weights are
// positive, |e_i^T u_fb| <= sqrt(e_i^T K_b P K_b^T e_i) sqrt(E) with E the curve's quadrature
// energy (Cauchy-Schwarz), the bound the tube's feedback projection uses. Infeasible (u_fb = 0)
// only when the curve is not finite.
FeedbackResult LinearGainFeedback(const LinearFeedbackGain& gain, const Geodesic& geodesic,
                                  const Eigen::VectorXd& weights);

}  // namespace safed
