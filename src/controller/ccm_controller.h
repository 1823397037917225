// The CCM tracking controller u = u* + u_fb (paper Sec. IV-C; docs/method.md item 6):
// at each control step the geodesic from the nominal state x* to the measured state x
// (controller/geodesic.h), warm-started from the previous step's, then either the min-norm
// feedback (controller/feedback.h) that makes its energy decay at rate 2 lambda (the paper's),
// or the bounded-gain feedback integrated along the geodesic (LinearGainFeedback,
// docs/tracking.md), when the controller is given a gain.
//
// Contract: Compute is called once per control step along one trajectory (the warm start
// carries over between calls; Reset before a new trajectory). Not thread-safe (one controller
// per trajectory); the models must outlive it.
#pragma once

#include <Eigen/Core>
#include <string>

#include "controller/feedback.h"
#include "controller/geodesic.h"
#include "models/components.h"
#include "models/flat_outputs.h"

namespace safed {

struct CcmControllerOptions {
  GeodesicOptions geodesic;
  bool warm_start = true;  // seed each geodesic with the previous step's
  bool IsValid(std::string* error) const;
};

struct ControlStep {
  Eigen::VectorXd u;        // u* + u_fb (never clipped: leaving D_u is the caller's event)
  FeedbackResult feedback;  // u_fb, whether the constraint was active, feasibility
  double energy = 0.0;      // geodesic energy E (an upper bound of d(x*, x)^2)
  GeodesicStatus geodesic_status = GeodesicStatus::kStraightLine;
  int geodesic_iterations = 0;
  double distance() const;  // sqrt(energy) >= d(x*, x)
};

class CcmController {
 public:
  // Throws InputError for invalid options, a non-positive lambda or mismatched models.
  CcmController(const Dynamics& dynamics, const Metric& metric, double lambda,
                const CcmControllerOptions& options = {});
  // The bounded-gain controller; `gain` (may be null: min-norm) must outlive the controller
  // and match the models' dimensions (InputError otherwise).
  CcmController(const Dynamics& dynamics, const Metric& metric, const LinearFeedbackGain* gain,
                double lambda, const CcmControllerOptions& options = {});
  // The flat-gain controller (F1) of models/flat_outputs.h: no geodesic is solved; the step's
  // energy is ||z(x) - z(x*)||_P^2, the flat metric's exact squared distance when the straight
  // line in z stays where z is invertible. Both must outlive the controller.
  CcmController(const Dynamics& dynamics, const FlatMetric& metric, const FlatFeedbackGain& gain,
                double lambda, const CcmControllerOptions& options = {});

  ControlStep Compute(const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                      const Eigen::VectorXd& x);
  void Reset() { have_last_ = false; }
  const Geodesic& last_geodesic() const { return last_; }
  const GeodesicSolver& solver() const { return solver_; }

 private:
  const Dynamics& dynamics_;
  const Metric& metric_;
  const LinearFeedbackGain* gain_ = nullptr;
  const FlatFeedbackGain* flat_gain_ = nullptr;
  const FlatMetric* flat_metric_ = nullptr;
  double lambda_;
  CcmControllerOptions options_;
  GeodesicSolver solver_;
  Geodesic last_;
  bool have_last_ = false;
};

}  // namespace safed
