// The jackal's structured CCM (models/planar_metric.h): see learn.h, TrainPlanarCcm.
#include <algorithm>
#include <limits>
#include <utility>

#include "common/error.h"
#include "common/rng.h"
#include "learn/learn.h"
#include "verify/ccm.h"

namespace safed::learn {

PlanarCcmResult TrainPlanarCcm(const Dynamics& dyn, const Box& dx, const PlanarCcmOptions& o) {
  const int n = dyn.state_dim(), m = dyn.input_dim();
  SAFED_CHECK(n >= 3 && dx.lower.size() == n && o.initial_points >= 1 && o.rounds >= 1 &&
                  o.check_points >= 0 && o.add_per_round >= 0,
              "planar CCM options");
  const PlanarRotationMetric frame(Eigen::MatrixXd::Identity(n, n), 0, 1, 2);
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
  auto body = [&](const Eigen::VectorXd& x) {
    return frame.BodyJacobian(x, dyn.DfDx(x), dyn.F(x)[frame.angle_index()]);
  };
  std::vector<Eigen::MatrixXd> a_set;
  for (int i = 0; i < o.initial_points; ++i) a_set.push_back(body(sample()));
  PlanarCcmResult out;
  nlohmann::json history = nlohmann::json::array();
  ConstantCcmResult r;
  for (int round = 0;; ++round) {
    r = SolveRobustConstantCcm(a_set, g, o.sdp);
    out.states = static_cast<int>(a_set.size());
    for (const std::string& line : r.log) {
      out.log.push_back("round " + std::to_string(round) + ": " + line);
    }
    if (!r.feasible) {
      out.info = {{"feasible", false}, {"states_in_sdp", a_set.size()}, {"rounds", history}};
      return out;
    }
    const PlanarRotationMetric metric(r.w, 0, 1, 2);
    std::vector<std::pair<double, Eigen::VectorXd>> worst;
    double max_eig = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < o.check_points; ++i) {
      const Eigen::VectorXd x = sample();
      const double e = MaxEigenvalueC1(dyn, metric, r.lambda, x, gp);
      max_eig = std::max(max_eig, e);
      if (e > -0.5 * o.sdp.margin) worst.emplace_back(e, x);
    }
    history.push_back({{"round", round}, {"states", a_set.size()}, {"lambda", r.lambda},
                       {"lambda_max_feasible", r.lambda_max_feasible},
                       {"max_eig_c1_on_set", r.max_eig_c1}, {"max_eig_c1_check", max_eig},
                       {"check_violations", worst.size()}});
    if (worst.empty() || round + 1 >= o.rounds) break;
    std::sort(worst.begin(), worst.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    for (std::size_t k = 0; k < worst.size() && k < static_cast<std::size_t>(o.add_per_round); ++k) {
      a_set.push_back(body(worst[k].second));
    }
  }
  out.metric = std::make_unique<PlanarRotationMetric>(r.w, 0, 1, 2);
  out.lambda = r.lambda;
  out.info = {{"kind", "planar_rotation (robust SDP over sampled body-frame Jacobians)"},
              {"feasible", true},
              {"lambda", r.lambda},
              {"lambda_max_feasible", r.lambda_max_feasible},
              {"lambda_fraction", o.sdp.lambda_fraction},
              {"cond_max", o.sdp.cond_max},
              {"margin", o.sdp.margin},
              {"states_in_sdp", a_set.size()},
              {"P_eig_min", r.w_eig_min},
              {"P_eig_max", r.w_eig_max},
              {"rounds", history}};
  return out;
}

}  // namespace safed::learn
