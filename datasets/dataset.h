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

// Throws InputError with file:line:column for every malformed input.
Dataset ReadDataset(const std::string& path, const SystemDescription& system);

}  // namespace safed
