#include "controller/tube_shape.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "controller/tube.h"

namespace safed {

namespace {

double RootLambdaMax(const Eigen::MatrixXd& s) {
  if (s.size() == 0) return 0.0;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (s + s.transpose()),
                                                          Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(es.eigenvalues().maxCoeff(), 0.0));
}

Eigen::MatrixXd Select(const Eigen::MatrixXd& p, const std::vector<int>& idx) {
  Eigen::MatrixXd s(idx.size(), idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i)
    for (std::size_t j = 0; j < idx.size(); ++j) s(i, j) = p(idx[i], idx[j]);
  return s;
}

}  // namespace

bool TubeProjections::IsValid(int n, int m, std::string* error) const {
  auto fail = [error](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (state.size() != n || input.size() != m) {
    return fail("tube projections: " + std::to_string(state.size()) + " state and " +
                std::to_string(input.size()) + " input entries, need " + std::to_string(n) +
                " and " + std::to_string(m));
  }
  if (!state.allFinite() || !input.allFinite() || state.minCoeff() < 0 ||
      (m > 0 && input.minCoeff() < 0)) {
    return fail("tube projections must be finite and >= 0");
  }
  if (!(position > 0) || !std::isfinite(position) || !(feedback_norm >= 0) ||
      !std::isfinite(feedback_norm)) {
    return fail("tube projections: position must be finite and > 0, feedback_norm finite");
  }
  if (flat_input.size() != 0 &&
      (flat_input.size() != m || !flat_input.allFinite() || flat_input.minCoeff() < 0)) {
    return fail("tube projections: flat_input must be empty or " + std::to_string(m) +
                " finite values >= 0");
  }
  return true;
}

TubeProjections ExactTubeProjections(const Metric& metric, const LinearFeedbackGain& gain,
                                     const std::vector<int>& position_indices) {
  const int n = metric.dim();
  const std::string where = "tube projections";
  if (gain.state_dim() != n) {
    throw InputError("the gain has " + std::to_string(gain.state_dim()) +
                         " columns, the metric dimension " + std::to_string(n),
                     where);
  }
  const auto frame = metric.planar_frame();
  if (!metric.is_constant() && !frame) {
    throw InputError("exact projections need a constant or rotation-invariant metric, not '" +
                         metric.kind() + "'",
                     where);
  }
  for (int k : position_indices) {
    if (k < 0 || k >= n)
      throw InputError("position index " + std::to_string(k) + " outside the state", where);
  }
  // P: W at theta = 0 (W itself for a constant metric).
  const Eigen::MatrixXd p = metric.W(Eigen::VectorXd::Zero(n));
  TubeProjections t;
  t.state = p.diagonal().cwiseMax(0.0).cwiseSqrt();
  if (frame) {
    const double plane = RootLambdaMax(Select(p, {frame->px, frame->py}));
    t.state[frame->px] = t.state[frame->py] = plane;
    std::vector<int> sorted = position_indices, want = {frame->px, frame->py};
    std::sort(sorted.begin(), sorted.end());
    std::sort(want.begin(), want.end());
    if (sorted != want) {
      throw InputError(
          "a rotation-invariant metric's projections need the workspace positions "
          "to be its plane (" +
              std::to_string(frame->px) + ", " + std::to_string(frame->py) + ")",
          where);
    }
    t.position = plane;
  } else {
    t.position = RootLambdaMax(Select(p, position_indices));
  }
  const Eigen::MatrixXd kpk = gain.k_body() * p * gain.k_body().transpose();
  t.input = kpk.diagonal().cwiseMax(0.0).cwiseSqrt();
  t.feedback_norm = RootLambdaMax(kpk);
  return t;
}

double DisturbanceTermOverBox(const Metric& metric, const DisturbanceBound& w,
                              const Eigen::VectorXd& x_lo, const Eigen::VectorXd& x_hi,
                              const Eigen::VectorXd& u_lo, const Eigen::VectorXd& u_hi,
                              double phi) {
  SAFED_CHECK(metric.is_constant() || metric.planar_frame().has_value(),
              "disturbance term over a box: constant or rotation-invariant metric");
  Eigen::VectorXd ub;
  try {  // a box whose interval bound overflows (or a non-finite box): no finite term
    ub = w.UpperBoundOverBox(x_lo, x_hi, u_lo, u_hi);
  } catch (const InputError&) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (!ub.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::VectorXd v = (ub.array().max(0.0) + phi).matrix();
  const DisturbanceBox box = TubeDisturbanceBox(metric, x_lo, v);
  return MaxMNormOverBox(box.m, box.half_widths);
}

TubeStepResult TubeStepOverSet(const Metric& metric, const DisturbanceBound& w,
                               const TubeConstants& c, const Eigen::VectorXd& x_a,
                               const Eigen::VectorXd& x_b, const Eigen::VectorXd& bow,
                               const Eigen::VectorXd& u_star, double eta_start, double h) {
  SAFED_CHECK(c.projections.has_value(), "TubeStepOverSet needs the tube's projections");
  const TubeProjections& proj = *c.projections;
  TubeStepResult r;
  r.eta_end = std::numeric_limits<double>::infinity();
  if (!(eta_start >= 0) || !std::isfinite(eta_start)) return r;
  if (c.stationary) {  // the box holds whatever the disturbance term along the step
    r.eta_end = r.radius = eta_start;
    r.iterations = 0;
    return r;
  }
  const Eigen::VectorXd lo = x_a.cwiseMin(x_b) - bow, hi = x_a.cwiseMax(x_b) + bow;
  double radius = eta_start;
  constexpr int kMaxIterations = 30;
  for (r.iterations = 1; r.iterations <= kMaxIterations; ++r.iterations) {
    const double b =
        DisturbanceTermOverBox(metric, w, lo - radius * proj.state, hi + radius * proj.state,
                               u_star - radius * proj.input, u_star + radius * proj.input, c.phi);
    if (!std::isfinite(b)) return r;
    // eta' = -lambda eta + b from eta_start: monotone towards b / lambda.
    const double end = TubeClosedForm(eta_start, b, h, c);
    const double top = std::max(eta_start, end);
    if (top <= radius) {
      r.eta_end = end;
      r.radius = radius;
      r.term = b;
      return r;
    }
    // Allow twice the growth just seen: the term rises little with the radius over one step,
    // so the next try is accepted unless the term is running away.
    radius = eta_start + 2.0 * (top - eta_start) + 1e-12;
  }
  return r;
}

}  // namespace safed
