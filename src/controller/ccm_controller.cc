#include "controller/ccm_controller.h"

#include <cmath>

#include "common/error.h"

namespace safed {

bool CcmControllerOptions::IsValid(std::string* error) const { return geodesic.IsValid(error); }

double ControlStep::distance() const { return std::sqrt(energy); }

namespace {
const GeodesicOptions& CheckedGeodesicOptions(const CcmControllerOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "controller options");
  return options.geodesic;
}
}  // namespace

CcmController::CcmController(const Dynamics& dynamics, const Metric& metric, double lambda,
                             const CcmControllerOptions& options)
    : CcmController(dynamics, metric, nullptr, lambda, options) {}

CcmController::CcmController(const Dynamics& dynamics, const Metric& metric,
                             const LinearFeedbackGain* gain, double lambda,
                             const CcmControllerOptions& options)
    : dynamics_(dynamics),
      metric_(metric),
      gain_(gain),
      lambda_(lambda),
      options_(options),
      solver_(metric, CheckedGeodesicOptions(options)) {
  if (!(lambda_ > 0) || !std::isfinite(lambda_)) {
    throw InputError(
        "contraction rate lambda must be positive and finite, got " + std::to_string(lambda_),
        "controller");
  }
  if (metric_.dim() != dynamics_.state_dim()) {
    throw InputError("metric has dimension " + std::to_string(metric_.dim()) +
                         ", dynamics state dimension " + std::to_string(dynamics_.state_dim()),
                     "controller");
  }
  if (gain_ && (gain_->state_dim() != dynamics_.state_dim() ||
                gain_->input_dim() != dynamics_.input_dim())) {
    throw InputError("gain is " + std::to_string(gain_->input_dim()) + " x " +
                         std::to_string(gain_->state_dim()) + ", the dynamics need " +
                         std::to_string(dynamics_.input_dim()) + " x " +
                         std::to_string(dynamics_.state_dim()),
                     "controller");
  }
}

CcmController::CcmController(const Dynamics& dynamics, const FlatMetric& metric,
                             const FlatFeedbackGain& gain, double lambda,
                             const CcmControllerOptions& options)
    : CcmController(dynamics, metric, nullptr, lambda, options) {
  if (&gain.outputs() != dynamics.flat_outputs() || &metric.outputs() != &gain.outputs()) {
    throw InputError("the flat gain and metric must be on the dynamics' own flat outputs",
                     "controller");
  }
  flat_gain_ = &gain;
  flat_metric_ = &metric;
}

ControlStep CcmController::Compute(const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                                   const Eigen::VectorXd& x) {
  if (flat_gain_) {
    ControlStep step;
    step.u = flat_gain_->Control(x_star, u_star, x);
    step.feedback.u_fb = step.u - u_star;
    step.feedback.feasible = step.u.allFinite();
    const Eigen::VectorXd e = flat_gain_->outputs().Error(x, x_star);
    step.energy = e.dot(flat_metric_->p() * e);
    step.geodesic_status = GeodesicStatus::kStraightLine;
    return step;
  }
  last_ = solver_.Solve(x_star, x, options_.warm_start && have_last_ ? &last_ : nullptr);
  have_last_ = true;
  ControlStep step;
  step.feedback = gain_ ? LinearGainFeedback(*gain_, last_, solver_.weights())
                        : MinNormFeedback(dynamics_, metric_, last_, x_star, u_star, x, lambda_);
  step.u = u_star + step.feedback.u_fb;
  step.energy = last_.energy;
  step.geodesic_status = last_.status;
  step.geodesic_iterations = last_.iterations;
  return step;
}

}  // namespace safed
