#include "datasets/dataset.h"

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/csv.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/generate.h"

namespace safed {
namespace {

void CheckManifest(const std::string& path, const std::string& csv_bytes,
                   const TrueSystem& system, Dataset* data) {
  const std::string manifest_path = path + ".json";
  std::ifstream probe(manifest_path);
  if (!probe) return;  // no manifest: data from elsewhere is accepted on its header alone
  nlohmann::json manifest;
  try {
    manifest = nlohmann::json::parse(ReadFileBytes(manifest_path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(std::string("manifest is not valid JSON (") + e.what() + ")", manifest_path);
  }
  if (!manifest.is_object() || !manifest.contains("system") || !manifest["system"].is_string() ||
      !manifest.contains("sha256") || !manifest["sha256"].is_string()) {
    throw InputError("manifest lacks string fields 'system' and 'sha256'", manifest_path);
  }
  const std::string named = manifest["system"].get<std::string>();
  if (named != system.name()) {
    throw InputError("manifest names system '" + named + "', expected '" + system.name() + "'",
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

}  // namespace

Dataset ReadDataset(const std::string& path, const TrueSystem& system) {
  const int n = system.state_dim(), m = system.input_dim();
  const std::string bytes = ReadFileBytes(path);
  Dataset data;
  // The manifest first: "this file is another system's data" says more than a header diff.
  CheckManifest(path, bytes, system, &data);
  // The rollout header is chosen when the header line ends in ",traj,t"; anything else is
  // checked against the plain header (so a wrong header is reported against that one).
  const std::string_view first_line = std::string_view(bytes).substr(0, bytes.find('\n'));
  std::string_view head = first_line;
  if (!head.empty() && head.back() == '\r') head.remove_suffix(1);
  const std::string_view suffix = ",traj,t";
  const bool rollout = head.size() >= suffix.size() &&
                       head.substr(head.size() - suffix.size()) == suffix;
  const std::vector<std::string> expected = DatasetHeader(n, m, rollout);
  const CsvTable table = ParseCsv(bytes, path, &expected);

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
    for (int i = 0; i < n; ++i) data.x(r, i) = table.at(r, i);
    for (int i = 0; i < m; ++i) data.u(r, i) = table.at(r, n + i);
    for (int i = 0; i < n; ++i) data.xdot(r, i) = table.at(r, n + m + i);
    if (rollout) {
      const double traj = table.at(r, 2 * n + m);
      if (traj < 0 || traj != std::floor(traj) || traj > 9.0e15) {
        throw InputError("traj must be a non-negative integer, got " + FormatDouble(traj),
                         path + ":" + std::to_string(r + 2) + ": column " +
                             std::to_string(2 * n + m + 1) + " (traj)");
      }
      data.traj[r] = static_cast<std::int64_t>(traj);
      data.t_s[r] = table.at(r, 2 * n + m + 1);
    }
  }
  return data;
}

}  // namespace safed
