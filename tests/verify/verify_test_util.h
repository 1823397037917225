// The double integrator x1' = x2, x2' = u with the constant CCM W = [[1, -1.5], [-1.5, 4]],
// lambda = 1 (C1 = 2 W12 + 2 lambda W11 = -1 exactly) and a constant disturbance bound.
#pragma once

#include <memory>

#include "models/bundle.h"

namespace safed::testing {

// k decoupled double integrators (states: k positions, then k velocities) share the dual
// metric W = [[I, -1.5 I], [-1.5 I, 4 I]] (k x k blocks), a constant CCM at lambda = 1.
inline Eigen::MatrixXd DoubleIntegratorDualMetric(int k) {
  const Eigen::MatrixXd i = Eigen::MatrixXd::Identity(k, k);
  Eigen::MatrixXd w(2 * k, 2 * k);
  w << i, -1.5 * i, -1.5 * i, 4 * i;
  return w;
}

inline ModelBundle DoubleIntegratorBundle() {
  ModelBundle b;
  b.dir = "synthetic";
  b.system = "double_integrator";
  b.nx = 2;
  b.nu = 1;
  b.lambda = 1.0;
  b.dynamics = std::make_unique<LinearDynamics>((Eigen::MatrixXd(2, 2) << 0, 1, 0, 0).finished(),
                                                (Eigen::MatrixXd(2, 1) << 0, 1).finished(),
                                                Eigen::VectorXd());
  b.disturbance = std::make_unique<ConstantDisturbanceBound>(Eigen::Vector2d(0.01, 0.02), 1);
  b.metric = std::make_unique<ConstantMetric>(DoubleIntegratorDualMetric(1));
  return b;
}

}  // namespace safed::testing
