#include "datasets/rollout.h"

#include <string>

#include "common/error.h"

namespace safed {

Eigen::VectorXd StepHeldNoise(const TrueSystem& system, const Eigen::VectorXd& x,
                              const Eigen::VectorXd& u, const Eigen::VectorXd& noise, double dt_s) {
  auto f = [&](const Eigen::VectorXd& s) -> Eigen::VectorXd {
    return system.Nominal(s, u) + noise;
  };
  const Eigen::VectorXd k1 = f(x);
  const Eigen::VectorXd k2 = f(x + 0.5 * dt_s * k1);
  const Eigen::VectorXd k3 = f(x + 0.5 * dt_s * k2);
  const Eigen::VectorXd k4 = f(x + dt_s * k3);
  return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

Rollout SimulateRollout(const TrueSystem& system, const Eigen::VectorXd& x0,
                        const Eigen::MatrixXd& controls, double dt_s, Rng& rng) {
  const int n = system.state_dim(), m = system.input_dim();
  if (x0.size() != n) {
    throw InputError("initial state has " + std::to_string(x0.size()) + " entries, expected " +
                         std::to_string(n),
                     system.name() + " rollout");
  }
  if (controls.cols() != m) {
    throw InputError("controls have " + std::to_string(controls.cols()) + " columns, expected " +
                         std::to_string(m),
                     system.name() + " rollout");
  }
  if (!(dt_s > 0.0)) {
    throw InputError("time step must be positive, got " + std::to_string(dt_s),
                     system.name() + " rollout");
  }
  const Eigen::Index steps = controls.rows();
  Rollout r;
  r.states.resize(steps + 1, n);
  r.controls = controls;
  r.xdots.resize(steps, n);
  Eigen::VectorXd x = x0;
  r.states.row(0) = x.transpose();
  for (Eigen::Index k = 0; k < steps; ++k) {
    const Eigen::VectorXd u = controls.row(k).transpose();
    const Eigen::VectorXd noise = system.SampleNoise(x, rng);
    r.xdots.row(k) = (system.Nominal(x, u) + noise).transpose();
    x = StepHeldNoise(system, x, u, noise, dt_s);
    r.states.row(k + 1) = x.transpose();
  }
  return r;
}

}  // namespace safed
