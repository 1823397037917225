// Shared pieces of the training tests.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "models/components.h"

namespace safed::testing {

// The smooth-floor jackal's true nominal dynamics (datasets/systems.h, smooth floor), as a
// Dynamics.
class TrueJackalNominal final : public Dynamics {
 public:
  std::string kind() const override { return "true_jackal"; }
  int state_dim() const override { return 5; }
  int input_dim() const override { return 2; }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(5);
    f << kK * x[3] * std::cos(x[2]), kK * x[3] * std::sin(x[2]), kKw * x[4], 0, 0;
    return f;
  }
  Eigen::MatrixXd G(const Eigen::VectorXd&) const override {
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(5, 2);
    g.bottomRows(2).setIdentity();
    return g;
  }
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const override {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(5, 5);
    a(0, 2) = -kK * x[3] * std::sin(x[2]);
    a(0, 3) = kK * std::cos(x[2]);
    a(1, 2) = kK * x[3] * std::cos(x[2]);
    a(1, 3) = kK * std::sin(x[2]);
    a(2, 4) = kKw;
    return a;
  }
  bool g_is_constant() const override { return true; }

 private:
  static constexpr double kK = 0.97, kKw = 0.93;
};

}  // namespace safed::testing
