// The edge validator of the planners (paper Algorithm 1, lines 8-10: "InCollision", "InDU",
// "InDX"): an ordered list of checks, cheapest and likeliest to fail first. The planner kinds
// are configurations of it:
//   safed:  u in U, the tube within delta_u_radius, the feedback ball in D_u and U, the tube
//           ball in D_x, the tube ball collision-free;
//   unsafe: the same, but only the nominal path collision-free;
//   naive:  u in U, the nominal path collision-free (no tube, no trusted-domain check).
// A check of the caller's (PlanProblem::extra_edge_check) comes last. The verdict does not
// depend on the order, only which refusal counter of PlanSummary an edge lands in.
//
// Every interval [t_k, t_k+1] of the edge's grid is checked as a whole, with the tube
// r = (1 + tube_margin_fraction) max(eta_k, eta_k+1) and the bow h/4 |xdot_k+1 - xdot_k| (the
// RK4 path's distance from the chord is about h^2/8 |x''|; twice that):
// - D_x, a box: per coordinate, the chord's range widened by the tube's projection and the bow;
//   a ball union: one covering ball at the chord's midpoint.
// - Collisions (positions, chord length L, bow beta, R = r + robot_radius_m): the interval's
//   tube is free when either
//     (1) Clearance(midpoint) > R + L/2 + beta  (one ball covering the interval), or
//     (2) (Clearance(a) + Clearance(b) - L)/2 - beta > R.
//   (2): Clearance is 1-Lipschitz, so at a point within beta of the chord point at distance s
//   from a it is at least max(c_a - s, c_b - (L - s)) - beta >= (c_a + c_b - L)/2 - beta. (2)
//   needs no extra clearance evaluation and is tighter near one convex obstacle; (1) is tried
//   when (2) fails.
// So the independent checker (planner/check.h), which re-runs every check on intervals 8 times
// finer with its own code, finds the same plan safe.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "models/flat_outputs.h"
#include "planner/parts.h"
#include "planner/rrt.h"

namespace safed::planner {

// What the planner's parts read of a run: the problem, the options, and what follows from them.
struct PlannerContext {
  PlannerContext(const PlanProblem& problem, const PlannerOptions& options);
  const PlanProblem& problem;
  const PlannerOptions& options;
  bool tube = true;             // safed and unsafe: the tube is computed and checked
  bool tube_collisions = true;  // safed: the tube ball, not the nominal, must be free
  double inflate = 1.0;         // 1 + tube_margin_fraction
  double h_s = 0.0;             // the grid spacing dt_s / substeps_per_edge
  CoordinateBox x_box;          // D_x's bounding box (the flat tube's input bound reads it)
};

// The tube's feedback half-width per input at eta, for nominal states in [lo, hi] and
// |u*| <= u_abs: the stationary flat tube's bound for that range (FlatOutputs::InputHalfWidths),
// else the constant projection or ball (InputHalfWidth). Requires a tube.
Eigen::VectorXd FeedbackHalfWidths(const PlannerContext& c, double eta, const Eigen::VectorXd& lo,
                                   const Eigen::VectorXd& hi, const Eigen::VectorXd& u_abs);
// |u*| bound the tube holds for: the flat gain's nominal inputs, else none (infinity).
Eigen::VectorXd NominalInputBound(const PlannerContext& c);

class EdgeValidator {
 public:
  // The checks of c.options.kind, then `extra` (may be null; not owned).
  EdgeValidator(const PlannerContext& c, EdgeCheckStep* extra);
  // eta along the edge's grid (its size the nominal's rows).
  EdgeVerdict Check(const EdgeTrajectory& nominal, const std::vector<double>& eta,
                    const Eigen::VectorXd& u);

 private:
  std::vector<std::unique_ptr<EdgeCheckStep>> steps_;
  EdgeCheckStep* extra_ = nullptr;
};

}  // namespace safed::planner
