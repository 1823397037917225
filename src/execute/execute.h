// Closed-loop execution of a plan on the true (simulated) stochastic system:
// the evidence that a certified tube translates into safety (paper Sec. V: executions of each
// plan, tracking error against the tube bound).
//
// Each run starts at x(0) = x*(0) (so d(x(0), x*(0)) = 0 <= eta0) and simulates the true
// system with classical RK4 steps of sim_dt_s, the noise drawn at the start of each step and
// held over it (datasets/rollout.h StepHeldNoise; `noise_scale` multiplies every draw). The
// CCM controller (controller/ccm_controller.h) runs every control_period_s (a multiple of
// sim_dt_s) on the learned model, u = u* + u_fb, held over the control period and never
// clipped. The nominal x*(t) between the plan's grid points is the learned dynamics integrated
// by RK4 from the plan's x* with the plan's u* (planner/propagate.h IntegrateLearnedDyn, one
// RK4 step per control period), restarted at every grid point; the tube bound eta(t) on the
// same grid is the tube ODE (docs/method.md item 7, controller/tube.h, through
// planner/propagate.h TrkErrBnd) with the certified constants, from eta0.
//
// Measured per run, and pooled over runs:
//   - tracking error ||x - x*||_2 at the control steps (mean, std, worst over time);
//   - goal error ||x(T)[goal.indices] - goal.center||, reached when <= mu + the Euclidean tube
//     radius eta(T) / sqrt(lambda_min(M)) (docs/method.md: the guarantee's "eta + mu");
//   - the Riemannian distance d(x, x*) <= sqrt(E), E the controller's geodesic energy (an
//     upper bound, so the check is conservative), against eta: worst ratio, and tube
//     violations (control steps with sqrt(E) > eta); also Euclidean violations,
//     ||x - x*|| > eta / sqrt(lambda_min(M)) (the square-root conversion);
//   - collisions (simulation steps whose position ball of the robot radius is not free, when
//     a workspace is given), exits from D_x (simulation steps), exits from D_u (control steps
//     whose u is outside D_u), geodesic fallbacks, infeasible feedback;
//   - controller time per step (wall clock around CcmController::Compute: median, p99).
// Runs are independent: run r draws its noise from Rng(StreamSeed(seed, kExecuteStream, r)).
//
// Thread safety: ExecutePlan has no shared state (one controller per run, runs in sequence so
// the controller timings are not disturbed).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "controller/ccm_controller.h"
#include "controller/tube.h"
#include "datasets/true_system.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "planner/plan.h"
#include "planner/scenario.h"

namespace safed::execute {

inline constexpr char kRolloutsFormat[] = "safed-rollouts/1";
inline constexpr std::uint64_t kExecuteStream = 0x657865637574ull;  // "execut"

struct ExecuteOptions {
  int runs = 20;
  std::uint64_t seed = 1;
  double sim_dt_s = 0.01;          // true-system RK4 step (noise held over it)
  double control_period_s = 0.01;  // an integer multiple of sim_dt_s that divides every plan
                                   // grid interval
  double noise_scale = 1.0;        // multiplies every noise draw (> 1: beyond the declared bound)
  int keep_every = 10;             // trajectories keep one control step in keep_every (and T)
  // The plan's x* at each grid point must be the re-integrated learned dynamics to this
  // relative tolerance, max |x - x*|_inf / (1 + |x*|_inf) (as planner/check.h).
  double nominal_tolerance = 1e-4;
  // A nominal x* outside D_x or u* outside D_u is refused unless this is set (naive plans,
  // executed to show what happens without the guarantee).
  bool allow_outside_domain = false;
  CcmControllerOptions controller;
  bool IsValid(std::string* error) const;
};

// What a plan is executed against. Non-owning: all must outlive ExecutePlan.
struct ExecuteProblem {
  const planner::Plan* plan = nullptr;
  const ModelBundle* model = nullptr;     // the learned model the controller uses
  const TrueSystem* system = nullptr;     // the true system simulated
  const TrustedDomain* domain = nullptr;  // the certified D = D_x x D_u
  TubeConstants tube;                     // the certified constants (lambda: the controller's)
  double eta0 = 0.0;                      // tube bound at t = 0
  const planner::Workspace* workspace = nullptr;  // obstacles; null: collisions not checked
};

// A series over time.
struct SeriesStats {
  double mean = 0.0;
  double std = 0.0;  // population standard deviation
  double worst = 0.0;
  int count = 0;
};
SeriesStats Summarize(const std::vector<double>& values);

// Subsampled trajectory (rows: kept control steps).
struct RunTrajectory {
  std::vector<double> t_s;
  Eigen::MatrixXd x, x_star, u;  // u: the applied u* + u_fb (at T: u*(T))
  std::vector<double> distance;  // sqrt(E) >= d(x, x*)
  std::vector<double> eta;
};

// Events counted in a run (and summed over runs).
struct EventCounts {
  int tube_violations = 0;       // control steps with sqrt(E) > eta
  int euclidean_violations = 0;  // control steps with ||x - x*|| > eta / sqrt(lambda_min(M))
  int collisions = 0;            // simulation steps in collision
  int domain_x_exits = 0;        // simulation steps with x outside D_x
  int domain_u_exits = 0;        // control steps with u outside D_u
  int geodesic_fallbacks = 0;
  int infeasible_feedback = 0;
  int non_finite = 0;        // control steps with a non-finite state, control or eta
  int delta_u_exceeded = 0;  // control steps with ||u_fb|| > delta_u ||x - x*|| (reported)
  // Bounded-gain tube: control steps where a projection failed (a state's |x_k - x*_k| >
  // eta state[k], the positions' norm > eta position, or an input's |u_fb,i| > eta input[i]).
  int projection_violations = 0;
  EventCounts& operator+=(const EventCounts& o);
};

// Controller time per step (wall clock).
struct TimeStats {
  double median_s = 0.0;
  double p99_s = 0.0;
};

struct RunResult {
  int run = 0;
  std::uint64_t seed = 0;      // this run's Rng seed
  SeriesStats tracking_error;  // ||x - x*||_2 over the control steps and T
  double goal_error = 0.0;
  bool goal_reached = false;
  double worst_distance_ratio = 0.0;  // max sqrt(E) / eta (infinite when eta = 0 < sqrt(E))
  EventCounts events;
  TimeStats controller_time;
  RunTrajectory trajectory;
};

enum class ExecuteStatus {
  kInsideTube,  // every run stayed in its tube, in D_x and D_u, and collided with nothing
  kViolated,    // at least one run did not (reason says which and how often)
};
const char* ExecuteStatusName(ExecuteStatus status);  // "inside_tube", "violated"

struct ExecutionSummary {
  ExecuteStatus status = ExecuteStatus::kInsideTube;
  std::string reason;
  int control_steps = 0;  // per run, excluding the final time
  int sim_steps_per_control = 1;
  bool collisions_checked = false;
  double max_nominal_deviation = 0.0;  // of the plan's x* from the re-integration
  bool nominal_inside_domain = true;
  double max_eta = 0.0;
  // max_eta / sqrt(lambda_min_M) <= the certificate's delta_u_radius. The planners and the
  // checker refuse a wider tube; a hand-made plan executed without its scenario can have one:
  // beyond that radius delta_u, the feedback ball in D_u and (when L_Thetaw > 0) eta itself
  // are not certified. Reported, not refused.
  bool tube_within_delta_u_radius = true;
  SeriesStats tracking_error;  // pooled over every control step of every run
  SeriesStats goal_error;      // over runs
  int goals_reached = 0;
  double worst_distance_ratio = 0.0;
  EventCounts events;  // summed over runs
  // A run "left the tube" when the Riemannian or the Euclidean check failed or its state,
  // control or eta became non-finite at some control step.
  int runs_with_tube_violation = 0, runs_with_collision = 0;
  int runs_leaving_domain_x = 0, runs_leaving_domain_u = 0;
  TimeStats controller_time;  // pooled over every step of every run
  std::vector<RunResult> runs;
  std::string BriefReport() const;
};

// Executes the plan options.runs times. Throws InputError for invalid options or a control
// period that does not fit the plan's grid, and CheckRefused (naming the check) for a plan
// that cannot be executed under the certificate: dimensions or system other than the model's,
// a nominal trajectory that is not a solution of the learned dynamics, a nominal state or
// input outside the certified domain (unless allow_outside_domain).
// `on_run_done(k)` (optional) is called after k runs have finished (progress display).
ExecutionSummary ExecutePlan(const ExecuteProblem& problem, const ExecuteOptions& options,
                             const std::function<void(int)>& on_run_done = nullptr);

// The rollouts file (format "safed-rollouts/1"): `provenance` (what was executed: plan, model,
// certificate, scenario digests), the options, the tube constants, the summary and every run
// with its subsampled trajectory. Non-finite numbers are written as null.
nlohmann::json RolloutsJson(const ExecutionSummary& summary, const ExecuteProblem& problem,
                            const ExecuteOptions& options, const nlohmann::json& provenance);

}  // namespace safed::execute
