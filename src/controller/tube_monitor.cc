#include "controller/tube_monitor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxStep_s = 0.005;  // RK4 step of the nominal between grid points

std::string Show(double v) { return std::isfinite(v) ? FormatDouble(v) : std::to_string(v); }

Eigen::VectorXd Rk4(const Dynamics& d, Eigen::VectorXd x, const Eigen::VectorXd& u,
                    double duration_s) {
  const int steps = static_cast<int>(std::ceil(duration_s / kMaxStep_s));
  const double h = steps > 0 ? duration_s / steps : 0.0;
  for (int s = 0; s < steps; ++s) {
    const Eigen::VectorXd k1 = d.Evaluate(x, u), k2 = d.Evaluate(x + 0.5 * h * k1, u),
                          k3 = d.Evaluate(x + 0.5 * h * k2, u), k4 = d.Evaluate(x + h * k3, u);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

void CheckPlan(const ModelBundle& model, const MonitoredPlan& p) {
  const std::string where = "monitored plan";
  const auto n = static_cast<Eigen::Index>(p.t_s.size());
  if (n < 1 || p.x_star.rows() != n || p.u_star.rows() != n ||
      static_cast<Eigen::Index>(p.eta.size()) != n) {
    throw InputError("t_s, x_star, u_star and eta must have the same number of points (at least 1)",
                     where);
  }
  if (p.x_star.cols() != model.nx || p.u_star.cols() != model.nu) {
    throw InputError("x_star must have " + std::to_string(model.nx) + " columns and u_star " +
                         std::to_string(model.nu) + " (the model's), they have " +
                         std::to_string(p.x_star.cols()) + " and " +
                         std::to_string(p.u_star.cols()),
                     where);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(i == 0 ? p.t_s[0] == 0.0 : p.t_s[i] > p.t_s[i - 1]) || !std::isfinite(p.t_s[i])) {
      throw InputError(
          "t_s must increase from 0, t_s[" + std::to_string(i) + "] = " + Show(p.t_s[i]), where);
    }
    if (!(p.eta[i] >= 0) || !std::isfinite(p.eta[i])) {
      throw InputError(
          "eta[" + std::to_string(i) + "] = " + Show(p.eta[i]) + " must be finite and >= 0", where);
    }
  }
  std::string why;
  if (!p.tube.IsValid(&why)) throw InputError("tube: " + why, where);
  if (p.tube.stationary && !p.tube.projections)
    throw InputError("a stationary tube needs projections", where);
  if (p.tube.projections && (p.tube.projections->state.size() != model.nx ||
                             p.tube.projections->input.size() != model.nu)) {
    throw InputError("the tube's projections are for " +
                         std::to_string(p.tube.projections->state.size()) + " states and " +
                         std::to_string(p.tube.projections->input.size()) +
                         " inputs, the model has " + std::to_string(model.nx) + " and " +
                         std::to_string(model.nu),
                     where);
  }
}

}  // namespace

double BoxDistance(const TubeProjections& p, const Eigen::VectorXd& e) {
  if (!e.allFinite()) return std::numeric_limits<double>::quiet_NaN();  // std::max would skip NaN
  double d = 0.0;
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    const double r = std::abs(e[k]);
    d = std::max(d, p.state[k] > 0 ? r / p.state[k] : (r > 0 ? kInf : 0.0));
  }
  return d;
}

std::unique_ptr<CcmController> MakeController(const ModelBundle& model, const TubeConstants& tube,
                                              const CcmControllerOptions& options) {
  if (model.flat_gain) {
    return std::make_unique<CcmController>(*model.dynamics, *model.flat_metric, *model.flat_gain,
                                           tube.lambda, options);
  }
  return std::make_unique<CcmController>(*model.dynamics, *model.metric, model.gain.get(),
                                         tube.lambda, options);
}

TubeMonitor::TubeMonitor(const ModelBundle& model, MonitoredPlan plan,
                         const CcmControllerOptions& options)
    : model_(model), plan_(std::move(plan)) {
  CheckPlan(model_, plan_);
  controller_ = MakeController(model_, plan_.tube, options);
}

TubeReading TubeMonitor::Check(double t_s, const Eigen::VectorXd& x) {
  if (!(t_s >= 0) || !std::isfinite(t_s))
    throw InputError("t must be finite and >= 0, got " + Show(t_s), "tube monitor");
  if (x.size() != model_.nx) {
    throw InputError("the state has " + std::to_string(x.size()) + " entries, the model " +
                         std::to_string(model_.nx),
                     "tube monitor");
  }
  TubeReading r;
  const std::vector<double>& t = plan_.t_s;
  const auto last = static_cast<Eigen::Index>(t.size()) - 1;
  const double snapped = t_s + kGridSnap_s;  // see the header: a clock a rounding off the grid
  if (snapped >= t.back()) {
    r.past_end = t_s > t.back() + kGridSnap_s;
    r.x_star = plan_.x_star.row(last).transpose();
    r.u_star = plan_.u_star.row(last).transpose();
    r.eta = plan_.eta.back();
  } else {
    const auto i =
        static_cast<Eigen::Index>(std::upper_bound(t.begin(), t.end(), snapped) - t.begin()) - 1;
    r.u_star = plan_.u_star.row(i).transpose();
    r.x_star =
        Rk4(*model_.dynamics, plan_.x_star.row(i).transpose(), r.u_star, std::max(t_s - t[i], 0.0));
    r.eta = std::max(plan_.eta[i], plan_.eta[i + 1]);
  }
  if (!x.allFinite()) {  // no distance to a state that is not a number: outside
    r.distance = std::numeric_limits<double>::quiet_NaN();
    r.margin = -kInf;
    r.u = r.u_star;
    return r;
  }
  const ControlStep step = controller_->Compute(r.x_star, r.u_star, x);
  r.u = step.u;
  r.distance =
      plan_.tube.stationary ? BoxDistance(*plan_.tube.projections, x - r.x_star) : step.distance();
  // Past the plan's end no tube is certified: outside, whatever the distance.
  r.inside = r.distance <= r.eta && !r.past_end;
  r.margin = !std::isfinite(r.distance) ? -kInf
             : r.eta > 0                ? 1.0 - r.distance / r.eta
                                        : (r.distance > 0 ? -kInf : 1.0);
  return r;
}

}  // namespace safed
