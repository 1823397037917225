// SAFED RRT (paper Algorithm 1, Sec. "Planner Formulation") and its two baselines.
//
// Each iteration: x_d = SampleState() (uniform in D_x; with probability goal_bias its goal
// coordinates are set to the goal centre); x_n, eta_n = NearestNeighbor(T, x_d) (the weighted
// Euclidean distance d on `nearest_indices`, incremental KD-tree, planner/nearest.h; the paper
// uses the plain Euclidean norm, here a choice of coordinates and weights per scenario);
// num_candidate_controls draws u_c = SampleCandidateControl() (uniform in U for naive; for
// safed and unsafe uniform in D_u among the controls that can pass the feedback test from
// x_n, i.e. in D_u and U shrunk by the feedback radius of eta_n, which every edge from x_n
// needs at least: the draws a certain refusal would waste are not made), each integrated over
// dt_s by IntegrateLearnedDyn's RK4 (substeps_per_edge steps, planner/propagate.h
// Rk4Integrator: f(x_n) shared by the k candidates, their stages evaluated together, a network
// f by PlannerOptions::network_kernel) and tried nearest-to-x_d first; the first that
// passes joins the tree as the node (x_c(dt), eta(dt)). An edge passes when (only with
// require_progress, off by default) it makes progress (d(x_c(dt), x_d) < d(x_n, x_d),
// algorithm line 11), its u_c is in U, and at every check interval [t_k, t_k+1] of its grid
// (lines 8-10, "InCollision", "InDU", "InDX"):
//   safed:  the tube ball is collision-free, the tube ball is inside D_x, the feedback ball
//           B(u_c, FeedbackBallRadius(eta)) is inside D_u and U;
//   unsafe: the nominal path is collision-free, tube ball in D_x, feedback ball in D_u;
//   naive:  the nominal path is collision-free (no tube, no trusted-domain check).
// The tube: eta(t) = TrkErrBnd(eta_n, x_c(t), u_c) (line 7; planner/propagate.h, on the
// controller library's tube ODE), Euclidean radius r = eta / sqrt(lambda_min_M)
// (controller/tube.h EuclideanRadius, the square-root departure of docs/method.md).
// Where the disturbance term is not constant (a non-constant metric or w), each step's term
// is raised by L_Thetaw sqrt(lambda_max(M)) (L/2 + bow), a Lipschitz bound of its excursion
// between the grid points (rrt.cc Rrt::Tube), so that a w that turns a corner between them is
// not understated (the independent checker found 5 % on the jackal otherwise).
//
// Mbar. The paper checks B_Mbar(x*(t), eta / lambda_min) with Mbar a constant bound of M(x).
// Containment needs Mbar <= M(x) on D_x: then ||x - x*||_Mbar <= d(x, x*) <= eta. The only
// constant bound a certificate vouches for is lambda_min_M, so Mbar = lambda_min_M I, whose
// eta-ball is exactly the Euclidean ball of radius eta / sqrt(lambda_min_M) used here, for the
// obstacles (projected onto the position coordinates, plus the robot radius), for D_x (the
// full state) and, times delta_u, for the feedback ball in D_u, which is certified only while
// that radius is within the certificate's delta_u_radius (edges past it are feedback refusals).
//
// Between grid points. Each interval [t_k, t_k+1] is checked as a whole, with the tube radius
// r = (1 + tube_margin_fraction) max(r_k, r_k+1) and the bow h/4 |xdot_k+1 - xdot_k| (the RK4
// path's distance from the chord is about h^2/8 |x''|; twice that): for obstacles, either the
// endpoint clearances give (c_a + c_b - L)/2 - bow > r (clearance is 1-Lipschitz), or one
// ball centred at the chord's midpoint (position coordinates) of radius r + L/2 + the bow is
// free; for a box D_x, per coordinate, the chord's range widened by r and the bow; for a ball
// union D_x, one covering ball as for obstacles. So the independent checker (planner/check.h),
// which re-runs every check on intervals 8 times finer with its own code, finds the same plan
// safe. The checks run cheapest and likeliest first (u in U, the feedback ball, D_x, then
// collisions, from the edge's end backwards); the verdict does not depend on the order, only
// which refusal counter of PlanSummary an edge lands in.
//
// Dead ends (project choice). A node from which max_extension_failures consecutive iterations
// found no admissible edge among the candidates that made progress (every candidate without
// the progress test; a tube grown too wide for D_x, a node facing a wall; iterations where no
// candidate made progress do not count) is
// retired from the nearest-neighbour index, so that the samples of its Voronoi region go to
// other nodes; it stays in the tree. Without it, one node whose tube grew on the jackal's
// rough patch attracts most samples and the tree stops growing everywhere.
//
// Termination: a node whose goal coordinates lie within mu of the goal centre (kSolved), or
// the budget (max_iterations, max_wall_time_s) runs out (kNoPlanWithinBudget). A start whose
// tube ball (eta0) collides or (safed/unsafe) leaves D_x or is wider than delta_u_radius is
// refused (kStartInvalid); a goal
// centre in collision is refused (kGoalInvalid). Where the tube's disturbance term b is one
// number (controller/tube.h DisturbanceTermIsConstant), safed and unsafe runs are refused at
// once when they certainly cannot keep any edge (kTubeCannotFit; a sufficient condition, not
// a necessary one): every node descends from the start, and every edge from the start ends
// with eta at least eta_1 = TubeClosedForm(eta0, b, dt_s) (the planner's tube starts from
// eta0; where the term is computed per grid point it is b plus a nonnegative margin), and is
// kept only
// when the feedback ball of the largest eta along it (at least eta_1; radius
// FeedbackBallRadius, times 1 + tube_margin_fraction as CheckEdge inflates it) fits in D_u and
// U, and the tube ball of its last interval (EuclideanRadius(eta_1) or more, inflated alike) in
// D_x and, for safed, inside the workspace bounds with the robot radius, and when the tube ball
// of the largest eta (at least max(eta0, eta_1), inflated alike) is within delta_u_radius. A
// ball wider than one of these sets in some coordinate (box) or than its balls (ball union),
// or than delta_u_radius, fails every edge from the start, so the tree never grows. With the
// bounded-gain tube (TubeConstants::projections) the same holds output by output, with b
// bounded below by the term of |d| <= phi (w >= 0) or of w + phi for a constant w: each
// state's, input's and the position's projection of eta_1 (inflated) must fit its set
// (ShapedTubeCannotFit). Algorithm 1 returns when any x_c(t) of an
// edge enters the goal ball; here only the edge's end counts, so that every plan ends inside
// the goal ball (no partial last edge). Deterministic for a seed and a network kernel: every
// draw comes from the Rng passed in; only the wall-time budget, when it is what stops the run,
// depends on the machine. The default kernel is the processor's fastest (network_kernel): the
// AVX2/FMA kernel finds the same tree as the reference on the tested seeds, with the nominal
// within rounding, but a rounding can in principle flip a check at its boundary.
// Thread safety: PlanRrt uses no shared state; the problem's objects must outlive the call.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/rng.h"
#include "controller/tube.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "planner/plan.h"
#include "planner/scenario.h"

namespace safed::planner {

struct PlannerOptions {
  PlannerKind kind = PlannerKind::kSafed;
  double dt_s = 0.5;                      // duration of one edge
  int substeps_per_edge = 5;              // RK4 steps per edge = check intervals per edge
  double goal_bias = 0.1;                 // probability that x_d takes the goal centre
  int num_candidate_controls = 4;         // k draws of u_c per iteration, best first
  std::int64_t max_iterations = 20000;
  double max_wall_time_s = 120.0;         // 0: no wall-time budget
  std::vector<int> nearest_indices;       // empty: the scenario's position coordinates
  std::vector<double> nearest_weights;    // empty: all 1
  double tube_margin_fraction = 0.01;     // see "Between grid points" above
  int max_extension_failures = 25;        // see "Dead ends" above; 0: never retire a node
  // Algorithm 1's progress test (||x_c(dt) - x_d|| < ||x_n - x_d||, line 11). Off by default:
  // without it every planner kind reaches the goal in fewer iterations on the shipped scenarios
  // (README, "Planner"), and every kept edge passes the same checks either way. Without it a
  // candidate also stops integrating at its first grid point in collision (rrt.cc).
  bool require_progress = false;
  // Refuse at once when no edge can be kept (kTubeCannotFit, above). Off: Algorithm 1 runs
  // anyway and spends its budget (the tests use it to show that the refusal is certain).
  bool tube_precheck = true;
  bool keep_tree = true;                  // return the tree (for plots) with the plan
  // How a network f is evaluated along the edges (models/network_kernel.h): the fastest this
  // processor runs; kReference for the reference bits (plans then repeat on every machine).
  NetworkKernel network_kernel = FastestNetworkKernel();

  bool IsValid(std::string* error) const;
};

// Overlays a scenario's "planner" member on `defaults`; every member must be known (kind is
// not settable there). Throws InputError naming `where` and the member.
PlannerOptions PlannerOptionsFromJson(const nlohmann::json& j, const std::string& where,
                                      PlannerOptions defaults = {});

// Replaceable parts. A part only proposes: every edge still passes the planner kind's checks
// (tube, D, feedback, collisions), so a custom sampler changes how fast a plan is found, never
// what a kept edge guarantees. Parts are called from the planning thread only.
//
// The target state x_d of an iteration (the default: uniform in D_x, the goal coordinates set
// to the goal centre with probability goal_bias). Must return a state of size nx.
class StateSampler {
 public:
  virtual ~StateSampler() = default;
  virtual Eigen::VectorXd Sample(Rng& rng) = 0;
};

// A candidate control u_c for an edge from x_n, whose tube starts at eta_n (the default: the
// SampleCandidateControl above). Must leave *u of size nu.
class ControlSampler {
 public:
  virtual ~ControlSampler() = default;
  virtual void Sample(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u) = 0;
};

// What the planner plans with. Non-owning: every pointer must outlive PlanRrt.
struct PlanProblem {
  const ModelBundle* model = nullptr;    // hhat, w, M
  const TrustedDomain* domain = nullptr; // D: checked by safed/unsafe, sampled by all
  std::optional<TubeConstants> tube;     // the certified constants (required unless naive)
  const Scenario* scenario = nullptr;    // workspace, eta0, regions
  Eigen::VectorXd start;                 // nx (planner/scenario.h ResolveStartGoal)
  PlanGoal goal;
  Eigen::VectorXd input_lower, input_upper;  // U (nu); naive samples controls here
  StateSampler* state_sampler = nullptr;      // null: the default above
  ControlSampler* control_sampler = nullptr;  // null: the planner kind's default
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
               rejected_feedback = 0;  // feedback: the ball outside D_u, or u_c outside U
  std::int64_t retired_nodes = 0;  // dead ends taken out of the nearest-neighbour index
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
