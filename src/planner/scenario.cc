#include "planner/scenario.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "common/sha256.h"
#include "common/strict_json.h"

namespace safed::planner {

using strict::StrictObject;

double Obstacle::Distance(const Eigen::VectorXd& p) const {
  switch (kind) {
    case Kind::kBox: {  // the norm of the per-coordinate excess (no temporaries)
      double s = 0.0;
      for (Eigen::Index i = 0; i < p.size(); ++i) {
        const double e = std::max({lower[i] - p[i], p[i] - upper[i], 0.0});
        s += e * e;
      }
      return std::sqrt(s);
    }
    case Kind::kSphere:
      return std::max((p - center).norm() - radius_m, 0.0);
    case Kind::kCylinder: {
      const double radial = std::max((p.head<2>() - center).norm() - radius_m, 0.0);
      if (p.size() < 3) return radial;
      const double axial = std::max({axis_lower - p[2], p[2] - axis_upper, 0.0});
      return std::hypot(radial, axial);
    }
  }
  return 0.0;
}

Eigen::VectorXd Workspace::Position(const Eigen::VectorXd& x) const {
  Eigen::VectorXd p(dim());
  for (int i = 0; i < dim(); ++i) p[i] = x[position_indices[i]];
  return p;
}

double Workspace::Clearance(const Eigen::VectorXd& p) const {
  double c = std::max(((p - lower).array().min((upper - p).array())).minCoeff(), 0.0);
  for (const Obstacle& o : obstacles) c = std::min(c, o.Distance(p));
  return c;
}

bool Workspace::BallFree(const Eigen::VectorXd& p, double radius_m) const {
  return Clearance(p) > radius_m + robot_radius_m;
}

bool DrawRegion::Contains(const Eigen::VectorXd& p) const {
  return (p.array() >= lower.array()).all() && (p.array() <= upper.array()).all();
}

namespace {

constexpr std::uint64_t kStartGoalStream = 0x5354415254474f41ull;  // "STARTGOA"

// A {"lower", "upper"} box of `dim` coordinates with lower <= upper.
std::pair<Eigen::VectorXd, Eigen::VectorXd> ReadBox(StrictObject& o, int dim) {
  Eigen::VectorXd lo = o.Vector("lower", dim);
  Eigen::VectorXd hi = o.Vector("upper", static_cast<int>(lo.size()));
  if (lo.size() == 0) o.Fail("lower", "must not be empty");
  if ((lo.array() > hi.array()).any()) o.Fail("upper", "must be >= lower in every coordinate");
  return {lo, hi};
}

Obstacle ReadObstacle(StrictObject& o, int dim) {
  Obstacle ob;
  const std::string kind = o.String("kind");
  auto radius = [&o] {
    const double r = o.Number("radius_m");
    if (!(r > 0)) o.Fail("radius_m", "must be positive");
    return r;
  };
  if (kind == "box") {
    ob.kind = Obstacle::Kind::kBox;
    std::tie(ob.lower, ob.upper) = ReadBox(o, dim);
  } else if (kind == "sphere") {
    ob.kind = Obstacle::Kind::kSphere;
    ob.center = o.Vector("center", dim);
    ob.radius_m = radius();
  } else if (kind == "cylinder") {
    if (dim < 2) o.Fail("kind", "a cylinder needs at least two position coordinates");
    ob.kind = Obstacle::Kind::kCylinder;
    ob.center = o.Vector("center", 2);
    ob.radius_m = radius();
    if (o.Has("axis_range")) {
      if (dim < 3) o.Fail("axis_range", "needs a third position coordinate");
      const std::vector<double> r = o.Numbers("axis_range", 2);
      if (r[0] > r[1]) o.Fail("axis_range", "must be [lower, upper] with lower <= upper");
      ob.axis_lower = r[0];
      ob.axis_upper = r[1];
    }
  } else {
    o.Fail("kind", "unknown obstacle kind '" + kind + "' (box, sphere, cylinder)");
  }
  o.Finish();
  return ob;
}

// The workspace: position coordinates, bounds, robot radius and obstacles.
void ReadWorkspace(StrictObject* o, int nx, Workspace* w) {
  w->position_indices = o->Integers("position_indices");
  if (w->position_indices.empty() || w->position_indices.size() > 3) {
    o->Fail("position_indices", "needs 1 to 3 state coordinates");
  }
  const int dim = w->dim();
  // The state dimension: from the caller, else from the start or template.
  for (int k : w->position_indices) {
    if (k < 0 || (nx > 0 && k >= nx)) {
      o->Fail("position_indices", "index " + std::to_string(k) + " is not a state coordinate");
    }
  }
  {
    StrictObject b = o->Object("bounds");
    std::tie(w->lower, w->upper) = ReadBox(b, dim);
    b.Finish();
  }
  w->robot_radius_m = o->NumberOr("robot_radius_m", 0.0);
  if (w->robot_radius_m < 0) o->Fail("robot_radius_m", "must be >= 0");
  for (StrictObject& ob : o->Objects("obstacles")) w->obstacles.push_back(ReadObstacle(ob, dim));
}

// The start or the random start and goal box; returns nx, from the start or template if < 0.
int ReadStart(StrictObject* o, int nx, int dim, Scenario* s) {
  if (o->Has("start") == o->Has("random_start_goal")) {
    o->Fail("start", "give exactly one of 'start' and 'random_start_goal'");
  }
  if (o->Has("start")) {
    s->start = o->Vector("start", nx);
    if (nx < 0) nx = static_cast<int>(s->start->size());
  } else {
    StrictObject r = o->Object("random_start_goal");
    RandomStartGoal rs;
    rs.template_state = r.Vector("template", nx);
    if (nx < 0) nx = static_cast<int>(rs.template_state.size());
    std::tie(rs.lower, rs.upper) = ReadBox(r, dim);
    rs.min_distance_m = r.Number("min_distance_m");
    rs.clearance_m = r.NumberOr("clearance_m", 0.0);
    if (rs.min_distance_m < 0) r.Fail("min_distance_m", "must be >= 0");
    if (rs.clearance_m < 0) r.Fail("clearance_m", "must be >= 0");
    r.Finish();
    s->random_start_goal = rs;
  }
  return nx;
}

// The goal ball: its coordinates, center (unless drawn at random) and radius mu.
void ReadGoal(StrictObject* o, int nx, Scenario* s) {
  const Workspace& w = s->workspace;
  {
    StrictObject g = o->Object("goal");
    s->goal.indices = g.Integers("indices");
    if (s->goal.indices.empty()) g.Fail("indices", "must not be empty");
    for (int k : s->goal.indices) {
      if (k < 0 || k >= nx)
        g.Fail("indices", "index " + std::to_string(k) + " is not a state coordinate");
    }
    if (g.Has("center")) {
      s->goal.center = g.Vector("center", static_cast<int>(s->goal.indices.size()));
    } else if (!s->random_start_goal) {
      g.Fail("center", "missing member (required without random_start_goal)");
    } else if (s->goal.indices != w.position_indices) {
      g.Fail("indices", "a random goal is drawn in the position coordinates: use those indices");
    }
    s->goal.mu = g.Number("mu");
    if (!(s->goal.mu > 0)) g.Fail("mu", "must be positive");
    g.Finish();
  }
}

// The optional members: eta0, the input set, the draw regions and the planner options.
void ReadOptionalMembers(StrictObject* o, int nu, int dim, Scenario* s) {
  s->eta0 = o->NumberOr("eta0", 0.0);
  if (s->eta0 < 0) o->Fail("eta0", "must be >= 0");
  if (o->Has("input_set")) {
    StrictObject u = o->Object("input_set");
    s->input_set = ReadBox(u, nu);
    u.Finish();
  }
  if (o->Has("regions")) {
    for (StrictObject& r : o->Objects("regions")) {
      DrawRegion d;
      d.name = r.String("name");
      std::tie(d.lower, d.upper) = ReadBox(r, dim);
      r.Finish();
      s->regions.push_back(d);
    }
  }
  if (o->Has("planner")) {
    s->planner_options = o->Take("planner");
    if (!s->planner_options.is_object()) o->Fail("planner", "must be a JSON object");
  }
}

}  // namespace

Scenario ScenarioFromJsonText(const std::string& text, const std::string& where, int nx, int nu) {
  const nlohmann::json j = strict::ParseJsonText(text, where);
  StrictObject o(j, where, "");
  if (o.String("format") != kScenarioFormat) {
    o.Fail("format", std::string("not '") + kScenarioFormat + "'");
  }
  Scenario s;
  s.source = where;
  s.sha256 = Sha256Hex(text);
  s.name = o.String("name");
  if (s.name.empty()) o.Fail("name", "must not be empty");
  s.system = o.String("system");
  Workspace& w = s.workspace;
  ReadWorkspace(&o, nx, &w);
  const int dim = w.dim();
  nx = ReadStart(&o, nx, dim, &s);
  for (int k : w.position_indices) {
    if (k >= nx) {
      o.Fail("position_indices", "index " + std::to_string(k) + " is not a state coordinate");
    }
  }
  ReadGoal(&o, nx, &s);
  ReadOptionalMembers(&o, nu, dim, &s);
  o.Finish();
  return s;
}

Scenario ReadScenario(const std::string& path, int nx, int nu) {
  return ScenarioFromJsonText(ReadFileBytes(path), path, nx, nu);
}

StartGoal ResolveStartGoal(const Scenario& s, std::uint64_t seed) {
  if (s.start) return {*s.start, s.goal};
  const RandomStartGoal& r = *s.random_start_goal;
  Rng rng(StreamSeed(seed, kStartGoalStream, 0));
  auto draw = [&] {
    Eigen::VectorXd p(r.lower.size());
    for (Eigen::Index i = 0; i < p.size(); ++i) p[i] = rng.Uniform(r.lower[i], r.upper[i]);
    return p;
  };
  for (int attempt = 0; attempt < 100000; ++attempt) {
    const Eigen::VectorXd a = draw(), b = draw();
    if ((a - b).norm() < r.min_distance_m) continue;
    if (!s.workspace.BallFree(a, r.clearance_m) || !s.workspace.BallFree(b, r.clearance_m)) {
      continue;
    }
    StartGoal sg;
    sg.start = r.template_state;
    for (int i = 0; i < s.workspace.dim(); ++i) sg.start[s.workspace.position_indices[i]] = a[i];
    sg.goal = s.goal;
    sg.goal.center = b;
    return sg;
  }
  throw InputError(
      "no start/goal pair found in 10^5 draws (obstacles too dense or "
      "min_distance_m too large)",
      s.source + ": field 'random_start_goal'");
}

double FractionInRegion(const Workspace& w, const DrawRegion& region, const Eigen::MatrixXd& x) {
  if (x.rows() == 0) return 0.0;
  Eigen::Index inside = 0;
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    inside += region.Contains(w.Position(x.row(i).transpose())) ? 1 : 0;
  }
  return static_cast<double>(inside) / static_cast<double>(x.rows());
}

double PathFractionInRegion(const Workspace& w, const DrawRegion& region,
                            const Eigen::MatrixXd& path) {
  double total = 0.0, inside = 0.0;
  for (Eigen::Index i = 0; i + 1 < path.rows(); ++i) {
    const Eigen::VectorXd a = w.Position(path.row(i).transpose());
    const Eigen::VectorXd b = w.Position(path.row(i + 1).transpose());
    const double len = (b - a).norm();
    total += len;
    if (region.Contains(0.5 * (a + b))) inside += len;
  }
  return total > 0 ? inside / total : 0.0;
}

bool SamePositions(const ModelBundle& model, const Workspace& workspace) {
  std::vector<int> a = model.position_indices, b = workspace.position_indices;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  return a == b;
}

std::string IndexList(const std::vector<int>& indices) {
  std::string s = "[";
  for (std::size_t i = 0; i < indices.size(); ++i)
    s += (i ? ", " : "") + std::to_string(indices[i]);
  return s + "]";
}

}  // namespace safed::planner
