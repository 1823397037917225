#include "planner/candidates.h"

#include <cmath>
#include <limits>

namespace safed::planner {

namespace {

// A stable insertion sort by d2 (k is small; no allocation).
void NearestFirst(const std::vector<Candidate>& candidates, std::vector<int>* order) {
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

}  // namespace

CandidatePropagator::CandidatePropagator(const PlannerContext& c, std::vector<int> nn,
                                         std::vector<double> nn_weights)
    : c_(c),
      rk4_(*c.problem.model->dynamics, c.options.network_kernel),
      nn_(std::move(nn)),
      nn_weights_(std::move(nn_weights)),
      candidates_(c.options.num_candidate_controls),
      order_(candidates_.size()),
      fn_(c.problem.model->nx) {
  for (Candidate& cand : candidates_) {
    inputs_.push_back(&cand.u);
    edges_.push_back(&cand.edge);
  }
  const Workspace& w = c.problem.scenario->workspace;
  stop_position_.resize(w.dim());
  in_collision_ = [this, &w](const Eigen::VectorXd& x) {
    for (int j = 0; j < w.dim(); ++j) stop_position_[j] = x[w.position_indices[j]];
    return std::isfinite(stop_position_.sum()) &&
           w.Clearance(stop_position_) < w.robot_radius_m - kStopDepth_m;
  };
}

double CandidatePropagator::SquaredDistance(const Eigen::MatrixXd& m, Eigen::Index row,
                                            const Eigen::VectorXd& b) const {
  double s = 0.0;
  for (std::size_t k = 0; k < nn_.size(); ++k) {
    const double w = nn_weights_[k];
    const double d = w * m(row, nn_[k]) - w * b[nn_[k]];
    s += d * d;
  }
  return s;
}

void CandidatePropagator::Propagate(const Eigen::VectorXd& x_n, const Eigen::VectorXd& x_d) {
  const PlannerOptions& o = c_.options;
  // f(x_n) once for a constant g, and each stage of every candidate in one call.
  const bool shared_drift = c_.problem.model->dynamics->g_is_constant();
  if (shared_drift) rk4_.FreeDrift(x_n, &fn_);
  const auto* stop = o.require_progress ? nullptr : &in_collision_;
  rk4_.IntegrateColumns(x_n, inputs_, o.dt_s, o.substeps_per_edge, edges_,
                        shared_drift ? &fn_ : nullptr, stop, &stopped_);
  for (std::size_t i = 0; i < candidates_.size(); ++i) {
    Candidate& cand = candidates_[i];
    cand.stopped = stopped_[i] != 0;
    cand.d2 = cand.stopped ? std::numeric_limits<double>::infinity()
                           : SquaredDistance(cand.edge.x, o.substeps_per_edge, x_d);
  }
  NearestFirst(candidates_, &order_);
}

}  // namespace safed::planner
