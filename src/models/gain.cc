#include "models/gain.h"

#include <string>

#include "common/error.h"

namespace safed {

LinearFeedbackGain::LinearFeedbackGain(Eigen::MatrixXd k_body, const Metric& metric)
    : k_body_(std::move(k_body)), frame_(metric.planar_frame()) {
  const std::string where = "linear feedback gain";
  if (k_body_.cols() != metric.dim() || k_body_.rows() < 1 || !k_body_.allFinite()) {
    throw InputError("K must be a finite m x " + std::to_string(metric.dim()) +
                         " matrix (the metric's dimension), is " + std::to_string(k_body_.rows()) +
                         " x " + std::to_string(k_body_.cols()),
                     where);
  }
  if (!metric.is_constant() && !frame_) {
    throw InputError("a linear gain needs a constant metric or a rotation-invariant one, not '" +
                         metric.kind() + "'",
                     where);
  }
}

Eigen::MatrixXd LinearFeedbackGain::K(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == state_dim(), "linear gain: state size");
  if (!frame_) return k_body_;
  return k_body_ * frame_->T(x, state_dim()).transpose();
}

}  // namespace safed
