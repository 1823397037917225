// Reading a dataset CSV (the format written by datasets/generate.h) for a given true system,
// strictly: the header must be exactly the system's (with or without the rollout columns
// traj,t), every field a finite number (common/csv.h), traj a non-negative integer. If the
// manifest FILE.csv.json exists it must name the same system and the CSV's sha256.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "datasets/true_system.h"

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
Dataset ReadDataset(const std::string& path, const TrueSystem& system);

}  // namespace safed
