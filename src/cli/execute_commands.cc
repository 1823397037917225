// safed execute: run a plan K times on the true simulated system with the CCM
// tracking controller, behind the certificate gate. Thin: parse, load and check
// (execute/certified.h), execute (execute/execute.h), print, write the rollouts file.
//
// Exit codes: 0 executed (whether or not every run stayed in its tube: the summary and the
// rollouts file say); 2 bad usage or input (a malformed plan names the file and JSON path);
// 3 refused: the certificate gate (naming the failed check), a plan for another system or
// model or certificate, a plan outside the certified domain, a scenario other than the plan's.
#include <cstdio>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "cli/commands.h"
#include "cli/gate_options.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/progress.h"
#include "execute/certified.h"
#include "execute/execute.h"

namespace safed::cli {
namespace {

struct ExecuteArgs : GateArgs {
  std::string plan, scenario, out, terrain = "mixed";
  int runs = 20;
  std::uint64_t seed = 1;
  double sim_dt_s = 0.01;
  double control_rate_hz = 100.0;
  double noise_scale = 1.0;
  int keep_every = 10;
  bool allow_outside_domain = false;
  int geodesic_degree = GeodesicOptions().degree;
  int geodesic_nodes = GeodesicOptions().num_nodes;
  int geodesic_iterations = GeodesicOptions().max_iterations;
  double geodesic_tolerance = GeodesicOptions().tolerance;
  bool quiet = false;
};

void Run(const ExecuteArgs& a) {
  Require(a.plan, "--plan");
  Require(a.model, "--model");
  Require(a.cert, "--cert");
  if (a.trust.empty()) throw InputError("missing --trust PREFIX.pub", "command line");
  Require(a.out, "--out");
  CheckWritablePath(a.out);

  execute::CertifiedInputs in;
  in.plan_path = a.plan;
  in.model_dir = a.model;
  in.certificate_path = a.cert;
  in.scenario_path = a.scenario;
  for (const auto& p : a.trust) in.trusted_keys.push_back(certificates::LoadPublicKey(p));
  in.now_unix_s = a.now.empty() ? static_cast<std::int64_t>(std::time(nullptr))
                                : certificates::ParseRfc3339Utc(a.now, "--now");
  in.min_confidence = a.min_confidence;
  in.ledger = LedgerPolicyOf(a.ledger);
  in.terrain = ParseJackalTerrain(a.terrain, "--terrain");

  execute::ExecuteOptions o;
  o.runs = a.runs;
  o.seed = a.seed;
  o.sim_dt_s = a.sim_dt_s;
  o.control_period_s = 1.0 / a.control_rate_hz;
  o.noise_scale = a.noise_scale;
  o.keep_every = a.keep_every;
  o.allow_outside_domain = a.allow_outside_domain;
  o.controller.geodesic.degree = a.geodesic_degree;
  o.controller.geodesic.num_nodes = a.geodesic_nodes;
  o.controller.geodesic.max_iterations = a.geodesic_iterations;
  o.controller.geodesic.tolerance = a.geodesic_tolerance;
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "command line");

  const execute::CertifiedExecution loaded(in);
  const execute::ExecuteProblem problem = loaded.Problem();
  std::printf("safed execute: %s plan %s on %s (%d runs, seed %llu, noise scale %s)\n",
              planner::PlannerKindName(loaded.plan.planner), a.plan.c_str(),
              loaded.system->name().c_str(), a.runs, static_cast<unsigned long long>(a.seed),
              FormatDouble(a.noise_scale).c_str());
  std::printf("  certificate %s valid (joint confidence %s, expires %s)\n",
              loaded.admitted.certificate.certificate_id.c_str(),
              FormatDouble(loaded.admitted.joint_confidence).c_str(),
              loaded.admitted.expires_at.c_str());
  Progress progress("executing", a.runs, !a.quiet);
  const execute::ExecutionSummary summary =
      execute::ExecutePlan(problem, o, [&](int done) { progress.Update(done); });
  progress.Finish();
  if (!summary.nominal_inside_domain) {
    std::fprintf(stderr,
                 "safed: warning: the plan leaves the certified domain; its executions carry no "
                 "guarantee\n");
  }
  if (!summary.tube_within_delta_u_radius) {
    std::fprintf(stderr,
                 "safed: warning: the plan's tube is wider than the certificate's delta_u_radius "
                 "(%s): its feedback ball is not certified\n",
                 FormatDouble(problem.tube.delta_u_radius).c_str());
  }
  std::printf("%s", summary.BriefReport().c_str());
  WriteFileAtomic(a.out,
                  execute::RolloutsJson(summary, problem, o, loaded.Provenance()).dump() + "\n");
  std::printf("wrote %s\n", a.out.c_str());
}

}  // namespace

void RegisterExecuteCommand(CLI::App& app) {
  auto a = std::make_shared<ExecuteArgs>();
  auto* cmd = app.add_subcommand(
      "execute",
      "Execute a plan K times on the true simulated system with the CCM tracking controller; "
      "the certificate must pass the gate for the bundle (exit 3 naming the failed check)");
  cmd->add_option("--plan", a->plan, "Plan file (safed-plan/3)");
  AddGateOptions(cmd, a.get());
  cmd->add_option("--out", a->out, "Write the rollouts here (format safed-rollouts/1)");
  cmd->add_option("--runs", a->runs, "Number of executions K (default 20)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", a->seed, "Seed of the noise draws (default 1)");
  cmd->add_option("--scenario", a->scenario,
                  "The plan's scenario file (optional): obstacles for the collision count, and "
                  "the independent plan check before running");
  cmd->add_option("--sim-dt", a->sim_dt_s, "Simulation step of the true system, s (default 0.01)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--control-rate", a->control_rate_hz,
                  "Controller rate, Hz (default 100); its period must be a multiple of --sim-dt "
                  "and divide the plan's grid interval")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--noise-scale", a->noise_scale,
                  "Multiply every noise draw (default 1; > 1 exceeds the declared bound)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--keep-every", a->keep_every,
                  "Keep one control step in N in the trajectories (default 10)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--terrain", a->terrain, "jackal floor: smooth, mixed (default), rough");
  cmd->add_flag("--allow-outside-domain", a->allow_outside_domain,
                "Execute a plan whose nominal leaves the certified domain (naive plans) "
                "instead of refusing it");
  cmd->add_option("--geodesic-degree", a->geodesic_degree, "Chebyshev degree (default 5)");
  cmd->add_option("--geodesic-nodes", a->geodesic_nodes, "Clenshaw-Curtis nodes (default 11)");
  cmd->add_option("--geodesic-iterations", a->geodesic_iterations,
                  "Quasi-Newton iteration cap per control step (default 20)");
  cmd->add_option("--geodesic-tolerance", a->geodesic_tolerance,
                  "Relative energy tolerance of the geodesic (default 1e-6)");
  cmd->add_flag("--quiet", a->quiet, "No progress display");
  cmd->callback([a] { Run(*a); });
}

}  // namespace safed::cli
