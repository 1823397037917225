// Reading a dataset CSV (the format written by datasets/generate.h) for a described system,
// strictly: the header holds each of the system's columns (SystemDescription::DatasetColumns:
// states, inputs, "xdot_<state>") exactly once, in any order, optionally with the rollout
// columns traj and t (both), and nothing else; a missing, unknown or repeated column is named
// in the error. Every field is a finite number (common/csv.h), traj a non-negative integer. If
// the manifest FILE.csv.json exists it must be safed-dataset/2, name the same system and hold
// the CSV's sha256.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "system/description.h"

namespace safed {

struct Dataset {
  std::string source;
  Eigen::MatrixXd x;     // N x n
  Eigen::MatrixXd u;     // N x m
  Eigen::MatrixXd xdot;  // N x n
  bool has_rollout_columns = false;
  std::vector<std::int64_t> traj;  // N entries when has_rollout_columns
  Eigen::VectorXd t_s;             // N entries when has_rollout_columns
  bool manifest_checked = false;   // a manifest was present and matched
  Eigen::Index size() const { return x.rows(); }
};

// The column of each name in `required`, then in `optional` (-1 when absent), in a CSV header.
// Throws InputError at "<path>:1: column k" for a column in neither list (`unknown(name)` is
// the message) or repeated, and at "<path>:1" for a missing required one ("missing column
// 'x' " + missing_of).
std::vector<int> MatchColumns(const std::vector<std::string>& header,
                              const std::vector<std::string>& required,
                              const std::vector<std::string>& optional,
                              const std::function<std::string(const std::string&)>& unknown,
                              const std::string& missing_of, const std::string& path);

// Throws InputError with file:line:column for every malformed input.
Dataset ReadDataset(const std::string& path, const SystemDescription& system);

}  // namespace safed
