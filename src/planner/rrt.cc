#include "planner/rrt.h"

#include "controller/tube_shape.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <functional>
#include <limits>
#include <chrono>
#include <cmath>
#include <numeric>

#include "common/error.h"
#include "common/file_io.h"
#include "planner/nearest.h"
#include "planner/propagate.h"
#include "certificates/strict_json.h"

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
    if (tube->projections && !SamePositions(*model, scenario->workspace)) {
      return fail("the tube's position projection is for the states " +
                  IndexList(model->position_indices) + ", the scenario's workspace positions are " +
                  IndexList(scenario->workspace.position_indices));
    }
  }
  if (!(scenario->eta0 >= 0)) return fail("eta0 must be >= 0");
  if (tube && tube->stationary && kind != PlannerKind::kNaive && scenario->eta0 != 0) {
    return fail("the flat controller's tube holds for runs that start on the nominal: eta0 must be 0");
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

// A candidate edge; its buffers persist across iterations (no allocation per candidate).
struct Candidate {
  Eigen::VectorXd u;
  EdgeTrajectory edge;
  double d2 = 0.0;
  bool stopped = false;  // its nominal hit an obstacle at a grid point (refused, not integrated on)
};

class Rrt {
 public:
  Rrt(const PlanProblem& p, const PlannerOptions& o)
      : p_(p), o_(o), w_(p.scenario->workspace), rk4_(*p.model->dynamics, o.network_kernel) {
    tube_ = o.kind != PlannerKind::kNaive;
    tube_collisions_ = o.kind == PlannerKind::kSafed;
    x_box_ = {p.domain->x.bounding_lower(), p.domain->x.bounding_upper()};
    // With a constant metric and a constant w the tube's disturbance term is one number
    // (TrkErrBnd's shortcut, taken once for the run).
    if (tube_ && !p.tube->projections && p.model->metric->is_constant() &&
        p.model->disturbance->kind() == "constant") {
      const Eigen::VectorXd x0 = p.start;
      const Eigen::VectorXd u0 = Eigen::VectorXd::Zero(p.model->nu);
      constant_term_ = TubeDisturbanceTerm(*p.model->metric, *p.model->disturbance, x0, u0,
                                           p.tube->phi);
    }
    if (tube_ && p.model->metric->is_constant()) {
      metric_root_lmax_ = RootLambdaMax(p.start);
    }
    root_lmax_.resize(o.substeps_per_edge + 1);
    const int d = w_.dim();
    pa_.resize(d);
    pb_.resize(d);
    pm_.resize(d);
  }

  PlanResult Run(Rng& rng);

 private:
  double Radius(double eta) const {
    return tube_ ? StateRadius(eta, *p_.tube) : 0.0;
  }
  // The tube's extent in the workspace (its projection on the positions, or its ball).
  double PositionRadius(double eta) const {
    return tube_ ? safed::PositionRadius(eta, *p_.tube) : 0.0;
  }
  double GoalDistance(const Eigen::VectorXd& x) const {
    double s = 0.0;
    for (std::size_t i = 0; i < p_.goal.indices.size(); ++i) {
      const double d = x[p_.goal.indices[i]] - p_.goal.center[static_cast<Eigen::Index>(i)];
      s += d * d;
    }
    return std::sqrt(s);
  }
  // The nearest-neighbour distance (planner/nearest.h's arithmetic) between row `row` of `m`
  // and the full state `b`.
  double SquaredDistance(const Eigen::MatrixXd& m, Eigen::Index row,
                         const Eigen::VectorXd& b) const {
    double s = 0.0;
    for (std::size_t k = 0; k < nn_.size(); ++k) {
      const double w = nn_weights_[k];
      const double d = w * m(row, nn_[k]) - w * b[nn_[k]];
      s += d * d;
    }
    return s;
  }
  Eigen::VectorXd SampleState(Rng& rng) const;
  // x_d from the problem's state sampler or SampleState; InputError for a wrong size.
  Eigen::VectorXd SampleTarget(Rng& rng) const;
  // u_c from the problem's control sampler or SampleControl; InputError for a wrong size.
  void SampleCandidateControl(Rng& rng, const Eigen::VectorXd& x_n, double eta_n,
                              Eigen::VectorXd* u) const;
  void SampleControl(Rng& rng, Eigen::VectorXd* u, double eta_n, const Eigen::VectorXd& x_n) const;
  // The feedback's half-width per input at eta, for nominal states in [lo, hi] and |u*| <= u_abs:
  // the stationary flat tube's bound for that range (FlatOutputs::InputHalfWidths), else the
  // constant projection or ball (InputHalfWidth).
  Eigen::VectorXd InputWidths(double eta, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                              const Eigen::VectorXd& u_abs) const;
  // eta along the edge from eta_start (TrkErrBnd) into *eta.
  void Tube(const Candidate& c, double eta_start, std::vector<double>* eta);
  EdgeCheck CheckEdge(const EdgeTrajectory& e, const std::vector<double>& eta,
                      const Eigen::VectorXd& u);
  // The tube ball of radius r along the interval [k, k+1] of e lies in D_x: exactly per
  // coordinate for a box, by one covering ball otherwise.
  // eta: the tube over the interval, inflated by (1 + tube_margin_fraction).
  bool IntervalInDomain(const EdgeTrajectory& e, Eigen::Index k, double h, double eta) const;
  // The tube's feedback around u, for the largest eta of an edge (inflated), lies in D_u and U.
  bool FeedbackFits(const Eigen::VectorXd& u, double eta, const EdgeTrajectory& e) const;
  // The start's tube in D_x: per state for projections on a box D_x, else the ball.
  bool StartTubeInside(double eta0) const;
  // |u*| bound the tube holds for: the flat gain's nominal inputs, else none (infinity).
  Eigen::VectorXd NominalInputBound() const;
  Plan Extract(int goal_node, std::int64_t iterations) const;
  PlanTree Tree() const;
  // The reason no edge can be kept (rrt.h, kTubeCannotFit), or empty.
  std::string TubeCannotFit(double eta0) const;
  // The same for the bounded-gain tube, output by output (its projections).
  std::string ShapedTubeCannotFit(double eta0) const;

  const PlanProblem& p_;
  const PlannerOptions& o_;
  const Workspace& w_;
  Rk4Integrator rk4_;
  bool tube_ = true, tube_collisions_ = true;
  std::optional<double> constant_term_;
  CoordinateBox x_box_;  // D_x's bounding box (the flat tube's input bound reads it per edge)
  std::vector<int> nn_;
  std::vector<double> nn_weights_;
  std::vector<Node> nodes_;
  // Work vectors of CheckEdge and Tube.
  Eigen::VectorXd pa_, pb_, pm_, xa_;
  std::vector<double> clearance_, terms_;
  std::vector<double> root_lmax_;
  double metric_root_lmax_ = 0.0;  // sqrt(lambda_max(M)) of a constant metric (0: not constant)
  double RootLambdaMax(const Eigen::VectorXd& x) const {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(p_.model->metric->M(x),
                                                             Eigen::EigenvaluesOnly);
    return std::sqrt(std::max(es.eigenvalues().maxCoeff(), 0.0));
  }
};

Eigen::VectorXd Rrt::SampleTarget(Rng& rng) const {
  const Eigen::VectorXd xd = p_.state_sampler ? p_.state_sampler->Sample(rng) : SampleState(rng);
  if (xd.size() != p_.model->nx || !xd.allFinite()) {
    throw InputError("the state sampler returned " + std::to_string(xd.size()) +
                         " coordinates (finite: " + (xd.allFinite() ? "yes" : "no") +
                         "), the model has " + std::to_string(p_.model->nx),
                     "planner parts");
  }
  return xd;
}

void Rrt::SampleCandidateControl(Rng& rng, const Eigen::VectorXd& x_n, double eta_n,
                                 Eigen::VectorXd* u) const {
  if (!p_.control_sampler) return SampleControl(rng, u, eta_n, x_n);
  p_.control_sampler->Sample(rng, x_n, eta_n, u);
  if (u->size() != p_.model->nu) {
    throw InputError("the control sampler returned " + std::to_string(u->size()) +
                         " inputs, the model has " + std::to_string(p_.model->nu),
                     "planner parts");
  }
}

void NearestFirst(const std::vector<Candidate>& candidates, std::vector<int>* order) {
  // A stable insertion sort by d2 (k is small; no allocation).
  for (std::size_t i = 0; i < order->size(); ++i) {
    const int ci = static_cast<int>(i);
    std::size_t j = i;
    while (j > 0 && candidates[ci].d2 < candidates[(*order)[j - 1]].d2) {
      (*order)[j] = (*order)[j - 1];
      --j;
    }
    (*order)[j] = ci;
  }
}

Eigen::VectorXd Rrt::SampleState(Rng& rng) const {
  Eigen::VectorXd x = p_.domain->x.Sample(rng);
  if (rng.Uniform01() < o_.goal_bias) {
    for (std::size_t i = 0; i < p_.goal.indices.size(); ++i) {
      x[p_.goal.indices[i]] = p_.goal.center[static_cast<Eigen::Index>(i)];
    }
  }
  return x;
}

// SampleCandidateControl. Naive: uniform in U. Safed and unsafe: uniform in D_u, but only
// among the controls that can pass the feedback test from this node: an edge's feedback ball
// has radius r_fb >= r0 = (1 + tube_margin_fraction) FeedbackBallRadius(eta_n) (eta starts at
// the node's eta_n), and the ball must lie in D_u and in U, so a control outside
// (D_u and U) shrunk by r0 fails whatever the edge. For a box D_u that set is a box, sampled
// uniformly (when it is empty every control fails: D_u is sampled as it is); for a union of
// balls, D_u is sampled until a draw qualifies (at most 64 draws, then the last is kept). The
// draws that remain are the same distribution as D_u's conditioned on not failing for sure.
Eigen::VectorXd Rrt::InputWidths(double eta, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                                 const Eigen::VectorXd& u_abs) const {
  const TubeConstants& c = *p_.tube;
  if (c.stationary) {
    return eta * p_.model->dynamics->flat_outputs()->InputHalfWidths(
                     c.projections->flat_input, c.projections->state, lo, hi, u_abs, x_box_);
  }
  Eigen::VectorXd r(u_abs.size());
  for (Eigen::Index i = 0; i < r.size(); ++i) r[i] = InputHalfWidth(eta, c, i);
  return r;
}

void Rrt::SampleControl(Rng& rng, Eigen::VectorXd* u, double eta_n, const Eigen::VectorXd& x_n) const {
  if (tube_) {
    const Region& du = p_.domain->u;
    const double inflate = 1.0 + o_.tube_margin_fraction;
    const double r0 = inflate * FeedbackBallRadius(eta_n, *p_.tube);
    const Eigen::Index m = p_.input_lower.size();
    if (du.is_box()) {
      bool empty = false;
      u->resize(m);
      // At u* = 0 and the node's state: no edge from it has a smaller feedback projection.
      const Eigen::VectorXd widths = InputWidths(eta_n, x_n, x_n, Eigen::VectorXd::Zero(m));
      auto half = [&](Eigen::Index i) { return inflate * widths[i]; };
      const Eigen::VectorXd nom = NominalInputBound();
      for (Eigen::Index i = 0; i < m && !empty; ++i) {
        const double lo = std::max(du.lower()[i], p_.input_lower[i]) + half(i);
        const double hi = std::min(du.upper()[i], p_.input_upper[i]) - half(i);
        empty = !(std::max(lo, -nom[i]) <= std::min(hi, nom[i]));
      }
      if (empty) {
        *u = du.Sample(rng);
        return;
      }
      // A stationary tube's feedback grows with |u*|: redraw (at most 16 times) the controls
      // whose own widths at the node already leave D_u or U.
      const Eigen::VectorXd nominal = NominalInputBound();
      for (int tries = 0; tries < (p_.tube->stationary ? 16 : 1); ++tries) {
        for (Eigen::Index i = 0; i < m; ++i) {
          const double lo = std::max(du.lower()[i], p_.input_lower[i]) + half(i);
          const double hi = std::min(du.upper()[i], p_.input_upper[i]) - half(i);
          (*u)[i] = rng.Uniform(std::max(lo, -nominal[i]), std::min(hi, nominal[i]));
        }
        if (!p_.tube->stationary) return;
        const Eigen::VectorXd own = inflate * InputWidths(eta_n, x_n, x_n, u->cwiseAbs());
        bool fits = true;
        for (Eigen::Index i = 0; i < m && fits; ++i) {
          fits = (*u)[i] - own[i] >= std::max(du.lower()[i], p_.input_lower[i]) &&
                 (*u)[i] + own[i] <= std::min(du.upper()[i], p_.input_upper[i]);
        }
        if (fits) return;
      }
      return;
    }
    for (int tries = 0; tries < 64; ++tries) {
      *u = du.Sample(rng);
      bool in_u = true;
      for (Eigen::Index i = 0; i < m; ++i) {
        in_u = in_u && (*u)[i] - r0 >= p_.input_lower[i] && (*u)[i] + r0 <= p_.input_upper[i];
      }
      if (in_u && du.ContainsBall(*u, r0)) return;
    }
    return;
  }
  u->resize(p_.input_lower.size());
  for (Eigen::Index i = 0; i < u->size(); ++i) {
    (*u)[i] = rng.Uniform(p_.input_lower[i], p_.input_upper[i]);
  }
}

void Rrt::Tube(const Candidate& c, double eta_start, std::vector<double>* eta) {
  const Eigen::Index n = c.edge.x.rows();
  if (!tube_) {
    eta->assign(n, 0.0);
    return;
  }
  if (p_.tube->projections) {  // the term bounded over the tube's set (tube_shape.h)
    ShapedTrkErrBnd(*p_.model->metric, *p_.model->disturbance, *p_.tube, c.edge.x, c.edge.xdot,
                    c.u, o_.dt_s, eta_start, eta);
    return;
  }
  if (!constant_term_) {
    // TrkErrBnd's step (the larger end value of the term, the exact solution over the step)
    // plus a Lipschitz margin for the term's excursion between the grid points:
    //   b(y) <= b(x_k) + L_Thetaw d(y, x_k),  d(y, x_k) <= sqrt(lambda_max(M)) |y - x_k|,
    // with |y - x_k| at most half the interval's chord plus its bow (the nearer end), so
    //   b on [t_k, t_k+1] <= max(b_k, b_k+1) + L_Thetaw sqrt(lambda_max(M)) (L/2 + bow).
    // (The finer independent checker otherwise finds the tube understated where a ReLU w
    // turns a corner between grid points.) lambda_max(M) is exact for a constant metric; for
    // another it is the larger of its values at the interval's ends (an estimate: no
    // certificate bounds M from above).
    const Eigen::Index nx = c.edge.x.cols();
    const double h = o_.dt_s / static_cast<double>(n - 1);
    terms_.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      xa_ = c.edge.x.row(k).transpose();
      terms_[k] = TubeDisturbanceTerm(*p_.model->metric, *p_.model->disturbance, xa_, c.u,
                                      p_.tube->phi);
      root_lmax_[k] = metric_root_lmax_ > 0 ? metric_root_lmax_ : RootLambdaMax(xa_);
    }
    eta->resize(n);
    (*eta)[0] = eta_start;
    for (Eigen::Index k = 0; k + 1 < n; ++k) {
      double chord2 = 0.0, dv2 = 0.0;
      for (Eigen::Index i = 0; i < nx; ++i) {
        const double dc = c.edge.x(k + 1, i) - c.edge.x(k, i);
        const double dv = c.edge.xdot(k + 1, i) - c.edge.xdot(k, i);
        chord2 += dc * dc;
        dv2 += dv * dv;
      }
      const double reach = 0.5 * std::sqrt(chord2) + 0.25 * h * std::sqrt(dv2);
      const double margin =
          p_.tube->l_theta_w * std::max(root_lmax_[k], root_lmax_[k + 1]) * reach;
      const double b = std::isfinite(terms_[k]) && std::isfinite(terms_[k + 1])
                           ? std::max(terms_[k], terms_[k + 1]) + margin
                           : std::numeric_limits<double>::quiet_NaN();
      (*eta)[k + 1] = TubeClosedForm((*eta)[k], b, h, *p_.tube);
    }
    return;
  }
  // TrkErrBnd with its constant term: the closed form step by step.
  const double h = o_.dt_s / static_cast<double>(n - 1);
  eta->resize(n);
  (*eta)[0] = eta_start;
  for (Eigen::Index k = 0; k + 1 < n; ++k) {
    (*eta)[k + 1] = TubeClosedForm((*eta)[k], *constant_term_, h, *p_.tube);
  }
}

bool Rrt::IntervalInDomain(const EdgeTrajectory& e, Eigen::Index k, double h, double eta) const {
  const Region& dx = p_.domain->x;
  if (dx.is_box()) {  // per coordinate: the interval's range, widened by the tube and the bow
    const Eigen::VectorXd& lo = dx.lower();
    const Eigen::VectorXd& hi = dx.upper();
    for (Eigen::Index i = 0; i < e.x.cols(); ++i) {
      const double r = StateHalfWidth(eta, *p_.tube, i);
      const double a = e.x(k, i), b = e.x(k + 1, i);
      const double bow = 0.25 * h * std::abs(e.xdot(k + 1, i) - e.xdot(k, i));
      if (!(std::min(a, b) - r - bow >= lo[i]) || !(std::max(a, b) + r + bow <= hi[i])) {
        return false;
      }
    }
    return true;
  }
  const Eigen::VectorXd a = e.x.row(k).transpose(), b = e.x.row(k + 1).transpose();
  const double bow = 0.25 * h * (e.xdot.row(k + 1) - e.xdot.row(k)).norm();
  return dx.ContainsBall(0.5 * (a + b), StateRadius(eta, *p_.tube) + 0.5 * (b - a).norm() + bow);
}

bool Rrt::StartTubeInside(double eta0) const {
  const Region& dx = p_.domain->x;
  if (!p_.tube->projections || !dx.is_box()) return dx.ContainsBall(p_.start, StateRadius(eta0, *p_.tube));
  for (Eigen::Index k = 0; k < p_.start.size(); ++k) {
    const double r = StateHalfWidth(eta0, *p_.tube, k);
    if (!(p_.start[k] - r >= dx.lower()[k]) || !(p_.start[k] + r <= dx.upper()[k])) return false;
  }
  return true;
}

Eigen::VectorXd Rrt::NominalInputBound() const {
  const Eigen::Index m = p_.input_lower.size();
  const FlatFeedbackGain* flat = p_.model->flat_gain.get();
  if (!tube_ || !flat || flat->sampling().nominal_input_abs.size() == 0) {
    return Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
  }
  return flat->sampling().nominal_input_abs;
}

bool Rrt::FeedbackFits(const Eigen::VectorXd& u, double eta, const EdgeTrajectory& e) const {
  const Region& du = p_.domain->u;
  // The flat controller's tube holds for the nominal inputs its sampling names.
  if ((u.cwiseAbs().array() > NominalInputBound().array()).any()) return false;
  const Eigen::VectorXd widths =
      InputWidths(eta, e.x.colwise().minCoeff().transpose(), e.x.colwise().maxCoeff().transpose(),
                  u.cwiseAbs());
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    // Per input: the projection (or the ball's radius) within U, and within a box D_u.
    const double r = widths[i];
    if (!(u[i] - r >= p_.input_lower[i]) || !(u[i] + r <= p_.input_upper[i])) return false;
    if (du.is_box() && (!(u[i] - r >= du.lower()[i]) || !(u[i] + r <= du.upper()[i]))) {
      return false;
    }
  }
  return du.is_box() || du.ContainsBall(u, FeedbackBallRadius(eta, *p_.tube));
}

// The checks, cheapest and likeliest to fail first (the verdict does not depend on the order;
// only which refusal counter an edge lands in does): u in U, the feedback ball (one test per
// edge), then D_x over every interval, then collisions, each from the edge's end backwards
// (the tube and the drift grow along the edge; its start is an accepted node).
//
// Collision of an interval [a, b] (positions, chord length L, bow beta, tube radius r, robot
// radius included in R = r + robot_radius_m): the interval's tube is free when either
//   (1) Clearance(midpoint) > R + L/2 + beta  (one ball covering the interval), or
//   (2) (Clearance(a) + Clearance(b) - L)/2 - beta > R.
// (2): Clearance is 1-Lipschitz, so at a point within beta of the chord point at distance s
// from a it is at least max(c_a - s, c_b - (L - s)) - beta >= (c_a + c_b - L)/2 - beta.
// Either is sufficient; (2) needs no extra clearance evaluation (the grid points' are
// computed once per edge) and is tighter near one convex obstacle, (1) is tried when (2)
// fails.
EdgeCheck Rrt::CheckEdge(const EdgeTrajectory& e, const std::vector<double>& eta,
                         const Eigen::VectorXd& u) {
  const Eigen::Index n = e.x.rows();
  const double h = o_.dt_s / static_cast<double>(n - 1);
  const double inflate = 1.0 + o_.tube_margin_fraction;
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    if (!(u[i] >= p_.input_lower[i]) || !(u[i] <= p_.input_upper[i])) {
      return EdgeCheck::kFeedback;  // outside U (D_u is sampled for safed and unsafe)
    }
  }
  if (tube_) {
    double eta_max = 0.0;
    for (double v : eta) {
      if (!(v >= 0) || !std::isfinite(v)) return EdgeCheck::kDomain;  // a non-finite tube
      eta_max = std::max(eta_max, v);
    }
    // delta_u bounds the feedback only within delta_u_radius of x*: a wider tube has no
    // certified feedback ball (one comparison, before the ball's set tests).
    if (!(inflate * Radius(eta_max) <= p_.tube->delta_u_radius)) return EdgeCheck::kFeedback;
    // The feedback ball must lie in D_u and in U (a ball-union D_u can reach past the
    // actuator limits, and the controller never clips).
    if (!FeedbackFits(u, inflate * eta_max, e)) return EdgeCheck::kFeedback;
    for (Eigen::Index k = n - 2; k >= 0; --k) {
      if (!IntervalInDomain(e, k, h, inflate * std::max(eta[k], eta[k + 1]))) {
        return EdgeCheck::kDomain;
      }
    }
  }
  const int d = w_.dim();
  clearance_.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    for (int j = 0; j < d; ++j) pa_[j] = e.x(k, w_.position_indices[j]);
    clearance_[k] = w_.Clearance(pa_);
  }
  for (Eigen::Index k = n - 2; k >= 0; --k) {
    const double r =
        tube_collisions_ ? PositionRadius(inflate * std::max(eta[k], eta[k + 1])) : 0.0;
    const double radius = r + w_.robot_radius_m;
    double chord2 = 0.0, bow2 = 0.0;
    for (int j = 0; j < d; ++j) {
      const int i = w_.position_indices[j];
      pa_[j] = e.x(k, i);
      pb_[j] = e.x(k + 1, i);
      const double c = pb_[j] - pa_[j], dv = e.xdot(k + 1, i) - e.xdot(k, i);
      chord2 += c * c;
      bow2 += dv * dv;
    }
    const double half_chord = 0.5 * std::sqrt(chord2), bow = 0.25 * h * std::sqrt(bow2);
    if (0.5 * (clearance_[k] + clearance_[k + 1]) - half_chord - bow > radius) continue;  // (2)
    pm_ = 0.5 * (pa_ + pb_);
    if (!w_.BallFree(pm_, r + half_chord + bow)) return EdgeCheck::kCollision;  // (1)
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
  plan.eta[0] = tube_ ? InitialEta(p_.scenario->eta0, *p_.tube) : 0.0;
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

std::string Rrt::TubeCannotFit(double eta0) const {
  const ModelBundle& model = *p_.model;
  if (o_.tube_precheck && tube_ && p_.tube->projections) return ShapedTubeCannotFit(eta0);
  if (!o_.tube_precheck || !tube_ ||
      !DisturbanceTermIsConstant(*model.metric, *model.disturbance)) {
    return "";
  }
  const TubeConstants& c = *p_.tube;
  const double b = TubeDisturbanceTerm(*model.metric, *model.disturbance, p_.start,
                                       Eigen::VectorXd::Zero(model.nu), c.phi);
  if (!std::isfinite(b)) return "";
  const double a = TubeGrowthRate(c);
  // Round-off slack: the planner's own tube takes substeps_per_edge closed-form steps.
  const double eta1 = TubeClosedForm(eta0, b, o_.dt_s, c) * (1.0 - 1e-9);
  // CheckEdge inflates every radius by this factor.
  const double inflate = 1.0 + o_.tube_margin_fraction;
  const std::string head = "no edge can be kept: after one edge (dt_s = " + FormatDouble(o_.dt_s) +
                           " s) the tube is at least eta = " + FormatDouble(eta1) + " (eta0 " +
                           FormatDouble(eta0) + ", disturbance term " + FormatDouble(b) +
                           ", growth rate " + FormatDouble(a) + " 1/s), ";
  // A ball of radius r fits in [lo, hi] only if 2 r <= hi - lo.
  auto too_wide = [](double r, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                     Eigen::Index* k) {
    for (Eigen::Index i = 0; i < lo.size(); ++i) {
      if (2.0 * r > hi[i] - lo[i]) {
        *k = i;
        return true;
      }
    }
    return false;
  };
  auto diameter = [](double r, double width) {
    return "diameter " + FormatDouble(2.0 * r) + " > width " + FormatDouble(width);
  };
  const double r_fb = inflate * FeedbackBallRadius(eta1, c);
  const std::string fb = "whose feedback ball (radius (1 + tube_margin_fraction) delta_u eta / "
                         "sqrt(lambda_min_M) = " + FormatDouble(r_fb) + ") does not fit in ";
  const Region& du = p_.domain->u;
  Eigen::VectorXd ulo = p_.input_lower, uhi = p_.input_upper;
  if (du.is_box()) {
    ulo = ulo.cwiseMax(du.lower());
    uhi = uhi.cwiseMin(du.upper());
  }
  Eigen::Index k = 0;
  if (too_wide(r_fb, ulo, uhi, &k)) {
    return head + fb + (du.is_box() ? "D_u and U" : "U") + ": input " + std::to_string(k) + ", " +
           diameter(r_fb, uhi[k] - ulo[k]);
  }
  if (!du.is_box() && r_fb > du.radius()) {
    return head + fb + "a ball of D_u (radius " + FormatDouble(du.radius()) + ")";
  }
  const double r = inflate * Radius(eta1);
  const std::string ball = "whose tube ball (radius (1 + tube_margin_fraction) eta / "
                           "sqrt(lambda_min_M) = " + FormatDouble(r) + ") does not fit in ";
  const Region& dx = p_.domain->x;
  if (dx.is_box() && too_wide(r, dx.lower(), dx.upper(), &k)) {
    return head + ball + "D_x: state " + std::to_string(k) + ", " +
           diameter(r, dx.upper()[k] - dx.lower()[k]);
  }
  if (!dx.is_box() && r > dx.radius()) {
    return head + ball + "a ball of D_x (radius " + FormatDouble(dx.radius()) + ")";
  }
  if (tube_collisions_ && too_wide(r + w_.robot_radius_m, w_.lower, w_.upper, &k)) {
    return head + ball + "the workspace bounds with the robot radius " +
           FormatDouble(w_.robot_radius_m) + ": position " + std::to_string(k) + ", " +
           diameter(r + w_.robot_radius_m, w_.upper[k] - w_.lower[k]);
  }
  // Every edge from the start holds eta0 at its first point too (the edge checks take the
  // largest eta on the edge).
  const double r01 = inflate * Radius(std::max(eta0, eta1));
  if (!(r01 <= c.delta_u_radius)) {
    return head + "whose tube ball (radius (1 + tube_margin_fraction) max(eta0, eta) / "
                  "sqrt(lambda_min_M) = " + FormatDouble(r01) + ") is wider than delta_u_radius = " +
           FormatDouble(c.delta_u_radius) + ", the distance from x* within which delta_u is certified";
  }
  return "";
}

// A lower bound of the term anywhere: w >= 0, so every disturbance box holds |d| <= phi
// (|d| <= w + phi for a constant w). Every edge then ends with eta at least eta_1 (from eta0;
// every node descends from the start), whose projections, inflated as CheckEdge inflates
// them, must fit: each state in D_x's box, each input in D_u and U, the position (with the
// robot) in the workspace bounds.
std::string Rrt::ShapedTubeCannotFit(double eta0) const {
  const ModelBundle& model = *p_.model;
  const TubeConstants& c = *p_.tube;
  const TubeProjections& pr = *c.projections;
  const bool constant_w = DisturbanceTermIsConstant(*model.metric, *model.disturbance);
  const double b = c.stationary ? 0.0  // the box tube does not grow
                   : constant_w ? TubeDisturbanceTerm(*model.metric, *model.disturbance, p_.start,
                                                    Eigen::VectorXd::Zero(model.nu), c.phi)
                              : DisturbanceTermOverBox(*model.metric,
                                                       ConstantDisturbanceBound(
                                                           Eigen::VectorXd::Zero(model.nx), model.nu),
                                                       p_.start, p_.start,
                                                       Eigen::VectorXd::Zero(model.nu),
                                                       Eigen::VectorXd::Zero(model.nu), c.phi);
  if (!std::isfinite(b)) return "";
  const double eta1 = TubeClosedForm(eta0, b, o_.dt_s, c) * (1.0 - 1e-9);
  const double e = (1.0 + o_.tube_margin_fraction) * eta1;
  const std::string head = "no edge can be kept: after one edge (dt_s = " + FormatDouble(o_.dt_s) +
                           " s) the tube is at least eta = " + FormatDouble(eta1) +
                           " (disturbance term " + FormatDouble(b) + "), whose ";
  auto wider = [](double half, double width) { return !(2.0 * half <= width); };
  const Region& dx = p_.domain->x;
  for (Eigen::Index k = 0; dx.is_box() && k < pr.state.size(); ++k) {
    if (wider(e * pr.state[k], dx.upper()[k] - dx.lower()[k])) {
      return head + "projection on state " + std::to_string(k) + " (half-width " +
             FormatDouble(e * pr.state[k]) + ") does not fit in D_x (width " +
             FormatDouble(dx.upper()[k] - dx.lower()[k]) + ")";
    }
  }
  const Region& du = p_.domain->u;
  // (A stationary tube's feedback depends on the nominal: no constant lower bound to test.)
  for (Eigen::Index i = 0; !c.stationary && i < pr.input.size(); ++i) {
    double lo = p_.input_lower[i], hi = p_.input_upper[i];
    if (du.is_box()) lo = std::max(lo, du.lower()[i]), hi = std::min(hi, du.upper()[i]);
    if (wider(e * pr.input[i], hi - lo)) {
      return head + "feedback projection on input " + std::to_string(i) + " (half-width " +
             FormatDouble(e * pr.input[i]) + ") does not fit in D_u and U (width " +
             FormatDouble(hi - lo) + ")";
    }
  }
  for (Eigen::Index k = 0; tube_collisions_ && k < w_.lower.size(); ++k) {
    if (wider(e * pr.position + w_.robot_radius_m, w_.upper[k] - w_.lower[k])) {
      return head + "position projection (radius " + FormatDouble(e * pr.position) +
             ", with the robot radius) does not fit in the workspace bounds";
    }
  }
  return "";
}

PlanResult Rrt::Run(Rng& rng) {
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&t0] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  PlanResult result;
  PlanSummary& s = result.summary;
  const double eta0 = tube_ ? InitialEta(p_.scenario->eta0, *p_.tube) : 0.0;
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
  if (!w_.BallFree(p0, tube_collisions_ ? PositionRadius(eta0) : 0.0)) {
    return finish(PlanStatus::kStartInvalid,
                  tube_collisions_ ? "the start's tube ball (eta0) is in collision or outside the bounds"
                                   : "the start is in collision or outside the bounds");
  }
  if (tube_ && !StartTubeInside(eta0)) {
    return finish(PlanStatus::kStartInvalid,
                  "the start's tube ball (eta0) is not inside the trusted domain D_x");
  }
  if (tube_ && !(Radius(eta0) <= p_.tube->delta_u_radius)) {
    return finish(PlanStatus::kStartInvalid,
                  "the start's tube ball (eta0 / sqrt(lambda_min_M) = " + FormatDouble(Radius(eta0)) +
                      ") is wider than delta_u_radius = " + FormatDouble(p_.tube->delta_u_radius) +
                      ", the distance within which delta_u is certified");
  }
  if (p_.goal.indices == w_.position_indices && !w_.BallFree(p_.goal.center, 0.0)) {
    return finish(PlanStatus::kGoalInvalid, "the goal centre is in collision or outside the bounds");
  }

  nn_ = o_.nearest_indices.empty() ? w_.position_indices : o_.nearest_indices;
  for (int k : nn_) {
    if (k < 0 || k >= p_.model->nx) throw InputError("nearest_indices: " + std::to_string(k) +
                                                     " is not a state coordinate", "planner options");
  }
  nn_weights_ =
      o_.nearest_weights.empty() ? std::vector<double>(nn_.size(), 1.0) : o_.nearest_weights;
  NearestIndex index(nn_, o_.nearest_weights, static_cast<std::size_t>(o_.max_iterations) + 1);
  Node root;
  root.edge.x = p_.start.transpose();
  root.eta = {eta0};
  nodes_.push_back(std::move(root));
  index.Add(p_.start);
  s.closest_goal_distance = GoalDistance(p_.start);
  if (s.closest_goal_distance <= p_.goal.mu) {
    return finish(PlanStatus::kStartInvalid, "the start is already inside the goal ball");
  }
  if (std::string why = TubeCannotFit(eta0); !why.empty()) {
    return finish(PlanStatus::kTubeCannotFit, std::move(why));
  }

  std::vector<Candidate> candidates(o_.num_candidate_controls);
  std::vector<const Eigen::VectorXd*> inputs;
  std::vector<EdgeTrajectory*> edges;
  for (Candidate& c : candidates) {
    inputs.push_back(&c.u);
    edges.push_back(&c.edge);
  }
  // Without the progress test no candidate needs its end state unless it is kept, so a
  // candidate stops at the first grid point whose nominal position is in collision by more than
  // kStopDepth_m: every planner kind refuses both intervals at such a point (CheckEdge's test
  // (2) needs an endpoint clearance above the robot radius, test (1) a free ball that contains
  // the point's; the depth keeps rounding out of it). The kept edge is the same; the refusal
  // counters are not comparable with the progress test's (a stopped candidate counts as a
  // collision), and a candidate whose integration would turn non-finite after the point now
  // counts as refused rather than skipped (it feeds the dead-end count).
  constexpr double kStopDepth_m = 1e-9;
  std::vector<char> stopped;
  Eigen::VectorXd stop_position(w_.dim());
  const std::function<bool(const Eigen::VectorXd&)> in_collision =
      [this, &stop_position](const Eigen::VectorXd& x) {
        for (int j = 0; j < w_.dim(); ++j) stop_position[j] = x[w_.position_indices[j]];
        return std::isfinite(stop_position.sum()) &&
               w_.Clearance(stop_position) < w_.robot_radius_m - kStopDepth_m;
      };
  const auto* stop = o_.require_progress ? nullptr : &in_collision;
  std::vector<int> order(candidates.size());
  std::vector<double> eta;
  Eigen::VectorXd xn(p_.model->nx), fn(p_.model->nx);
  const bool shared_drift = p_.model->dynamics->g_is_constant();
  const int last = o_.substeps_per_edge;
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
    const Eigen::VectorXd xd = SampleTarget(rng);
    double d2_near = 0.0;
    const int near = index.Nearest(xd, &d2_near);
    {
      const EdgeTrajectory& ne = nodes_[near].edge;
      xn = ne.x.row(ne.x.rows() - 1).transpose();
    }
    for (Candidate& c : candidates) SampleCandidateControl(rng, xn, nodes_[near].eta.back(), &c.u);
    // f(x_n) once for a constant g, and each stage of every candidate in one call.
    if (shared_drift) rk4_.FreeDrift(xn, &fn);
    rk4_.IntegrateColumns(xn, inputs, o_.dt_s, o_.substeps_per_edge, edges,
                          shared_drift ? &fn : nullptr, stop, &stopped);
    for (std::size_t i = 0; i < candidates.size(); ++i) candidates[i].stopped = stopped[i] != 0;
    for (Candidate& c : candidates) {
      c.d2 = c.stopped ? std::numeric_limits<double>::infinity()
                       : SquaredDistance(c.edge.x, last, xd);
    }
    NearestFirst(candidates, &order);
    bool extended = false, refused = false;  // refused: progress made, but a check failed
    for (int ci : order) {
      Candidate& c = candidates[ci];
      if (c.stopped) {  // refused at a grid point in collision
        refused = true;
        ++s.rejected_collision;
        continue;
      }
      if (!std::isfinite(c.d2) || !c.edge.x.allFinite()) continue;
      if (o_.require_progress && !(c.d2 < d2_near)) {
        ++s.rejected_no_progress;
        break;  // the rest are farther still
      }
      rk4_.EndDerivative(c.u, &c.edge);  // only the candidates checked need it
      Tube(c, nodes_[near].eta.back(), &eta);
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
