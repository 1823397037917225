// The planners' default samplers (the parts of planner/parts.h a user may replace).
//
// DefaultStateSampler: x_d uniform in D_x; with probability goal_bias its goal coordinates are
// set to the goal centre.
//
// DefaultControlSampler. Naive: uniform in U. Safed and unsafe: uniform in D_u, but only among
// the controls that can pass the feedback test from the node: an edge's feedback ball has
// radius r_fb >= r0 = (1 + tube_margin_fraction) FeedbackBallRadius(eta_n) (eta starts at the
// node's eta_n), and the ball must lie in D_u and in U, so a control outside (D_u and U) shrunk
// by r0 fails whatever the edge. For a box D_u that set is a box, sampled uniformly (when it is
// empty every control fails: D_u is sampled as it is); for a union of balls, D_u is sampled
// until a draw qualifies (at most 64 draws, then the last is kept). The draws that remain are
// the same distribution as D_u's conditioned on not failing for sure.
#pragma once

#include <Eigen/Core>

#include "planner/edge_validator.h"
#include "planner/parts.h"

namespace safed::planner {

class DefaultStateSampler final : public StateSampler {
 public:
  explicit DefaultStateSampler(const PlannerContext& c) : c_(c) {}
  Eigen::VectorXd Sample(Rng& rng) override;

 private:
  const PlannerContext& c_;
};

class DefaultControlSampler final : public ControlSampler {
 public:
  explicit DefaultControlSampler(const PlannerContext& c) : c_(c), nominal_(NominalInputBound(c)) {}
  void Sample(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u) override;

 private:
  // A box D_u: uniform in the box of controls that can pass (above).
  void SampleInBox(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u) const;
  const PlannerContext& c_;
  const Eigen::VectorXd nominal_;
};

}  // namespace safed::planner
