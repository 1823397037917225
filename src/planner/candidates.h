// The propagator of the planners (IntegrateLearnedDyn of paper Algorithm 1, line 6): the k
// candidate controls of an iteration integrated from x_n over dt_s by RK4 on the learned mean
// dynamics (planner/propagate.h Rk4Integrator: f(x_n) shared by the candidates when g is
// constant, their stages evaluated together, a network f by PlannerOptions::network_kernel),
// then ranked nearest to x_d first.
//
// The stop rule (without the progress test): no candidate needs its end state unless it is
// kept, so a candidate stops at the first grid point whose nominal position is in collision by
// more than kStopDepth_m. Every planner kind refuses both intervals at such a point (the edge
// validator's test (2) needs an endpoint clearance above the robot radius, test (1) a free ball
// that contains the point's; the depth keeps rounding out of it), so the kept edge is the same.
// The refusal counters are not comparable with the progress test's (a stopped candidate counts
// as a collision), and a candidate whose integration would turn non-finite after the point
// counts as refused rather than skipped (it feeds the dead-end count).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "planner/edge_validator.h"
#include "planner/propagate.h"

namespace safed::planner {

// A candidate edge; its buffers persist across iterations (no allocation per candidate).
struct Candidate {
  Eigen::VectorXd u;
  EdgeTrajectory edge;
  double d2 = 0.0;       // squared nearest-neighbour distance of its end to x_d
  bool stopped = false;  // its nominal hit an obstacle at a grid point (refused, not integrated on)
};

class CandidatePropagator {
 public:
  static constexpr double kStopDepth_m = 1e-9;
  CandidatePropagator(const PlannerContext& c, std::vector<int> nn, std::vector<double> nn_weights);
  std::vector<Candidate>& candidates() { return candidates_; }
  // Integrates every candidate's u from x_n and ranks them by the distance of their ends to
  // x_d (stopped ones last); the ranking is order().
  void Propagate(const Eigen::VectorXd& x_n, const Eigen::VectorXd& x_d);
  const std::vector<int>& order() const { return order_; }
  // The last row of the candidate's xdot (only the candidates checked need it).
  void EndDerivative(Candidate* c) { rk4_.EndDerivative(c->u, &c->edge); }
  // The nearest-neighbour distance (planner/nearest.h's arithmetic) of state b to row `row` of m.
  double SquaredDistance(const Eigen::MatrixXd& m, Eigen::Index row,
                         const Eigen::VectorXd& b) const;

 private:
  const PlannerContext& c_;
  Rk4Integrator rk4_;
  std::vector<int> nn_;
  std::vector<double> nn_weights_;
  std::vector<Candidate> candidates_;
  std::vector<const Eigen::VectorXd*> inputs_;
  std::vector<EdgeTrajectory*> edges_;
  std::vector<char> stopped_;
  std::vector<int> order_;
  Eigen::VectorXd fn_, stop_position_;
  std::function<bool(const Eigen::VectorXd&)> in_collision_;
};

}  // namespace safed::planner
