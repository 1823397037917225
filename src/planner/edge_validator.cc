#include "planner/edge_validator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "controller/tube.h"

namespace safed::planner {

PlannerContext::PlannerContext(const PlanProblem& p, const PlannerOptions& o)
    : problem(p), options(o) {
  tube = o.kind != PlannerKind::kNaive;
  tube_collisions = o.kind == PlannerKind::kSafed;
  inflate = 1.0 + o.tube_margin_fraction;
  h_s = o.dt_s / static_cast<double>(o.substeps_per_edge);
  x_box = {p.domain->x.bounding_lower(), p.domain->x.bounding_upper()};
}

Eigen::VectorXd FeedbackHalfWidths(const PlannerContext& c, double eta, const Eigen::VectorXd& lo,
                                   const Eigen::VectorXd& hi, const Eigen::VectorXd& u_abs) {
  const TubeConstants& t = *c.problem.tube;
  if (t.stationary) {
    return eta * c.problem.model->dynamics->flat_outputs()->InputHalfWidths(
                     t.projections->flat_input, t.projections->state, lo, hi, u_abs, c.x_box);
  }
  Eigen::VectorXd r(u_abs.size());
  for (Eigen::Index i = 0; i < r.size(); ++i) r[i] = InputHalfWidth(eta, t, i);
  return r;
}

Eigen::VectorXd NominalInputBound(const PlannerContext& c) {
  const Eigen::Index m = c.problem.input_lower.size();
  const FlatFeedbackGain* flat = c.problem.model->flat_gain.get();
  if (!c.tube || !flat || flat->sampling().nominal_input_abs.size() == 0) {
    return Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
  }
  return flat->sampling().nominal_input_abs;
}

namespace {

// The edge's constant control in U.
class InputInU final : public EdgeCheckStep {
 public:
  explicit InputInU(const PlannerContext& c) : c_(c) {}
  EdgeVerdict Check(const CandidateEdge& e) override {
    const PlanProblem& p = c_.problem;
    for (Eigen::Index i = 0; i < e.u.size(); ++i) {
      if (!(e.u[i] >= p.input_lower[i]) || !(e.u[i] <= p.input_upper[i])) {
        return EdgeVerdict::kFeedback;  // outside U (D_u is sampled for safed and unsafe)
      }
    }
    return EdgeVerdict::kPass;
  }

 private:
  const PlannerContext& c_;
};

// A finite tube, within delta_u_radius: delta_u bounds the feedback only within that distance
// of x*, so a wider tube has no certified feedback ball.
class TubeWithinCertifiedRadius final : public EdgeCheckStep {
 public:
  explicit TubeWithinCertifiedRadius(const PlannerContext& c) : c_(c) {}
  EdgeVerdict Check(const CandidateEdge& e) override {
    if (!std::isfinite(e.eta_max)) return EdgeVerdict::kDomain;  // a non-finite tube
    const TubeConstants& t = *c_.problem.tube;
    if (!(c_.inflate * StateRadius(e.eta_max, t) <= t.delta_u_radius))
      return EdgeVerdict::kFeedback;
    return EdgeVerdict::kPass;
  }

 private:
  const PlannerContext& c_;
};

// The feedback around u for the edge's largest eta (inflated) lies in D_u and in U (a
// ball-union D_u can reach past the actuator limits, and the controller never clips), for
// nominal inputs the tube holds for.
class FeedbackInInputDomain final : public EdgeCheckStep {
 public:
  explicit FeedbackInInputDomain(const PlannerContext& c) : c_(c), nominal_(NominalInputBound(c)) {}
  EdgeVerdict Check(const CandidateEdge& e) override {
    const PlanProblem& p = c_.problem;
    const Region& du = p.domain->u;
    const Eigen::VectorXd& u = e.u;
    if ((u.cwiseAbs().array() > nominal_.array()).any()) return EdgeVerdict::kFeedback;
    const double eta = c_.inflate * e.eta_max;
    const Eigen::MatrixXd& x = e.nominal.x;
    const Eigen::VectorXd widths =
        FeedbackHalfWidths(c_, eta, x.colwise().minCoeff().transpose(),
                           x.colwise().maxCoeff().transpose(), u.cwiseAbs());
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      const double r = widths[i];
      if (!(u[i] - r >= p.input_lower[i]) || !(u[i] + r <= p.input_upper[i])) {
        return EdgeVerdict::kFeedback;
      }
      if (du.is_box() && (!(u[i] - r >= du.lower()[i]) || !(u[i] + r <= du.upper()[i]))) {
        return EdgeVerdict::kFeedback;
      }
    }
    if (!du.is_box() && !du.ContainsBall(u, FeedbackBallRadius(eta, *p.tube))) {
      return EdgeVerdict::kFeedback;
    }
    return EdgeVerdict::kPass;
  }

 private:
  const PlannerContext& c_;
  const Eigen::VectorXd nominal_;
};

// The tube over every interval in D_x, from the edge's end backwards (the tube grows along the
// edge; its start is an accepted node).
class TubeInStateDomain final : public EdgeCheckStep {
 public:
  explicit TubeInStateDomain(const PlannerContext& c) : c_(c) {}
  EdgeVerdict Check(const CandidateEdge& e) override {
    for (Eigen::Index k = e.nominal.x.rows() - 2; k >= 0; --k) {
      if (!IntervalInside(e.nominal, k, c_.inflate * std::max(e.eta[k], e.eta[k + 1]))) {
        return EdgeVerdict::kDomain;
      }
    }
    return EdgeVerdict::kPass;
  }

 private:
  bool IntervalInside(const EdgeTrajectory& e, Eigen::Index k, double eta) const {
    const Region& dx = c_.problem.domain->x;
    const TubeConstants& t = *c_.problem.tube;
    const double h = c_.h_s;
    if (dx.is_box()) {
      for (Eigen::Index i = 0; i < e.x.cols(); ++i) {
        const double r = StateHalfWidth(eta, t, i);
        const double a = e.x(k, i), b = e.x(k + 1, i);
        const double bow = 0.25 * h * std::abs(e.xdot(k + 1, i) - e.xdot(k, i));
        if (!(std::min(a, b) - r - bow >= dx.lower()[i]) ||
            !(std::max(a, b) + r + bow <= dx.upper()[i])) {
          return false;
        }
      }
      return true;
    }
    const Eigen::VectorXd a = e.x.row(k).transpose(), b = e.x.row(k + 1).transpose();
    const double bow = 0.25 * h * (e.xdot.row(k + 1) - e.xdot.row(k)).norm();
    return dx.ContainsBall(0.5 * (a + b), StateRadius(eta, t) + 0.5 * (b - a).norm() + bow);
  }

  const PlannerContext& c_;
};

// Every interval collision-free by test (2) or (1) of the header: the tube's position
// projection (safed) or the nominal alone (unsafe, naive), with the robot radius.
class CollisionFree final : public EdgeCheckStep {
 public:
  explicit CollisionFree(const PlannerContext& c) : c_(c), w_(c.problem.scenario->workspace) {
    pa_.resize(w_.dim());
    pb_.resize(w_.dim());
  }
  EdgeVerdict Check(const CandidateEdge& e) override {
    const Eigen::MatrixXd& x = e.nominal.x;
    const Eigen::Index n = x.rows();
    const int d = w_.dim();
    clearance_.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      for (int j = 0; j < d; ++j) pa_[j] = x(k, w_.position_indices[j]);
      clearance_[k] = w_.Clearance(pa_);
    }
    for (Eigen::Index k = n - 2; k >= 0; --k) {
      const double r =
          c_.tube_collisions
              ? PositionRadius(c_.inflate * std::max(e.eta[k], e.eta[k + 1]), *c_.problem.tube)
              : 0.0;
      double chord2 = 0.0, bow2 = 0.0;
      for (int j = 0; j < d; ++j) {
        const int i = w_.position_indices[j];
        pa_[j] = x(k, i);
        pb_[j] = x(k + 1, i);
        const double ch = pb_[j] - pa_[j], dv = e.nominal.xdot(k + 1, i) - e.nominal.xdot(k, i);
        chord2 += ch * ch;
        bow2 += dv * dv;
      }
      const double half_chord = 0.5 * std::sqrt(chord2), bow = 0.25 * c_.h_s * std::sqrt(bow2);
      const double radius = r + w_.robot_radius_m;
      if (0.5 * (clearance_[k] + clearance_[k + 1]) - half_chord - bow > radius) continue;  // (2)
      pm_ = 0.5 * (pa_ + pb_);
      if (!w_.BallFree(pm_, r + half_chord + bow)) return EdgeVerdict::kCollision;  // (1)
    }
    return EdgeVerdict::kPass;
  }

 private:
  const PlannerContext& c_;
  const Workspace& w_;
  Eigen::VectorXd pa_, pb_, pm_;
  std::vector<double> clearance_;
};

}  // namespace

EdgeValidator::EdgeValidator(const PlannerContext& c, EdgeCheckStep* extra) : extra_(extra) {
  steps_.push_back(std::make_unique<InputInU>(c));
  if (c.tube) {
    steps_.push_back(std::make_unique<TubeWithinCertifiedRadius>(c));
    steps_.push_back(std::make_unique<FeedbackInInputDomain>(c));
    steps_.push_back(std::make_unique<TubeInStateDomain>(c));
  }
  steps_.push_back(std::make_unique<CollisionFree>(c));
}

EdgeVerdict EdgeValidator::Check(const EdgeTrajectory& nominal, const std::vector<double>& eta,
                                 const Eigen::VectorXd& u) {
  CandidateEdge e{nominal, eta, u, 0.0};
  for (double v : eta) {
    if (!(v >= 0) || !std::isfinite(v)) {
      e.eta_max = std::numeric_limits<double>::quiet_NaN();
      break;
    }
    e.eta_max = std::max(e.eta_max, v);
  }
  for (const auto& step : steps_) {
    if (const EdgeVerdict v = step->Check(e); v != EdgeVerdict::kPass) return v;
  }
  if (!extra_) return EdgeVerdict::kPass;
  const EdgeVerdict v = extra_->Check(e);
  return v == EdgeVerdict::kPass ? v : EdgeVerdict::kExtraCheck;
}

}  // namespace safed::planner
