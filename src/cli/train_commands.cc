// safed train: train a model bundle from true-system data (src/learn/train.h).
// Without libtorch (SAFED_WITH_TORCH=OFF) the subcommand exists and refuses with exit 2.
#include <cstdio>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "common/error.h"
#ifdef SAFED_HAVE_LEARN
#include "learn/train.h"
#endif

namespace safed::cli {

void RegisterTrainCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "train", "Train a model bundle (dynamics, disturbance bound w, CCM) from a dataset");
  struct Args {
    std::string system, data, disturbance, validation, out, config;
    std::uint64_t seed = 1;
    bool quiet = false;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("--system", args->system, "System: crazyflie | jackal")->required();
  cmd->add_option("--data", args->data,
                  "Training CSV (jackal: smooth-floor data for f and the CCM)")
      ->required();
  cmd->add_option("--disturbance-data", args->disturbance,
                  "CSV to train w on (default: --data; jackal: mixed-terrain data)");
  cmd->add_option("--validation-data", args->validation,
                  "Held-out CSV: hinge coverage, and (crazyflie) the ball-union domain radii");
  cmd->add_option("--out", args->out, "Bundle folder to write (replaced atomically)")->required();
  cmd->add_option("--config", args->config, "Training configuration JSON (strict)");
  cmd->add_option("--seed", args->seed, "Seed (training is deterministic for a seed)");
  cmd->add_flag("--quiet", args->quiet, "No progress output");
  cmd->callback([args] {
#ifdef SAFED_HAVE_LEARN
    learn::TrainRequest req;
    req.system = args->system;
    req.data = args->data;
    req.disturbance_data = args->disturbance;
    req.validation_data = args->validation;
    req.out_dir = args->out;
    req.config_path = args->config;
    req.seed = args->seed;
    req.quiet = args->quiet;
    const nlohmann::json quality = learn::RunTraining(req);
    std::printf("%s\n", quality.dump(2).c_str());
#else
    throw InputError("this build has no libtorch (configure with -DSAFED_WITH_TORCH=ON)",
                     "safed train");
#endif
  });
}

}  // namespace safed::cli
