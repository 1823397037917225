#include "planner/rrt.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "common/error.h"
#include "common/file_io.h"
#include "planner/nearest.h"
#include "planner/propagate.h"
#include "planner/strict_json.h"

namespace safed::planner {

bool PlannerOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(dt_s > 0) || !std::isfinite(dt_s)) return fail("dt_s must be positive, got " + std::to_string(dt_s));
  if (substeps_per_edge < 1 || substeps_per_edge > 10000) {
    return fail("substeps_per_edge must be in [1, 10000]");
  }
  if (!(goal_bias >= 0 && goal_bias <= 1)) return fail("goal_bias must be in [0, 1]");
  if (num_candidate_controls < 1 || num_candidate_controls > 1000) {
    return fail("num_candidate_controls must be in [1, 1000]");
  }
  if (max_iterations < 1 || max_iterations > 100000000) {
    return fail("max_iterations must be in [1, 10^8]");
  }
  if (!(max_wall_time_s >= 0) || !std::isfinite(max_wall_time_s)) {
    return fail("max_wall_time_s must be >= 0 (0: none)");
  }
  if (!nearest_weights.empty() && nearest_weights.size() != nearest_indices.size()) {
    return fail("nearest_weights needs one weight per nearest_indices entry");
  }
  for (double w : nearest_weights) {
    if (!(w > 0) || !std::isfinite(w)) return fail("nearest_weights must be positive");
  }
  if (!(tube_margin_fraction >= 0 && tube_margin_fraction <= 1)) {
    return fail("tube_margin_fraction must be in [0, 1]");
  }
  if (max_extension_failures < 0) return fail("max_extension_failures must be >= 0");
  return true;
}

PlannerOptions PlannerOptionsFromJson(const nlohmann::json& j, const std::string& where,
                                      PlannerOptions o) {
  internal::StrictObject s(j, where, "planner");
  o.dt_s = s.NumberOr("dt_s", o.dt_s);
  o.substeps_per_edge = static_cast<int>(s.IntegerOr("substeps_per_edge", o.substeps_per_edge));
  o.goal_bias = s.NumberOr("goal_bias", o.goal_bias);
  o.num_candidate_controls =
      static_cast<int>(s.IntegerOr("num_candidate_controls", o.num_candidate_controls));
  o.max_iterations = s.IntegerOr("max_iterations", o.max_iterations);
  o.max_wall_time_s = s.NumberOr("max_wall_time_s", o.max_wall_time_s);
  if (s.Has("nearest_indices")) o.nearest_indices = s.Integers("nearest_indices");
  if (s.Has("nearest_weights")) o.nearest_weights = s.Numbers("nearest_weights");
  o.tube_margin_fraction = s.NumberOr("tube_margin_fraction", o.tube_margin_fraction);
  o.max_extension_failures =
      static_cast<int>(s.IntegerOr("max_extension_failures", o.max_extension_failures));
  o.require_progress = s.BoolOr("require_progress", o.require_progress);
  o.keep_tree = s.BoolOr("keep_tree", o.keep_tree);
  s.Finish();
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, s.Where());
  return o;
}

bool PlanProblem::IsValid(PlannerKind kind, std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!model || !model->dynamics || !model->disturbance || !model->metric) {
    return fail("no model");
  }
  if (!domain) return fail("no trusted domain (the planners sample it)");
  if (!scenario) return fail("no scenario");
  const int nx = model->nx, nu = model->nu;
  if (domain->x.dim() != nx || domain->u.dim() != nu) {
    return fail("the trusted domain's dimensions differ from the model's");
  }
  if (start.size() != nx) return fail("the start has " + std::to_string(start.size()) +
                                      " coordinates, the model " + std::to_string(nx));
  for (int k : scenario->workspace.position_indices) {
    if (k < 0 || k >= nx) return fail("a position index is not a state coordinate");
  }
  if (input_lower.size() != nu || input_upper.size() != nu ||
      (input_lower.array() > input_upper.array()).any()) {
    return fail("the input set U needs nu lower <= upper bounds");
  }
  if (goal.indices.empty() || static_cast<int>(goal.indices.size()) != goal.center.size() ||
      !(goal.mu > 0)) {
    return fail("the goal needs indices, a centre of the same size and mu > 0");
  }
  for (int k : goal.indices) {
    if (k < 0 || k >= nx) return fail("a goal index is not a state coordinate");
  }
  if (kind != PlannerKind::kNaive) {
    if (!tube) return fail("the safed and unsafe planners need the certified tube constants");
    std::string why;
    if (!tube->IsValid(&why)) return fail(why);
    if (!certificate) return fail("the safed and unsafe planners need the certificate reference");
  }
  if (!(scenario->eta0 >= 0)) return fail("eta0 must be >= 0");
  return true;
}

std::string PlanSummary::BriefReport() const {
  std::string s = std::string("status: ") + PlanStatusName(status) + "\n";
  if (!reason.empty()) s += "reason: " + reason + "\n";
  s += "iterations: " + std::to_string(iterations) + ", tree nodes: " + std::to_string(tree_nodes) +
       ", wall time: " + FormatDouble(wall_time_s) + " s\n";
  s += "closest approach to the goal centre: " + FormatDouble(closest_goal_distance) + "\n";
  s += "candidate edges refused: no progress " + std::to_string(rejected_no_progress) +
       ", collision " + std::to_string(rejected_collision) + ", outside D_x " +
       std::to_string(rejected_domain) + ", feedback ball outside D_u (or u outside U) " +
       std::to_string(rejected_feedback) + "; dead-end nodes retired " +
       std::to_string(retired_nodes) + "\n";
  return s;
}

namespace {

enum class EdgeCheck { kPass, kNoProgress, kCollision, kDomain, kFeedback };

struct Node {
  int parent = -1;
  Eigen::VectorXd u;          // the input of the edge into this node
  EdgeTrajectory edge;        // from the parent's state to this node's (empty for the root)
  std::vector<double> eta;    // along the edge (eta.back() is the node's)
  int failures = 0;           // consecutive iterations without an admissible edge from here
  Eigen::VectorXd x() const { return edge.x.row(edge.x.rows() - 1).transpose(); }
};

class Rrt {
 public:
  Rrt(const PlanProblem& p, const PlannerOptions& o) : p_(p), o_(o), w_(p.scenario->workspace) {
    tube_ = o.kind != PlannerKind::kNaive;
    tube_collisions_ = o.kind == PlannerKind::kSafed;
  }

  PlanResult Run(Rng& rng);

 private:
  double Radius(double eta) const {
    return tube_ ? EuclideanRadius(eta, p_.tube->lambda_min_m) : 0.0;
  }
  double GoalDistance(const Eigen::VectorXd& x) const {
    double s = 0.0;
    for (std::size_t i = 0; i < p_.goal.indices.size(); ++i) {
      const double d = x[p_.goal.indices[i]] - p_.goal.center[static_cast<Eigen::Index>(i)];
      s += d * d;
    }
    return std::sqrt(s);
  }
  Eigen::VectorXd SampleState(Rng& rng) const;
  Eigen::VectorXd SampleControl(Rng& rng) const;
  EdgeCheck CheckEdge(const EdgeTrajectory& e, const std::vector<double>& eta,
                      const Eigen::VectorXd& u) const;
  // The tube ball of radius r along the interval [a, b] (state derivatives differing by dxdot,
  // step h) lies in D_x: exactly per coordinate for a box, by one covering ball otherwise.
  bool IntervalInDomain(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                        const Eigen::VectorXd& dxdot, double h, double r) const;
  Plan Extract(int goal_node, std::int64_t iterations) const;
  PlanTree Tree() const;

  const PlanProblem& p_;
  const PlannerOptions& o_;
  const Workspace& w_;
  bool tube_ = true, tube_collisions_ = true;
  std::vector<Node> nodes_;
};

Eigen::VectorXd Rrt::SampleState(Rng& rng) const {
  Eigen::VectorXd x = p_.domain->x.Sample(rng);
  if (rng.Uniform01() < o_.goal_bias) {
    for (std::size_t i = 0; i < p_.goal.indices.size(); ++i) {
      x[p_.goal.indices[i]] = p_.goal.center[static_cast<Eigen::Index>(i)];
    }
  }
  return x;
}

Eigen::VectorXd Rrt::SampleControl(Rng& rng) const {
  if (tube_) return p_.domain->u.Sample(rng);
  Eigen::VectorXd u(p_.input_lower.size());
  for (Eigen::Index i = 0; i < u.size(); ++i) u[i] = rng.Uniform(p_.input_lower[i], p_.input_upper[i]);
  return u;
}

bool Rrt::IntervalInDomain(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                           const Eigen::VectorXd& dxdot, double h, double r) const {
  const Region& dx = p_.domain->x;
  if (dx.is_box()) {  // per coordinate: the interval's range, widened by r and the bow
    const Eigen::ArrayXd bow = 0.25 * h * dxdot.array().abs();
    return ((a.array().min(b.array()) - r - bow) >= dx.lower().array()).all() &&
           ((a.array().max(b.array()) + r + bow) <= dx.upper().array()).all();
  }
  return dx.ContainsBall(0.5 * (a + b), r + 0.5 * (b - a).norm() + 0.25 * h * dxdot.norm());
}

EdgeCheck Rrt::CheckEdge(const EdgeTrajectory& e, const std::vector<double>& eta,
                         const Eigen::VectorXd& u) const {
  const Eigen::Index n = e.x.rows();
  const double h = o_.dt_s / static_cast<double>(n - 1);
  const double inflate = 1.0 + o_.tube_margin_fraction;
  double eta_max = 0.0;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    const Eigen::VectorXd a = e.x.row(k).transpose(), b = e.x.row(k + 1).transpose();
    const double r = inflate * Radius(std::max(eta[k], eta[k + 1]));
    eta_max = std::max({eta_max, eta[k], eta[k + 1]});
    // Collision: the ball covering the interval's tube (or nominal path) in position space.
    const Eigen::VectorXd pa = w_.Position(a), pb = w_.Position(b);
    const Eigen::VectorXd dpa = w_.Position(e.xdot.row(k).transpose());
    const Eigen::VectorXd dpb = w_.Position(e.xdot.row(k + 1).transpose());
    const double cover_p = 0.5 * (pb - pa).norm() + 0.25 * h * (dpb - dpa).norm();
    if (!w_.BallFree(0.5 * (pa + pb), (tube_collisions_ ? r : 0.0) + cover_p)) {
      return EdgeCheck::kCollision;
    }
    if (tube_ && !IntervalInDomain(a, b, (e.xdot.row(k + 1) - e.xdot.row(k)).transpose(), h, r)) {
      return EdgeCheck::kDomain;
    }
  }
  if ((u.array() < p_.input_lower.array()).any() || (u.array() > p_.input_upper.array()).any()) {
    return EdgeCheck::kFeedback;  // outside U (D_u is sampled for safed and unsafe)
  }
  if (tube_) {
    // The feedback ball must lie in D_u and in U (a ball-union D_u can reach past the
    // actuator limits, and the controller never clips).
    const double r_fb = inflate * FeedbackBallRadius(eta_max, *p_.tube);
    if (!p_.domain->u.ContainsBall(u, r_fb) ||
        ((u.array() - r_fb) < p_.input_lower.array()).any() ||
        ((u.array() + r_fb) > p_.input_upper.array()).any()) {
      return EdgeCheck::kFeedback;
    }
  }
  return EdgeCheck::kPass;
}

Plan Rrt::Extract(int goal_node, std::int64_t iterations) const {
  std::vector<int> path;
  for (int i = goal_node; i > 0; i = nodes_[i].parent) path.push_back(i);
  std::reverse(path.begin(), path.end());
  const int s = o_.substeps_per_edge, nx = p_.model->nx, nu = p_.model->nu;
  const int n = static_cast<int>(path.size()) * s + 1;
  Plan plan;
  plan.system = p_.model->system;
  plan.planner = o_.kind;
  plan.seed = p_.seed;
  plan.status = PlanStatus::kSolved;
  plan.iterations = iterations;
  plan.model_sha256 = p_.model_sha256;
  plan.certificate = o_.kind == PlannerKind::kNaive ? std::nullopt : p_.certificate;
  plan.scenario = {p_.scenario->name, p_.scenario->sha256};
  plan.dt_s = o_.dt_s;
  plan.substeps_per_edge = s;
  plan.t_s.resize(n);
  plan.x_star.resize(n, nx);
  plan.u_star.resize(n, nu);
  plan.eta.assign(n, 0.0);
  const double h = o_.dt_s / s;
  for (int i = 0; i < n; ++i) plan.t_s[i] = i * h;
  plan.x_star.row(0) = p_.start.transpose();
  plan.eta[0] = tube_ ? p_.scenario->eta0 : 0.0;
  for (std::size_t e = 0; e < path.size(); ++e) {
    const Node& node = nodes_[path[e]];
    for (int k = 1; k <= s; ++k) {
      const int i = static_cast<int>(e) * s + k;
      plan.x_star.row(i) = node.edge.x.row(k);
      plan.eta[i] = tube_ ? node.eta[k] : 0.0;
      plan.u_star.row(i - 1) = node.u.transpose();
    }
  }
  plan.u_star.row(n - 1) = plan.u_star.row(n - 2);
  if (tube_) plan.tube = *p_.tube;
  plan.eta0 = plan.eta[0];
  plan.goal = p_.goal;
  if (o_.keep_tree) plan.tree = Tree();
  return plan;
}

PlanTree Rrt::Tree() const {
  PlanTree tree;
  const int m = static_cast<int>(nodes_.size());
  tree.parent.resize(m);
  tree.states.resize(m, p_.model->nx);
  tree.eta.resize(m);
  for (int i = 0; i < m; ++i) {
    tree.parent[i] = nodes_[i].parent;
    tree.states.row(i) = nodes_[i].x().transpose();
    tree.eta[i] = tube_ ? nodes_[i].eta.back() : 0.0;
  }
  return tree;
}

PlanResult Rrt::Run(Rng& rng) {
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&t0] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  PlanResult result;
  PlanSummary& s = result.summary;
  const double eta0 = tube_ ? p_.scenario->eta0 : 0.0;
  auto finish = [&](PlanStatus status, std::string reason) {
    s.status = status;
    s.reason = std::move(reason);
    s.tree_nodes = static_cast<std::int64_t>(nodes_.size());
    s.wall_time_s = elapsed();
    if (o_.keep_tree && !nodes_.empty()) {
      result.tree = result.plan && result.plan->tree ? *result.plan->tree : Tree();
    }
    return std::move(result);
  };

  // The start and goal.
  const Eigen::VectorXd p0 = w_.Position(p_.start);
  if (!w_.BallFree(p0, tube_collisions_ ? Radius(eta0) : 0.0)) {
    return finish(PlanStatus::kStartInvalid,
                  tube_collisions_ ? "the start's tube ball (eta0) is in collision or outside the bounds"
                                   : "the start is in collision or outside the bounds");
  }
  if (tube_ && !p_.domain->x.ContainsBall(p_.start, Radius(eta0))) {
    return finish(PlanStatus::kStartInvalid,
                  "the start's tube ball (eta0) is not inside the trusted domain D_x");
  }
  if (p_.goal.indices == w_.position_indices && !w_.BallFree(p_.goal.center, 0.0)) {
    return finish(PlanStatus::kGoalInvalid, "the goal centre is in collision or outside the bounds");
  }

  std::vector<int> nn = o_.nearest_indices.empty() ? w_.position_indices : o_.nearest_indices;
  for (int k : nn) {
    if (k < 0 || k >= p_.model->nx) throw InputError("nearest_indices: " + std::to_string(k) +
                                                     " is not a state coordinate", "planner options");
  }
  NearestIndex index(nn, o_.nearest_weights, static_cast<std::size_t>(o_.max_iterations) + 1);
  Node root;
  root.edge.x = p_.start.transpose();
  root.eta = {eta0};
  nodes_.push_back(std::move(root));
  index.Add(p_.start);
  s.closest_goal_distance = GoalDistance(p_.start);
  if (s.closest_goal_distance <= p_.goal.mu) {
    return finish(PlanStatus::kStartInvalid, "the start is already inside the goal ball");
  }

  struct Candidate {
    Eigen::VectorXd u;
    EdgeTrajectory edge;
    double d2 = 0.0;
  };
  std::vector<Candidate> candidates(o_.num_candidate_controls);
  std::vector<int> order(candidates.size());
  for (std::int64_t it = 1; it <= o_.max_iterations; ++it) {
    s.iterations = it;
    if (index.active_size() == 0) {
      return finish(PlanStatus::kNoPlanWithinBudget,
                    "every node of the tree is a dead end (no admissible edge in " +
                        std::to_string(o_.max_extension_failures) + " tries from each)");
    }
    if (o_.max_wall_time_s > 0 && (it & 15) == 0 && elapsed() > o_.max_wall_time_s) {
      return finish(PlanStatus::kNoPlanWithinBudget,
                    "wall-time budget of " + FormatDouble(o_.max_wall_time_s) + " s used up");
    }
    const Eigen::VectorXd xd = SampleState(rng);
    double d2_near = 0.0;
    const int near = index.Nearest(xd, &d2_near);
    const Eigen::VectorXd xn = nodes_[near].x();
    for (Candidate& c : candidates) {
      c.u = SampleControl(rng);
      c.edge = IntegrateLearnedDyn(*p_.model->dynamics, xn, c.u, o_.dt_s, o_.substeps_per_edge);
      c.d2 = index.SquaredDistance(c.edge.x.row(o_.substeps_per_edge).transpose(), xd);
    }
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return candidates[a].d2 < candidates[b].d2; });
    bool extended = false, refused = false;  // refused: progress made, but a check failed
    for (int ci : order) {
      Candidate& c = candidates[ci];
      if (!std::isfinite(c.d2) || !c.edge.x.allFinite()) continue;
      if (o_.require_progress && !(c.d2 < d2_near)) {
        ++s.rejected_no_progress;
        break;  // the rest are farther still
      }
      std::vector<double> eta;
      if (tube_) {
        eta = TrkErrBnd(*p_.model->metric, *p_.model->disturbance, *p_.tube, c.edge.x, c.u,
                        o_.dt_s, nodes_[near].eta.back());
      } else {
        eta.assign(c.edge.x.rows(), 0.0);
      }
      const EdgeCheck verdict = CheckEdge(c.edge, eta, c.u);
      if (verdict != EdgeCheck::kPass) {
        refused = true;
        if (verdict == EdgeCheck::kCollision) ++s.rejected_collision;
        if (verdict == EdgeCheck::kDomain) ++s.rejected_domain;
        if (verdict == EdgeCheck::kFeedback) ++s.rejected_feedback;
        continue;
      }
      extended = true;
      nodes_[near].failures = 0;
      Node node;
      node.parent = near;
      node.u = c.u;
      node.edge = std::move(c.edge);
      node.eta = std::move(eta);
      const Eigen::VectorXd x_new = node.x();
      nodes_.push_back(std::move(node));
      index.Add(x_new);
      const double dg = GoalDistance(x_new);
      s.closest_goal_distance = std::min(s.closest_goal_distance, dg);
      if (dg <= p_.goal.mu) {
        result.plan = Extract(static_cast<int>(nodes_.size()) - 1, it);
        return finish(PlanStatus::kSolved, "");
      }
      break;
    }
    if (!extended && refused && o_.max_extension_failures > 0 &&
        ++nodes_[near].failures >= o_.max_extension_failures) {
      index.Remove(near);
      ++s.retired_nodes;
    }
  }
  return finish(PlanStatus::kNoPlanWithinBudget,
                "no node reached the goal ball within " + std::to_string(o_.max_iterations) +
                    " iterations");
}

}  // namespace

PlanResult PlanRrt(const PlanProblem& problem, const PlannerOptions& options, Rng& rng) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "planner options");
  if (!problem.IsValid(options.kind, &error)) throw InputError(error, "planning problem");
  Rrt rrt(problem, options);
  return rrt.Run(rng);
}

}  // namespace safed::planner
