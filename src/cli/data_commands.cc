// safed systems; safed data generate; safed data inspect.
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/progress.h"
#include "common/strict_json.h"
#include "common/strict_parse.h"
#include "datasets/dataset.h"
#include "datasets/from_log.h"
#include "datasets/generate.h"
#include "system/description.h"

namespace safed::cli {
namespace {

std::string FormatBox(const Box& box) {
  std::string s;
  for (int i = 0; i < box.dim(); ++i) {
    s += (i ? " x " : "") + std::string("[") + FormatDouble(box.lower[i]) + ", " +
         FormatDouble(box.upper[i]) + "]";
  }
  return s;
}

void RunSystems(const std::string& describe) {
  if (!describe.empty()) {
    std::printf(
        "%s",
        strict::JsonText(SystemDescriptionToJson(MakeTrueSystem(describe)->description())).c_str());
    return;
  }
  for (const auto& name : TrueSystemNames()) {
    const auto system = MakeTrueSystem(name);
    std::printf("%s: n = %d, m = %d%s\n", name.c_str(), system->state_dim(), system->input_dim(),
                system->nominal_known() ? " (nominal model known to the learner)" : "");
    std::printf("  x = [%s] in %s\n", JoinNames(system->state_names()).c_str(),
                FormatBox(system->data_domain()).c_str());
    std::printf("  u = [%s] in %s\n", JoinNames(system->input_names()).c_str(),
                FormatBox(system->input_set()).c_str());
  }
}

struct GenerateArgs {
  GenerateOptions options;
  std::string mode = "uniform";
  std::string terrain;
  std::string out;
  bool quiet = false;
};

void RunGenerate(GenerateArgs& args) {
  GenerateOptions& o = args.options;
  // No simulator: fail before any work.
  const std::unique_ptr<TrueSystem> simulator =
      MakeSimulatorFor("data generate", o.system, "--system");
  o.mode = ParseSampleMode(args.mode, "--mode");
  if (!args.terrain.empty()) {
    if (!simulator->has_terrain()) {
      throw InputError(
          "--terrain applies to a simulator with terrain (the jackal), not '" + o.system + "'",
          "--terrain");
    }
    o.terrain = ParseJackalTerrain(args.terrain, "--terrain");
  }
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "command line");
  CheckWritablePath(args.out);  // fail before the work, not after it
  GeneratedDataset data;
  {
    Progress progress("generating " + o.system, o.num_samples, !args.quiet);
    data = GenerateDataset(o, [&](std::int64_t done) { progress.Update(done); });
    progress.Finish();
  }
  WriteDataset(data, args.out);
  std::printf("wrote %s: %lld rows of %s (%s, seed %llu), sha256 %s\n", args.out.c_str(),
              static_cast<long long>(data.num_rows), o.system.c_str(), args.mode.c_str(),
              static_cast<unsigned long long>(o.seed),
              data.manifest["sha256"].get<std::string>().c_str());
}

struct InspectArgs {
  std::string file;
  std::string system;
  std::string system_file;
};

void RunInspect(const InspectArgs& args) {
  std::string system_name = args.system;
  nlohmann::json manifest;
  std::ifstream probe(args.file + ".json");
  if (probe) {
    StrictJsonResult parsed = ParseStrictJson(ReadFileBytes(args.file + ".json"));
    if (!parsed.ok()) {
      throw InputError("manifest is not valid JSON (" + parsed.message + ")", args.file + ".json");
    }
    manifest = std::move(parsed.value);
    if (system_name.empty() && manifest.contains("system") && manifest["system"].is_string()) {
      system_name = manifest["system"].get<std::string>();
    }
  }
  if (system_name.empty() && args.system_file.empty()) {
    throw InputError("no manifest beside the file; name the system with --system or --system-file",
                     args.file);
  }
  const SystemDescription system = args.system_file.empty()
                                       ? MakeTrueSystem(system_name)->description()
                                       : ReadSystemDescription(args.system_file);
  system_name = system.name;
  const Dataset data = ReadDataset(args.file, system);
  std::printf("%s: %lld rows of %s", args.file.c_str(), static_cast<long long>(data.size()),
              system_name.c_str());
  if (manifest.is_object()) {
    std::printf(" (mode %s, seed %s%s), sha256 %s checked", manifest.value("mode", "?").c_str(),
                manifest.contains("seed") ? manifest["seed"].dump().c_str() : "?",
                manifest.contains("terrain")
                    ? (", terrain " + manifest["terrain"].get<std::string>()).c_str()
                    : "",
                manifest.value("sha256", "?").substr(0, 16).c_str());
  }
  if (data.has_rollout_columns && !data.traj.empty()) {
    std::printf(", %lld rollouts", static_cast<long long>(data.traj.back() + 1));
  }
  std::printf("\n");
  const auto names = system.state_names();
  for (int i = 0; i < system.state_dim(); ++i) {
    const auto col = data.xdot.col(i);
    const auto xcol = data.x.col(i);
    if (data.size() == 0) break;
    std::printf("  %-8s x in [%9.4f, %9.4f]   xdot in [%9.4f, %9.4f]\n", names[i].c_str(),
                xcol.minCoeff(), xcol.maxCoeff(), col.minCoeff(), col.maxCoeff());
  }
}

struct FromLogArgs {
  std::string log, system, system_file, out;
  FromLogOptions options;
  double min_extremal_index = 0.5;
};

SystemDescription DescribedSystem(const std::string& system, const std::string& system_file) {
  if (system.empty() == system_file.empty()) {
    throw InputError("name the system with exactly one of --system and --system-file",
                     "command line");
  }
  return system_file.empty() ? MakeTrueSystem(system)->description()
                             : ReadSystemDescription(system_file);
}

void RunFromLog(const FromLogArgs& a) {
  const SystemDescription system = DescribedSystem(a.system, a.system_file);
  if (!(a.min_extremal_index >= 0 && a.min_extremal_index <= 1)) {
    throw InputError("must be in [0, 1], got " + FormatDouble(a.min_extremal_index),
                     "--min-extremal-index");
  }
  CheckWritablePath(a.out);
  FromLogSummary s;
  const GeneratedDataset data = DatasetFromLog(a.log, system, a.options, &s);
  std::printf(
      "%s: %lld log rows in %lld segments at %g s -> %lld rows (Savitzky-Golay window %d, "
      "order %d, every %d)\n",
      a.log.c_str(), static_cast<long long>(s.log_rows), static_cast<long long>(s.segments),
      s.sample_period_s, static_cast<long long>(s.kept_rows), a.options.window, a.options.order,
      a.options.every);
  std::printf(
      "  dependence of the noise proxy: extremal index %.3f (%lld exceedances; 1 when "
      "independent), lag-1 autocorrelation %.3f (independent: within +-%.3f)\n",
      s.extremal_index, static_cast<long long>(s.exceedances), s.lag1_autocorrelation, s.band_95);
  if (s.extremal_index < a.min_extremal_index) {
    throw CheckRefused("kept rows are dependent: the noise proxy's extremal index " +
                           FormatDouble(s.extremal_index) + " is below " +
                           FormatDouble(a.min_extremal_index) + " (raise --every)",
                       a.log);
  }
  WriteDataset(data, a.out);
  std::printf("wrote %s, sha256 %s\n", a.out.c_str(),
              data.manifest["sha256"].get<std::string>().c_str());
}

}  // namespace

void RegisterDataCommands(CLI::App& app) {
  auto* systems = app.add_subcommand("systems", "List the simulated true systems");
  auto describe = std::make_shared<std::string>();
  systems->add_option("--describe", *describe,
                      "Print this system's description (safed-system/1 JSON) instead");
  systems->callback([describe] { RunSystems(*describe); });

  auto* data = app.add_subcommand("data", "Generate and inspect true-system datasets");
  data->require_subcommand(1);

  auto gen = std::make_shared<GenerateArgs>();
  auto* generate = data->add_subcommand(
      "generate", "Sample (x, u, xdot) from a true system into a CSV and its manifest");
  generate->add_option("--system", gen->options.system, "toy1d | quad10d | crazyflie | jackal")
      ->required();
  generate->add_option("--samples", gen->options.num_samples, "Number of rows (> 0)")->required();
  generate->add_option("--seed", gen->options.seed, "Random seed (recorded in the manifest)")
      ->required();
  generate->add_option("--out", gen->out, "Output CSV (manifest: OUT.json)")->required();
  generate->add_option("--mode", gen->mode, "uniform (i.i.d.) | rollout (subsampled rollouts)")
      ->capture_default_str();
  generate->add_option("--terrain", gen->terrain, "jackal only: smooth | mixed | rough")
      ->default_str("mixed");
  generate->add_option("--dt", gen->options.dt_s, "rollout: simulation step in seconds")
      ->capture_default_str();
  generate
      ->add_option("--subsample-every", gen->options.subsample_every,
                   "rollout: keep one step in this many")
      ->capture_default_str();
  generate
      ->add_option("--hold-steps", gen->options.control_hold_steps,
                   "rollout: steps a random control is held")
      ->capture_default_str();
  generate
      ->add_option("--max-steps", gen->options.max_steps_per_rollout,
                   "rollout: longest rollout in steps")
      ->capture_default_str();
  generate->add_flag("--quiet", gen->quiet, "No progress output");
  generate->callback([gen] { RunGenerate(*gen); });

  auto insp = std::make_shared<InspectArgs>();
  auto* inspect = data->add_subcommand(
      "inspect", "Read a dataset strictly (header, every field, manifest digest) and summarise");
  inspect->add_option("file", insp->file, "Dataset CSV")->required();
  inspect->add_option("--system", insp->system, "Built-in system (default: from the manifest)");
  inspect->add_option("--system-file", insp->system_file, "A system description (safed-system/1)");
  inspect->callback([insp] { RunInspect(*insp); });

  auto fl = std::make_shared<FromLogArgs>();
  auto* from_log = data->add_subcommand(
      "from-log", "Turn a robot's log of (t, x, u) into a dataset of (x, u, xdot) rows");
  from_log
      ->add_option("--log", fl->log, "Log CSV: t, the states and inputs by name, optional segment")
      ->required();
  from_log->add_option("--system", fl->system, "Built-in system");
  from_log->add_option("--system-file", fl->system_file, "System description (safed-system/1)");
  from_log->add_option("--out", fl->out, "Output dataset CSV (manifest: OUT.json)")->required();
  from_log->add_option("--window", fl->options.window, "Savitzky-Golay window in samples (odd)")
      ->capture_default_str();
  from_log->add_option("--order", fl->options.order, "Savitzky-Golay polynomial degree")
      ->capture_default_str();
  from_log
      ->add_option("--every", fl->options.every, "Keep one window centre in this many (>= window)")
      ->capture_default_str();
  from_log
      ->add_option("--min-extremal-index", fl->min_extremal_index,
                   "Refuse when the kept rows' noise proxy has a smaller extremal index")
      ->capture_default_str();
  from_log->callback([fl] { RunFromLog(*fl); });
}

}  // namespace safed::cli
