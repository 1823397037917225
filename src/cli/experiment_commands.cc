// safed experiment: the paper's experiments on a simulated true system. Thin: parse,
// fill the experiment's inputs from --system, call src/experiment, print.
//
// Exit codes: 0 the experiment ran and wrote its results (certification refused included: the
// results record it, and only the naive baseline ran); 2 bad usage or input (unknown system,
// --plans or --runs < 1, an unwritable --out, a malformed bundle or scenario); 3 a SAFED
// invariant did not hold (a tube violation, collision or domain exit of a SAFED execution, a
// goal error beyond eta(T) + mu, a SAFED plan failing the independent check).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "common/error.h"
#include "datasets/true_system.h"
#include "experiment/experiment.h"
#include "experiment/toy1d_figure.h"

namespace safed::cli {
namespace {

struct ExperimentArgs {
  std::string system, model, scenario, out, terrain = "mixed";
  int plans = 0, runs = 0;  // 0: the paper's
  std::uint64_t seed = 1;
  std::int64_t validation_rows = 0;  // 0: the paper's
  std::int64_t max_iterations = 0;
  double max_wall_time_s = 0.0;
  int threads = 2;
  double confidence = 0.99;
  bool quiet = false;
  std::int64_t phi_batches = 0;
  double delta_u_radius = CertifyOptions{}.delta_u_radius;
  bool plans_given = false, runs_given = false, rows_given = false, phi_batches_given = false;
};

void Run(const ExperimentArgs& a) {
  MakeSimulatorFor("experiment", a.system, "--system");  // no simulator: say so first
  if (a.plans_given && a.plans < 1)
    throw InputError("--plans must be >= 1, got " + std::to_string(a.plans), "--plans");
  if (a.runs_given && a.runs < 1)
    throw InputError("--runs must be >= 1, got " + std::to_string(a.runs), "--runs");
  if (a.rows_given && a.validation_rows < 1) {
    throw InputError("--validation-rows must be >= 1, got " + std::to_string(a.validation_rows),
                     "--validation-rows");
  }
  if (a.out.empty()) throw InputError("missing --out DIR", "command line");

  if (a.system == "toy1d") {
    experiment::Toy1dFigureOptions o;
    o.seed = a.seed;
    if (a.rows_given) o.validation_rows = a.validation_rows;
    o.confidence = a.confidence;
    o.progress = !a.quiet;
    const experiment::Toy1dFigureSummary s = experiment::RunToy1dFigure(a.out, o);
    std::printf("%s", s.BriefReport().c_str());
    return;
  }

  const std::unique_ptr<TrueSystem> system =
      MakeTrueSystem(a.system, ParseJackalTerrain(a.terrain, "--terrain"));
  experiment::ExperimentInputs in;
  in.model_dir = a.model.empty() ? "models/" + a.system : a.model;
  in.scenario_path = a.scenario.empty() ? "datasets/scenarios/" + a.system + ".json" : a.scenario;
  in.system = system.get();
  in.out_dir = a.out;
  in.paper = experiment::PaperResults(a.system);

  experiment::ExperimentOptions o;
  experiment::PaperBudgets(a.system, &o);
  if (a.plans_given) o.safed.plans = o.unsafe.plans = o.naive.plans = a.plans;
  if (a.runs_given) o.safed.runs = o.unsafe.runs = o.naive.runs = a.runs;
  experiment::CertificationDefaults(a.system, &o);
  if (a.rows_given) o.validation_rows = a.validation_rows;
  if (a.phi_batches_given) o.certify.phi_num_batches = a.phi_batches;
  o.seed = a.seed;
  o.terrain = ParseJackalTerrain(a.terrain, "--terrain");
  o.max_iterations = a.max_iterations;
  o.max_wall_time_s = a.max_wall_time_s;
  o.certify.confidence = a.confidence;
  o.certify.num_threads = a.threads;
  o.certify.delta_u_radius = a.delta_u_radius;
  o.progress = !a.quiet;
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "command line");

  std::printf(
      "safed experiment: %s, model %s, scenario %s, seed %llu (safed %d x %d, unsafe %d x %d, "
      "naive %d x %d "
      "plans x runs; %lld validation rows)\n",
      a.system.c_str(), in.model_dir.c_str(), in.scenario_path.c_str(),
      static_cast<unsigned long long>(a.seed), o.safed.plans, o.safed.runs, o.unsafe.plans,
      o.unsafe.runs, o.naive.plans, o.naive.runs, static_cast<long long>(o.validation_rows));
  const experiment::ExperimentSummary s = experiment::RunExperiment(in, o);
  std::printf("%s", s.BriefReport().c_str());
  if (s.status == experiment::ExperimentStatus::kInvariantViolated) {
    throw CheckRefused("a SAFED invariant did not hold (" + s.reason + ")", s.results_path);
  }
}

}  // namespace

void RegisterExperimentCommand(CLI::App& app) {
  auto a = std::make_shared<ExperimentArgs>();
  auto* cmd = app.add_subcommand(
      "experiment",
      "The paper's experiment on a simulated system: fresh validation data, certification with a "
      "fresh key, SAFED RRT and the unsafe and naive baselines, executions on the true system, "
      "results.json and report.html (toy1d: the paper's Figure 1)");
  cmd->add_option("--system", a->system, "quad10d, crazyflie, jackal or toy1d")->required();
  cmd->add_option("--model", a->model, "Model bundle to certify (default models/SYSTEM)");
  cmd->add_option("--scenario", a->scenario,
                  "Planning scenario (default datasets/scenarios/SYSTEM.json)");
  auto* plans =
      cmd->add_option("--plans", a->plans,
                      "Plans per planner (default the paper's: quad10d 20, crazyflie 20, jackal 8 "
                      "SAFED and 5 per baseline)");
  auto* runs =
      cmd->add_option("--runs", a->runs, "Executions per plan (default the paper's: 5, 3, 3)");
  cmd->add_option("--seed", a->seed, "Seed every other seed derives from (recorded; default 1)");
  auto* rows =
      cmd->add_option("--validation-rows", a->validation_rows,
                      "Fresh i.i.d. validation rows (default the paper's, quad10d 100000 and "
                      "crazyflie 10800, but jackal 110000 (the paper's 1100 cannot certify phi "
                      "on this stand-in); toy1d 2000)");
  auto* phi_batches =
      cmd->add_option("--phi-batches", a->phi_batches, "N_s for phi (default 50; jackal 250)");
  cmd->add_option("--out", a->out, "Output folder (created; results.json, report.html, ...)")
      ->required();
  cmd->add_option("--terrain", a->terrain,
                  "jackal floor for data and executions: smooth, mixed (default), rough");
  cmd->add_option("--max-iterations", a->max_iterations,
                  "Planner iteration budget (default: the scenario's)");
  cmd->add_option("--max-wall-time", a->max_wall_time_s,
                  "Planner wall-time budget per plan, s (default: the scenario's)");
  cmd->add_option("--threads", a->threads,
                  "Certification sampling threads (results do not depend on it)")
      ->capture_default_str();
  cmd->add_option("--confidence", a->confidence, "psi per constant")->capture_default_str();
  cmd->add_option("--delta-u-radius", a->delta_u_radius,
                  "delta_u is certified on pairs with |x - x*|_inf <= this, and the planners keep "
                  "the tube within it")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No progress display");
  cmd->callback([a, plans, runs, rows, phi_batches] {
    a->plans_given = plans->count() > 0;
    a->runs_given = runs->count() > 0;
    a->rows_given = rows->count() > 0;
    a->phi_batches_given = phi_batches->count() > 0;
    Run(*a);
  });
}

}  // namespace safed::cli
