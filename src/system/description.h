// A system described by a file: what safed needs to know about a robot to read its data,
// certify a model of it and plan for it, with no simulator (docs/formats.md, "System
// description").
//
// system.json (format "safed-system/1"):
//   {"format": "safed-system/1", "name": "myrobot",
//    "states": [{"name": "px", "unit": "m"}, {"name": "theta", "unit": "rad", "angle": true},
//               ...],
//    "inputs": [{"name": "a", "unit": "m/s^2"}, ...],
//    "data_domain": {"lower": [n], "upper": [n]},   where data was collected (states)
//    "input_set": {"lower": [m], "upper": [m]},     the admissible inputs U
//    "position_indices": [i, j]}                    optional: the states that are the robot's
//                                                   position (1 to 3 of them, distinct)
// "angle" (default false) marks a state that wraps (radians; its domain within [-pi, pi]).
// Names are identifiers ([A-Za-z_][A-Za-z0-9_]*), distinct over states and inputs, and name
// the dataset columns: each state `s` and input `i`, then `xdot_s` for each state (datasets/
// dataset.h); so no name may be "traj", "t" (the rollout columns) or "segment" (a log's) or "xdot_"
// plus a state's name. The system's name is an identifier, every unit non-empty, each box's lower
// below its upper, and position states distinct and not angles. The same object (with its "format")
// is model.json's "system" member, so a bundle carries the description its certificate covers.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/rng.h"

namespace safed {

inline constexpr const char* kSystemFormat = "safed-system/1";

// An axis-aligned box [lower, upper].
struct Box {
  Eigen::VectorXd lower;
  Eigen::VectorXd upper;
  int dim() const { return static_cast<int>(lower.size()); }
  bool Contains(const Eigen::VectorXd& p) const {
    return (p.array() >= lower.array()).all() && (p.array() <= upper.array()).all();
  }
  // A uniform draw from the box (one Rng word per coordinate, in order).
  Eigen::VectorXd Sample(Rng& rng) const;
};

struct SystemVariable {
  std::string name;
  std::string unit;    // free text ("m", "rad/s", "1" for dimensionless)
  bool angle = false;  // states only: wraps into [-pi, pi)
};

struct SystemDescription {
  std::string name;
  std::vector<SystemVariable> states, inputs;
  Box data_domain, input_set;
  std::vector<int> position_indices;  // empty: the system names no position

  int state_dim() const { return static_cast<int>(states.size()); }
  int input_dim() const { return static_cast<int>(inputs.size()); }
  std::vector<std::string> state_names() const;
  std::vector<std::string> input_names() const;
  std::vector<int> angle_indices() const;
  // The dataset columns: states, inputs, then "xdot_<state>" for each state.
  std::vector<std::string> DatasetColumns() const;
  // Throws InputError naming the first violated rule above, located as
  // "<file>: field '<path.member>'" ("states[2].unit").
  void Validate(const std::string& file, const std::string& path = "") const;
};

// Reads a description from JSON strictly (every member checked, unknown members refused);
// `file` locates errors as "<file>: field '<path>'" ("system.states[2].unit").
// The position-index rules above (1 to 3 distinct, non-angle states, or none).
void ValidatePositions(const SystemDescription& d, const std::string& where);

SystemDescription SystemDescriptionFromJson(const nlohmann::json& j, const std::string& file,
                                            const std::string& path = "");
SystemDescription ReadSystemDescription(const std::string& path);
nlohmann::json SystemDescriptionToJson(const SystemDescription& d);

}  // namespace safed
