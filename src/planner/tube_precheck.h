// The refusal of a run that certainly cannot keep any edge (PlanStatus::kTubeCannotFit; a
// sufficient condition, not a necessary one), made before the first iteration.
//
// Every node descends from the start, and every edge from the start ends with eta at least
// eta_1 = TubeClosedForm(eta0, b, dt_s) (the planner's tube starts from eta0), where b is a lower
// bound of the tube's disturbance term anywhere. An edge is kept only when the feedback ball of
// the largest eta along it (at least eta_1; radius FeedbackBallRadius, times 1 +
// tube_margin_fraction as the edge validator inflates it) fits in D_u and U, and the tube ball
// of its last interval (EuclideanRadius(eta_1) or more, inflated alike) in D_x and, for safed,
// inside the workspace bounds with the robot radius, and when the tube ball of the largest eta
// (at least max(eta0, eta_1), inflated alike) is within delta_u_radius. A ball wider than one
// of these sets in some coordinate (box) or than its balls (ball union), or than
// delta_u_radius, fails every edge from the start, so the tree never grows.
// - The ball tube: only where the term is one number (controller/tube.h
//   DisturbanceTermIsConstant); b is that number.
// - The bounded-gain tube (TubeConstants::projections): output by output, with b the term of
//   |d| <= phi (w >= 0), or of w + phi for a constant w: each state's, input's and the
//   position's projection of eta_1 (inflated) must fit its set.
#pragma once

#include <string>

#include "planner/edge_validator.h"

namespace safed::planner {

// The reason no edge can be kept, or empty (also when options.tube_precheck is off or the run
// has no tube).
std::string TubeCannotFit(const PlannerContext& c, double eta0);

}  // namespace safed::planner
