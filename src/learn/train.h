// `safed train`: the training driver (no libtorch in this header).
//
// Per system (docs/systems.md):
//   crazyflie  dynamics linear A, B, c by least squares; constant CCM by bisection + Ipopt;
//              w a network by hinge loss.
//   jackal     f a network (MSE on smooth-floor data, --data) with g = [0_{3x2}; I_2];
//              W(px, py, theta) = L L^T + w_lb I from two networks, trained with L1 + L2 + L3;
//              w a network by hinge loss on --disturbance-data (mixed terrain).
// The configuration is JSON; every key must be known, and every value in range (a located
// InputError otherwise). Defaults: DefaultTrainConfig(system).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace safed::learn {

// The systems `safed train` supports.
bool TrainSupported(const std::string& system);

nlohmann::json DefaultTrainConfig(const std::string& system);

// Defaults overlaid by the user's file (`where` names it in errors); validated strictly.
nlohmann::json MergeTrainConfig(const std::string& system, const nlohmann::json& user,
                                const std::string& where);

struct TrainRequest {
  std::string system;
  std::string data;              // training CSV
  std::string disturbance_data;  // optional: w's training CSV (default: data)
  std::string validation_data;   // optional: held-out CSV for quality figures and D
  std::string out_dir;
  std::string config_path;  // optional
  std::uint64_t seed = 1;
  bool quiet = false;
};

// Trains, writes the bundle (temporary folder, then rename) and returns the quality summary
// (also stored in model.json's provenance under "quality").
nlohmann::json RunTraining(const TrainRequest& request);

}  // namespace safed::learn
