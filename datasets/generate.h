// Dataset generation on the true systems (docs/formats.md, "Dataset CSV").
//
// CSV columns (safed-dataset/2): the system's states and inputs by name, then xdot_<state> for
// each state (SystemDescription::DatasetColumns), plus traj,t for rollouts. Numbers are
// written as the shortest decimal that round-trips (std::to_chars), so the same options and
// seed give byte-identical files on any machine. A manifest FILE.csv.json beside the CSV
// records the system, dimensions, mode, options, seed, count, generator version and sha256.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/true_system.h"

namespace safed {

inline constexpr const char* kDatasetGeneratorVersion = "safed-datagen/1";
inline constexpr const char* kDatasetFormat = "safed-dataset/2";

enum class SampleMode {
  kUniform,  // i.i.d. (x, u) uniform in the data domain and U; xdot sampled at each
  kRollout,  // random rollouts from uniform starts, subsampled every `subsample_every` steps
};

struct GenerateOptions {
  std::string system;
  std::int64_t num_samples = 0;
  std::uint64_t seed = 0;
  SampleMode mode = SampleMode::kUniform;
  JackalTerrain terrain = JackalTerrain::kMixed;  // jackal only
  // Rollout mode only:
  double dt_s = 0.02;                // simulation step
  int subsample_every = 10;          // keep one step in this many (spacing subsample_every*dt_s)
  int control_hold_steps = 5;        // a random control is held for this many steps
  int max_steps_per_rollout = 1000;  // a rollout also ends when it leaves the data domain

  // Ceres-style validation: false and a message naming the offending option.
  bool IsValid(std::string* error) const;
};

std::string SampleModeName(SampleMode mode);
SampleMode ParseSampleMode(const std::string& text, const std::string& where);

// The CSV header for a system's dataset: its columns by name (SystemDescription::
// DatasetColumns), then traj and t for rollouts.
std::vector<std::string> DatasetHeader(const SystemDescription& system, bool with_rollout_columns);

// One dataset row "x,u,xdot," appended to *out (shortest round-trip decimals), and the row's
// end (its trailing comma becomes a newline).
void AppendRow(const Eigen::VectorXd& x, const Eigen::VectorXd& u, const Eigen::VectorXd& xdot,
               std::string* out);
void EndRow(std::string* out);

struct GeneratedDataset {
  std::string csv;          // the whole CSV text
  nlohmann::json manifest;  // without the file name (set by WriteDataset)
  std::int64_t num_rows = 0;
  std::int64_t num_rollouts = 0;  // 0 in uniform mode
};

// Generates a dataset. Throws InputError for invalid options. `on_progress(rows_done)` is
// called now and then when given.
GeneratedDataset GenerateDataset(const GenerateOptions& options,
                                 const std::function<void(std::int64_t)>& on_progress = {});
// The same on a given true system (synthetic systems in tests and experiments); options.system
// must be system.name() (InputError otherwise), options.terrain is not used.
GeneratedDataset GenerateDataset(const TrueSystem& system, const GenerateOptions& options,
                                 const std::function<void(std::int64_t)>& on_progress = {});

// Writes the CSV to `csv_path` and the manifest to `csv_path + ".json"`, each atomically (a
// failure leaves neither a partial CSV nor a manifest for a CSV that does not exist).
void WriteDataset(const GeneratedDataset& data, const std::string& csv_path);

}  // namespace safed
