// The independent plan checker (`safed plan check`): re-verifies a plan from
// scratch so that a planner bug cannot certify its own output. It trusts nothing the plan
// computed and shares no numerical code with the planner (only data types and the models'
// evaluations): its own RK4 re-integrates every edge of the nominal trajectory at `refine`
// times the plan's resolution (from the plan's state at the edge start, with the plan's u*,
// through Dynamics::Evaluate); its own solution of the tube ODE (docs/method.md item
// 7: eta' = a eta + b(x*, u*), b the bound of ||Theta d|| over |d| <= w + phi (its own
// vertex enumeration; controller/tube.h for the definition), exact on each fine step with the
// disturbance term held at the larger of its end values) runs from the scenario's eta0 over
// the whole plan with the constants of the certificate it is given (not the plan's), the term
// raised by the Lipschitz bound L_Thetaw sqrt(lambda_max(M)) (L/2 + bow) of its excursion
// between fine points where it is not constant (as the planner does on its coarse grid); its own
// geometry (distances to boxes, spheres and cylinders, the bounds, ball-in-box, ball-in-union
// by brute force over the centres) runs every check at every fine grid point and over every
// fine interval between two of them:
//
//   provenance       system, model.json digest, scenario digest, certificate digest and id,
//                    the plan's tube constants and eta0 equal the certificate's / scenario's
//   start            x*(0) is the scenario's start (for this seed, if drawn at random)
//   goal             the plan's goal is the scenario's; x*(T) lies in the goal ball
//   control_set      u* is inside U at every edge
//   dynamics         the plan's x* is within state_tolerance of the re-integration
//   tube_understated the plan's eta is not below the re-integrated eta (relative tolerance)
//   collision_nominal  the nominal position (plus the robot radius) is collision-free
//   collision_tube   the tube ball B(p*, eta / sqrt(lambda_min_M)) is collision-free
//   domain_tube      the tube ball around x* is inside D_x
//   feedback_ball    the tube ball's radius eta / sqrt(lambda_min_M) is within delta_u_radius
//                    (where delta_u holds) and B(u*, delta_u eta / sqrt(lambda_min_M)) is
//                    inside D_u and inside U
//
// Between fine points (the stated bound). On a fine interval [t_k, t_k + h] the path is taken
// to stay within bow = h^2/8 max|x''| of the chord between the two fine points (the error
// bound of linear interpolation), with max|x''| bounded by twice the largest divided
// difference |xdot_j+1 - xdot_j| / h over the interval and its neighbours on the same edge
// (bow = h/4 max |Delta xdot|; per coordinate for a box D_x, over the position coordinates
// for collisions); the tube radius on the interval is the larger of its ends' (eta is
// monotone on a step with a constant disturbance term). An interval's tube is collision-free
// when one ball at the chord's midpoint of radius r + L/2 + bow is, or when the endpoint
// clearances give (c_a + c_b - L)/2 - bow > r (clearance is 1-Lipschitz); it is in a box D_x
// when each coordinate's chord range widened by r and its bow is; in a ball union when one
// covering ball is inside one ball. So every point of the continuous nominal path, not only
// the sampled ones, is covered, up to that bound on x''; a fine point's own checks need no
// such bound. With refine = 8 the allowance is 1/64 of the planner's, whose checks are on the
// coarse intervals (planner/rrt.h "Between grid points").
//
// The tube checks run whenever the certificate's constants are given (naive plans included:
// that is how their plans are shown to fail them); without them only the nominal checks run
// (tube_checked = false). The first failure of each check is reported, in the order above.
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "controller/tube.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "planner/admission.h"
#include "planner/plan.h"
#include "planner/scenario.h"

namespace safed::planner {

struct CheckOptions {
  int refine = 8;                 // fine RK4 steps per plan grid interval
  double state_tolerance = 1e-4;  // max |x_fine - x*|_inf / (1 + |x*|_inf) at the plan's points
  double eta_tolerance = 1e-3;    // the plan's eta may be below the fine eta by this fraction
  bool IsValid(std::string* error) const;
};

// What the plan is checked against. Non-owning; all must outlive CheckPlan.
struct CheckInputs {
  const ModelBundle* model = nullptr;
  const Scenario* scenario = nullptr;
  Eigen::VectorXd input_lower, input_upper;  // U
  // From an admitted certificate (planner/admission.h): required to check a safed or unsafe
  // plan; optional for a naive one (then its tube is checked too).
  const TrustedDomain* domain = nullptr;
  std::optional<TubeConstants> tube;
  std::optional<PlanCertificateRef> certificate;
  // The three above from an admitted certificate (which must outlive CheckPlan).
  void UseCertificate(const AdmittedModel& admitted) {
    domain = &admitted.domain;
    tube = admitted.tube;
    certificate = admitted.certificate;
  }
};

struct CheckFinding {
  std::string check;  // the stable name above
  int index = -1;     // plan grid index (or fine-grid time below), -1 when not about a point
  double t_s = 0.0;
  std::string message;
};

struct CheckReport {
  std::vector<CheckFinding> failures;  // first failure of each failed check
  bool tube_checked = false;
  int fine_points = 0;
  double max_state_deviation = 0.0;     // max over the plan's points, relative as above
  double max_eta_understatement = 0.0;  // max (eta_fine - eta_plan) / max(eta_fine, tiny)
  double max_eta = 0.0;                 // of the re-integrated tube
  double min_clearance_m = 0.0;         // min over fine points of clearance - robot radius -
                                        // tube radius
  bool passed() const { return failures.empty(); }
  std::string BriefReport() const;
};

// Checks `plan`. Throws InputError when a safed or unsafe plan is checked without the
// certificate's constants and domain, or the inputs' dimensions differ from the plan's.
CheckReport CheckPlan(const Plan& plan, const CheckInputs& inputs, const CheckOptions& options);

// Throws CheckRefused "plan check failed (<check>): <message>" naming `where` for the report's
// first failure; returns when the report passed.
void RefuseIfFailed(const CheckReport& report, const std::string& where);

}  // namespace safed::planner
