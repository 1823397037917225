#include "experiment/experiment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <optional>

#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/numbers.h"
#include "common/progress.h"
#include "common/rng.h"
#include "common/sha256.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "models/bundle.h"
#include "planner/admission.h"
#include "planner/check.h"
#include "planner/plan.h"
#include "planner/rrt.h"
#include "planner/scenario.h"
#include "reports/certification_report.h"
#include "reports/experiment_report.h"
#include "verify/certificate_from_summary.h"

#ifndef SAFED_VERSION
#define SAFED_VERSION "unknown"
#endif

namespace safed::experiment {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using planner::PlannerKind;

constexpr PlannerKind kKinds[] = {PlannerKind::kSafed, PlannerKind::kUnsafe, PlannerKind::kNaive};

json Seed(std::uint64_t s) { return std::to_string(s); }

json Vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(FiniteOrNull(v[i]));
  return a;
}

// "K of N plans not found (status: count, ...); the first: <its reason>".
std::string NotFoundReason(const std::map<std::string, int>& status_counts, int not_found,
                           int requested, const std::string& first_reason) {
  std::string s =
      std::to_string(not_found) + " of " + std::to_string(requested) + " plans not found (";
  bool first = true;
  for (const auto& [name, n] : status_counts) {
    if (name == planner::PlanStatusName(planner::PlanStatus::kSolved)) continue;
    s += (first ? "" : ", ") + name + ": " + std::to_string(n);
    first = false;
  }
  return s + "); the first: " + first_reason;
}

// mean, population std and worst (largest) over `values`; null when any value is not finite
// (non_finite counts them) or there is none.
json Stats(const std::vector<double>& values) {
  int non_finite = 0;
  double sum = 0.0, worst = -std::numeric_limits<double>::infinity();
  for (double v : values) {
    if (!std::isfinite(v)) ++non_finite;
    sum += v;
    worst = std::max(worst, v);
  }
  const double n = static_cast<double>(values.size());
  const double mean = values.empty() ? std::nan("") : sum / n;
  double ss = 0.0;
  for (double v : values) ss += (v - mean) * (v - mean);
  const bool ok = !values.empty() && non_finite == 0;
  return {{"mean", ok ? FiniteOrNull(mean) : json(nullptr)},
          {"std", ok ? FiniteOrNull(std::sqrt(ss / n)) : json(nullptr)},
          {"worst", ok ? FiniteOrNull(worst) : json(nullptr)},
          {"count", static_cast<int>(values.size())},
          {"non_finite", non_finite}};
}

// `count` indices spread evenly over [0, n), always including the first and the last.
std::vector<Eigen::Index> Spread(Eigen::Index n, int count) {
  std::vector<Eigen::Index> idx;
  if (n <= 0) return idx;
  if (n <= count || count < 2) {
    for (Eigen::Index i = 0; i < n; ++i) idx.push_back(i);
    return idx;
  }
  for (int k = 0; k < count; ++k) {
    idx.push_back(
        static_cast<Eigen::Index>(std::llround(static_cast<double>(k) * (n - 1) / (count - 1))));
  }
  idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
  return idx;
}

json Positions(const planner::Workspace& w, const Eigen::MatrixXd& states,
               const std::vector<Eigen::Index>& idx) {
  json a = json::array();
  for (Eigen::Index i : idx) a.push_back(Vec(w.Position(states.row(i).transpose())));
  return a;
}

json Pick(const std::vector<double>& v, const std::vector<Eigen::Index>& idx) {
  json a = json::array();
  for (Eigen::Index i : idx) a.push_back(FiniteOrNull(v[static_cast<std::size_t>(i)]));
  return a;
}

json WorkspaceJson(const planner::Scenario& s, const TrueSystem& system) {
  const planner::Workspace& w = s.workspace;
  json obstacles = json::array();
  for (const planner::Obstacle& o : w.obstacles) {
    switch (o.kind) {
      case planner::Obstacle::Kind::kBox:
        obstacles.push_back({{"kind", "box"}, {"lower", Vec(o.lower)}, {"upper", Vec(o.upper)}});
        break;
      case planner::Obstacle::Kind::kSphere:
        obstacles.push_back(
            {{"kind", "sphere"}, {"center", Vec(o.center)}, {"radius_m", o.radius_m}});
        break;
      case planner::Obstacle::Kind::kCylinder:
        obstacles.push_back(
            {{"kind", "cylinder"},
             {"center", Vec(o.center)},
             {"radius_m", o.radius_m},
             {"axis_range", {FiniteOrNull(o.axis_lower), FiniteOrNull(o.axis_upper)}}});
        break;
    }
  }
  json regions = json::array();
  for (const planner::DrawRegion& r : s.regions) {
    regions.push_back({{"name", r.name}, {"lower", Vec(r.lower)}, {"upper", Vec(r.upper)}});
  }
  json names = json::array();
  const std::vector<std::string> state_names = system.state_names();
  for (int i : w.position_indices) {
    names.push_back(i < static_cast<int>(state_names.size()) ? state_names[i]
                                                             : "x" + std::to_string(i));
  }
  return {{"position_indices", w.position_indices},
          {"position_names", names},
          {"lower", Vec(w.lower)},
          {"upper", Vec(w.upper)},
          {"robot_radius_m", w.robot_radius_m},
          {"obstacles", obstacles},
          {"regions", regions}};
}

json ConstantsJson(const CertifySummary& s, double lambda) {
  json c = json::object();
  for (const ConstantEstimate& e : s.constants) {
    json j = {{"value", FiniteOrNull(e.value)},
              {"sense", e.upper ? "upper" : "lower"},
              {"certified", e.certified},
              {"reason", e.reason},
              {"confidence", e.confidence},
              {"method", e.method},
              {"seed", Seed(e.seed)}};
    if (e.has_gev)
      j["gev"] = {
          {"mu", FiniteOrNull(e.mu)}, {"sigma", FiniteOrNull(e.sigma)}, {"xi", FiniteOrNull(e.xi)}};
    c[e.name] = j;
  }
  c["lambda"] = {{"value", lambda}, {"source", "the bundle's contraction rate (model.json)"}};
  c["delta_u_radius"] = {{"value", s.delta_u_radius},
                         {"source",
                          "delta_u holds for |x - x*|_inf <= this (its pairs' radius); "
                          "the planners keep the tube within it"}};
  return c;
}

// What every planner's runs share.
struct Context {
  const ExperimentOptions* options = nullptr;
  const ModelBundle* model = nullptr;
  const planner::Scenario* scenario = nullptr;
  const TrueSystem* system = nullptr;
  std::string scenario_path, plans_dir;
  Eigen::VectorXd u_lower, u_upper;
  std::optional<planner::AdmittedModel> admitted;  // set when certified
  std::optional<TrustedDomain> bundle_domain;      // D for the naive planner without certificate
  std::string refusal;  // why safed/unsafe cannot plan ("" when certified)
  Progress* progress = nullptr;
  std::int64_t progress_done = 0;
};

struct PlannerRecord {
  json results;
  json figure;
  // For the invariants (SAFED).
  int executions = 0, tube_violations = 0, collisions = 0, domain_exits = 0, goals_missed = 0;
  int plans_found = 0, checks_passed = 0, execution_refusals = 0;
};

// One planner's settings, the same for each of its plans.
struct PlannerSetup {
  PlannerKind kind;
  int kind_index;  // its place in kKinds: the offset of its execution seeds' stream
  const PlannerBudget& budget;
  bool naive;
  bool tube_checked;            // a certificate sized the tube: tube quantities are reported
  const TrustedDomain& domain;  // D: the certificate's, or the bundle's for the naive planner
  TubeConstants tube;           // what the executions' controller uses
};

// What one planner's plans add up to, plan by plan.
struct PlannerTally {
  json plans = json::array(), figure_plans = json::array();
  std::vector<double> plan_times, tracking, tracking_instant_worst, goal_errors;
  std::map<std::string, int> status_counts, check_failures;
  std::string first_failure;  // the reason of the first plan not found
  std::vector<std::string> refusal_reasons;
  std::vector<std::vector<double>> region_path, region_tree;  // per draw region
  execute::EventCounts steps;
  int goals_reached = 0, goals_within_mu = 0;
  json tree_figure = nullptr;
};

// One plan's executions, as its entry and its figure show them.
struct PlanRuns {
  json figure = json::array(), goal_errors = json::array(), tracking_errors = json::array();
};

// The record of safed or unsafe without a certificate: nothing planned, the refusal as reason.
PlannerRecord RefusedPlannerRecord(Context& c, const PlannerBudget& budget) {
  PlannerRecord rec;
  rec.results = {{"plans_requested", budget.plans},
                 {"plans_found", 0},
                 {"runs_per_plan", budget.runs},
                 {"executions", 0},
                 {"tube_checked", false},
                 {"tube_violations", nullptr},
                 {"collisions", 0},
                 {"domain_exits", 0},
                 {"goals_reached", nullptr},
                 {"goals_within_mu", 0},
                 {"tracking_error", Stats({})},
                 {"goal_error", Stats({})},
                 {"plan_time_s", Stats({})},
                 {"found_within_budget_fraction", 0.0},
                 {"plan_check", {{"checked", 0}, {"passed", 0}, {"failures", json::object()}}},
                 {"reason", "refused: " + c.refusal},
                 {"plans", json::array()}};
  rec.figure = {{"plans", json::array()}, {"tree", nullptr}, {"tube_checked", false}};
  c.progress_done += budget.plans;
  if (c.progress) c.progress->Update(c.progress_done);
  return rec;
}

// The constants the executions' controller uses.
TubeConstants ExecutionTube(const Context& c) {
  // Without a certificate the controller still needs its rate; the other constants only size
  // a tube, which is then not reported (see the header).
  TubeConstants tube;
  if (c.admitted) {
    tube = c.admitted->tube;
  } else {
    tube.lambda = c.model->lambda;
    tube.lambda_min_m = 1.0;
  }
  return tube;
}

// PlanRrt from the start and goal `seed` resolves, with the scenario's planner options and the
// experiment's budget overrides.
planner::PlanResult PlanWithSeed(const Context& c, const PlannerSetup& p, std::uint64_t seed) {
  const ExperimentOptions& o = *c.options;
  planner::PlannerOptions po;
  po.kind = p.kind;
  po = planner::PlannerOptionsFromJson(c.scenario->planner_options, c.scenario_path, po);
  if (o.max_iterations > 0) po.max_iterations = o.max_iterations;
  if (o.max_wall_time_s > 0) po.max_wall_time_s = o.max_wall_time_s;
  po.keep_tree = true;
  const planner::StartGoal sg = planner::ResolveStartGoal(*c.scenario, seed);
  planner::PlanProblem problem;
  problem.model = c.model;
  problem.domain = &p.domain;
  if (!p.naive) {
    problem.tube = c.admitted->tube;
    problem.certificate = c.admitted->certificate;
  }
  problem.scenario = c.scenario;
  problem.start = sg.start;
  problem.goal = sg.goal;
  problem.input_lower = c.u_lower;
  problem.input_upper = c.u_upper;
  problem.seed = seed;
  problem.model_sha256 = c.model->manifest_sha256;
  Rng rng(seed);
  return planner::PlanRrt(problem, po, rng);
}

// The tree's figure: edges spread over its nodes (figure_tree_edges), in workspace positions.
json TreeFigure(const Context& c, const planner::PlanTree& t, int plan_index) {
  const std::vector<Eigen::Index> idx =
      Spread(static_cast<Eigen::Index>(t.parent.size()) - 1, c.options->figure_tree_edges);
  json segments = json::array();
  for (Eigen::Index k : idx) {
    const Eigen::Index node = k + 1;
    const int parent = t.parent[static_cast<std::size_t>(node)];
    if (parent < 0) continue;
    json seg = Vec(c.scenario->workspace.Position(t.states.row(parent).transpose()));
    for (const auto& v : Vec(c.scenario->workspace.Position(t.states.row(node).transpose())))
      seg.push_back(v);
    segments.push_back(seg);
  }
  return {{"plan_index", plan_index},
          {"nodes", static_cast<int>(t.parent.size())},
          {"segments", segments}};
}

// The independent check of the plan, counted in the tally and the record; returns the plan's
// "check" entry.
json CheckIndependently(const Context& c, const planner::Plan& plan, PlannerTally& tally,
                        PlannerRecord& rec) {
  planner::CheckInputs ci;
  ci.model = c.model;
  ci.scenario = c.scenario;
  ci.input_lower = c.u_lower;
  ci.input_upper = c.u_upper;
  if (c.admitted) ci.UseCertificate(*c.admitted);
  const planner::CheckReport check = planner::CheckPlan(plan, ci, planner::CheckOptions());
  json failed = json::array();
  for (const auto& f : check.failures) {
    ++tally.check_failures[f.check];
    failed.push_back(f.check);
  }
  rec.checks_passed += check.passed();
  return {{"passed", check.passed()}, {"tube_checked", check.tube_checked}, {"failed", failed}};
}

// What the plan is executed against on the true system.
execute::ExecuteProblem MakeExecuteProblem(const Context& c, const PlannerSetup& p,
                                           const planner::Plan& plan) {
  execute::ExecuteProblem ep;
  ep.plan = &plan;
  ep.model = c.model;
  ep.system = c.system;
  ep.domain = &p.domain;
  ep.tube = p.tube;
  ep.eta0 = plan.tube ? plan.eta0
                      : InitialEta(c.scenario->eta0, p.tube);  // the box for a stationary tube
  ep.workspace = &c.scenario->workspace;
  return ep;
}

// The experiment's execution options, with the planner's runs and the plan's execution seed.
execute::ExecuteOptions MakeExecuteOptions(const Context& c, const PlannerSetup& p,
                                           std::uint64_t exec_seed) {
  execute::ExecuteOptions eo = c.options->execute;
  eo.runs = p.budget.runs;
  eo.seed = exec_seed;
  eo.allow_outside_domain = p.naive;
  return eo;
}

// The plan's figure (subsampled positions, tube radius, goal); with a tube, also records the
// certified position tube in the plan's entry.
json PlanFigure(const Context& c, const planner::Plan& plan, int i, std::uint64_t seed,
                json& entry) {
  json fig_plan = {{"index", i}, {"seed", Seed(seed)}};
  const std::vector<Eigen::Index> idx = Spread(plan.num_points(), c.options->figure_points);
  fig_plan["positions"] = Positions(c.scenario->workspace, plan.x_star, idx);
  if (plan.tube) {
    std::vector<double> radius;
    for (double e : plan.eta) radius.push_back(PositionRadius(e, *plan.tube));
    fig_plan["tube_radius"] = Pick(radius, idx);
    // The certified position tube: its projection on the workspace positions (the ball
    // eta / sqrt(lambda_min_M) for the min-norm controller), largest and at the end.
    const double eta_max = *std::max_element(plan.eta.begin(), plan.eta.end());
    entry["position_tube_m"] = {{"max", *std::max_element(radius.begin(), radius.end())},
                                {"final", radius.back()}};
    // Per position axis, the tube's half-width at its largest eta (StateHalfWidth: the
    // projection on that state, or the ball).
    json axes = json::array();
    for (int k : c.scenario->workspace.position_indices)
      axes.push_back(StateHalfWidth(eta_max, *plan.tube, k));
    entry["position_tube_m"]["axis_max"] = axes;
  } else {
    fig_plan["tube_radius"] = nullptr;
  }
  fig_plan["goal"] = {
      {"indices", plan.goal.indices}, {"center", Vec(plan.goal.center)}, {"mu", plan.goal.mu}};
  return fig_plan;
}

// Counts one execution in the tally and the record, and adds it to the plan's runs.
void TallyRun(const Context& c, const PlannerSetup& p, const planner::Plan& plan,
              const execute::RunResult& run, PlanRuns& runs, PlannerTally& tally,
              PlannerRecord& rec) {
  ++rec.executions;
  tally.tracking.push_back(run.tracking_error.mean);
  tally.tracking_instant_worst.push_back(run.tracking_error.worst);
  tally.goal_errors.push_back(run.goal_error);
  tally.goals_reached += run.goal_reached;
  rec.goals_missed += !run.goal_reached;
  tally.goals_within_mu += run.goal_error <= plan.goal.mu;
  runs.goal_errors.push_back(FiniteOrNull(run.goal_error));
  runs.tracking_errors.push_back(FiniteOrNull(run.tracking_error.mean));
  const execute::EventCounts& e = run.events;
  rec.tube_violations +=
      (e.tube_violations + e.euclidean_violations + e.non_finite + e.projection_violations) > 0;
  rec.collisions += e.collisions > 0;
  rec.domain_exits += (e.domain_x_exits + e.domain_u_exits) > 0;
  const execute::RunTrajectory& tr = run.trajectory;
  const std::vector<Eigen::Index> idx =
      Spread(static_cast<Eigen::Index>(tr.t_s.size()), c.options->figure_points);
  std::vector<double> err;
  for (Eigen::Index k = 0; k < tr.x.rows(); ++k)
    err.push_back((tr.x.row(k) - tr.x_star.row(k)).norm());
  json fr = {{"run", run.run},
             {"t_s", Pick(tr.t_s, idx)},
             {"positions", Positions(c.scenario->workspace, tr.x, idx)},
             {"tracking_error", Pick(err, idx)}};
  if (p.tube_checked) {
    fr["distance"] = Pick(tr.distance, idx);
    fr["eta"] = Pick(tr.eta, idx);
  }
  runs.figure.push_back(fr);
}

// Executes the plan on the true system and tallies its runs; a plan the execution refuses
// (CheckRefused) is counted as refused, with its reason.
PlanRuns ExecuteAndTally(const Context& c, const PlannerSetup& p, const planner::Plan& plan,
                         const execute::ExecuteProblem& ep, const execute::ExecuteOptions& eo,
                         json& entry, PlannerTally& tally, PlannerRecord& rec) {
  PlanRuns runs;
  try {
    const execute::ExecutionSummary es = execute::ExecutePlan(ep, eo);
    entry["execution_status"] = execute::ExecuteStatusName(es.status);
    entry["nominal_inside_domain"] = es.nominal_inside_domain;
    tally.steps += es.events;
    for (const execute::RunResult& run : es.runs) TallyRun(c, p, plan, run, runs, tally, rec);
  } catch (const CheckRefused& e) {
    ++rec.execution_refusals;
    tally.refusal_reasons.push_back(e.what());
    entry["execution_status"] = "refused";
    entry["execution_reason"] = e.what();
  }
  return runs;
}

// Plan i of the planner: plans it and, when one is found, writes, checks and executes it; adds
// its entry (and figure) to the tally.
void PlanCheckAndExecute(const Context& c, const PlannerSetup& p, int i, PlannerTally& tally,
                         PlannerRecord& rec) {
  const ExperimentOptions& o = *c.options;
  const std::uint64_t seed = StreamSeed(o.seed, kPlanStream, static_cast<std::uint64_t>(i));
  const std::uint64_t exec_seed =
      StreamSeed(o.seed, kExecuteStream + static_cast<std::uint64_t>(p.kind_index),
                 static_cast<std::uint64_t>(i));
  const planner::PlanResult r = PlanWithSeed(c, p, seed);
  tally.plan_times.push_back(r.summary.wall_time_s);
  ++tally.status_counts[planner::PlanStatusName(r.summary.status)];
  json entry = {{"index", i},
                {"seed", Seed(seed)},
                {"status", planner::PlanStatusName(r.summary.status)},
                {"reason", r.summary.reason},
                {"iterations", r.summary.iterations},
                {"tree_nodes", r.summary.tree_nodes},
                {"plan_time_s", r.summary.wall_time_s}};
  if (r.tree && tally.tree_figure.is_null() && !c.scenario->regions.empty()) {
    // One tree per planner, for scenarios with regions to see it against (the jackal's patch).
    tally.tree_figure = TreeFigure(c, *r.tree, i);
  }
  for (std::size_t g = 0; g < c.scenario->regions.size(); ++g) {
    if (r.tree)
      tally.region_tree[g].push_back(
          planner::FractionInRegion(c.scenario->workspace, c.scenario->regions[g], r.tree->states));
  }
  if (r.summary.status != planner::PlanStatus::kSolved) {
    if (tally.first_failure.empty()) tally.first_failure = r.summary.reason;
    tally.plans.push_back(entry);
    return;
  }
  ++rec.plans_found;
  planner::Plan plan = *r.plan;
  plan.tree.reset();
  const std::string plan_file =
      std::string(planner::PlannerKindName(p.kind)) + "-" + std::to_string(i) + ".json";
  planner::WritePlan(c.plans_dir + "/" + plan_file, plan);
  entry["file"] = "plans/" + plan_file;
  entry["duration_s"] = plan.t_s.back();
  for (std::size_t g = 0; g < c.scenario->regions.size(); ++g) {
    tally.region_path[g].push_back(
        planner::PathFractionInRegion(c.scenario->workspace, c.scenario->regions[g], plan.x_star));
  }

  // The independent check, with the certificate's constants when there is one.
  entry["check"] = CheckIndependently(c, plan, tally, rec);

  // Executions on the true system.
  const execute::ExecuteProblem ep = MakeExecuteProblem(c, p, plan);
  const execute::ExecuteOptions eo = MakeExecuteOptions(c, p, exec_seed);
  entry["execution_seed"] = Seed(exec_seed);
  json fig_plan = PlanFigure(c, plan, i, seed, entry);
  const PlanRuns runs = ExecuteAndTally(c, p, plan, ep, eo, entry, tally, rec);
  entry["goal_errors"] = runs.goal_errors;
  entry["tracking_errors"] = runs.tracking_errors;
  fig_plan["executions"] = runs.figure;
  tally.figure_plans.push_back(fig_plan);
  tally.plans.push_back(entry);
}

// The planner's results member: counts and statistics over its plans and executions, and every
// plan's entry.
json PlannerResults(const Context& c, const PlannerSetup& p, const PlannerTally& tally,
                    const PlannerRecord& rec) {
  const PlannerBudget& budget = p.budget;
  const bool tube_checked = p.tube_checked;
  const execute::EventCounts& steps = tally.steps;
  json regions = json::array();
  for (std::size_t g = 0; g < c.scenario->regions.size(); ++g) {
    regions.push_back({{"name", c.scenario->regions[g].name},
                       {"plan_length_fraction", Stats(tally.region_path[g])},
                       {"tree_node_fraction", Stats(tally.region_tree[g])}});
  }
  json checks = json::object();
  for (const auto& [name, n] : tally.check_failures) checks[name] = n;
  json statuses = json::object();
  for (const auto& [name, n] : tally.status_counts) statuses[name] = n;
  json plan_time = Stats(tally.plan_times);
  plan_time["median"] = FiniteOrNull(Median(tally.plan_times));
  json results = {
      {"plans_requested", budget.plans},
      {"plans_found", rec.plans_found},
      {"runs_per_plan", budget.runs},
      {"executions", rec.executions},
      {"tube_checked", tube_checked},
      {"tube_violations", tube_checked ? json(rec.tube_violations) : json(nullptr)},
      {"collisions", rec.collisions},
      {"domain_exits", rec.domain_exits},
      {"goals_reached", tube_checked ? json(tally.goals_reached) : json(nullptr)},
      {"goals_within_mu", tally.goals_within_mu},
      {"tracking_error", Stats(tally.tracking)},
      {"tracking_error_instant_worst", Stats(tally.tracking_instant_worst)},
      {"goal_error", Stats(tally.goal_errors)},
      {"plan_time_s", plan_time},
      {"found_within_budget_fraction", static_cast<double>(rec.plans_found) / budget.plans},
      {"plan_status", statuses},
      {"plan_check",
       {{"checked", rec.plans_found}, {"passed", rec.checks_passed}, {"failures", checks}}},
      {"execution_refusals", rec.execution_refusals},
      {"event_steps",
       {{"tube_violations", tube_checked ? json(steps.tube_violations) : json(nullptr)},
        {"euclidean_violations", tube_checked ? json(steps.euclidean_violations) : json(nullptr)},
        {"collisions", steps.collisions},
        {"domain_x_exits", steps.domain_x_exits},
        {"domain_u_exits", steps.domain_u_exits},
        {"non_finite", steps.non_finite},
        {"geodesic_fallbacks", steps.geodesic_fallbacks},
        {"infeasible_feedback", steps.infeasible_feedback},
        {"delta_u_exceeded", tube_checked ? json(steps.delta_u_exceeded) : json(nullptr)},
        {"projection_violations",
         tube_checked ? json(steps.projection_violations) : json(nullptr)}}},
      {"regions", regions},
      {"reason", rec.plans_found == budget.plans
                     ? ""
                     : NotFoundReason(tally.status_counts, budget.plans - rec.plans_found,
                                      budget.plans, tally.first_failure)},
      {"plans", tally.plans}};
  if (!tube_checked) {
    results["tube_note"] =
        "no certificate: executions ran with the bundle's lambda and no certified tube, so tube "
        "violations are not reported";
  }
  if (!tally.refusal_reasons.empty()) results["execution_refusal_reasons"] = tally.refusal_reasons;
  return results;
}

PlannerRecord RunPlanner(Context& c, PlannerKind kind, int kind_index,
                         const PlannerBudget& budget) {
  const bool naive = kind == PlannerKind::kNaive;
  const bool tube_checked = c.admitted.has_value();
  if (!naive && !c.admitted) return RefusedPlannerRecord(c, budget);

  const TrustedDomain& domain = c.admitted ? c.admitted->domain : *c.bundle_domain;
  const PlannerSetup setup{kind, kind_index, budget, naive, tube_checked, domain, ExecutionTube(c)};
  PlannerRecord rec;
  PlannerTally tally;
  tally.region_path.resize(c.scenario->regions.size());
  tally.region_tree.resize(c.scenario->regions.size());
  for (int i = 0; i < budget.plans; ++i) {
    PlanCheckAndExecute(c, setup, i, tally, rec);
    c.progress_done += 1;
    if (c.progress) c.progress->Update(c.progress_done);
  }
  rec.results = PlannerResults(c, setup, tally, rec);
  rec.figure = {
      {"plans", tally.figure_plans}, {"tree", tally.tree_figure}, {"tube_checked", tube_checked}};
  return rec;
}

void WriteJson(const std::string& path, const json& j) { WriteFileAtomic(path, j.dump(1) + "\n"); }

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Throws InputError for invalid options, or inputs without a true system or an output folder.
void CheckOptionsAndInputs(const ExperimentInputs& in, const ExperimentOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "experiment options");
  if (in.system == nullptr) throw InputError("no true system given", "experiment inputs");
  if (in.out_dir.empty()) throw InputError("no output folder given", "--out");
}

// Creates the output folder, empty of an earlier run's outputs, with its plans folder.
void PrepareOutputFolder(const ExperimentInputs& in) {
  // The output folder may not be inside the bundle (the certificate's subjects are every file
  // of the bundle folder), and an unwritable one fails before any work.
  {
    const auto dir = fs::weakly_canonical(fs::absolute(in.model_dir));
    const auto target = fs::weakly_canonical(fs::absolute(in.out_dir));
    const auto mismatch = std::mismatch(dir.begin(), dir.end(), target.begin(), target.end());
    if (mismatch.first == dir.end())
      throw InputError("the output folder may not be inside the bundle", in.out_dir);
  }
  {
    std::error_code ec;
    fs::create_directories(in.out_dir, ec);
    if (ec || !fs::is_directory(in.out_dir)) {
      throw InputError("cannot create the output folder (" +
                           (ec ? ec.message() : std::string("not a folder")) + ")",
                       in.out_dir);
    }
    CheckWritablePath(in.out_dir + "/results.json");
    // An earlier run's outputs go first: none may sit beside this run's data and key.
    for (const char* f : {"results.json", "figures.json", "report.html", "certificate.json",
                          "certification_report.html"}) {
      fs::remove(in.out_dir + "/" + f, ec);
    }
    fs::remove_all(in.out_dir + "/plans", ec);
    fs::create_directories(in.out_dir + "/plans", ec);
    if (ec)
      throw InputError("cannot create the plans folder (" + ec.message() + ")",
                       in.out_dir + "/plans");
  }
}

// Throws InputError unless the bundle is for the true system.
void CheckBundleSystem(const ModelBundle& model, const ExperimentInputs& in) {
  if (model.system != in.system->name()) {
    throw InputError("the bundle is for system '" + model.system + "', the true system is '" +
                         in.system->name() + "'",
                     in.model_dir + "/model.json: field 'system'");
  }
}

// Throws InputError unless the scenario is for the bundle's system.
void CheckScenarioSystem(const planner::Scenario& scenario, const ModelBundle& model,
                         const std::string& scenario_path) {
  if (scenario.system != model.system) {
    throw InputError("the scenario is for system '" + scenario.system + "', the model for '" +
                         model.system + "'",
                     scenario_path + ": field 'system'");
  }
}

// The validation data's file.
struct ValidationFile {
  std::uint64_t seed = 0;
  std::string path, sha256;
  double seconds = 0.0;  // since the experiment started, when it was read back and digested
};

// Writes o.validation_rows fresh i.i.d. uniform rows of the true system to `path` (with its
// manifest), showing the progress.
void WriteValidationData(const TrueSystem& system, const ExperimentOptions& o, std::uint64_t seed,
                         const std::string& path) {
  GenerateOptions g;
  g.system = system.name();
  g.num_samples = o.validation_rows;
  g.seed = seed;
  g.mode = SampleMode::kUniform;
  g.terrain = o.terrain;
  Progress progress("validation data", o.validation_rows, o.progress);
  WriteDataset(GenerateDataset(system, g, [&](std::int64_t rows) { progress.Update(rows); }), path);
  progress.Finish();
}

// What certification left: its options and summary, the fresh key, and the certificate.
struct Certification {
  CertifyOptions options;  // the experiment's, with the certification seed
  CertifySummary summary;
  double seconds = 0.0;
  bool certified = false;
  std::int64_t now = 0;  // the certificate's issue time, and the gate's "now"
  certificates::PublicKey public_key;
  std::string certificate_path;
  std::string certificate_sha, certificate_id;  // "" when refused
};

// "certification refused (<each reason>; ...)".
std::string RefusalReason(const CertifySummary& cs) {
  std::string reasons;
  for (const auto& r : cs.reasons) reasons += (reasons.empty() ? "" : "; ") + r;
  return "certification refused (" + reasons + ")";
}

// Signs the certificate of the certified summary with the fresh key and writes it to
// cert.certificate_path; sets its digest and id.
void SignAndWriteCertificate(const std::string& model_dir, const ExperimentOptions& o,
                             const ModelBundle& model, const TrustedDomain& bundle_domain,
                             const std::string& validation_sha,
                             const certificates::SecretKey& secret_key, Certification& cert) {
  const std::vector<certificates::Subject> subjects = BundleSubjects(model, model_dir);
  CertificateIssueOptions io;
  io.validation_name = "validation.csv";
  io.validation_sha256 = validation_sha;
  io.issued_at_unix_s = cert.now;
  io.valid_days = o.valid_days;
  io.seed = cert.options.seed;
  io.tool_version = std::string("safed ") + SAFED_VERSION;
  const certificates::Certificate certificate =
      CertificateFromSummary(model, bundle_domain, cert.summary, subjects, io, secret_key);
  const std::string bytes = certificates::SignCertificate(certificate, subjects, secret_key);
  WriteFileAtomic(cert.certificate_path, bytes);
  cert.certificate_sha = Sha256Hex(bytes);
  cert.certificate_id = certificate.certificate_id;
}

// A fresh key (OUT/auditor.key, OUT/auditor.pub), certification, and the certificate only when
// certified: signed, written and admitted through the gate into ctx.admitted; when refused,
// ctx.refusal says why.
Certification CertifyAndIssue(const ExperimentInputs& in, const ExperimentOptions& o,
                              const ModelBundle& model, const TrustedDomain& bundle_domain,
                              const Dataset& validation, const std::string& validation_sha,
                              Context& ctx) {
  const std::string& out = in.out_dir;
  const std::string key_prefix = out + "/auditor";
  fs::remove(key_prefix + ".key");
  fs::remove(key_prefix + ".pub");
  Certification cert;
  cert.public_key = certificates::GenerateKeyFiles(key_prefix);
  const certificates::SecretKey secret_key = certificates::LoadSecretKey(key_prefix + ".key");
  cert.options = o.certify;
  cert.options.seed = StreamSeed(o.seed, kCertifyStream, 0);
  if (o.progress)
    std::fprintf(stderr, "certifying %s (seed %llu)...\n", model.dir.c_str(),
                 static_cast<unsigned long long>(cert.options.seed));
  const auto t_certify = std::chrono::steady_clock::now();
  cert.summary = Certify(model, bundle_domain, validation, cert.options);
  cert.seconds = Seconds(t_certify);
  cert.certified = cert.summary.status == CertifyStatus::kCertified;
  cert.now =
      o.issued_at_unix_s > 0 ? o.issued_at_unix_s : static_cast<std::int64_t>(std::time(nullptr));
  cert.certificate_path = out + "/certificate.json";
  fs::remove(cert.certificate_path);  // never leave an earlier run's certificate beside new results
  if (cert.certified) {
    SignAndWriteCertificate(in.model_dir, o, model, bundle_domain, validation_sha, secret_key,
                            cert);
    // Through the gate, as every planner admits a certificate.
    ctx.admitted.emplace(planner::AdmitCertificate(model, ReadFileBytes(cert.certificate_path),
                                                   cert.certificate_path, {cert.public_key},
                                                   cert.now, 0.0));
  } else {
    ctx.refusal = RefusalReason(cert.summary);
  }
  return cert;
}

// OUT/certification_report.html, in both outcomes.
void WriteCertificationReport(const std::string& out, const ModelBundle& model,
                              const ValidationFile& validation, const Certification& cert) {
  const nlohmann::json cert_provenance = {
      {"system", model.system},
      {"model_dir", model.dir},
      {"model_sha256", model.manifest_sha256},
      {"files", model.file_sha256},
      {"validation", {{"path", validation.path}, {"sha256", validation.sha256}}},
      {"seed", std::to_string(cert.options.seed)},
      {"confidence", cert.options.confidence},
      {"tool_version", std::string("safed ") + SAFED_VERSION},
      {"certificate_sha256", cert.certified ? json(cert.certificate_sha) : json("none (refused)")}};
  WriteFileAtomic(
      out + "/certification_report.html",
      reports::RenderCertificationReport(CertifySummaryToJson(cert.summary), cert_provenance));
}

// Fills the planners' context: the inputs, U (the scenario's, else the true system's) and,
// without a certificate, the bundle's D for the naive planner.
void SetUpPlanning(const ExperimentInputs& in, const ExperimentOptions& o, const ModelBundle& model,
                   const planner::Scenario& scenario, bool certified, Context& ctx) {
  ctx.options = &o;
  ctx.model = &model;
  ctx.scenario = &scenario;
  ctx.system = in.system;
  ctx.scenario_path = in.scenario_path;
  ctx.plans_dir = in.out_dir + "/plans";
  if (scenario.input_set) {
    std::tie(ctx.u_lower, ctx.u_upper) = *scenario.input_set;
  } else {
    const Box u = in.system->input_set();
    ctx.u_lower = u.lower;
    ctx.u_upper = u.upper;
  }
  if (!certified) ctx.bundle_domain.emplace(planner::BundleDomain(model));
}

// Every planner's results and figure, SAFED's record (for the invariants), and the time taken.
struct PlanningResults {
  json planners = json::object(), figure_planners = json::object();
  PlannerRecord safed_record;
  double seconds = 0.0;
};

// Plans and executes with safed, unsafe and naive in turn, showing the progress.
PlanningResults PlanWithEveryPlanner(Context& ctx) {
  const ExperimentOptions& o = *ctx.options;
  const PlannerBudget budgets[] = {o.safed, o.unsafe, o.naive};
  Progress progress("planning and executing", o.safed.plans + o.unsafe.plans + o.naive.plans,
                    o.progress);
  ctx.progress = &progress;
  PlanningResults planning;
  const auto t_plan = std::chrono::steady_clock::now();
  for (int k = 0; k < 3; ++k) {
    PlannerRecord rec = RunPlanner(ctx, kKinds[k], k, budgets[k]);
    planning.planners[planner::PlannerKindName(kKinds[k])] = rec.results;
    planning.figure_planners[planner::PlannerKindName(kKinds[k])] = rec.figure;
    if (k == 0) planning.safed_record = rec;
  }
  progress.Finish();
  planning.seconds = Seconds(t_plan);
  ctx.progress = nullptr;  // `progress` ends here
  return planning;
}

// The invariants' results member, and whether they all hold.
struct Invariants {
  json checks;
  bool all_hold = true;
  bool vacuous = false;  // no SAFED execution: nothing was shown
};

// The invariants of the guarantee, on the SAFED executions (vacuous without any).
Invariants CheckInvariants(const PlannerRecord& safed_record) {
  json inv = {{"safed_executions", safed_record.executions},
              {"safed_zero_tube_violations", safed_record.tube_violations == 0},
              {"safed_zero_collisions", safed_record.collisions == 0},
              {"safed_zero_domain_exits", safed_record.domain_exits == 0},
              {"safed_goal_error_within_eta_plus_mu", safed_record.goals_missed == 0},
              {"safed_plans_pass_check", safed_record.checks_passed == safed_record.plans_found},
              {"safed_no_execution_refused", safed_record.execution_refusals == 0}};
  bool all_hold = true;
  for (auto it = inv.begin(); it != inv.end(); ++it) {
    if (it.value().is_boolean()) all_hold = all_hold && it.value().get<bool>();
  }
  // Without a SAFED execution nothing was shown: all_hold is null, not true.
  const bool vacuous = safed_record.executions == 0;
  inv["all_hold"] = vacuous ? json(nullptr) : json(all_hold);
  inv["vacuous"] = vacuous;
  inv["note"] =
      "goal error within eta + mu: ||x(T)[goal] - goal|| <= mu + eta(T) / sqrt(lambda_min_M) per "
      "execution; tube violations: sqrt(E) > eta or ||x - x*|| > eta / sqrt(lambda_min_M) at a "
      "control step";
  return {inv, all_hold, vacuous};
}

// The experiment's status and its reason.
ExperimentSummary Verdict(bool certified, const std::string& refusal, const Invariants& inv,
                          const PlannerRecord& safed_record) {
  ExperimentSummary summary;
  if (!certified) {
    summary.status = ExperimentStatus::kRefused;
    summary.reason = refusal;
  } else if (!inv.all_hold) {
    summary.status = ExperimentStatus::kInvariantViolated;
    std::string failed;
    for (auto it = inv.checks.begin(); it != inv.checks.end(); ++it) {
      if (it.value().is_boolean() && !it.value().get<bool>() && it.key() != "all_hold" &&
          it.key() != "vacuous") {
        failed += (failed.empty() ? "" : ", ") + it.key();
      }
    }
    summary.reason = "does not hold: " + failed;
  } else if (inv.vacuous) {
    summary.status = ExperimentStatus::kNoSafedExecution;
    summary.reason = "certified, but SAFED RRT found no plan: nothing to show the invariants on; " +
                     safed_record.results.value("reason", std::string());
  } else {
    summary.status = ExperimentStatus::kInvariantsHold;
  }
  return summary;
}

// The seeds of every step and of every plan and execution, with how they derive.
json SeedsJson(const ExperimentOptions& o, std::uint64_t validation_seed,
               std::uint64_t certify_seed) {
  const PlannerBudget budgets[] = {o.safed, o.unsafe, o.naive};
  json seeds = {{"experiment", Seed(o.seed)},
                {"validation", Seed(validation_seed)},
                {"certify", Seed(certify_seed)}};
  json plan_seeds = json::array(), exec_seeds = json::object();
  int most = std::max({o.safed.plans, o.unsafe.plans, o.naive.plans});
  for (int i = 0; i < most; ++i)
    plan_seeds.push_back(Seed(StreamSeed(o.seed, kPlanStream, static_cast<std::uint64_t>(i))));
  for (int k = 0; k < 3; ++k) {
    json s = json::array();
    for (int i = 0; i < budgets[k].plans; ++i) {
      s.push_back(Seed(StreamSeed(o.seed, kExecuteStream + static_cast<std::uint64_t>(k),
                                  static_cast<std::uint64_t>(i))));
    }
    exec_seeds[planner::PlannerKindName(kKinds[k])] = s;
  }
  seeds["plans"] = plan_seeds;
  seeds["executions"] = exec_seeds;
  seeds["derivation"] =
      "validation: StreamSeed(seed, 'valid', 0); certify: StreamSeed(seed, 'cert', 0); plan i "
      "(every "
      "planner): StreamSeed(seed, 'plan', i); executions of plan i of planner k (safed 0, unsafe "
      "1, "
      "naive 2): StreamSeed(seed, 'exec' + k, i), run r then StreamSeed(that, execute stream, r)";
  return seeds;
}

// results.json's "certification" member.
json CertificationJson(const ExperimentInputs& in, const ExperimentOptions& o,
                       const ValidationFile& validation, const Certification& cert) {
  const CertifySummary& cs = cert.summary;
  return {
      {"status", CertifyStatusName(cs.status)},
      {"reasons", cs.reasons},
      {"joint_confidence", FiniteOrNull(cs.joint_confidence)},
      {"confidence_per_constant", cert.options.confidence},
      {"orthogonality_residual", FiniteOrNull(cs.orthogonality_residual)},
      {"certificate", cert.certified ? json{{"file", "certificate.json"},
                                            {"sha256", cert.certificate_sha},
                                            {"id", cert.certificate_id},
                                            {"signer_keyid", cert.public_key.keyid},
                                            {"public_key", "auditor.pub"},
                                            {"issued_at", certificates::FormatRfc3339Utc(cert.now)},
                                            {"valid_days", o.valid_days}}
                                     : json(nullptr)},
      {"report", "certification_report.html"},
      {"validation",
       {{"file", "validation.csv"},
        {"sha256", validation.sha256},
        {"rows", cs.validation_rows},
        {"rows_in_domain", cs.validation_rows_in_domain},
        {"mode", "uniform"},
        {"terrain",
         in.system->has_terrain() ? json(JackalTerrainName(o.terrain)) : json(nullptr)}}}};
}

// What results.json holds: every step's outcome, the seeds, options, provenance and timing.
json ResultsJson(const ExperimentInputs& in, const ExperimentOptions& o, const ModelBundle& model,
                 const planner::Scenario& scenario, const ExperimentSummary& summary,
                 const ValidationFile& validation, const Certification& cert,
                 const PlanningResults& planning, const json& invariants,
                 std::chrono::steady_clock::time_point t_start) {
  const CertifySummary& cs = cert.summary;
  const CertifyOptions& co = cert.options;
  const LipschitzBaseline& lb = cs.lipschitz;
  return {{"format", kResultsFormat},
          {"system", model.system},
          {"status", ExperimentStatusName(summary.status)},
          {"reason", summary.reason},
          {"certified", cert.certified},
          {"certification", CertificationJson(in, o, validation, cert)},
          {"constants", ConstantsJson(cs, model.lambda)},
          {"lipschitz_baseline",
           {{"xi", FiniteOrNull(lb.xi)},
            {"finite", lb.finite},
            {"bound", FiniteOrNull(lb.bound)},
            {"reason", lb.reason}}},
          {"planners", planning.planners},
          {"invariants", invariants},
          {"seeds", SeedsJson(o, validation.seed, co.seed)},
          {"paper", in.paper},
          {"options",
           {{"validation_rows", o.validation_rows},
            {"budgets",
             {{"safed", {{"plans", o.safed.plans}, {"runs", o.safed.runs}}},
              {"unsafe", {{"plans", o.unsafe.plans}, {"runs", o.unsafe.runs}}},
              {"naive", {{"plans", o.naive.plans}, {"runs", o.naive.runs}}}}},
            {"max_iterations", o.max_iterations},
            {"max_wall_time_s", o.max_wall_time_s},
            {"sim_dt_s", o.execute.sim_dt_s},
            {"control_period_s", o.execute.control_period_s},
            {"noise_scale", o.execute.noise_scale},
            {"certify_threads", co.num_threads}}},
          {"provenance",
           {{"model_dir", in.model_dir},
            {"model_sha256", model.manifest_sha256},
            {"scenario",
             {{"file", in.scenario_path}, {"name", scenario.name}, {"sha256", scenario.sha256}}},
            {"true_system", in.system->name()},
            {"tool_version", std::string("safed ") + SAFED_VERSION}}},
          {"timing_s",
           {{"validation_data", validation.seconds},
            {"certify", cert.seconds},
            {"plan_and_execute", planning.seconds},
            {"total", Seconds(t_start)}}}};
}

}  // namespace

const char* ExperimentStatusName(ExperimentStatus status) {
  switch (status) {
    case ExperimentStatus::kInvariantsHold:
      return "invariants_hold";
    case ExperimentStatus::kInvariantViolated:
      return "invariant_violated";
    case ExperimentStatus::kRefused:
      return "certification_refused";
    case ExperimentStatus::kNoSafedExecution:
      return "no_safed_execution";
  }
  return "?";
}

bool ExperimentOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (validation_rows < 1)
    return fail("validation rows must be >= 1, got " + std::to_string(validation_rows));
  const std::pair<const char*, const PlannerBudget*> budgets[] = {
      {"safed", &safed}, {"unsafe", &unsafe}, {"naive", &naive}};
  for (const auto& [name, b] : budgets) {
    if (b->plans < 1)
      return fail(std::string(name) + " plans must be >= 1, got " + std::to_string(b->plans));
    if (b->runs < 1)
      return fail(std::string(name) + " runs must be >= 1, got " + std::to_string(b->runs));
  }
  if (valid_days < 1 || valid_days > 36500)
    return fail("valid days must be in [1, 36500], got " + std::to_string(valid_days));
  if (issued_at_unix_s < 0)
    return fail("issued_at must be >= 0, got " + std::to_string(issued_at_unix_s));
  if (max_iterations < 0)
    return fail("max iterations must be >= 0, got " + std::to_string(max_iterations));
  if (!(max_wall_time_s >= 0) || !std::isfinite(max_wall_time_s)) {
    return fail("max wall time must be finite and >= 0, got " + std::to_string(max_wall_time_s));
  }
  if (figure_points < 2)
    return fail("figure points must be >= 2, got " + std::to_string(figure_points));
  if (figure_time_series < 0)
    return fail("figure time series must be >= 0, got " + std::to_string(figure_time_series));
  if (figure_tree_edges < 0)
    return fail("figure tree edges must be >= 0, got " + std::to_string(figure_tree_edges));
  std::string sub;
  if (!certify.IsValid(&sub)) return fail("certification: " + sub);
  if (!execute.IsValid(&sub)) return fail("execution: " + sub);
  return true;
}

std::string ExperimentSummary::BriefReport() const {
  std::string s = std::string("experiment: ") + ExperimentStatusName(status) +
                  (reason.empty() ? "" : " (" + reason + ")") + "\n";
  if (results.contains("planners")) {
    for (const char* name : {"safed", "unsafe", "naive"}) {
      const json& p = results["planners"][name];
      auto g3 = [](double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.3g", v);
        return std::string(buf);
      };
      auto stat = [&](const json& j) {
        return j["mean"].is_number()
                   ? g3(j["mean"].get<double>()) + " +- " + g3(j["std"].get<double>()) + " (" +
                         g3(j["worst"].get<double>()) + ")"
                   : std::string("-");
      };
      s +=
          std::string("  ") + name + ": " + std::to_string(p["plans_found"].get<int>()) + "/" +
          std::to_string(p["plans_requested"].get<int>()) + " plans, " +
          std::to_string(p["executions"].get<int>()) + " executions, tube violations " +
          (p["tube_violations"].is_null() ? "-" : std::to_string(p["tube_violations"].get<int>())) +
          ", collisions " + std::to_string(p["collisions"].get<int>()) + ", domain exits " +
          std::to_string(p["domain_exits"].get<int>()) + "; tracking " + stat(p["tracking_error"]) +
          ", goal " + stat(p["goal_error"]) + "\n";
    }
  }
  s += "wrote " + results_path + ", " + report_path +
       (certificate_path.empty() ? "" : ", " + certificate_path) + "\n";
  return s;
}

ExperimentSummary RunExperiment(const ExperimentInputs& in, const ExperimentOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  CheckOptionsAndInputs(in, o);
  PrepareOutputFolder(in);
  const std::string out = in.out_dir;
  const ModelBundle model = LoadModelBundle(in.model_dir);
  CheckBundleSystem(model, in);
  const planner::Scenario scenario = planner::ReadScenario(in.scenario_path, model.nx, model.nu);
  CheckScenarioSystem(scenario, model, in.scenario_path);
  const TrustedDomain bundle_domain = DomainOfBundle(model);

  // 1. Fresh validation data, i.i.d. uniform (the jackal on its mixed floor: the system given).
  ValidationFile validation_file;
  validation_file.seed = StreamSeed(o.seed, kValidationStream, 0);
  validation_file.path = out + "/validation.csv";
  WriteValidationData(*in.system, o, validation_file.seed, validation_file.path);
  const Dataset validation = ReadDataset(validation_file.path, in.system->description());
  validation_file.sha256 = Sha256HexOfFile(validation_file.path);
  validation_file.seconds = Seconds(t_start);

  // 2. A fresh key, certification, the report; the certificate only when certified.
  Context ctx;
  const Certification cert =
      CertifyAndIssue(in, o, model, bundle_domain, validation, validation_file.sha256, ctx);
  WriteCertificationReport(out, model, validation_file, cert);

  // 3. Plans and executions.
  SetUpPlanning(in, o, model, scenario, cert.certified, ctx);
  const PlanningResults planning = PlanWithEveryPlanner(ctx);
  const Invariants inv = CheckInvariants(planning.safed_record);
  ExperimentSummary summary = Verdict(cert.certified, ctx.refusal, inv, planning.safed_record);

  // 4. results.json, figures.json, report.html.
  const json results = ResultsJson(in, o, model, scenario, summary, validation_file, cert, planning,
                                   inv.checks, t_start);
  const json figures = {{"format", "safed-experiment-figures/1"},
                        {"system", model.system},
                        {"workspace", WorkspaceJson(scenario, *in.system)},
                        {"figure_time_series", o.figure_time_series},
                        {"planners", planning.figure_planners}};
  summary.results = results;
  summary.results_path = out + "/results.json";
  summary.report_path = out + "/report.html";
  summary.certificate_path = cert.certified ? cert.certificate_path : "";
  WriteJson(out + "/figures.json", figures);
  WriteJson(summary.results_path, results);
  WriteFileAtomic(summary.report_path, reports::RenderExperimentReport(results, figures));
  return summary;
}

json PaperResults(const std::string& system) {
  auto stat = [](double mean, double sd, double worst) {
    return json{{"mean", mean}, {"std", sd}, {"worst", worst}};
  };
  const char* source =
      "paper result tables (docs/systems.md): tracking error ||x* - x||_2, mean +- std (worst)";
  if (system == "quad10d") {
    return {{"source", source},
            {"plans", 20},
            {"runs", 5},
            {"safed",
             {{"tracking_error", stat(0.021, 0.009, 0.052)},
              {"goal_error", stat(0.038, 0.025, 0.117)}}},
            {"naive",
             {{"tracking_error", stat(5.47e3, 2.88e4, 2.48e5)},
              {"goal_error", stat(7.24e3, 3.52e4, 3.95e5)}}}};
  }
  if (system == "crazyflie") {
    return {{"source", source},
            {"plans", 20},
            {"runs", 3},
            {"safed",
             {{"tracking_error", stat(0.066, 0.012, 0.121)},
              {"goal_error", stat(0.107, 0.042, 0.203)}}},
            {"naive", {{"tracking_error", stat(0.198, 0.044, 0.294)}, {"goal_error", "aborted"}}}};
  }
  if (system == "jackal") {
    return {
        {"source", source},
        {"plans", 8},
        {"runs", 3},
        {"safed",
         {{"tracking_error", stat(0.193, 0.0529, 0.256)},
          {"goal_error", stat(0.187, 0.0556, 0.262)}}},
        {"naive",
         {{"tracking_error", stat(0.512, 0.450, 1.514)}, {"goal_error", stat(1.24, 1.06, 3.60)}}},
        {"unsafe",
         {{"note", "tracking like SAFED, but 40 % of executions hit a barrel; SAFED none"},
          {"collision_fraction", 0.4}}}};
  }
  return nullptr;
}

void PaperBudgets(const std::string& system, ExperimentOptions* o) {
  if (system == "quad10d") {
    o->safed = o->unsafe = o->naive = {20, 5};
  } else if (system == "crazyflie") {
    o->safed = o->unsafe = o->naive = {20, 3};
  } else if (system == "jackal") {
    o->safed = {8, 3};
    o->unsafe = o->naive = {5, 3};
  } else {
    throw InputError("no paper budget for system '" + system + "' (quad10d, crazyflie, jackal)",
                     "--system");
  }
}

std::int64_t PaperValidationRows(const std::string& system) {
  if (system == "quad10d") return 100000;
  if (system == "crazyflie") return 10800;
  if (system == "jackal") return 1100;
  throw InputError(
      "no paper validation size for system '" + system + "' (quad10d, crazyflie, jackal)",
      "--system");
}

void CertificationDefaults(const std::string& system, ExperimentOptions* o) {
  o->validation_rows = PaperValidationRows(system);
  o->certify.phi_num_batches = 50;
  if (system == "jackal") {
    o->validation_rows = 110000;
    o->certify.phi_num_batches = 250;
  }
}

}  // namespace safed::experiment
