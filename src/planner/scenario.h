// Planning scenarios: the workspace (bounds and obstacles in the position coordinates), the
// start, the goal ball, regions to draw, and planner options. Scenario files are JSON, format
// "safed-scenario/1" (datasets/scenarios/<system>.json):
//
//   {"format": "safed-scenario/1", "name": "jackal-arena", "system": "jackal",
//    "position_indices": [0, 1],            state coordinates the obstacles live in
//    "bounds": {"lower": [..], "upper": [..]},   workspace box (positions): outside is collision
//    "robot_radius_m": 0.25,                added to every collision radius (default 0)
//    "obstacles": [{"kind": "box", "lower": [..], "upper": [..]},
//                  {"kind": "sphere", "center": [..], "radius_m": r},
//                  {"kind": "cylinder", "center": [x, y], "radius_m": r,
//                   "axis_range": [lo, hi]}],   vertical: its axis is the third position
//                                               coordinate (2-D positions: a disc; axis_range
//                                               optional, default unbounded)
//    "start": [nx numbers],                  the full start state, or
//    "random_start_goal": {"template": [nx], "lower": [..], "upper": [..],
//                          "min_distance_m": 4, "clearance_m": 0.5},
//                                            start and goal positions drawn from the run's seed
//                                            (uniform in the box, the other coordinates from
//                                            the template), each clear of obstacles by
//                                            clearance_m and at least min_distance_m apart
//    "goal": {"indices": [0, 1], "center": [..], "mu": 0.3},   center optional with random
//    "eta0": 0,                              Riemannian tube bound at the start (default 0)
//    "input_set": {"lower": [nu], "upper": [nu]},  optional: U (default: the model's system
//                                                  description's input_set)
//    "regions": [{"name": "rough patch", "lower": [..], "upper": [..]}],   drawn only
//    "planner": {PlannerOptions members, see planner/rrt.h}}
//
// Collision geometry: a ball B(p, r) in position space is free when its centre is at distance
// greater than r from every obstacle (closed sets) and from the complement of the bounds box.
// Reading is strict (common/strict_json.h): errors name the file and the JSON path.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "models/bundle.h"
#include "planner/plan.h"

namespace safed::planner {

inline constexpr char kScenarioFormat[] = "safed-scenario/1";

struct Obstacle {
  enum class Kind { kBox, kSphere, kCylinder };
  Kind kind = Kind::kBox;
  Eigen::VectorXd lower, upper;  // box
  Eigen::VectorXd center;        // sphere (all position coordinates), cylinder (first two)
  double radius_m = 0.0;         // sphere, cylinder
  double axis_lower = -std::numeric_limits<double>::infinity();  // cylinder, along the
  double axis_upper = std::numeric_limits<double>::infinity();   // third position coordinate

  // Euclidean distance from `p` (position coordinates) to the obstacle; 0 inside.
  double Distance(const Eigen::VectorXd& p) const;
};

// The collision geometry in position space.
struct Workspace {
  std::vector<int> position_indices;
  Eigen::VectorXd lower, upper;  // bounds box
  std::vector<Obstacle> obstacles;
  double robot_radius_m = 0.0;

  int dim() const { return static_cast<int>(position_indices.size()); }
  Eigen::VectorXd Position(const Eigen::VectorXd& x) const;
  // Distance from p to the nearest obstacle or to the outside of the bounds (0 when p is
  // inside an obstacle or outside the bounds). Does not include the robot radius.
  double Clearance(const Eigen::VectorXd& p) const;
  // True when the ball B(p, radius + robot_radius_m) touches no obstacle and lies inside the
  // bounds: Clearance(p) > radius + robot_radius_m.
  bool BallFree(const Eigen::VectorXd& p, double radius_m) const;
};

// A region drawn in pictures and measured in reports (the jackal's rough patch).
struct DrawRegion {
  std::string name;
  Eigen::VectorXd lower, upper;  // a box in position coordinates
  bool Contains(const Eigen::VectorXd& p) const;
};

struct RandomStartGoal {
  Eigen::VectorXd template_state;  // nx
  Eigen::VectorXd lower, upper;    // position box the start and goal are drawn in
  double min_distance_m = 0.0;
  double clearance_m = 0.0;
};

struct Scenario {
  std::string name;
  std::string system;
  std::string source;  // the file it was read from ("" when built in code)
  std::string sha256;  // of the file's bytes
  Workspace workspace;
  std::optional<Eigen::VectorXd> start;  // fixed start, or
  std::optional<RandomStartGoal> random_start_goal;
  PlanGoal goal;  // goal.center empty when drawn at random
  double eta0 = 0.0;
  std::optional<std::pair<Eigen::VectorXd, Eigen::VectorXd>> input_set;  // U (lower, upper)
  std::vector<DrawRegion> regions;
  nlohmann::json planner_options = nlohmann::json::object();  // "planner", checked by rrt.h
};

// Reads and checks a scenario file (structure, sizes, radii > 0, lower <= upper, ...), with
// `state_dim` and `input_dim` of the model it will be planned with (checked when > 0).
// Throws InputError naming the file and the JSON path.
Scenario ReadScenario(const std::string& path, int state_dim = -1, int input_dim = -1);
Scenario ScenarioFromJsonText(const std::string& text, const std::string& where, int state_dim = -1,
                              int input_dim = -1);

struct StartGoal {
  Eigen::VectorXd start;
  PlanGoal goal;
};

// The start and goal of a run: the scenario's own, or drawn for `seed` (a stream of its own,
// independent of the planner's draws) when the scenario has random_start_goal. Deterministic.
// Throws InputError when 10^5 draws find no admissible pair.
StartGoal ResolveStartGoal(const Scenario& scenario, std::uint64_t seed);

// Fraction of `points` (rows: full states) whose position lies in `region`.
double FractionInRegion(const Workspace& workspace, const DrawRegion& region,
                        const Eigen::MatrixXd& points);
// Fraction of the length of the polyline through the positions of `path` (rows: full states)
// that lies in `region` (each segment counted by its midpoint; 0 for a path of zero length).
double PathFractionInRegion(const Workspace& workspace, const DrawRegion& region,
                            const Eigen::MatrixXd& path);

// The bundle's position indices (which the bounded-gain tube's position projection is for)
// are the workspace's, as a set; IndexList formats indices as "[0, 1]".
bool SamePositions(const ModelBundle& model, const Workspace& workspace);
std::string IndexList(const std::vector<int>& indices);

}  // namespace safed::planner
