#include "datasets/generate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>

#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/rollout.h"

namespace safed {
namespace {

std::string Basename(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// Calls `on_progress` (when given) with the row count every `every` rows.
struct ProgressReport {
  const std::function<void(std::int64_t)>& on_progress;
  std::int64_t every;

  void operator()(std::int64_t rows) const {
    if (on_progress && rows % every == 0) on_progress(rows);
  }
};

// Appends options.num_samples rows of i.i.d. uniform (x, u) and a sampled xdot to data->csv.
void SampleUniformRows(const TrueSystem& system, const GenerateOptions& options, const Box& domain,
                       const Box& inputs, Rng* rng, const ProgressReport& report,
                       GeneratedDataset* data) {
  std::string& csv = data->csv;
  for (std::int64_t row = 0; row < options.num_samples; ++row) {
    const Eigen::VectorXd x = domain.Sample(*rng);
    const Eigen::VectorXd u = inputs.Sample(*rng);
    const Eigen::VectorXd xdot = system.SampleXdot(x, u, *rng);
    AppendRow(x, u, xdot, &csv);
    EndRow(&csv);
    data->num_rows = row + 1;
    report(data->num_rows);
  }
}

// Appends subsampled rows of random rollouts to data->csv until it has options.num_samples.
void SampleRolloutRows(const TrueSystem& system, const GenerateOptions& options, const Box& domain,
                       const Box& inputs, Rng* rng, const ProgressReport& report,
                       GeneratedDataset* data) {
  std::string& csv = data->csv;
  while (data->num_rows < options.num_samples) {
    const std::int64_t traj = data->num_rollouts++;
    Eigen::VectorXd x = domain.Sample(*rng);
    Eigen::VectorXd u;
    for (int step = 0; step < options.max_steps_per_rollout; ++step) {
      if (step % options.control_hold_steps == 0) u = inputs.Sample(*rng);
      const Eigen::VectorXd noise = system.SampleNoise(x, *rng);
      if (step % options.subsample_every == 0) {
        AppendRow(x, u, system.Nominal(x, u) + noise, &csv);
        csv += std::to_string(traj) + "," + FormatDouble(step * options.dt_s) + ",";
        EndRow(&csv);
        ++data->num_rows;
        report(data->num_rows);
        if (data->num_rows == options.num_samples) break;
      }
      x = StepHeldNoise(system, x, u, noise, options.dt_s);
      if (!domain.Contains(x)) break;
    }
  }
}

// Fills data->manifest: format, system, columns, sampling options, row count and CSV digest.
void DescribeDataset(const TrueSystem& system, const SystemDescription& description,
                     const GenerateOptions& options, int n, int m, bool rollout,
                     GeneratedDataset* data) {
  nlohmann::json& j = data->manifest;
  j["format"] = kDatasetFormat;
  j["generator_version"] = kDatasetGeneratorVersion;
  j["system"] = system.name();
  j["state_dim"] = n;
  j["input_dim"] = m;
  j["state_names"] = description.state_names();
  j["input_names"] = description.input_names();
  j["columns"] = DatasetHeader(description, rollout);
  j["mode"] = SampleModeName(options.mode);
  j["seed"] = options.seed;
  j["count"] = data->num_rows;
  if (system.has_terrain()) j["terrain"] = JackalTerrainName(options.terrain);
  if (rollout) {
    j["rollouts"] = data->num_rollouts;
    j["dt_s"] = options.dt_s;
    j["subsample_every"] = options.subsample_every;
    j["sample_spacing_s"] = options.subsample_every * options.dt_s;
    j["control_hold_steps"] = options.control_hold_steps;
    j["max_steps_per_rollout"] = options.max_steps_per_rollout;
  }
  j["noise"] = "additive, independent per component, uniform on [-b_k(x), b_k(x)]";
  j["sha256"] = Sha256Hex(data->csv);
}

}  // namespace

void AppendRow(const Eigen::VectorXd& x, const Eigen::VectorXd& u, const Eigen::VectorXd& xdot,
               std::string* out) {
  auto append = [out](const Eigen::VectorXd& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      *out += FormatDouble(v[i]);
      *out += ',';
    }
  };
  append(x);
  append(u);
  append(xdot);
}

void EndRow(std::string* out) {
  out->back() = '\n';  // replaces the trailing comma
}

bool GenerateOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (num_samples <= 0) {
    return fail("sample count must be positive, got " + std::to_string(num_samples));
  }
  if (mode == SampleMode::kRollout) {
    if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
      return fail("dt_s must be positive and finite, got " + std::to_string(dt_s));
    }
    if (subsample_every < 1) {
      return fail("subsample_every must be >= 1, got " + std::to_string(subsample_every));
    }
    if (control_hold_steps < 1) {
      return fail("control_hold_steps must be >= 1, got " + std::to_string(control_hold_steps));
    }
    if (max_steps_per_rollout < 1) {
      return fail("max_steps_per_rollout must be >= 1, got " +
                  std::to_string(max_steps_per_rollout));
    }
  }
  return true;
}

std::string SampleModeName(SampleMode mode) {
  return mode == SampleMode::kUniform ? "uniform" : "rollout";
}

SampleMode ParseSampleMode(const std::string& text, const std::string& where) {
  if (text == "uniform") return SampleMode::kUniform;
  if (text == "rollout") return SampleMode::kRollout;
  throw InputError("unknown mode '" + text + "' (known: uniform, rollout)", where);
}

std::vector<std::string> DatasetHeader(const SystemDescription& system, bool with_rollout_columns) {
  std::vector<std::string> header = system.DatasetColumns();
  if (with_rollout_columns) {
    header.push_back("traj");
    header.push_back("t");
  }
  return header;
}

GeneratedDataset GenerateDataset(const GenerateOptions& options,
                                 const std::function<void(std::int64_t)>& on_progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "dataset options");
  return GenerateDataset(*MakeTrueSystem(options.system, options.terrain), options, on_progress);
}

GeneratedDataset GenerateDataset(const TrueSystem& true_system, const GenerateOptions& options,
                                 const std::function<void(std::int64_t)>& on_progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "dataset options");
  if (options.system != true_system.name()) {
    throw InputError("dataset options name system '" + options.system + "', the true system is '" +
                         true_system.name() + "'",
                     "dataset options");
  }
  const TrueSystem* system = &true_system;
  const int n = system->state_dim(), m = system->input_dim();
  const bool rollout = options.mode == SampleMode::kRollout;
  const Box domain = system->data_domain(), inputs = system->input_set();

  GeneratedDataset data;
  std::string& csv = data.csv;
  const SystemDescription description = system->description();
  for (const auto& name : DatasetHeader(description, rollout)) csv += name + ",";
  EndRow(&csv);
  csv.reserve(static_cast<size_t>(options.num_samples) * (2 * n + m + 2) * 20);

  Rng rng(options.seed);
  const std::int64_t progress_every = std::max<std::int64_t>(1, options.num_samples / 100);
  const ProgressReport report{on_progress, progress_every};

  if (!rollout) {
    SampleUniformRows(*system, options, domain, inputs, &rng, report, &data);
  } else {
    SampleRolloutRows(*system, options, domain, inputs, &rng, report, &data);
  }
  if (on_progress) on_progress(data.num_rows);

  DescribeDataset(*system, description, options, n, m, rollout, &data);
  return data;
}

void WriteDataset(const GeneratedDataset& data, const std::string& csv_path) {
  nlohmann::json manifest = data.manifest;
  manifest["file"] = Basename(csv_path);
  WriteFileAtomic(csv_path, data.csv);
  try {
    WriteFileAtomic(csv_path + ".json", manifest.dump(2) + "\n");
  } catch (...) {
    std::remove(csv_path.c_str());  // never leave a CSV without its manifest
    throw;
  }
}

}  // namespace safed
