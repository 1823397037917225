#include "datasets/dataset.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "common/csv.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "common/strict_parse.h"
#include "datasets/generate.h"

namespace safed {
namespace {

void CheckManifest(const std::string& path, const std::string& csv_bytes,
                   const SystemDescription& system, Dataset* data) {
  const std::string manifest_path = path + ".json";
  std::ifstream probe(manifest_path);
  if (!probe) return;  // no manifest: data from elsewhere is accepted on its header alone
  StrictJsonResult parsed = ParseStrictJson(ReadFileBytes(manifest_path));
  if (!parsed.ok()) {
    throw InputError("manifest is not valid JSON (" + parsed.message + ")", manifest_path);
  }
  nlohmann::json& manifest = parsed.value;
  if (!manifest.is_object() || !manifest.contains("system") || !manifest["system"].is_string() ||
      !manifest.contains("sha256") || !manifest["sha256"].is_string() ||
      !manifest.contains("format") || !manifest["format"].is_string()) {
    throw InputError("manifest lacks string fields 'format', 'system' and 'sha256'", manifest_path);
  }
  const std::string format = manifest["format"].get<std::string>();
  if (format != kDatasetFormat) {
    throw InputError("manifest format '" + format + "' is not '" + kDatasetFormat +
                         "' (safed-dataset/1 files name their columns by position: regenerate "
                         "with `safed data generate`)",
                     manifest_path);
  }
  const std::string named = manifest["system"].get<std::string>();
  if (named != system.name) {
    throw InputError("manifest names system '" + named + "', expected '" + system.name + "'",
                     manifest_path);
  }
  const std::string digest = Sha256Hex(csv_bytes);
  if (manifest["sha256"].get<std::string>() != digest) {
    throw InputError("CSV does not match its manifest (sha256 " + digest + ", manifest says " +
                         manifest["sha256"].get<std::string>() + ")",
                     path);
  }
  data->manifest_checked = true;
}

// The header's column of each of the system's columns (DatasetColumns order), then traj and t
// (-1 without rollout columns). Throws naming the first missing, unknown or repeated column.
std::vector<int> MatchHeader(const std::vector<std::string>& header,
                             const SystemDescription& system, const std::string& path) {
  const std::vector<std::string> wanted = system.DatasetColumns();
  const auto unknown = [&](const std::string& name) {
    const bool positional = name == "x0" || name == "u0" || name == "xdot0";
    return "column '" + name + "' is not a column of system '" + system.name +
           "' (its columns: " + JoinNames(wanted) + ", and traj, t for rollouts)" +
           (positional ? "; positional names x0, u0, xdot0 are safed-dataset/1: regenerate with "
                         "`safed data generate`"
                       : "");
  };
  std::vector<int> columns =
      MatchColumns(header, wanted, {"traj", "t"}, unknown, "of system '" + system.name + "'", path);
  if ((columns[wanted.size()] < 0) != (columns[wanted.size() + 1] < 0)) {
    throw InputError("the rollout columns traj and t come together", path + ":1");
  }
  return columns;
}

}  // namespace

std::vector<int> MatchColumns(const std::vector<std::string>& header,
                              const std::vector<std::string>& required,
                              const std::vector<std::string>& optional,
                              const std::function<std::string(const std::string&)>& unknown,
                              const std::string& missing_of, const std::string& path) {
  const auto listed = [](const std::vector<std::string>& names, const std::string& name) {
    return std::find(names.begin(), names.end(), name) != names.end();
  };
  std::map<std::string, int> at;
  for (std::size_t c = 0; c < header.size(); ++c) {
    const std::string where = path + ":1: column " + std::to_string(c + 1);
    if (!listed(required, header[c]) && !listed(optional, header[c])) {
      throw InputError(unknown(header[c]), where);
    }
    if (!at.emplace(header[c], static_cast<int>(c)).second) {
      throw InputError("column '" + header[c] + "' appears twice", where);
    }
  }
  std::vector<int> columns;
  for (const auto& name : required) {
    if (!at.count(name))
      throw InputError("missing column '" + name + "' " + missing_of, path + ":1");
    columns.push_back(at[name]);
  }
  for (const auto& name : optional) columns.push_back(at.count(name) ? at[name] : -1);
  return columns;
}

Dataset ReadDataset(const std::string& path, const SystemDescription& system) {
  const int n = system.state_dim(), m = system.input_dim();
  const std::string bytes = ReadFileBytes(path);
  Dataset data;
  // The manifest first: "this file is another system's data" says more than a header diff.
  CheckManifest(path, bytes, system, &data);
  const CsvTable table = ParseCsv(bytes, path);
  const std::vector<int> col = MatchHeader(table.header, system, path);
  const bool rollout = col[2 * n + m] >= 0;

  data.source = path;
  data.has_rollout_columns = rollout;
  const Eigen::Index rows = static_cast<Eigen::Index>(table.num_rows);
  data.x.resize(rows, n);
  data.u.resize(rows, m);
  data.xdot.resize(rows, n);
  if (rollout) {
    data.traj.resize(table.num_rows);
    data.t_s.resize(rows);
  }
  for (Eigen::Index r = 0; r < rows; ++r) {
    for (int i = 0; i < n; ++i) data.x(r, i) = table.at(r, col[i]);
    for (int i = 0; i < m; ++i) data.u(r, i) = table.at(r, col[n + i]);
    for (int i = 0; i < n; ++i) data.xdot(r, i) = table.at(r, col[n + m + i]);
    if (rollout) {
      const double traj = table.at(r, col[2 * n + m]);
      if (traj < 0 || traj != std::floor(traj) || traj > 9.0e15) {
        throw InputError("traj must be a non-negative integer, got " + FormatDouble(traj),
                         path + ":" + std::to_string(r + 2) + ": column " +
                             std::to_string(col[2 * n + m] + 1) + " (traj)");
      }
      data.traj[r] = static_cast<std::int64_t>(traj);
      data.t_s[r] = table.at(r, col[2 * n + m + 1]);
    }
  }
  return data;
}

}  // namespace safed
