// safed model inspect DIR: load a model bundle with every check and describe it.
#include <cstdio>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "models/bundle.h"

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
  for (int i : b.metric->input_indices()) indices += (indices.empty() ? "" : ", ") + std::to_string(i);
  std::printf("  metric       %s%s\n", b.metric->kind().c_str(),
              indices.empty() ? "" : (" of states [" + indices + "]").c_str());
  std::printf("  lambda       %.17g 1/s\n", b.lambda);
  std::printf("  orthogonality condition by construction: %s\n",
              b.orthogonality_by_construction ? "yes" : "no");
  for (const auto& [name, digest] : b.file_sha256) {
    std::printf("  file %-22s sha256 %s (verified)\n", name.c_str(), digest.c_str());
  }
}

}  // namespace

void RegisterModelCommands(CLI::App& app) {
  auto* model = app.add_subcommand("model", "Inspect trained model bundles");
  model->require_subcommand(1);
  auto dir = std::make_shared<std::string>();
  auto* inspect = model->add_subcommand(
      "inspect", "Load a bundle with every check (digests, dimensions, structure) and describe it");
  inspect->add_option("dir", *dir, "Bundle folder (with model.json)")->required();
  inspect->callback([dir] { RunInspect(*dir); });
}

}  // namespace safed::cli
