// TrkErrBnd of paper Algorithm 1 (line 7) as the planner computes it along a candidate edge:
// eta at the edge's grid rows from the tube at its start, on the controller library's tube ODE
// (controller/tube.h; the square-root departure of docs/method.md). One of four forms, chosen
// once per run from what the components are:
// - no tube (naive): eta = 0;
// - the bounded-gain tube (TubeConstants::projections): the disturbance term bounded over the
//   tube's set at each step (planner/propagate.h ShapedTrkErrBnd);
// - a constant metric and a constant w: the term is one number, and eta the closed form step by
//   step;
// - otherwise the term at each grid point, each step taking the larger end value plus a
//   Lipschitz margin for its excursion between the points, L_Thetaw sqrt(lambda_max(M))
//   (L/2 + bow), so that a w that turns a corner between them is not understated (the
//   independent checker found 5 % on the jackal otherwise).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "planner/edge_validator.h"

namespace safed::planner {

class EdgeTube {
 public:
  explicit EdgeTube(const PlannerContext& c);
  // eta along `nominal` (its rows), eta[0] = eta_start, for the constant input u.
  void Compute(const EdgeTrajectory& nominal, const Eigen::VectorXd& u, double eta_start,
               std::vector<double>* eta);

 private:
  void PerGridPoint(const EdgeTrajectory& nominal, const Eigen::VectorXd& u, double eta_start,
                    std::vector<double>* eta);
  double RootLambdaMax(const Eigen::VectorXd& x) const;

  const PlannerContext& c_;
  std::optional<double> constant_term_;
  double metric_root_lmax_ = 0.0;  // sqrt(lambda_max(M)) of a constant metric (0: not constant)
  Eigen::VectorXd xa_;
  std::vector<double> terms_, root_lmax_;
};

}  // namespace safed::planner
