#include "planner/samplers.h"

#include <algorithm>

#include "controller/tube.h"

namespace safed::planner {

Eigen::VectorXd DefaultStateSampler::Sample(Rng& rng) {
  const PlanGoal& goal = c_.problem.goal;
  Eigen::VectorXd x = c_.problem.domain->x.Sample(rng);
  if (rng.Uniform01() < c_.options.goal_bias) {
    for (std::size_t i = 0; i < goal.indices.size(); ++i) {
      x[goal.indices[i]] = goal.center[static_cast<Eigen::Index>(i)];
    }
  }
  return x;
}

void DefaultControlSampler::Sample(Rng& rng, const Eigen::VectorXd& x_n, double eta_n,
                                   Eigen::VectorXd* u) {
  const PlanProblem& p = c_.problem;
  if (!c_.tube) {
    u->resize(p.input_lower.size());
    for (Eigen::Index i = 0; i < u->size(); ++i) {
      (*u)[i] = rng.Uniform(p.input_lower[i], p.input_upper[i]);
    }
    return;
  }
  const Region& du = p.domain->u;
  if (du.is_box()) return SampleInBox(rng, x_n, eta_n, u);
  const double r0 = c_.inflate * FeedbackBallRadius(eta_n, *p.tube);
  for (int tries = 0; tries < 64; ++tries) {
    *u = du.Sample(rng);
    bool in_u = true;
    for (Eigen::Index i = 0; i < u->size(); ++i) {
      in_u = in_u && (*u)[i] - r0 >= p.input_lower[i] && (*u)[i] + r0 <= p.input_upper[i];
    }
    if (in_u && du.ContainsBall(*u, r0)) return;
  }
}

void DefaultControlSampler::SampleInBox(Rng& rng, const Eigen::VectorXd& x_n, double eta_n,
                                        Eigen::VectorXd* u) const {
  const PlanProblem& p = c_.problem;
  const Region& du = p.domain->u;
  const Eigen::Index m = p.input_lower.size();
  const bool stationary = p.tube->stationary;
  u->resize(m);
  // At u* = 0 and the node's state: no edge from it has a smaller feedback projection.
  const Eigen::VectorXd half =
      c_.inflate * FeedbackHalfWidths(c_, eta_n, x_n, x_n, Eigen::VectorXd::Zero(m));
  Eigen::VectorXd lo(m), hi(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    lo[i] = std::max(du.lower()[i], p.input_lower[i]);
    hi[i] = std::min(du.upper()[i], p.input_upper[i]);
    if (!(std::max(lo[i] + half[i], -nominal_[i]) <= std::min(hi[i] - half[i], nominal_[i]))) {
      *u = du.Sample(rng);  // no control can pass: D_u as it is
      return;
    }
  }
  // A stationary tube's feedback grows with |u*|: redraw (at most 16 times) the controls whose
  // own widths at the node already leave D_u or U.
  for (int tries = 0; tries < (stationary ? 16 : 1); ++tries) {
    for (Eigen::Index i = 0; i < m; ++i) {
      (*u)[i] = rng.Uniform(std::max(lo[i] + half[i], -nominal_[i]),
                            std::min(hi[i] - half[i], nominal_[i]));
    }
    if (!stationary) return;
    const Eigen::VectorXd own = c_.inflate * FeedbackHalfWidths(c_, eta_n, x_n, x_n, u->cwiseAbs());
    bool fits = true;
    for (Eigen::Index i = 0; i < m && fits; ++i) {
      fits = (*u)[i] - own[i] >= lo[i] && (*u)[i] + own[i] <= hi[i];
    }
    if (fits) return;
  }
}

}  // namespace safed::planner
