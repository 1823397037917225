// The bounded-gain CCM trainer and the disturbance polytope (learn.h, "bounded-gain CCM";
// docs/tracking.md, "Synthesis"): cutting planes over sampled (body-frame) Jacobians around
// SolveBoundedGainSdp (gain_sdp.cc, the only translation unit that includes SDPA).
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "common/error.h"
#include "common/rng.h"
#include "learn/learn.h"

namespace safed::learn {

std::vector<Eigen::VectorXd> DisturbanceVertices(const Eigen::VectorXd& w, int px, int py,
                                                 int sides) {
  const std::string where = "disturbance vertices";
  const int n = static_cast<int>(w.size());
  if (n < 1 || !w.allFinite() || (w.array() < 0.0).any()) {
    throw InputError("w must be finite, >= 0 and non-empty", where);
  }
  const bool pair = px >= 0 || py >= 0;
  if (pair && (px < 0 || py < 0 || px >= n || py >= n || px == py)) {
    throw InputError("position indices " + std::to_string(px) + ", " + std::to_string(py) +
                         " must be distinct and in [0, " + std::to_string(n) + ")",
                     where);
  }
  if (pair && sides < 3) throw InputError("sides must be >= 3", where);
  std::vector<Eigen::VectorXd> bases;
  const double r = pair ? std::hypot(w[px], w[py]) : 0.0;
  if (r > 0.0) {
    const double pi = std::acos(-1.0), radius = r / std::cos(pi / sides);
    for (int k = 0; k < sides; ++k) {
      Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
      v[px] = radius * std::cos(2.0 * pi * k / sides);
      v[py] = radius * std::sin(2.0 * pi * k / sides);
      bases.push_back(v);
    }
  } else {
    bases.push_back(Eigen::VectorXd::Zero(n));
  }
  std::vector<int> others;
  for (int k = 0; k < n; ++k) {
    if (w[k] > 0.0 && !(pair && (k == px || k == py))) others.push_back(k);
  }
  if (others.size() > 20) throw InputError("more than 20 signed components", where);
  std::vector<Eigen::VectorXd> out;
  for (const Eigen::VectorXd& base : bases) {
    for (unsigned mask = 0; mask < (1u << others.size()); ++mask) {
      Eigen::VectorXd v = base;
      for (std::size_t t = 0; t < others.size(); ++t) {
        v[others[t]] = ((mask >> t) & 1u) ? -w[others[t]] : w[others[t]];
      }
      out.push_back(v);
    }
  }
  return out;
}

bool BoundedGainOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!sdp.IsValid(why)) return false;
  if (disturbance.size() < 1 || !disturbance.allFinite() || (disturbance.array() < 0.0).any() ||
      !(disturbance.array() > 0.0).any()) {
    return fail("disturbance must be finite, >= 0 and not all zero");
  }
  if (polygon_sides < 3) return fail("polygon_sides must be >= 3");
  if (input_targets.size() < 1 || !input_targets.allFinite() ||
      !(input_targets.array() > 0.0).all()) {
    return fail("input_targets must be finite and > 0");
  }
  for (const OutputGroup& g : groups) {
    if (g.indices.empty() || !(g.target > 0.0) || !std::isfinite(g.target)) {
      return fail("groups: '" + g.name + "' needs indices and a target > 0");
    }
  }
  if (initial_points < 1) return fail("initial_points must be >= 1");
  if (check_points < 0) return fail("check_points must be >= 0");
  if (add_per_round < 0) return fail("add_per_round must be >= 0");
  if (rounds < 1) return fail("rounds must be >= 1");
  return true;
}

namespace {

void ValidateTrainer(const Dynamics& dyn, const Box& box, const BoundedGainOptions& o) {
  const std::string where = "bounded-gain CCM options";
  std::string why;
  if (!o.IsValid(&why)) throw InputError(why, where);
  const int n = dyn.state_dim(), m = dyn.input_dim();
  if (o.disturbance.size() != n) {
    throw InputError("disturbance has " + std::to_string(o.disturbance.size()) +
                         " entries, the state " + std::to_string(n),
                     where);
  }
  if (o.input_targets.size() != m) {
    throw InputError("input_targets has " + std::to_string(o.input_targets.size()) +
                         " entries, the input " + std::to_string(m),
                     where);
  }
  if (box.lower.size() != n || box.upper.size() != n || !box.lower.allFinite() ||
      !box.upper.allFinite() || (box.lower.array() > box.upper.array()).any()) {
    throw InputError(
        "the state box must be finite, of size " + std::to_string(n) + ", lower <= upper", where);
  }
  if (!dyn.g_is_constant()) throw InputError("g must be constant", where);
  if (o.planar) {
    const Eigen::MatrixXd g = dyn.G(box.lower);
    if (n < 3 || g.topRows(3).cwiseAbs().maxCoeff() != 0.0) {
      throw InputError("planar: states 0, 1 (position) and 2 (heading) must be unactuated", where);
    }
  }
}

nlohmann::json Matrix(const Eigen::MatrixXd& a) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < a.cols(); ++j) row.push_back(a(i, j));
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json Info(const BoundedGainResult& r, const BoundedGainOptions& o, int vertices,
                    const nlohmann::json& history) {
  const GainSdpResult& s = r.sdp;
  const GainSdpSummary& sum = s.summary;
  nlohmann::json info = {
      {"kind", o.planar ? "bounded_gain planar_rotation (SDPA over body-frame Jacobians)"
                        : "bounded_gain constant (SDPA over Jacobians df/dx)"},
      {"feasible", s.feasible},
      {"status", ToString(sum.status)},
      {"message", sum.message},
      {"margin", o.sdp.margin},
      {"w_min", o.sdp.w_min},
      {"w_max", o.sdp.w_max},
      {"lambda_bracket", {o.sdp.lambda_lo, o.sdp.lambda_hi}},
      {"lambda_grid", o.sdp.lambda_grid},
      {"refine_iterations", o.sdp.refine_iterations},
      {"disturbance",
       std::vector<double>(o.disturbance.data(), o.disturbance.data() + o.disturbance.size())},
      {"polygon_sides", o.polygon_sides},
      {"disturbance_vertices", vertices},
      {"seed", o.seed},
      {"states_in_sdp", r.states},
      {"sdpa",
       {{"phase", sum.sdpa_phase},
        {"iterations", sum.iterations},
        {"rates", sum.rates},
        {"solves", sum.solves},
        {"retries", sum.retries},
        {"total_iterations", sum.total_iterations},
        {"solve_seconds", sum.solve_seconds}}},
      {"rounds", history}};
  if (!s.feasible) return info;
  const GainDesignEvaluation& e = s.evaluation;
  nlohmann::json groups = nlohmann::json::array(), inputs = nlohmann::json::array();
  for (std::size_t g = 0; g < o.groups.size(); ++g) {
    groups.push_back({{"name", o.groups[g].name},
                      {"indices", o.groups[g].indices},
                      {"target", o.groups[g].target},
                      {"extent", e.group_extents[g]}});
  }
  for (Eigen::Index i = 0; i < o.input_targets.size(); ++i) {
    inputs.push_back({{"index", i},
                      {"target", o.input_targets[i]},
                      {"extent", e.input_extents[static_cast<std::size_t>(i)]}});
  }
  info.update({{"lambda", s.lambda},
               {"tau", s.tau},
               {"max_ratio", e.max_ratio},
               {"eta_ss", e.eta_ss},
               {"disturbance_norm", e.disturbance_norm},
               {"groups", groups},
               {"inputs", inputs},
               {"max_eig_closed_loop_on_set", e.max_eig_closed_loop},
               {"max_eig_closed_loop_check", r.max_eig_check},
               {"check_violations", r.check_violations},
               {o.planar ? "P" : "W", Matrix(s.w)},
               {"K", Matrix(s.k)},
               {"w_eig_min", e.w_eig_min},
               {"w_eig_max", e.w_eig_max}});
  return info;
}

// States drawn in the box (half of them with the actuated coordinates, the rows where g is
// nonzero, at random faces) and the matrix A whose LMI (C) is the closed-loop condition there.
class Sampler {
 public:
  Sampler(const Dynamics& dyn, const Box& box, const BoundedGainOptions& o,
          const Eigen::MatrixXd& g)
      : dyn_(dyn),
        box_(box),
        planar_(o.planar),
        frame_(Eigen::MatrixXd::Identity(dyn.state_dim(), dyn.state_dim()), 0, 1, 2),
        rng_(o.seed) {
    for (int k = 0; k < dyn.state_dim(); ++k) {
      if (g.row(k).cwiseAbs().maxCoeff() != 0.0) actuated_.push_back(k);
    }
  }
  Eigen::VectorXd Sample() {
    Eigen::VectorXd x = box_.Sample(rng_);
    if (rng_.Uniform01() < 0.5) {
      for (int k : actuated_) x[k] = rng_.Uniform01() < 0.5 ? box_.lower[k] : box_.upper[k];
    }
    return x;
  }
  // The body-frame Jacobian A'(x) (models/planar_metric.h) when planar, df/dx otherwise.
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x) const {
    if (!planar_) return dyn_.DfDx(x);
    return frame_.BodyJacobian(x, dyn_.DfDx(x), dyn_.F(x)[frame_.angle_index()]);
  }

 private:
  const Dynamics& dyn_;
  const Box& box_;
  bool planar_;
  PlanarRotationMetric frame_;
  Rng rng_;
  std::vector<int> actuated_;
};

}  // namespace

BoundedGainResult TrainBoundedGainCcm(const Dynamics& dyn, const Box& box,
                                      const BoundedGainOptions& o) {
  ValidateTrainer(dyn, box, o);
  GainSdpProblem problem;
  problem.b = dyn.G(box.lower);
  problem.disturbance_vertices =
      DisturbanceVertices(o.disturbance, o.planar ? 0 : -1, o.planar ? 1 : -1, o.polygon_sides);
  problem.groups = o.groups;
  problem.input_targets = o.input_targets;
  Sampler sampler(dyn, box, o, problem.b);
  for (int i = 0; i < o.initial_points; ++i) {
    problem.a_set.push_back(sampler.Jacobian(sampler.Sample()));
  }
  BoundedGainResult out;
  nlohmann::json history = nlohmann::json::array();
  for (int round = 0;; ++round) {
    out.sdp = SolveBoundedGainSdp(problem, o.sdp);
    out.states = static_cast<int>(problem.a_set.size());
    for (const std::string& line : out.sdp.summary.log) {
      out.log.push_back("round " + std::to_string(round) + ": " + line);
    }
    if (!out.sdp.feasible) break;
    std::vector<std::pair<double, Eigen::VectorXd>> worst;
    out.max_eig_check = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < o.check_points; ++i) {
      const Eigen::VectorXd x = sampler.Sample();
      const double e = ClosedLoopMaxEigenvalue(sampler.Jacobian(x), problem.b, out.sdp.w, out.sdp.k,
                                               out.sdp.lambda);
      out.max_eig_check = std::max(out.max_eig_check, e);
      if (e > -0.5 * o.sdp.margin) worst.emplace_back(e, x);
    }
    out.check_violations = static_cast<int>(worst.size());
    history.push_back({{"round", round},
                       {"states", out.states},
                       {"lambda", out.sdp.lambda},
                       {"tau", out.sdp.tau},
                       {"max_ratio", out.sdp.evaluation.max_ratio},
                       {"max_eig_closed_loop_check", out.max_eig_check},
                       {"check_violations", out.check_violations}});
    if (worst.empty() || round + 1 >= o.rounds) break;
    std::sort(worst.begin(), worst.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    worst.resize(std::min(worst.size(), static_cast<std::size_t>(o.add_per_round)));
    for (const auto& w : worst) problem.a_set.push_back(sampler.Jacobian(w.second));
  }
  if (out.sdp.feasible) {
    if (o.planar) {
      out.metric = std::make_unique<PlanarRotationMetric>(out.sdp.w, 0, 1, 2);
    } else {
      out.metric = std::make_unique<ConstantMetric>(out.sdp.w);
    }
    out.gain = std::make_unique<LinearFeedbackGain>(out.sdp.k, *out.metric);
    out.lambda = out.sdp.lambda;
  }
  out.info = Info(out, o, static_cast<int>(problem.disturbance_vertices.size()), history);
  return out;
}

}  // namespace safed::learn
