// Fixtures for the execution tests: a hand-written nominal plan on any model, a certified
// double integrator (bundle on disk, its true system, a certificate signed with the planner
// tests' key), and a certified toy1d model for the CLI. Swapping in another certified bundle
// (the jackal's, when its certificate exists) takes a CertifiedCase with its paths and a plan
// from NominalPlan on that model: see RunCertified.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/true_system.h"
#include "execute/certified.h"
#include "execute/execute.h"
#include "models/bundle.h"
#include "planner/plan.h"
#include "planner/propagate.h"
#include "tests/planner/planner_test_util.h"
#include "tests/system_test_util.h"
#include "tests/verify/verify_test_util.h"

namespace safed::testing {

// The plan the learned model follows from x0 under piecewise-constant inputs (one per edge of
// dt_s, `substeps` RK4 steps each, exactly as the planner integrates), with the tube bound of
// the given constants from eta0, the goal ball around the final state's `goal_indices`.
inline planner::Plan NominalPlan(
    const ModelBundle& model, const TubeConstants& tube,
    const planner::PlanCertificateRef& certificate, const Eigen::VectorXd& x0,
    const std::vector<Eigen::VectorXd>& edge_inputs, double dt_s, int substeps, double eta0,
    const std::vector<int>& goal_indices, double mu,
    const planner::PlanScenarioRef& scenario = {"hand-written", std::string(64, '0')}) {
  planner::Plan p;
  p.system = model.system;
  p.planner = planner::PlannerKind::kSafed;
  p.seed = 1;
  p.iterations = 1;
  p.model_sha256 = model.manifest_sha256;
  p.certificate = certificate;
  p.scenario = scenario;
  p.dt_s = dt_s;
  p.substeps_per_edge = substeps;
  const int n = static_cast<int>(edge_inputs.size()) * substeps + 1;
  p.x_star.resize(n, model.nx);
  p.u_star.resize(n, model.nu);
  Eigen::VectorXd x = x0;
  eta0 = InitialEta(eta0, tube);  // 1 for the flat controller's stationary box
  double eta = eta0;
  p.t_s.push_back(0.0);
  p.eta.push_back(eta0);
  p.x_star.row(0) = x0.transpose();
  for (std::size_t e = 0; e < edge_inputs.size(); ++e) {
    const planner::EdgeTrajectory edge =
        planner::IntegrateLearnedDyn(*model.dynamics, x, edge_inputs[e], dt_s, substeps);
    const std::vector<double> etas = planner::TrkErrBnd(
        *model.metric, *model.disturbance, tube, edge.x, edge_inputs[e], dt_s, eta, &edge.xdot);
    for (int k = 1; k <= substeps; ++k) {
      const int row = static_cast<int>(e) * substeps + k;
      p.t_s.push_back(dt_s * static_cast<double>(e) + dt_s * k / substeps);
      p.x_star.row(row) = edge.x.row(k);
      p.eta.push_back(etas[k]);
      p.u_star.row(row - 1) = edge_inputs[e].transpose();
    }
    x = edge.x.row(substeps).transpose();
    eta = etas.back();
  }
  p.u_star.row(n - 1) = p.u_star.row(n - 2);
  p.tube = tube;
  p.eta0 = eta0;
  p.goal.indices = goal_indices;
  p.goal.center.resize(static_cast<Eigen::Index>(goal_indices.size()));
  for (std::size_t i = 0; i < goal_indices.size(); ++i) p.goal.center[i] = x[goal_indices[i]];
  p.goal.mu = mu;
  return p;
}

// ---- the double integrator: x1' = x2, x2' = u + eps, |eps| <= b = (0.005, 0.01), inside the
// bundle's constant w = (0.01, 0.02) (DoubleIntegratorBundle), so phi = 0 is a true bound.
class DoubleIntegratorSystem final : public TrueSystem {
 public:
  std::string name() const override { return "double_integrator"; }
  int state_dim() const override { return 2; }
  int input_dim() const override { return 1; }
  std::vector<std::string> state_names() const override { return {"p", "v"}; }
  std::vector<std::string> input_names() const override { return {"a"}; }
  Box data_domain() const override { return {Eigen::Vector2d(-3, -2), Eigen::Vector2d(3, 2)}; }
  Box input_set() const override {
    return {Eigen::VectorXd::Constant(1, -5), Eigen::VectorXd::Constant(1, 5)};
  }
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override {
    return Eigen::Vector2d(x[1], u[0]);
  }
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd&) const override {
    return Eigen::Vector2d(0.005, 0.01);
  }
  SystemDescription description() const override {
    return Describe({"m", "m/s"}, {"m/s^2"}, {}, {0});
  }
};

inline std::string WriteDoubleIntegratorBundle(const std::string& dir) {
  fs::create_directories(dir);
  const ModelBundle b = DoubleIntegratorBundle();
  const nlohmann::json domain = {
      {"x", BoxJson(Eigen::Vector2d(-3, -2), Eigen::Vector2d(3, 2))},
      {"u", BoxJson(Eigen::VectorXd::Constant(1, -5), Eigen::VectorXd::Constant(1, 5))}};
  safed::WriteModelBundle(dir, DoubleIntegratorSystem().description(), *b.dynamics, *b.disturbance,
                          *b.metric, b.lambda, nlohmann::json::object(), DType::kF64, domain);
  return dir;
}

// delta_u of the min-norm feedback of a linear model with a constant metric: u_fb is linear
// in e = x - x* on each side of the switching surface, so max |u_fb| / |e| over unit
// directions (sampled densely on the unit circle of the 2-state model), with a 10 % margin.
inline double DoubleIntegratorDeltaU(const ModelBundle& b) {
  double worst = 0.0;
  const GeodesicSolver solver(*b.metric);
  for (int k = 0; k < 20000; ++k) {
    const double a = 2 * M_PI * k / 20000.0;
    const Eigen::Vector2d e(std::cos(a), std::sin(a)), zero = Eigen::Vector2d::Zero();
    const Eigen::VectorXd u = Eigen::VectorXd::Zero(1);
    const FeedbackResult fb =
        MinNormFeedback(*b.dynamics, *b.metric, solver.Solve(zero, e), zero, u, e, b.lambda);
    worst = std::max(worst, fb.u_fb.norm());
  }
  return 1.1 * worst;
}

// Certified constants of the double integrator: lambda 1 (the bundle's CCM), phi = 0
// (w covers the noise), L_Thetaw = 0 (Theta w constant), delta_u sampled, lambda_min(M) exact.
inline TubeConstants DoubleIntegratorConstants() {
  const ModelBundle b = DoubleIntegratorBundle();
  TubeConstants k;
  k.lambda = b.lambda;
  k.phi = 0.0;
  k.l_theta_w = 0.0;
  k.delta_u = DoubleIntegratorDeltaU(b);
  k.lambda_min_m = b.metric->MEigenvalues(Eigen::Vector2d::Zero())[0];
  // Linear dynamics and a constant metric: ||u_fb|| / ||x - x*|| depends on the direction of
  // x - x* only, so delta_u holds at every distance; a certificate holds a finite radius, and
  // 1e6 is wider than any of these tests' domains.
  k.delta_u_radius = 1e6;
  return k;
}

// What RunCertified loads: a certified bundle, its certificate and the signer's public key,
// and the true system (null: MakeTrueSystem by the plan's system name).
struct CertifiedCase {
  std::string bundle_dir, certificate_path, public_key_path;
  std::function<std::unique_ptr<TrueSystem>()> system;
  std::int64_t now_unix_s = kPlanTestNowUnix;
};

// The double integrator certified with the planner tests' key, in `dir`.
inline CertifiedCase CertifiedDoubleIntegrator(const std::string& dir) {
  CertifiedCase c;
  c.bundle_dir = WriteDoubleIntegratorBundle(dir + "/bundle");
  c.certificate_path = IssueTestCertificate(c.bundle_dir, DoubleIntegratorConstants(),
                                            dir + "/cert.json", PlannerTestKey());
  c.public_key_path = WriteTestPublicKey(dir, PlannerTestKey());
  c.system = [] { return std::make_unique<DoubleIntegratorSystem>(); };
  return c;
}

// The case's certificate through the gate (for the tube constants a plan is made with).
inline planner::AdmittedModel AdmitCase(const CertifiedCase& c, const ModelBundle& model) {
  return planner::AdmitCertificate(model, ReadFileBytes(c.certificate_path), c.certificate_path,
                                   {certificates::LoadPublicKey(c.public_key_path)}, c.now_unix_s,
                                   0.0);
}

// A hand-written nominal plan on the case's model under its certificate (NominalPlan with
// the admitted tube constants and certificate reference), eta0 = 0.
inline planner::Plan CertifiedNominalPlan(const CertifiedCase& c, const Eigen::VectorXd& x0,
                                          const std::vector<Eigen::VectorXd>& edge_inputs,
                                          double dt_s, int substeps,
                                          const std::vector<int>& goal_indices, double mu) {
  const ModelBundle model = LoadModelBundle(c.bundle_dir);
  const planner::AdmittedModel admitted = AdmitCase(c, model);
  return NominalPlan(model, admitted.tube, admitted.certificate, x0, edge_inputs, dt_s, substeps,
                     0.0, goal_indices, mu);
}

// Loads the case as `safed execute` does (gate first), with `plan` written to DIR/plan.json.
inline std::unique_ptr<execute::CertifiedExecution> LoadCertified(const CertifiedCase& c,
                                                                  const planner::Plan& plan,
                                                                  const std::string& dir) {
  planner::WritePlan(dir + "/plan.json", plan);
  execute::CertifiedInputs in;
  in.plan_path = dir + "/plan.json";
  in.model_dir = c.bundle_dir;
  in.certificate_path = c.certificate_path;
  in.trusted_keys = {certificates::LoadPublicKey(c.public_key_path)};
  in.now_unix_s = c.now_unix_s;
  return std::make_unique<execute::CertifiedExecution>(in, c.system ? c.system() : nullptr);
}

// The certificate reference a plan made under `certificate_path` carries.
inline planner::PlanCertificateRef CertificateRef(const std::string& certificate_path,
                                                  const std::string& id) {
  return {Sha256HexOfFile(certificate_path), id};
}

}  // namespace safed::testing
