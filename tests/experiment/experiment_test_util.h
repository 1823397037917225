// A bundle that really certifies (through verify/certify.h, no hand-made certificate) for the
// experiment tests: the planar double integrator p' = v, v' = u + eps with the true noise
// |eps| <= (0.005, 0.005, 0.01, 0.01) inside the bundle's constant w = (0.01, 0.01, 0.02, 0.02)
// (so phi <= 0: certified as 0), the exact linear model, and the constant CCM
// W = [[I, -1.5 I], [-1.5 I, 4 I]] with lambda = 1: C1 = 2 W12 + 2 lambda W11 = -I exactly
// (lambda = 2 gives +I: refused). C1bar and lambda_min(M) are exact, L_Thetaw = 0 exactly
// (Theta w constant); only phi and delta_u are sampled. D: the data box times U; the scenario is
// the planner tests' wall with a gap (tests/planner/synthetic_models.h PlanarScenarioText) with
// U = D_u = [-2, 2]^2.
#pragma once

#include <Eigen/QR>
#include <filesystem>
#include <memory>
#include <string>

#include "common/file_io.h"
#include "datasets/true_system.h"
#include "experiment/experiment.h"
#include "models/bundle.h"
#include "models/gain.h"
#include "tests/planner/synthetic_models.h"
#include "tests/system_test_util.h"
#include "tests/verify/verify_test_util.h"

namespace safed::testing {

class PlanarTrueSystem final : public TrueSystem {
 public:
  std::string name() const override { return "planar"; }
  int state_dim() const override { return 4; }
  int input_dim() const override { return 2; }
  std::vector<std::string> state_names() const override { return {"px", "py", "vx", "vy"}; }
  std::vector<std::string> input_names() const override { return {"ax", "ay"}; }
  Box data_domain() const override {
    return {Eigen::Vector4d(-5, -5, -1, -1), Eigen::Vector4d(5, 5, 1, 1)};
  }
  Box input_set() const override { return {Eigen::Vector2d(-2, -2), Eigen::Vector2d(2, 2)}; }
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override {
    return Eigen::Vector4d(x[2], x[3], u[0], u[1]);
  }
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd&) const override {
    return Eigen::Vector4d(0.005, 0.005, 0.01, 0.01);
  }
  SystemDescription description() const override {
    return Describe({"m", "m", "m/s", "m/s"}, {"m/s^2", "m/s^2"}, {}, {0, 1});
  }
};

inline std::string WriteCertifiablePlanarBundle(const std::string& dir, double lambda = 1.0) {
  std::filesystem::create_directories(dir);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4), b = Eigen::MatrixXd::Zero(4, 2);
  a(0, 2) = a(1, 3) = 1.0;
  b(2, 0) = b(3, 1) = 1.0;
  const PlanarTrueSystem truth;
  const Box xs = truth.data_domain(), us = truth.input_set();
  const nlohmann::json domain = {{"x", BoxJson(xs.lower, xs.upper)},
                                 {"u", BoxJson(us.lower, us.upper)}};
  safed::WriteModelBundle(dir, truth.description(), LinearDynamics(a, b, Eigen::VectorXd::Zero(4)),
                          ConstantDisturbanceBound(Eigen::Vector4d(0.01, 0.01, 0.02, 0.02), 2),
                          ConstantMetric(DoubleIntegratorDualMetric(2)), lambda,
                          {{"trained_by", "tests/experiment (exact model)"}}, DType::kF64, domain);
  return dir;
}

inline std::string WritePlanarExperimentScenario(const std::string& path) {
  std::string text = PlanarScenarioText();
  const std::string from = "\"input_set\": {\"lower\": [-1, -1], \"upper\": [1, 1]}";
  const auto at = text.find(from);
  if (at != std::string::npos)
    text.replace(at, from.size(), "\"input_set\": {\"lower\": [-2, -2], \"upper\": [2, 2]}");
  WriteFileAtomic(path, text);
  return path;
}

// A reduced experiment: `plans` plans per planner, `runs` executions each, certification with
// fewer bootstrap refits and Lipschitz pairs than the defaults (the verdict is the same here).
inline experiment::ExperimentOptions ReducedExperimentOptions(int plans, int runs,
                                                              std::int64_t rows) {
  experiment::ExperimentOptions o;
  o.seed = 7;
  o.validation_rows = rows;
  o.safed = o.unsafe = o.naive = {plans, runs};
  o.certify.gof_bootstrap = 99;
  o.certify.lipschitz_pairs = 5000;
  o.certify.orthogonality_samples = 50;
  // The planar bundle is linear with a constant metric, so ||u_fb|| / ||x - x*|| depends on the
  // direction of x - x* only and delta_u is the same at any radius: 5 (D_x's half-width) lets
  // the tube use the whole domain.
  o.certify.delta_u_radius = 5.0;
  o.issued_at_unix_s = 1780272000;  // 2026-06-01T00:00:00Z
  o.progress = false;
  return o;
}

}  // namespace safed::testing
