// safed plan; safed plan check. Thin: parse, load the model, scenario and
// certificate, call the planner library (src/planner), print.
//
// Exit codes: 0 a plan (or a passed check); 2 bad usage or input; 3 the certificate gate
// refused, no plan was found within the budget, the start or goal is invalid, or a plan check
// failed (naming the check).
#include <cstdio>
#include <ctime>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "cli/audit.h"
#include "cli/commands.h"
#include "cli/gate_options.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "datasets/true_system.h"
#include "models/bundle.h"
#include "planner/admission.h"
#include "planner/check.h"
#include "planner/plan.h"
#include "planner/rrt.h"
#include "planner/scenario.h"

namespace safed::cli {
namespace {

using namespace safed::planner;  // NOLINT: the CLI is the planner's front end

struct Loaded {
  ModelBundle model;
  Scenario scenario;
  Eigen::VectorXd u_lower, u_upper;
  std::optional<AdmittedModel> admitted;
};

void AddCommonOptions(CLI::App* cmd, CommonArgs* a) {
  cmd->add_option("--scenario", a->scenario, "Scenario file (datasets/scenarios/*.json)");
  AddGateOptions(cmd, a);
}

// Loads the model, the scenario and (when given) admits the certificate.
Loaded Load(const CommonArgs& a, bool need_certificate, const char* why) {
  Require(a.scenario, "--scenario");
  Require(a.model, "--model");
  if (need_certificate && (a.cert.empty() || a.trust.empty())) {
    throw InputError(std::string(why) + ": give --cert CERT.json and --trust PREFIX.pub",
                     "command line");
  }
  if (!a.cert.empty() && a.trust.empty()) {
    throw InputError("--cert needs --trust PREFIX.pub", "command line");
  }
  Loaded l;
  l.model = LoadModelBundle(a.model);
  l.scenario = ReadScenario(a.scenario, l.model.nx, l.model.nu);
  if (l.scenario.system != l.model.system) {
    throw InputError("the scenario is for system '" + l.scenario.system + "', the model for '" +
                         l.model.system + "'",
                     a.scenario + ": field 'system'");
  }
  if (l.scenario.input_set) {
    std::tie(l.u_lower, l.u_upper) = *l.scenario.input_set;
  } else {
    l.u_lower = l.model.description.input_set.lower;
    l.u_upper = l.model.description.input_set.upper;
  }
  if (a.cert.empty() && !a.ledger.ledger.empty()) {
    throw InputError("--ledger needs --cert (the ledger is checked for a certificate's attempt)",
                     "command line");
  }
  if (!a.cert.empty()) {
    std::vector<certificates::PublicKey> keys;
    for (const auto& p : a.trust) keys.push_back(certificates::LoadPublicKey(p));
    const std::int64_t now = a.now.empty() ? static_cast<std::int64_t>(std::time(nullptr))
                                           : certificates::ParseRfc3339Utc(a.now, "--now");
    l.admitted = AdmitCertificate(l.model, ReadFileBytes(a.cert), a.cert, keys, now,
                                  a.min_confidence, LedgerPolicyOf(a.ledger));
  }
  return l;
}

double PathLength(const Workspace& w, const Eigen::MatrixXd& x) {
  double len = 0.0;
  for (Eigen::Index i = 0; i + 1 < x.rows(); ++i) {
    len += (w.Position(x.row(i + 1).transpose()) - w.Position(x.row(i).transpose())).norm();
  }
  return len;
}

struct Planned {
  Loaded l;
  PlannerKind kind;
  PlanResult r;
};

Planned MakePlan(const PlanArgs& args) {
  const PlannerKind kind = ParsePlannerKind(args.planner, "--planner");
  const bool naive = kind == PlannerKind::kNaive;
  if (!args.out.empty()) CheckWritablePath(args.out);
  if (naive) {
    std::fprintf(stderr,
                 "safed: warning: the naive planner uses no certificate, no tube and no trusted "
                 "domain: its plans carry no guarantee\n");
  }
  Loaded l = Load(args.common, !naive, "the safed and unsafe planners need a certificate");
  PlannerOptions defaults;
  defaults.kind = kind;
  PlannerOptions options =
      PlannerOptionsFromJson(l.scenario.planner_options, args.common.scenario, defaults);
  if (args.max_iterations > 0) options.max_iterations = args.max_iterations;
  if (args.no_tree) options.keep_tree = false;
  if (!args.network_kernel.empty()) {
    options.network_kernel = ParseNetworkKernel(args.network_kernel, "--network-kernel");
  }

  // D: the certified one, or for the naive planner (which only samples it) the bundle's.
  std::optional<TrustedDomain> bundle_domain;
  if (!l.admitted) bundle_domain.emplace(BundleDomain(l.model));
  const TrustedDomain& domain = l.admitted ? l.admitted->domain : *bundle_domain;
  const StartGoal sg = ResolveStartGoal(l.scenario, args.seed);
  PlanProblem problem;
  problem.model = &l.model;
  problem.domain = &domain;
  if (!naive) {
    problem.tube = l.admitted->tube;
    problem.certificate = l.admitted->certificate;
  }
  problem.scenario = &l.scenario;
  problem.start = sg.start;
  problem.goal = sg.goal;
  problem.input_lower = l.u_lower;
  problem.input_upper = l.u_upper;
  problem.seed = args.seed;
  problem.model_sha256 = l.model.manifest_sha256;
  Rng rng(args.seed);
  PlanResult r = PlanRrt(problem, options, rng);
  return {std::move(l), kind, std::move(r)};  // the planner is done with the pointers into l
}

void RunPlan(const PlanArgs& args) {
  const Planned p = MakePlan(args);
  const Loaded& l = p.l;
  const PlanResult& r = p.r;
  const PlannerKind kind = p.kind;
  std::printf("safed plan: %s planner on scenario '%s' (%s), seed %llu\n", PlannerKindName(kind),
              l.scenario.name.c_str(), l.model.system.c_str(),
              static_cast<unsigned long long>(args.seed));
  if (l.admitted) {
    std::printf("  certificate %s valid (joint confidence %s, expires %s)\n",
                l.admitted->certificate.certificate_id.c_str(),
                FormatDouble(l.admitted->joint_confidence).c_str(), l.admitted->expires_at.c_str());
  }
  std::printf("%s", r.summary.BriefReport().c_str());
  if (r.summary.status != PlanStatus::kSolved) {
    throw CheckRefused(
        std::string("no plan (") + PlanStatusName(r.summary.status) + "): " + r.summary.reason,
        args.common.scenario);
  }
  const Plan& plan = *r.plan;
  double max_eta = 0.0;
  for (double e : plan.eta) max_eta = std::max(max_eta, e);
  std::printf("plan: %d edges, %s s, path length %s, max eta %s", plan.num_edges(),
              FormatDouble(plan.t_s.back()).c_str(),
              FormatDouble(PathLength(l.scenario.workspace, plan.x_star)).c_str(),
              FormatDouble(max_eta).c_str());
  if (plan.tube) {
    std::printf(" (Euclidean tube radius %s)",
                FormatDouble(StateRadius(max_eta, *plan.tube)).c_str());
  }
  std::printf("\n");
  for (const DrawRegion& region : l.scenario.regions) {
    std::printf(
        "region '%s': %s of the plan's length, %s of the tree's nodes inside\n",
        region.name.c_str(),
        FormatDouble(PathFractionInRegion(l.scenario.workspace, region, plan.x_star)).c_str(),
        plan.tree ? FormatDouble(FractionInRegion(l.scenario.workspace, region, plan.tree->states))
                        .c_str()
                  : "-");
  }
  if (!args.out.empty()) {
    WritePlan(args.out, plan);
    std::printf("wrote %s\n", args.out.c_str());
  }
}

struct CheckedPlan {
  Plan plan;
  CheckReport report;
};

CheckedPlan CheckFile(const CheckArgs& args) {
  CheckedPlan c{ReadPlan(args.plan), {}};
  const bool naive = c.plan.planner == PlannerKind::kNaive;
  const Loaded l = Load(args.common, !naive,
                        (std::string("a ") + PlannerKindName(c.plan.planner) +
                         " plan is checked against its certificate")
                            .c_str());
  CheckInputs in;
  in.model = &l.model;
  in.scenario = &l.scenario;
  in.input_lower = l.u_lower;
  in.input_upper = l.u_upper;
  if (l.admitted) in.UseCertificate(*l.admitted);
  CheckOptions options;
  options.refine = args.refine;
  c.report = CheckPlan(c.plan, in, options);
  return c;
}

void RunCheck(const CheckArgs& args) {
  const CheckedPlan c = CheckFile(args);
  std::printf("safed plan check: %s (%s plan, %d edges)\n", args.plan.c_str(),
              PlannerKindName(c.plan.planner), c.plan.num_edges());
  std::printf("%s", c.report.BriefReport().c_str());
  RefuseIfFailed(c.report, args.plan);
}

}  // namespace

nlohmann::json PlanToFile(const PlanArgs& args) {
  const Planned p = MakePlan(args);
  nlohmann::json j = {{"status", PlanStatusName(p.r.summary.status)},
                      {"reason", p.r.summary.reason},
                      {"planner", PlannerKindName(p.kind)},
                      {"brief", p.r.summary.BriefReport()}};
  if (p.r.plan) {
    const Plan& plan = *p.r.plan;
    j["edges"] = plan.num_edges();
    j["duration_s"] = plan.t_s.back();
    j["iterations"] = plan.iterations;
    if (!args.out.empty()) WritePlan(args.out, plan);
  }
  return j;
}

nlohmann::json CheckPlanFile(const CheckArgs& args) {
  const CheckReport r = CheckFile(args).report;
  nlohmann::json failures = nlohmann::json::array();
  for (const CheckFinding& f : r.failures) {
    failures.push_back(
        {{"check", f.check}, {"index", f.index}, {"t_s", f.t_s}, {"message", f.message}});
  }
  return {{"passed", r.passed()},
          {"failures", failures},
          {"tube_checked", r.tube_checked},
          {"fine_points", r.fine_points},
          {"max_state_deviation", r.max_state_deviation},
          {"max_eta_understatement", r.max_eta_understatement},
          {"max_eta", r.max_eta},
          {"min_clearance_m", r.min_clearance_m},
          {"brief", r.BriefReport()}};
}

void RegisterPlanCommands(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  auto* plan = app.add_subcommand(
      "plan",
      "Plan with SAFED RRT (or a baseline) on a certified model: the certificate must pass the "
      "gate for the bundle; exit 3 when it does not or no plan is found");
  plan->require_subcommand(0, 1);
  AddCommonOptions(plan, &args->common);
  plan->add_option("--planner", args->planner, "safed (default), unsafe or naive");
  plan->add_option("--seed", args->seed, "Seed of the planner's draws (default 1)");
  plan->add_option("--out", args->out, "Write the plan here (format safed-plan/3)");
  plan->add_option("--max-iterations", args->max_iterations,
                   "Iteration budget (default: the scenario's planner options)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{100000000}));
  plan->add_flag("--no-tree", args->no_tree, "Leave the tree out of the plan file");
  plan->add_option("--network-kernel", args->network_kernel,
                   "How a network f is evaluated: reference (the certified bits; the same plan "
                   "on every machine) or avx2_fma (the default where the processor has them)");

  auto check_args = std::make_shared<CheckArgs>();
  auto* check = plan->add_subcommand(
      "check",
      "Re-verify a plan from scratch at a finer resolution (dynamics, tube, collisions, D); "
      "exit 3 naming the failed check");
  check->add_option("plan", check_args->plan, "Plan file (safed-plan/3)")->required();
  AddCommonOptions(check, &check_args->common);
  check
      ->add_option("--refine", check_args->refine,
                   "Fine RK4 steps per plan grid interval (default 8)")
      ->check(CLI::Range(1, 1000));
  check->callback([check_args] { RunCheck(*check_args); });
  plan->callback([args, check] {
    if (!check->parsed()) RunPlan(*args);
  });
}

}  // namespace safed::cli
