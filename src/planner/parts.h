// The planner's replaceable parts, after OMPL's separation of a planner into a state sampler, a
// control sampler, a propagator, a motion validator, a goal and a termination condition.
//
// What a user may replace, and what stays fixed:
// - StateSampler and ControlSampler only propose: every edge still passes the planner kind's
//   checks, so a custom sampler changes how fast a plan is found, never what a kept edge
//   guarantees.
// - EdgeCheckStep: a check of the user's is run after the planner kind's own checks (it can
//   refuse more edges, never admit one the kind refuses).
// - TerminationCondition: a caller's stop request (for example from another thread when a
//   replanning cycle is cancelled), besides the iteration and wall-time budgets.
// The propagator (RK4 on the learned mean dynamics, planner/propagate.h) and the goal ball
// (PlanGoal) are fixed: the plan file records both, and the independent checker re-derives the
// nominal and the goal test from them.
// Parts are called from the planning thread only (TerminationCondition::stop_requested may
// read state another thread writes; it must be safe to call concurrently with that writer).
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "common/rng.h"
#include "planner/propagate.h"

namespace safed::planner {

// The target state x_d of an iteration (the default: uniform in D_x, the goal coordinates set
// to the goal centre with probability goal_bias). Must return a finite state of size nx.
class StateSampler {
 public:
  virtual ~StateSampler() = default;
  virtual Eigen::VectorXd Sample(Rng& rng) = 0;
};

// A candidate control u_c for an edge from x_n, whose tube starts at eta_n (the default:
// planner/samplers.h DefaultControlSampler). Must leave *u of size nu.
class ControlSampler {
 public:
  virtual ~ControlSampler() = default;
  virtual void Sample(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u) = 0;
};

// The verdict on a candidate edge: passed, or the first check that refused it (the refusal
// counters of PlanSummary).
enum class EdgeVerdict { kPass, kCollision, kDomain, kFeedback, kExtraCheck };

// A candidate edge as the checks see it: its nominal (grid rows of x and hhat), the tube eta
// at those rows, its constant control, and eta's largest value (NaN when some eta is negative
// or not finite).
struct CandidateEdge {
  const EdgeTrajectory& nominal;
  const std::vector<double>& eta;
  const Eigen::VectorXd& u;
  double eta_max = 0.0;
};

// One check of an edge. The planner kinds are ordered lists of these (planner/edge_validator.h).
class EdgeCheckStep {
 public:
  virtual ~EdgeCheckStep() = default;
  // kPass, or the refusal (a user's check returns kExtraCheck to refuse).
  virtual EdgeVerdict Check(const CandidateEdge& edge) = 0;
};

// When the planner stops without a plan: after max_iterations, when the wall-time budget is
// used up, or when the caller's stop request says so (both asked every 16 iterations).
class TerminationCondition {
 public:
  // max_wall_time_s 0: no wall-time budget; stop_requested empty: none. Starts the clock.
  TerminationCondition(std::int64_t max_iterations, double max_wall_time_s,
                       std::function<bool()> stop_requested);
  std::int64_t max_iterations() const { return max_iterations_; }
  double ElapsedS() const;
  // Empty while iteration `iteration` (from 1, at most max_iterations) may run, else the reason
  // the planner stops before it.
  std::string Reason(std::int64_t iteration) const;
  // The reason when every iteration has run.
  std::string IterationsUsedUp() const;

 private:
  std::int64_t max_iterations_;
  double max_wall_time_s_;
  std::function<bool()> stop_requested_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace safed::planner
