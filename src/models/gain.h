// The bounded-gain contraction controller's differential feedback (docs/tracking.md, "The
// bounded-gain controller"): delta_u = K(x) delta_x with
//
//   K(x) = K_b F(x)^T,
//
// K_b a constant m x n matrix and F(x) the metric's frame: the identity for a constant metric,
// the planar rotation T(theta) for a rotation-invariant one (models/planar_metric.h, W(x) =
// T P T^T). The controller integrates it along the geodesic gamma from x* to x,
//
//   u = u* + int_0^1 K(gamma(s)) gamma_s(s) ds,
//
// which is K_b (x - x*) for a constant metric. With W(x) = F P F^T, K W K^T = K_b P K_b^T at
// every x, so the feedback's bounds per unit Riemannian distance are constants (docs/
// tracking.md, "Tube projections").
#pragma once

#include <Eigen/Core>
#include <optional>

#include "models/components.h"

namespace safed {

class LinearFeedbackGain {
 public:
  // Throws InputError unless k_body is finite with metric.dim() columns and the metric is
  // constant or has a planar frame (Metric::planar_frame).
  LinearFeedbackGain(Eigen::MatrixXd k_body, const Metric& metric);

  int state_dim() const { return static_cast<int>(k_body_.cols()); }
  int input_dim() const { return static_cast<int>(k_body_.rows()); }
  const Eigen::MatrixXd& k_body() const { return k_body_; }
  const std::optional<PlanarFrame>& frame() const { return frame_; }

  // K(x) (m x n).
  Eigen::MatrixXd K(const Eigen::VectorXd& x) const;

 private:
  Eigen::MatrixXd k_body_;
  std::optional<PlanarFrame> frame_;
};

}  // namespace safed
