// The jackal's structured CCM (models/planar_metric.h) and the constant CCM of nonlinear dynamics
// (quad10d): see learn.h, TrainPlanarCcm and TrainRobustConstantCcm.
#include <algorithm>
#include <limits>
#include <utility>

#include "common/error.h"
#include "common/rng.h"
#include "learn/learn.h"
#include "verify/ccm.h"

namespace safed::learn {

namespace {

// The cutting-plane loop shared by the planar and the constant metric: `jacobian(x)` is the
// matrix A_i whose LMI is the contraction condition at x for a metric built from the SDP's
// W by `make(W)` (the body-frame Jacobian for the planar metric, df/dx for a constant one).
struct LoopResult {
  ConstantCcmResult r;
  int states = 0;
  nlohmann::json history = nlohmann::json::array();
  std::vector<std::string> log;
};

template <class Jacobian, class MakeMetric>
LoopResult CuttingPlanes(const Dynamics& dyn, const Box& dx, const PlanarCcmOptions& o,
                         Jacobian jacobian, MakeMetric make) {
  const int n = dyn.state_dim(), m = dyn.input_dim();
  SAFED_CHECK(dyn.g_is_constant() && dx.lower.size() == n && o.initial_points >= 1 &&
                  o.rounds >= 1 && o.check_points >= 0 && o.add_per_round >= 0,
              "robust CCM options");
  const Eigen::MatrixXd g = dyn.G(dx.lower);
  const Eigen::MatrixXd gp = AnnihilatorOfG(g);
  Rng rng(o.seed);
  auto sample = [&]() {
    Eigen::VectorXd x = dx.Sample(rng);
    if (rng.Uniform01() < 0.5) {
      for (int k = n - m; k < n; ++k) x[k] = rng.Uniform01() < 0.5 ? dx.lower[k] : dx.upper[k];
    }
    return x;
  };
  std::vector<Eigen::MatrixXd> a_set;
  for (int i = 0; i < o.initial_points; ++i) a_set.push_back(jacobian(sample()));
  LoopResult out;
  for (int round = 0;; ++round) {
    out.r = SolveRobustConstantCcm(a_set, g, o.sdp);
    out.states = static_cast<int>(a_set.size());
    for (const std::string& line : out.r.log) {
      out.log.push_back("round " + std::to_string(round) + ": " + line);
    }
    if (!out.r.feasible) return out;
    const auto metric = make(out.r.w);
    std::vector<std::pair<double, Eigen::VectorXd>> worst;
    double max_eig = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < o.check_points; ++i) {
      const Eigen::VectorXd x = sample();
      const double e = MaxEigenvalueC1(dyn, metric, out.r.lambda, x, gp);
      max_eig = std::max(max_eig, e);
      if (e > -0.5 * o.sdp.margin) worst.emplace_back(e, x);
    }
    out.history.push_back({{"round", round},
                           {"states", a_set.size()},
                           {"lambda", out.r.lambda},
                           {"lambda_max_feasible", out.r.lambda_max_feasible},
                           {"max_eig_c1_on_set", out.r.max_eig_c1},
                           {"max_eig_c1_check", max_eig},
                           {"check_violations", worst.size()}});
    if (worst.empty() || round + 1 >= o.rounds) break;
    std::sort(worst.begin(), worst.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    for (std::size_t k = 0; k < worst.size() && k < static_cast<std::size_t>(o.add_per_round);
         ++k) {
      a_set.push_back(jacobian(worst[k].second));
    }
  }
  return out;
}

// `matrix`: the SDP variable's name in the metric ("P" for the planar metric, "W" for a
// constant one), for the eigenvalue keys.
nlohmann::json Info(const std::string& kind, const std::string& matrix, const LoopResult& l,
                    const PlanarCcmOptions& o) {
  if (!l.r.feasible) {
    return {{"feasible", false}, {"states_in_sdp", l.states}, {"rounds", l.history}};
  }
  return {{"kind", kind},
          {"feasible", true},
          {"lambda", l.r.lambda},
          {"lambda_max_feasible", l.r.lambda_max_feasible},
          {"lambda_fraction", o.sdp.lambda_fraction},
          {"cond_max", o.sdp.cond_max},
          {"margin", o.sdp.margin},
          {"states_in_sdp", l.states},
          {matrix + "_eig_min", l.r.w_eig_min},
          {matrix + "_eig_max", l.r.w_eig_max},
          {"rounds", l.history}};
}

}  // namespace

PlanarCcmResult TrainPlanarCcm(const Dynamics& dyn, const Box& dx, const PlanarCcmOptions& o) {
  SAFED_CHECK(dyn.state_dim() >= 3, "planar CCM needs a heading");
  const PlanarRotationMetric frame(Eigen::MatrixXd::Identity(dyn.state_dim(), dyn.state_dim()), 0,
                                   1, 2);
  LoopResult l = CuttingPlanes(
      dyn, dx, o,
      [&](const Eigen::VectorXd& x) {
        return frame.BodyJacobian(x, dyn.DfDx(x), dyn.F(x)[frame.angle_index()]);
      },
      [](const Eigen::MatrixXd& p) { return PlanarRotationMetric(p, 0, 1, 2); });
  PlanarCcmResult out;
  out.states = l.states;
  out.log = std::move(l.log);
  out.info = Info("planar_rotation (robust SDP over sampled body-frame Jacobians)", "P", l, o);
  if (!l.r.feasible) return out;
  out.metric = std::make_unique<PlanarRotationMetric>(l.r.w, 0, 1, 2);
  out.lambda = l.r.lambda;
  return out;
}

ConstantCcmTrainResult TrainRobustConstantCcm(const Dynamics& dyn, const Box& dx,
                                              const PlanarCcmOptions& o) {
  LoopResult l = CuttingPlanes(
      dyn, dx, o, [&](const Eigen::VectorXd& x) { return dyn.DfDx(x); },
      [](const Eigen::MatrixXd& w) { return ConstantMetric(w); });
  ConstantCcmTrainResult out;
  out.states = l.states;
  out.log = std::move(l.log);
  out.info = Info("constant (robust SDP over sampled Jacobians df/dx)", "W", l, o);
  if (!l.r.feasible) return out;
  out.metric = std::make_unique<ConstantMetric>(l.r.w);
  out.lambda = l.r.lambda;
  return out;
}

}  // namespace safed::learn
