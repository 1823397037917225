// safed model inspect DIR: load a model bundle with every check and describe it.
// safed model describe --model DIR [--system-file FILE]: write the system description into
// model.json (safed-model/2 bundles become /3; a bundle of a system of your own takes its
// description from FILE).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "common/error.h"
#include "common/file_io.h"
#include "datasets/true_system.h"
#include "models/bundle.h"
#include "system/description.h"

namespace safed::cli {
namespace {

void RunInspect(const std::string& dir) {
  const ModelBundle b = LoadModelBundle(dir);
  std::printf("%s: model bundle of %s (nx = %d, nu = %d), model.json sha256 %s\n", dir.c_str(),
              b.system.c_str(), b.nx, b.nu, b.manifest_sha256.c_str());
  std::printf("  dynamics     %s%s\n", b.dynamics->kind().c_str(),
              b.dynamics->g_is_constant() ? " (constant g)" : "");
  std::printf("  disturbance  %s\n", b.disturbance->kind().c_str());
  std::string indices;
  for (int i : b.metric->input_indices())
    indices += (indices.empty() ? "" : ", ") + std::to_string(i);
  std::printf("  metric       %s%s\n", b.metric->kind().c_str(),
              indices.empty() ? "" : (" of states [" + indices + "]").c_str());
  std::printf("  lambda       %.17g 1/s\n", b.lambda);
  std::string states;
  for (const auto& v : b.description.states) {
    states +=
        (states.empty() ? "" : ", ") + v.name + " [" + v.unit + (v.angle ? ", angle" : "") + "]";
  }
  std::printf("  states       %s\n", states.c_str());
  std::printf("  orthogonality condition by construction: %s\n",
              b.orthogonality_by_construction ? "yes" : "no");
  for (const auto& [name, digest] : b.file_sha256) {
    std::printf("  file %-22s sha256 %s (verified)\n", name.c_str(), digest.c_str());
  }
}

// The system a bundle names (safed-model/2: a string; /3: its description's name).
std::string NamedSystem(const std::string& dir) {
  const std::string path = dir + "/model.json";
  const nlohmann::json j = ParseBundleManifest(ReadFileBytes(path), path);
  const nlohmann::json system =
      j.is_object() ? j.value("system", nlohmann::json()) : nlohmann::json();
  if (system.is_string()) return system.get<std::string>();
  if (system.is_object() && system.contains("name") && system["name"].is_string()) {
    return system["name"].get<std::string>();
  }
  throw InputError("names no system", path + ": field 'system'");
}

void RunDescribe(const std::string& dir, const std::string& system_file) {
  SystemDescription d;
  if (system_file.empty()) {
    const std::string name = NamedSystem(dir);
    const std::vector<std::string> known = TrueSystemNames();
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      throw InputError("the bundle names system '" + name +
                           "', which is not built in: give its "
                           "description with --system-file",
                       dir + "/model.json: field 'system'");
    }
    d = MakeTrueSystem(name)->description();
  } else {
    d = ReadSystemDescription(system_file);
  }
  const ModelBundle b = DescribeModelBundle(dir, d);
  std::printf("%s: described as %s (%d states, %d inputs), model.json sha256 %s\n", dir.c_str(),
              b.system.c_str(), b.nx, b.nu, b.manifest_sha256.c_str());
}

}  // namespace

void RegisterModelCommands(CLI::App& app) {
  auto* model = app.add_subcommand("model", "Inspect model bundles and describe their system");
  model->require_subcommand(1);
  auto dir = std::make_shared<std::string>();
  auto* inspect = model->add_subcommand(
      "inspect", "Load a bundle with every check (digests, dimensions, structure) and describe it");
  inspect->add_option("dir", *dir, "Bundle folder (with model.json)")->required();
  inspect->callback([dir] { RunInspect(*dir); });

  auto describe_dir = std::make_shared<std::string>();
  auto system_file = std::make_shared<std::string>();
  auto* describe = model->add_subcommand(
      "describe", "Write a system description into a bundle's model.json (safed-model/2 -> /3)");
  describe->add_option("--model", *describe_dir, "Bundle folder (with model.json)")->required();
  describe->add_option(
      "--system-file", *system_file,
      "Description (safed-system/1; default: the built-in system the bundle names)");
  describe->callback([describe_dir, system_file] { RunDescribe(*describe_dir, *system_file); });
}

}  // namespace safed::cli
