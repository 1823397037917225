#include "planner/rrt.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/error.h"
#include "common/file_io.h"
#include "common/strict_json.h"
#include "planner/candidates.h"
#include "planner/edge_tube.h"
#include "planner/edge_validator.h"
#include "planner/nearest.h"
#include "planner/samplers.h"
#include "planner/tube_precheck.h"

namespace safed::planner {

bool PlannerOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(dt_s > 0) || !std::isfinite(dt_s))
    return fail("dt_s must be positive, got " + std::to_string(dt_s));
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
  if (!NetworkKernelSupported(network_kernel)) {
    return fail(std::string("network_kernel ") + NetworkKernelName(network_kernel) +
                " is not supported by this processor");
  }
  return true;
}

PlannerOptions PlannerOptionsFromJson(const nlohmann::json& j, const std::string& where,
                                      PlannerOptions o) {
  strict::StrictObject s(j, where, "planner");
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
  o.tube_precheck = s.BoolOr("tube_precheck", o.tube_precheck);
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
  if (start.size() != nx)
    return fail("the start has " + std::to_string(start.size()) + " coordinates, the model " +
                std::to_string(nx));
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
    if (tube->projections && !SamePositions(*model, scenario->workspace)) {
      return fail("the tube's position projection is for the states " +
                  IndexList(model->position_indices) + ", the scenario's workspace positions are " +
                  IndexList(scenario->workspace.position_indices));
    }
  }
  if (!(scenario->eta0 >= 0)) return fail("eta0 must be >= 0");
  if (tube && tube->stationary && kind != PlannerKind::kNaive && scenario->eta0 != 0) {
    return fail(
        "the flat controller's tube holds for runs that start on the nominal: eta0 must be 0");
  }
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
       std::to_string(rejected_feedback) + ", the caller's extra check " +
       std::to_string(rejected_extra_check) + "; dead-end nodes retired " +
       std::to_string(retired_nodes) + "\n";
  return s;
}

TerminationCondition::TerminationCondition(std::int64_t max_iterations, double max_wall_time_s,
                                           std::function<bool()> stop_requested)
    : max_iterations_(max_iterations),
      max_wall_time_s_(max_wall_time_s),
      stop_requested_(std::move(stop_requested)),
      start_(std::chrono::steady_clock::now()) {}

double TerminationCondition::ElapsedS() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string TerminationCondition::Reason(std::int64_t iteration) const {
  if ((iteration & 15) != 0) return "";
  if (max_wall_time_s_ > 0 && ElapsedS() > max_wall_time_s_) {
    return "wall-time budget of " + FormatDouble(max_wall_time_s_) + " s used up";
  }
  if (stop_requested_ && stop_requested_()) return "stopped at the caller's request";
  return "";
}

std::string TerminationCondition::IterationsUsedUp() const {
  return "no node reached the goal ball within " + std::to_string(max_iterations_) + " iterations";
}

namespace {

struct Node {
  int parent = -1;
  Eigen::VectorXd u;        // the input of the edge into this node
  EdgeTrajectory edge;      // from the parent's state to this node's (empty for the root)
  std::vector<double> eta;  // along the edge (eta.back() is the node's)
  int failures = 0;         // consecutive iterations without an admissible edge from here
  Eigen::VectorXd x() const { return edge.x.row(edge.x.rows() - 1).transpose(); }
};

// What became of a candidate of an iteration.
enum class Outcome { kAdmitted, kRefused, kSkipped, kNoProgress };

std::vector<int> NearestIndices(const PlanProblem& p, const PlannerOptions& o) {
  std::vector<int> nn =
      o.nearest_indices.empty() ? p.scenario->workspace.position_indices : o.nearest_indices;
  for (int k : nn) {
    if (k < 0 || k >= p.model->nx) {
      throw InputError("nearest_indices: " + std::to_string(k) + " is not a state coordinate",
                       "planner options");
    }
  }
  return nn;
}

class Rrt {
 public:
  Rrt(const PlanProblem& p, const PlannerOptions& o)
      : c_(p, o),
        p_(p),
        o_(o),
        w_(p.scenario->workspace),
        default_states_(c_),
        default_controls_(c_),
        propagator_(c_, NearestIndices(p, o),
                    o.nearest_weights.empty()
                        ? std::vector<double>(NearestIndices(p, o).size(), 1.0)
                        : o.nearest_weights),
        tube_(c_),
        validator_(c_, p.extra_edge_check),
        xn_(p.model->nx) {}

  PlanResult Run(Rng& rng);

 private:
  // The reason the start or the goal is refused (with its status), or empty.
  std::string StartRefusal(double eta0, PlanStatus* status) const;
  bool StartTubeInside(double eta0) const;
  // One iteration (paper Algorithm 1, lines 3-14): the node nearest a target, k candidates
  // from it, the first admissible one joins the tree. The new node when it reaches the goal
  // ball, else -1.
  int Iterate(Rng& rng, NearestIndex* index, PlanSummary* s);
  Outcome Admit(Candidate* c, double d2_near, double eta_n, PlanSummary* s);
  // Adds candidate c from node `parent`; the new node when it reaches the goal ball, else -1.
  int AddNode(int parent, Candidate* c, NearestIndex* index, PlanSummary* s);
  Eigen::VectorXd Target(Rng& rng);
  void Control(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u);
  double GoalDistance(const Eigen::VectorXd& x) const;
  Plan Extract(int goal_node, std::int64_t iterations) const;
  PlanTree Tree() const;

  const PlannerContext c_;
  const PlanProblem& p_;
  const PlannerOptions& o_;
  const Workspace& w_;
  DefaultStateSampler default_states_;
  DefaultControlSampler default_controls_;
  CandidatePropagator propagator_;
  EdgeTube tube_;
  EdgeValidator validator_;
  std::vector<Node> nodes_;
  std::vector<double> eta_;
  Eigen::VectorXd xn_;
};

Eigen::VectorXd Rrt::Target(Rng& rng) {
  StateSampler& sampler = p_.state_sampler ? *p_.state_sampler : default_states_;
  const Eigen::VectorXd xd = sampler.Sample(rng);
  if (xd.size() != p_.model->nx || !xd.allFinite()) {
    throw InputError("the state sampler returned " + std::to_string(xd.size()) +
                         " coordinates (finite: " + (xd.allFinite() ? "yes" : "no") +
                         "), the model has " + std::to_string(p_.model->nx),
                     "planner parts");
  }
  return xd;
}

void Rrt::Control(Rng& rng, const Eigen::VectorXd& x_n, double eta_n, Eigen::VectorXd* u) {
  ControlSampler& sampler = p_.control_sampler ? *p_.control_sampler : default_controls_;
  sampler.Sample(rng, x_n, eta_n, u);
  if (u->size() != p_.model->nu) {
    throw InputError("the control sampler returned " + std::to_string(u->size()) +
                         " inputs, the model has " + std::to_string(p_.model->nu),
                     "planner parts");
  }
}

double Rrt::GoalDistance(const Eigen::VectorXd& x) const {
  double s = 0.0;
  for (std::size_t i = 0; i < p_.goal.indices.size(); ++i) {
    const double d = x[p_.goal.indices[i]] - p_.goal.center[static_cast<Eigen::Index>(i)];
    s += d * d;
  }
  return std::sqrt(s);
}

bool Rrt::StartTubeInside(double eta0) const {
  const Region& dx = p_.domain->x;
  if (!p_.tube->projections || !dx.is_box()) {
    return dx.ContainsBall(p_.start, StateRadius(eta0, *p_.tube));
  }
  for (Eigen::Index k = 0; k < p_.start.size(); ++k) {
    const double r = StateHalfWidth(eta0, *p_.tube, k);
    if (!(p_.start[k] - r >= dx.lower()[k]) || !(p_.start[k] + r <= dx.upper()[k])) return false;
  }
  return true;
}

std::string Rrt::StartRefusal(double eta0, PlanStatus* status) const {
  *status = PlanStatus::kStartInvalid;
  const double position_radius = c_.tube_collisions ? PositionRadius(eta0, *p_.tube) : 0.0;
  if (!w_.BallFree(w_.Position(p_.start), position_radius)) {
    return c_.tube_collisions ? "the start's tube ball (eta0) is in collision or outside the bounds"
                              : "the start is in collision or outside the bounds";
  }
  if (c_.tube && !StartTubeInside(eta0)) {
    return "the start's tube ball (eta0) is not inside the trusted domain D_x";
  }
  if (c_.tube && !(StateRadius(eta0, *p_.tube) <= p_.tube->delta_u_radius)) {
    return "the start's tube ball (eta0 / sqrt(lambda_min_M) = " +
           FormatDouble(StateRadius(eta0, *p_.tube)) +
           ") is wider than delta_u_radius = " + FormatDouble(p_.tube->delta_u_radius) +
           ", the distance within which delta_u is certified";
  }
  *status = PlanStatus::kGoalInvalid;
  if (p_.goal.indices == w_.position_indices && !w_.BallFree(p_.goal.center, 0.0)) {
    return "the goal centre is in collision or outside the bounds";
  }
  return "";
}

Outcome Rrt::Admit(Candidate* c, double d2_near, double eta_n, PlanSummary* s) {
  if (c->stopped) {  // refused at a grid point in collision
    ++s->rejected_collision;
    return Outcome::kRefused;
  }
  if (!std::isfinite(c->d2) || !c->edge.x.allFinite()) return Outcome::kSkipped;
  if (o_.require_progress && !(c->d2 < d2_near)) {
    ++s->rejected_no_progress;
    return Outcome::kNoProgress;
  }
  propagator_.EndDerivative(c);
  tube_.Compute(c->edge, c->u, eta_n, &eta_);
  switch (validator_.Check(c->edge, eta_, c->u)) {
    case EdgeVerdict::kPass:
      return Outcome::kAdmitted;
    case EdgeVerdict::kCollision:
      ++s->rejected_collision;
      break;
    case EdgeVerdict::kDomain:
      ++s->rejected_domain;
      break;
    case EdgeVerdict::kFeedback:
      ++s->rejected_feedback;
      break;
    case EdgeVerdict::kExtraCheck:
      ++s->rejected_extra_check;
      break;
  }
  return Outcome::kRefused;
}

int Rrt::AddNode(int parent, Candidate* c, NearestIndex* index, PlanSummary* s) {
  nodes_[parent].failures = 0;
  Node node;
  node.parent = parent;
  node.u = c->u;
  node.edge = std::move(c->edge);
  node.eta = std::move(eta_);
  const Eigen::VectorXd x_new = node.x();
  nodes_.push_back(std::move(node));
  index->Add(x_new);
  const double dg = GoalDistance(x_new);
  s->closest_goal_distance = std::min(s->closest_goal_distance, dg);
  return dg <= p_.goal.mu ? static_cast<int>(nodes_.size()) - 1 : -1;
}

int Rrt::Iterate(Rng& rng, NearestIndex* index, PlanSummary* s) {
  const Eigen::VectorXd xd = Target(rng);
  double d2_near = 0.0;
  const int near = index->Nearest(xd, &d2_near);
  const double eta_n = nodes_[near].eta.back();
  {
    const EdgeTrajectory& ne = nodes_[near].edge;
    xn_ = ne.x.row(ne.x.rows() - 1).transpose();
  }
  for (Candidate& c : propagator_.candidates()) Control(rng, xn_, eta_n, &c.u);
  propagator_.Propagate(xn_, xd);
  bool refused = false;  // progress made, but a check failed
  for (int ci : propagator_.order()) {
    Candidate& c = propagator_.candidates()[ci];
    const Outcome outcome = Admit(&c, d2_near, eta_n, s);
    if (outcome == Outcome::kAdmitted) return AddNode(near, &c, index, s);
    if (outcome == Outcome::kNoProgress) break;  // the rest are farther still
    refused = refused || outcome == Outcome::kRefused;
  }
  if (refused && o_.max_extension_failures > 0 &&
      ++nodes_[near].failures >= o_.max_extension_failures) {
    index->Remove(near);
    ++s->retired_nodes;
  }
  return -1;
}

PlanResult Rrt::Run(Rng& rng) {
  const TerminationCondition termination(o_.max_iterations, o_.max_wall_time_s, p_.stop_requested);
  PlanResult result;
  PlanSummary& s = result.summary;
  const double eta0 = c_.tube ? InitialEta(p_.scenario->eta0, *p_.tube) : 0.0;
  auto finish = [&](PlanStatus status, std::string reason) {
    s.status = status;
    s.reason = std::move(reason);
    s.tree_nodes = static_cast<std::int64_t>(nodes_.size());
    s.wall_time_s = termination.ElapsedS();
    if (o_.keep_tree && !nodes_.empty()) {
      result.tree = result.plan && result.plan->tree ? *result.plan->tree : Tree();
    }
    return std::move(result);
  };
  PlanStatus refusal = PlanStatus::kStartInvalid;
  if (std::string why = StartRefusal(eta0, &refusal); !why.empty()) return finish(refusal, why);
  NearestIndex index(NearestIndices(p_, o_), o_.nearest_weights,
                     static_cast<std::size_t>(o_.max_iterations) + 1);
  Node root;
  root.edge.x = p_.start.transpose();
  root.eta = {eta0};
  nodes_.push_back(std::move(root));
  index.Add(p_.start);
  s.closest_goal_distance = GoalDistance(p_.start);
  if (s.closest_goal_distance <= p_.goal.mu) {
    return finish(PlanStatus::kStartInvalid, "the start is already inside the goal ball");
  }
  if (std::string why = TubeCannotFit(c_, eta0); !why.empty()) {
    return finish(PlanStatus::kTubeCannotFit, std::move(why));
  }
  for (std::int64_t it = 1; it <= termination.max_iterations(); ++it) {
    s.iterations = it;
    if (index.active_size() == 0) {
      return finish(PlanStatus::kNoPlanWithinBudget,
                    "every node of the tree is a dead end (no admissible edge in " +
                        std::to_string(o_.max_extension_failures) + " tries from each)");
    }
    if (std::string why = termination.Reason(it); !why.empty()) {
      return finish(PlanStatus::kNoPlanWithinBudget, std::move(why));
    }
    if (const int reached = Iterate(rng, &index, &s); reached >= 0) {
      result.plan = Extract(reached, it);
      return finish(PlanStatus::kSolved, "");
    }
  }
  return finish(PlanStatus::kNoPlanWithinBudget, termination.IterationsUsedUp());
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
  plan.eta[0] = c_.tube ? InitialEta(p_.scenario->eta0, *p_.tube) : 0.0;
  for (std::size_t e = 0; e < path.size(); ++e) {
    const Node& node = nodes_[path[e]];
    for (int k = 1; k <= s; ++k) {
      const int i = static_cast<int>(e) * s + k;
      plan.x_star.row(i) = node.edge.x.row(k);
      plan.eta[i] = c_.tube ? node.eta[k] : 0.0;
      plan.u_star.row(i - 1) = node.u.transpose();
    }
  }
  plan.u_star.row(n - 1) = plan.u_star.row(n - 2);
  if (c_.tube) plan.tube = *p_.tube;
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
    tree.eta[i] = c_.tube ? nodes_[i].eta.back() : 0.0;
  }
  return tree;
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
