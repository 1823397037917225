// SAFED RRT (paper Algorithm 1, Sec. "Planner Formulation") and its two baselines, naive and
// unsafe, as configurations of one loop of parts (planner/parts.h).
//
// Each iteration: x_d from the state sampler; x_n, eta_n = NearestNeighbor(T, x_d) (the
// weighted Euclidean distance on `nearest_indices`, an incremental KD-tree, planner/nearest.h;
// the paper uses the plain Euclidean norm, here a choice of coordinates and weights per
// scenario); num_candidate_controls draws u_c from the control sampler (planner/samplers.h),
// integrated by the propagator (planner/candidates.h) and tried nearest-to-x_d first; the
// first that passes joins the tree as the node (x_c(dt), eta(dt)). A candidate passes when
// (only with require_progress, off by default) it makes progress (d(x_c(dt), x_d) < d(x_n,
// x_d), algorithm line 11) and the edge validator of the planner kind (planner/edge_validator.h,
// lines 8-10) admits it with its tube eta(t) = TrkErrBnd(eta_n, x_c(t), u_c) (line 7,
// planner/edge_tube.h).
//
// Mbar. The paper checks B_Mbar(x*(t), eta / lambda_min) with Mbar a constant bound of M(x).
// Containment needs Mbar <= M(x) on D_x: then ||x - x*||_Mbar <= d(x, x*) <= eta. The only
// constant bound a certificate vouches for is lambda_min_M, so Mbar = lambda_min_M I, whose
// eta-ball is exactly the Euclidean ball of radius eta / sqrt(lambda_min_M) used here
// (controller/tube.h EuclideanRadius, the square-root departure of docs/method.md), for the
// obstacles (projected onto the position coordinates, plus the robot radius), for D_x (the
// full state) and, times delta_u, for the feedback ball in D_u, which is certified only while
// that radius is within the certificate's delta_u_radius. The bounded-gain tube
// (TubeConstants::projections) replaces the ball by its projections, state by state and input
// by input.
//
// Dead ends (project choice). A node from which max_extension_failures consecutive iterations
// found no admissible edge among the candidates that made progress (every candidate without
// the progress test; a tube grown too wide for D_x, a node facing a wall; iterations where no
// candidate made progress do not count) is retired from the nearest-neighbour index, so that
// the samples of its Voronoi region go to other nodes; it stays in the tree. Without it, one
// node whose tube grew on the jackal's rough patch attracts most samples and the tree stops
// growing everywhere.
//
// Termination: a node whose goal coordinates lie within mu of the goal centre (kSolved), or
// the budget (max_iterations, max_wall_time_s, the problem's stop request) runs out
// (kNoPlanWithinBudget). A start whose tube ball (eta0) collides or (safed/unsafe) leaves D_x
// or is wider than delta_u_radius is refused (kStartInvalid); a goal centre in collision is
// refused (kGoalInvalid); a run that certainly cannot keep any edge is refused at once
// (kTubeCannotFit, planner/tube_precheck.h). Algorithm 1 returns when any x_c(t) of an edge
// enters the goal ball; here only the edge's end counts, so that every plan ends inside the
// goal ball (no partial last edge).
//
// Deterministic for a seed and a network kernel: every draw comes from the Rng passed in; only
// the wall-time budget and the stop request, when they stop the run, depend on the machine. The
// default kernel is the processor's fastest (network_kernel): the AVX2/FMA kernel finds the
// same tree as the reference on the tested seeds, with the nominal within rounding, but a
// rounding can in principle flip a check at its boundary.
// Thread safety: PlanRrt uses no shared state; the problem's objects must outlive the call.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/rng.h"
#include "controller/tube.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "planner/parts.h"
#include "planner/plan.h"
#include "planner/scenario.h"

namespace safed::planner {

struct PlannerOptions {
  PlannerKind kind = PlannerKind::kSafed;
  double dt_s = 0.5;               // duration of one edge
  int substeps_per_edge = 5;       // RK4 steps per edge = check intervals per edge
  double goal_bias = 0.1;          // probability that x_d takes the goal centre
  int num_candidate_controls = 4;  // k draws of u_c per iteration, best first
  std::int64_t max_iterations = 20000;
  double max_wall_time_s = 120.0;       // 0: no wall-time budget
  std::vector<int> nearest_indices;     // empty: the scenario's position coordinates
  std::vector<double> nearest_weights;  // empty: all 1
  double tube_margin_fraction = 0.01;   // planner/edge_validator.h
  int max_extension_failures = 25;      // see "Dead ends" above; 0: never retire a node
  // Algorithm 1's progress test (||x_c(dt) - x_d|| < ||x_n - x_d||, line 11). Off by default:
  // without it every planner kind reaches the goal in fewer iterations on the shipped
  // scenarios (docs/planning.md, "Planner"), and every kept edge passes the same checks either
  // way. Without it a candidate also stops integrating at its first grid point in collision
  // (planner/candidates.h).
  bool require_progress = false;
  // Refuse at once when no edge can be kept (kTubeCannotFit, planner/tube_precheck.h). Off:
  // Algorithm 1 runs anyway and spends its budget (the tests use it to show that the refusal
  // is certain).
  bool tube_precheck = true;
  bool keep_tree = true;  // return the tree (for plots) with the plan
  // How a network f is evaluated along the edges (models/network_kernel.h): the fastest this
  // processor runs; kReference for the reference bits (plans then repeat on every machine).
  NetworkKernel network_kernel = FastestNetworkKernel();

  bool IsValid(std::string* error) const;
};

// Overlays a scenario's "planner" member on `defaults`; every member must be known (kind is
// not settable there). Throws InputError naming `where` and the member.
PlannerOptions PlannerOptionsFromJson(const nlohmann::json& j, const std::string& where,
                                      PlannerOptions defaults = {});

// What the planner plans with. Non-owning: every pointer must outlive PlanRrt.
struct PlanProblem {
  const ModelBundle* model = nullptr;     // hhat, w, M
  const TrustedDomain* domain = nullptr;  // D: checked by safed/unsafe, sampled by all
  std::optional<TubeConstants> tube;      // the certified constants (required unless naive)
  const Scenario* scenario = nullptr;     // workspace, eta0, regions
  Eigen::VectorXd start;                  // nx (planner/scenario.h ResolveStartGoal)
  PlanGoal goal;
  Eigen::VectorXd input_lower, input_upper;  // U (nu); naive samples controls here
  // Parts (planner/parts.h; not owned):
  StateSampler* state_sampler = nullptr;      // null: the default (planner/samplers.h)
  ControlSampler* control_sampler = nullptr;  // null: the planner kind's default
  EdgeCheckStep* extra_edge_check = nullptr;  // null: none; run after the kind's checks
  std::function<bool()> stop_requested;       // empty: none; asked every 16 iterations
  // Recorded in the plan file:
  std::uint64_t seed = 0;  // the seed the caller's Rng was constructed with
  std::string model_sha256;
  std::optional<PlanCertificateRef> certificate;

  bool IsValid(PlannerKind kind, std::string* error) const;
};

struct PlanSummary {
  PlanStatus status = PlanStatus::kNoPlanWithinBudget;
  std::string reason;
  std::int64_t iterations = 0;
  std::int64_t tree_nodes = 0;
  double wall_time_s = 0.0;
  double closest_goal_distance = 0.0;  // over the tree, in the goal coordinates
  // Candidate edges refused, by the first check that failed.
  std::int64_t rejected_no_progress = 0, rejected_collision = 0, rejected_domain = 0,
               rejected_feedback = 0,  // feedback: the ball outside D_u, or u_c outside U
      rejected_extra_check = 0;        // by PlanProblem::extra_edge_check
  std::int64_t retired_nodes = 0;      // dead ends taken out of the nearest-neighbour index
  std::string BriefReport() const;
};

struct PlanResult {
  PlanSummary summary;
  std::optional<Plan> plan;      // set exactly when summary.status == kSolved
  std::optional<PlanTree> tree;  // the tree as it ended (when keep_tree), solved or not
};

// Runs the planner. Throws InputError when the options or the problem are invalid.
PlanResult PlanRrt(const PlanProblem& problem, const PlannerOptions& options, Rng& rng);

}  // namespace safed::planner
