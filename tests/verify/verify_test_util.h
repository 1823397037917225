// The double integrator x1' = x2, x2' = u with the constant CCM W = [[1, -1.5], [-1.5, 4]],
// lambda = 1 (C1 = 2 W12 + 2 lambda W11 = -1 exactly) and a constant disturbance bound.
#pragma once

#include <memory>

#include "models/bundle.h"

namespace safed::testing {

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
  b.metric = std::make_unique<ConstantMetric>((Eigen::MatrixXd(2, 2) << 1, -1.5, -1.5, 4).finished());
  return b;
}

}  // namespace safed::testing
