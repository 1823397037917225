// The paper's experiments (paper Sec. V, docs/systems.md "The paper's result
// tables"): certify a model bundle on fresh true-system data, plan with SAFED RRT and the two
// baselines, execute every plan on the true system, and compare.
//
//   1. Validation data: `validation_rows` i.i.d. rows, (x, u) uniform in the true system's data
//      domain and U (datasets/generate.h, mode uniform; the jackal on its mixed floor), written
//      to OUT/validation.csv with its manifest and read back strictly.
//   2. A fresh Ed25519 key (OUT/auditor.key, OUT/auditor.pub; an earlier run's key there is
//      replaced), certification through verify/certify.h Certify() as `safed certify` does it,
//      OUT/certification_report.html in both outcomes, and OUT/certificate.json (signed,
//      verify/certificate_from_summary.h) only when every constant is certified. The
//      certificate is then admitted through the validity gate (planner/admission.h) like any
//      planner's; the tube constants and D come from the admitted certificate.
//   3. For each planner (safed, unsafe, naive) `plans` runs of PlanRrt (planner/rrt.h) with
//      seeds StreamSeed(seed, kPlanStream, i), the same i-th seed for every planner (so the same
//      start and goal where the scenario draws them); each plan found is checked by the
//      independent checker (planner/check.h; with the certificate's constants when there is
//      one, so naive plans are shown to fail the tube checks), written to
//      OUT/plans/<planner>-<i>.json, and executed `runs` times on the true system
//      (execute/execute.h ExecutePlan, seed StreamSeed(seed, kExecuteStream + planner, i);
//      naive plans with allow_outside_domain). Without a certificate safed and unsafe plan
//      nothing (plans_found 0, reason "refused: ...") and naive plans are executed with a
//      controller-only placeholder tube (the bundle's lambda; phi = L_Thetaw = delta_u = 0,
//      lambda_min_M = 1): tube quantities are then not reported (tube_checked false, null).
//   4. OUT/results.json (ResultsSchema below), OUT/figures.json (subsampled plans, tubes,
//      executions and trees for the pictures) and OUT/report.html
//      (reports/experiment_report.h). Every file is written atomically.
//
// Per execution: tracking error = the time average of ||x - x*||_2 over its control steps
// (execute/execute.h RunResult::tracking_error.mean); goal error = ||x(T)[goal] - goal||. Per
// planner both are summarised over executions (mean, population std, worst). Counts of
// executions: tube_violations (the Riemannian sqrt(E) <= eta or the Euclidean check failed or
// the state diverged), collisions, domain_exits (left D_x or D_u). The invariants of the SAFED
// guarantee (paper Sec. IV): SAFED executions have no tube violation, no collision, no domain
// exit, and every goal error is within mu + eta(T) / sqrt(lambda_min_M); every SAFED plan
// passes the independent check.
//
// Thread safety: RunExperiment uses no shared state; certification samples on
// certify.num_threads threads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/true_system.h"
#include "execute/execute.h"
#include "verify/certify.h"

namespace safed::experiment {

inline constexpr char kResultsFormat[] = "safed-experiment/1";
inline constexpr std::uint64_t kValidationStream = 0x76616c6964ull;  // "valid"
inline constexpr std::uint64_t kCertifyStream = 0x63657274ull;       // "cert"
inline constexpr std::uint64_t kPlanStream = 0x706c616eull;          // "plan"
inline constexpr std::uint64_t kExecuteStream = 0x65786563ull;       // "exec" (+ planner index)

// How many plans of one planner, and how many executions of each.
struct PlannerBudget {
  int plans = 1;
  int runs = 1;
};

struct ExperimentOptions {
  std::uint64_t seed = 1;  // every other seed derives from it (recorded in results.json)
  std::int64_t validation_rows = 10000;
  PlannerBudget safed, unsafe, naive;
  JackalTerrain terrain = JackalTerrain::kMixed;  // recorded (the true system is given)
  // Certification (CertifyOptions::seed is replaced by StreamSeed(seed, kCertifyStream, 0)).
  CertifyOptions certify;
  int valid_days = 30;
  std::int64_t issued_at_unix_s = 0;  // the certificate's issue time, and the gate's "now"; 0: now
  // Planner budget overrides (0: the scenario's planner options, or the planner's default).
  std::int64_t max_iterations = 0;
  double max_wall_time_s = 0.0;
  // Execution (runs and seed are set per plan; allow_outside_domain for naive plans only).
  execute::ExecuteOptions execute;
  // Pictures: points kept per plan and per execution, executions drawn in the time plots per
  // planner, tree edges drawn (one tree per planner, for scenarios with draw regions).
  int figure_points = 80;
  int figure_time_series = 6;
  int figure_tree_edges = 2500;
  bool progress = true;  // progress lines on stderr
  bool IsValid(std::string* error) const;
};

struct ExperimentInputs {
  std::string model_dir;               // the bundle to certify
  std::string scenario_path;           // the planning scenario (its system must be the bundle's)
  const TrueSystem* system = nullptr;  // the true system (data and executions); its name must
                                       // be the bundle's
  std::string out_dir;                 // created when missing
  // The paper's table row for this system (results.json "paper"); null when none.
  nlohmann::json paper = nullptr;
};

enum class ExperimentStatus {
  kInvariantsHold,     // certified, and every SAFED invariant holds
  kInvariantViolated,  // certified, and some SAFED invariant does not hold
  kRefused,            // certification refused: only the naive baseline ran
  kNoSafedExecution,   // certified, but SAFED RRT found no plan (the invariants are vacuous)
};
const char* ExperimentStatusName(ExperimentStatus status);  // "invariants_hold", ...

struct ExperimentSummary {
  ExperimentStatus status = ExperimentStatus::kRefused;
  std::string reason;
  nlohmann::json results;                                   // what results.json holds
  std::string results_path, report_path, certificate_path;  // certificate: "" when refused
  std::string BriefReport() const;
};

// Runs the experiment. Throws InputError for invalid options or inputs (naming the value:
// an unknown or mismatched system, an unwritable output folder, a malformed bundle or
// scenario), before any heavy work where it can be known then.
ExperimentSummary RunExperiment(const ExperimentInputs& inputs, const ExperimentOptions& options);

// The paper's numbers for `system` (quad10d, crazyflie, jackal; docs/systems.md's table), null for
// any other.
nlohmann::json PaperResults(const std::string& system);

// The paper's plans x executions (docs/systems.md): quad10d 20 x 5, crazyflie 20 x 3, jackal 8 x 3
// for SAFED and 5 x 3 for each baseline. Throws InputError naming `system` for another.
void PaperBudgets(const std::string& system, ExperimentOptions* options);

// The paper's validation-set size: quad10d 100,000, crazyflie 10,800, jackal 1,100 (the
// w validation set, docs/systems.md). Throws InputError naming `system` for another.
std::int64_t PaperValidationRows(const std::string& system);

// The certification defaults of an experiment: the validation size and phi's batch count.
// The paper's size and 50 batches, but for the jackal 110,000 rows and 250 batches (project
// choice, models/README.md: with the paper's 1,100 rows, or 11,000, phi's xi interval reaches
// 0 on rollout data; the rough patch, 7.7 % of rollout rows and 6.5 % of the experiment's
// uniform rows, sets the tail and every batch needs some of its rows).
// Throws InputError naming `system` for another.
void CertificationDefaults(const std::string& system, ExperimentOptions* options);

}  // namespace safed::experiment
