// The plan file, format "safed-plan/3": what `safed plan` writes and `safed plan check` and
// `safed execute` read. One JSON object (numbers in the shortest form that round-trips,
// std::to_chars via FormatDouble, so a file read back and written again gives the same
// bytes; 64-bit seeds as decimal strings; members sorted by name):
//
//   {"format": "safed-plan/3",
//    "system": "jackal",                    the true system the model is of
//    "planner": "safed" | "unsafe" | "naive",
//    "seed": "7",                           the planner's seed (decimal string)
//    "status": "solved",                    PlanStatus name; only solved plans are written
//    "iterations": 812,                     RRT iterations used
//    "model": {"sha256": "<hex>"},          sha256 of the bundle's model.json (which lists the
//                                           digests of every other bundle file)
//    "certificate": {"sha256": "<hex of the certificate file>", "id": "<certificateId>"}
//                                           absent for naive plans
//    "scenario": {"name": "jackal-arena", "sha256": "<hex of the scenario file>"},
//    "dt_s": 0.5,                           duration of one RRT edge (s)
//    "substeps_per_edge": 5,                RK4 steps (= grid intervals) per edge
//    "t_s": [N],                            the time grid, t_s[0] = 0, increasing; edge e
//                                           spans grid intervals [e*S, (e+1)*S], S = substeps
//    "x_star": [[nx] x N],                  nominal states at t_s
//    "u_star": [[nu] x N],                  u_star[i] applies on [t_i, t_{i+1}); the last row
//                                           repeats the one before it (constant per edge)
//    "eta": [N],                            Riemannian tube bound eta(t_i) (docs/
//                                           method.md item 7); all 0 for naive plans
//    "tube": {"lambda", "phi", "L_Thetaw", "delta_u", "lambda_min_M", "delta_u_radius" (null:
//             no limit), "projections" (null: the min-norm ball tube; else the bounded-gain
//             tube's {"state": [nx], "position", "input": [nu], "feedback_norm",
//             "flat_input" ([nu] for the flat-gain tube, else null)},
//             controller/tube.h; new in safed-plan/3), "eta0"}
//                                           the certified constants used; absent for naive
//    "goal": {"indices": [k...], "center": [..], "mu": 0.3}
//                                           goal ball: ||x[indices] - center|| <= mu
//    "tree": {"parent": [M], "states": [[nx] x M], "eta": [M]}
//                                           optional, for plotting: node 0 is the root
//                                           (parent -1), every other parent index is smaller
//                                           than its node's index
//   }
//
// The Euclidean tube radius at t_i is EuclideanRadius(eta[i], lambda_min_M)
// (controller/tube.h, the square-root departure of docs/method.md).
//
// ReadPlan is strict: every member above is required except "certificate", "tube" and "tree"
// (which must be present exactly when the planner is not naive, for the first two), no
// unknown member, no duplicate member, every number finite, sizes consistent (nx, nu, N, M),
// the grid increasing from 0, eta >= 0, u_star constant over each edge. A refusal is an
// InputError naming the file and the JSON path ("plan.json: field 'x_star[3][2]'").
// Thread safety: free functions without shared state.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "controller/tube.h"
#include "controller/tube_monitor.h"

namespace safed::planner {

inline constexpr char kPlanFormat[] = "safed-plan/3";

enum class PlannerKind {
  kSafed,   // SAFED RRT (paper Algorithm 1): tube collision-free, in D_x, feedback ball in D_u
  kUnsafe,  // tube in D_x and feedback ball in D_u, collisions checked on the nominal path only
  kNaive,   // the learned mean dynamics only: no tube, no trusted-domain check
};
const char* PlannerKindName(PlannerKind kind);  // "safed", "unsafe", "naive"
// Throws InputError("unknown planner '<text>' (safed, unsafe, naive)", where).
PlannerKind ParsePlannerKind(const std::string& text, const std::string& where);

// How a planning run ended.
enum class PlanStatus {
  kSolved,              // the nominal state reached the goal ball
  kNoPlanWithinBudget,  // iterations or wall time ran out first
  kStartInvalid,        // the start (with its tube eta0) is in collision or outside D
  kGoalInvalid,         // the goal ball lies entirely in an obstacle or outside the bounds
  kTubeCannotFit,       // safed/unsafe: no edge can be kept, the tube after one edge is too wide
};
const char* PlanStatusName(PlanStatus status);  // "solved", "no_plan_within_budget", ...

struct PlanCertificateRef {
  std::string sha256;          // of the certificate file's bytes
  std::string certificate_id;  // the certificate's certificateId
};

struct PlanScenarioRef {
  std::string name;
  std::string sha256;  // of the scenario file's bytes
};

struct PlanGoal {
  std::vector<int> indices;  // state coordinates the goal ball is in
  Eigen::VectorXd center;    // size indices.size()
  double mu = 0.0;           // radius, in the units of those coordinates
};

// The tree, for plotting: node 0 is the root (parent -1).
struct PlanTree {
  std::vector<int> parent;  // M
  Eigen::MatrixXd states;   // M x nx
  std::vector<double> eta;  // M
};

struct Plan {
  std::string system;
  PlannerKind planner = PlannerKind::kSafed;
  std::uint64_t seed = 0;
  PlanStatus status = PlanStatus::kSolved;
  std::int64_t iterations = 0;
  std::string model_sha256;
  std::optional<PlanCertificateRef> certificate;  // absent for naive plans
  PlanScenarioRef scenario;
  double dt_s = 0.0;
  int substeps_per_edge = 1;
  std::vector<double> t_s;            // N
  Eigen::MatrixXd x_star;             // N x nx
  Eigen::MatrixXd u_star;             // N x nu
  std::vector<double> eta;            // N
  std::optional<TubeConstants> tube;  // absent for naive plans
  double eta0 = 0.0;                  // Riemannian tube bound at the start (part of "tube")
  PlanGoal goal;
  std::optional<PlanTree> tree;

  int num_points() const { return static_cast<int>(t_s.size()); }
  int num_edges() const { return (num_points() - 1) / substeps_per_edge; }
  int state_dim() const { return static_cast<int>(x_star.cols()); }
  int input_dim() const { return static_cast<int>(u_star.cols()); }
};

// Checks the invariants ReadPlan enforces (sizes, grid, finiteness, optional members by
// planner). Returns false with a message naming the member when one fails.
bool IsValidPlan(const Plan& plan, std::string* error);

// The "tube" member of plans and execution results: the constants and eta0; delta_u_radius is
// null when infinite (no limit).
nlohmann::json TubeToJson(const TubeConstants& c, double eta0);

// The plan's JSON text (with a final newline). SAFED_CHECKs IsValidPlan: writing an
// inconsistent plan is a programming error.
std::string PlanToJsonText(const Plan& plan);
// Parses and checks plan text; `where` names its source in errors (a file name).
Plan PlanFromJsonText(const std::string& text, const std::string& where);

// Reads and checks a plan file; throws InputError naming the file and the JSON path.
Plan ReadPlan(const std::string& path);

// The plan's nominal and tube for the runtime tube monitor (controller/tube_monitor.h).
// Throws InputError for a naive plan (it has no tube).
MonitoredPlan MonitoredPlanOf(const Plan& plan);
// Writes atomically (common/file_io.h WriteFileAtomic): a failed write leaves no partial file.
void WritePlan(const std::string& path, const Plan& plan);

}  // namespace safed::planner
