// Synthetic certified models for the planner's tests and benchmark (no GoogleTest here):
// bundles written to a folder, a fixed test key, certificates signed with it, small scenarios,
// and CertifiedProblem, which loads all of it the way `safed plan` does. The certificates'
// constants are chosen, not certified: they exercise the planner and the gate path, not EVT.
#pragma once

#include <Eigen/QR>
#include <cmath>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

#include "certificates/certificate.h"
#include "certificates/dsse.h"
#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "controller/tube.h"
#include "datasets/true_system.h"
#include "models/bundle.h"
#include "models/gain.h"
#include "planner/admission.h"
#include "planner/check.h"
#include "planner/rrt.h"
#include "planner/scenario.h"
#include "tests/system_test_util.h"

namespace safed::testing {

namespace fs = std::filesystem;

// Certificates are valid from 2026-01-01 to 2036-01-01; tests check them at kPlanTestNow.
inline constexpr char kPlanTestNow[] = "2026-06-01T00:00:00Z";
inline constexpr std::int64_t kPlanTestNowUnix = 1780272000;  // 2026-06-01T00:00:00Z

inline certificates::SecretKey PlannerTestKey(char fill = 0x2a) {
  return certificates::SecretKey::FromSeed(std::string(32, fill));
}

// Writes the key's PREFIX.pub (the file `--trust` takes) and returns its path.
inline std::string WriteTestPublicKey(const std::string& dir, const certificates::SecretKey& key,
                                      const std::string& name = "signer") {
  const std::string path = dir + "/" + name + ".pub";
  WriteFileAtomic(path, certificates::SerializePublicKey(key.public_key()));
  return path;
}

// A certificate for the bundle in `bundle_dir` (subjects: every file in it) with the given tube
// constants, C1bar = -0.1, every constant "exact" (confidence 1), the bundle's domain, and
// deltaURadius = k.delta_u_radius, which must be finite (a certificate holds a finite radius).
inline std::string IssueTestCertificate(const std::string& bundle_dir, const TubeConstants& k,
                                        const std::string& out_path,
                                        const certificates::SecretKey& key,
                                        const std::string& expires_at = "2036-01-01T00:00:00Z") {
  using namespace certificates;  // NOLINT
  const ModelBundle model = LoadModelBundle(bundle_dir);
  Certificate c;
  c.certificate_id = "planner-test-" + model.system;
  c.serial = 1;
  c.issuer = "safed planner tests";
  c.tool_version = "safed 0.1.0";
  c.issued_at = "2026-01-01T00:00:00Z";
  c.not_before = "2026-01-01T00:00:00Z";
  c.expires_at = expires_at;
  c.system = model.system;
  c.validation_data = {"synthetic.csv", std::string(64, 'a'), 1000};
  c.domain.spec = model.domain;
  c.lambda = k.lambda;
  if (!std::isfinite(k.delta_u_radius))
    throw std::logic_error("test certificate: infinite delta_u_radius");
  c.delta_u_radius = k.delta_u_radius;
  if (k.projections) {  // the bounded-gain or the flat-gain controller's certificate
    const TubeProjections& p = *k.projections;
    c.controller = k.stationary ? CertifiedController::kFlatGain : CertifiedController::kLinearGain;
    c.disturbance_route = RouteOf(c.controller);
    c.projections = CertifiedProjections{
        std::vector<double>(p.state.data(), p.state.data() + p.state.size()),
        model.position_indices,
        p.position,
        std::vector<double>(p.input.data(), p.input.data() + p.input.size()),
        p.feedback_norm,
        std::vector<double>(p.flat_input.data(), p.flat_input.data() + p.flat_input.size())};
  }
  const double values[] = {k.phi, -0.1, k.delta_u, k.l_theta_w, k.lambda_min_m};
  for (ConstantId id : kAllConstants) {
    ConstantBound& b = c.constant(id);
    b.value = values[static_cast<int>(id)];
    b.sense = RequiredSense(id);
    b.confidence = 1.0;
    b.method = kMethodExact;
  }
  c.joint_confidence = {1.0, JointComposition::kProduct, "synthetic test certificate"};
  c.seed = 1;
  WriteFileAtomic(out_path, IssueCertificate(c, bundle_dir, key));
  return out_path;
}

inline nlohmann::json BoxJson(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  return {{"kind", "box"},
          {"lower", std::vector<double>(lo.data(), lo.data() + lo.size())},
          {"upper", std::vector<double>(hi.data(), hi.data() + hi.size())}};
}

// A planar double integrator, x = [px, py, vx, vy], u = [ax, ay], xdot = A x + B u, with a
// constant metric W = diag(1, 1, 0.5, 0.5) / lambda_min_m (so M = lambda_min_m diag(1, 1, 2, 2)
// and lambda_min(M) = lambda_min_m), a constant disturbance bound and the box domain
// D_x = [-5, 5]^2 x [-1, 1]^2, D_u = [-1, 1]^2.
inline std::string WritePlanarBundle(const std::string& dir, double w_bound = 0.01,
                                     double lambda_min_m = 1.0) {
  fs::create_directories(dir);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4), b = Eigen::MatrixXd::Zero(4, 2);
  a(0, 2) = a(1, 3) = 1.0;
  b(2, 0) = b(3, 1) = 1.0;
  const LinearDynamics dyn(a, b, Eigen::VectorXd::Zero(4));
  const ConstantDisturbanceBound w(Eigen::VectorXd::Constant(4, w_bound), 2);
  const ConstantMetric metric(
      (Eigen::Vector4d(1, 1, 0.5, 0.5) / lambda_min_m).asDiagonal().toDenseMatrix());
  const nlohmann::json domain = {
      {"x", BoxJson(Eigen::Vector4d(-5, -5, -1, -1), Eigen::Vector4d(5, 5, 1, 1))},
      {"u", BoxJson(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1))}};
  testing::WriteModelBundle(dir, "planar", dyn, w, metric, 1.0, nlohmann::json::object(),
                            DType::kF64, domain);
  return dir;
}

// The tests' chosen tube constants below are {lambda, phi, L_Thetaw, delta_u, lambda_min_M,
// delta_u_radius}, the radius wider than every test domain (the tests of the radius set their
// own).
inline constexpr double kTestDeltaURadius = 1e6;

// The planar bundle's tube constants: eta' = -0.8 eta + b (lambda_min_M = 1;
// with another lambda_min_M, the bundle written with the same one).
inline TubeConstants PlanarConstants(double lambda_min_m = 1.0, double delta_u = 1.0) {
  return {1.0, 0.005, 0.1, delta_u, lambda_min_m, kTestDeltaURadius, std::nullopt};
}

// quad10d with its known nominal model (paper Sec. V-A), a constant metric W = I, the paper's
// noise bound as a constant w, and the data domain box as D.
inline std::string WriteQuad10dBundle(const std::string& dir) {
  fs::create_directories(dir);
  const Quad10dNominalDynamics dyn;
  Eigen::VectorXd wb(10);
  wb << 0.01, 0.01, 0.01, 0.05, 0.05, 0.05, 0.07, 0.07, 0.07, 0.0;
  const ConstantDisturbanceBound w(wb, 4);
  const ConstantMetric metric(Eigen::MatrixXd::Identity(10, 10));
  const double pi3 = M_PI / 3, g = 9.81;
  Eigen::VectorXd lo(10), hi(10);
  lo << -5, -5, -5, -1.5, -1.5, -1.5, 0.5 * g, -pi3, -pi3, -M_PI;
  hi << 5, 5, 5, 1.5, 1.5, 1.5, 2 * g, pi3, pi3, M_PI;
  const nlohmann::json domain = {
      {"x", BoxJson(lo, hi)},
      {"u", BoxJson(Eigen::Vector4d(-3, -1.5, -1.5, -1.5), Eigen::Vector4d(3, 1.5, 1.5, 1.5))}};
  testing::WriteModelBundle(dir, "quad10d", dyn, w, metric, 1.29, nlohmann::json::object(),
                            DType::kF64, domain);
  return dir;
}

inline TubeConstants Quad10dConstants() {  // paper: lambda 1.29, phi 0.0075; Theta w is constant
  return {1.29, 0.0075, 0.0, 1.0, 1.0, kTestDeltaURadius, std::nullopt};
}

// The paper's certified jackal constants (for the shipped bundle, whose constant w covers the
// rough patch everywhere, too wide for them to give a usable tube: tests only check that the
// gate admits it and planning runs).
inline TubeConstants JackalPaperConstants() {
  return {0.3277, 0.000204, 0.046, 0.106, 0.1508, kTestDeltaURadius, std::nullopt};
}

// w(x, u) = base + (rough - base) * bump(px, py) as a ReLU network on [x; u] (7 inputs):
// bump = relu(T(px) + T(py) - 1) with T the trapezoid that is 1 on [lo, hi] and 0 outside
// [lo - ramp, hi + ramp]: 1 on the patch, 0 away from it.
// `inputs`: the network's input size (its first two inputs are px, py).
inline Mlp RoughPatchDisturbanceNet(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                                    double ramp, const Eigen::VectorXd& base,
                                    const Eigen::VectorXd& rough, int inputs = 7) {
  DenseLayer l1, l2, l3;
  l1.weight = Eigen::MatrixXd::Zero(8, inputs);
  l1.bias.resize(8);
  l2.weight = Eigen::MatrixXd::Zero(1, 8);
  l2.bias = Eigen::VectorXd::Constant(1, -1.0);
  for (int axis = 0; axis < 2; ++axis) {
    const double knots[4] = {lo[axis] - ramp, lo[axis], hi[axis], hi[axis] + ramp};
    const double sign[4] = {1, -1, -1, 1};
    for (int k = 0; k < 4; ++k) {
      l1.weight(4 * axis + k, axis) = 1.0;
      l1.bias[4 * axis + k] = -knots[k];
      l2.weight(0, 4 * axis + k) = sign[k] / ramp;
    }
  }
  l1.activation = l2.activation = l3.activation = Activation::kReLU;
  l3.weight = rough - base;
  l3.bias = base;
  return Mlp({l1, l2, l3}, "rough-patch w");
}

// The planar double integrator (as WritePlanarBundle, exact model, w = (0.01, 0.01, 0.02,
// 0.02)) with the bounded-gain controller (docs/tracking.md): per axis the gain
// K = [-1, -2] (closed-loop poles -1, -1) and W the solution of the Lyapunov equation
// (A_cl + lambda I) W + W (A_cl + lambda I)^T = -I at lambda = 0.5, so the closed-loop
// condition C1cl = -I holds exactly; W = kron(W_axis, I_2) in the order (px, py, vx, vy).
// `patch`: w a ReLU network of py instead, the constant w below py = 2 and 20 times it above
// py = 2.3 (a linear ramp between: min(relu(py - 2) / 0.3, 1), as two units whose interval
// bounds are exact where neither is active), so the tube's disturbance term is bounded by
// interval propagation over the tube's set.
inline std::string WriteBoundedGainPlanarBundle(const std::string& dir, bool patch = false) {
  std::filesystem::create_directories(dir);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4), b = Eigen::MatrixXd::Zero(4, 2);
  a(0, 2) = a(1, 3) = 1.0;
  b(2, 0) = b(3, 1) = 1.0;
  const double lambda = 0.5;
  Eigen::Matrix2d as;
  as << lambda, 1.0, -1.0, -2.0 + lambda;
  // vec(As W + W As^T) = (I (x) As + As (x) I) vec(W) = -vec(I).
  Eigen::Matrix4d kron = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) {
        kron(2 * j + i, 2 * j + k) += as(i, k);
        kron(2 * j + i, 2 * k + i) += as(j, k);
      }
  const Eigen::Vector4d vw = kron.colPivHouseholderQr().solve(-Eigen::Vector4d(1, 0, 0, 1));
  Eigen::Matrix2d w_axis;
  w_axis << vw[0], vw[2], vw[1], vw[3];
  w_axis = 0.5 * (w_axis + w_axis.transpose()).eval();
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(4, 4), k = Eigen::MatrixXd::Zero(2, 4);
  for (int axis = 0; axis < 2; ++axis) {
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) w(2 * i + axis, 2 * j + axis) = w_axis(i, j);
    k(axis, axis) = -1.0;
    k(axis, 2 + axis) = -2.0;
  }
  // The experiment tests' planar true system's data domain and input set.
  const nlohmann::json domain = {
      {"x", BoxJson(Eigen::Vector4d(-5, -5, -1, -1), Eigen::Vector4d(5, 5, 1, 1))},
      {"u", BoxJson(Eigen::Vector2d(-2, -2), Eigen::Vector2d(2, 2))}};
  const ConstantMetric metric(w);
  const LinearFeedbackGain gain(k, metric);
  const Eigen::Vector4d base(0.01, 0.01, 0.02, 0.02);
  const ConstantDisturbanceBound constant_w(base, 2);
  DenseLayer ramp, out;
  ramp.weight = (Eigen::MatrixXd(2, 1) << 1.0 / 0.3, 1.0 / 0.3).finished();
  ramp.bias = Eigen::Vector2d(-2.0 / 0.3, -2.0 / 0.3 - 1.0);
  ramp.activation = out.activation = Activation::kReLU;
  out.weight = 19.0 * base * Eigen::RowVector2d(1.0, -1.0);
  out.bias = base;
  const NetworkDisturbanceBound patch_w(Mlp({ramp, out}, "py patch w"), 4, 2, {1});
  const DisturbanceBound& wb = patch ? static_cast<const DisturbanceBound&>(patch_w) : constant_w;
  testing::WriteModelBundle(dir, "planar", LinearDynamics(a, b, Eigen::VectorXd::Zero(4)), wb,
                            metric, lambda,
                            {{"trained_by", "tests/experiment (exact model, Lyapunov design)"}},
                            DType::kF64, domain, {&gain, nullptr, {0, 1}});
  return dir;
}

// A jackal bundle: the shipped bundle's learned mean dynamics (f network, g = [0; I]), a
// constant metric W = I, and w from RoughPatchDisturbanceNet over the scenario's rough patch:
// [0.01, 0.01, 0.02, 0, 0] on the smooth floor (docs/systems.md), [0.3, 0.3, 0.5, 0, 0] on the
// patch (its noise plus the model's error there), ramps of 0.3 m. D: the shipped bundle's box.
inline std::string WriteJackalBundle(const std::string& dir, const std::string& shipped_dir) {
  fs::create_directories(dir);
  const ModelBundle shipped = LoadModelBundle(shipped_dir);
  Eigen::VectorXd base(5), rough(5);
  base << 0.01, 0.01, 0.02, 0, 0;
  rough << 0.3, 0.3, 0.5, 0, 0;
  const NetworkDisturbanceBound w(
      RoughPatchDisturbanceNet(Eigen::Vector2d(-2.5, -2.1), Eigen::Vector2d(-1.25, 0.3), 0.3, base,
                               rough),
      5, 2);
  const ConstantMetric metric(Eigen::MatrixXd::Identity(5, 5));
  testing::WriteModelBundle(dir, "jackal", *shipped.dynamics, w, metric, 1.0,
                            nlohmann::json::object(), DType::kF64, shipped.domain);
  return dir;
}

inline TubeConstants JackalConstants() {  // chosen: eta' = -0.88 eta + ||w + phi||
  return {1.0, 0.001, 0.1, 0.2, 1.0, kTestDeltaURadius, std::nullopt};
}

// A crazyflie bundle: the true system linearised at hover (p' = v, v' = -D v + [g pitch,
// -g roll, a_T]), a constant metric W = I, the noise bound at mid height as a constant w, and
// the data domain box as D.
inline std::string WriteCrazyflieBundle(const std::string& dir) {
  fs::create_directories(dir);
  const double g = 9.81;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(6, 6), b = Eigen::MatrixXd::Zero(6, 3);
  a.topRightCorner(3, 3).setIdentity();
  a(3, 3) = a(4, 4) = -0.21;
  a(5, 5) = -0.23;
  b(3, 1) = g;
  b(4, 0) = -g;
  b(5, 2) = 1.0;
  const LinearDynamics dyn(a, b, Eigen::VectorXd::Zero(6));
  Eigen::VectorXd wb(6);
  wb << 0.002, 0.002, 0.002, 0.08, 0.08, 0.06;
  const ConstantDisturbanceBound w(wb, 3);
  const ConstantMetric metric(Eigen::MatrixXd::Identity(6, 6));
  Eigen::VectorXd lo(6), hi(6);
  lo << -2, -2, 0.1, -1, -1, -1;
  hi << 2, 2, 2, 1, 1, 1;
  const nlohmann::json domain = {
      {"x", BoxJson(lo, hi)},
      {"u", BoxJson(Eigen::Vector3d(-0.35, -0.35, -3), Eigen::Vector3d(0.35, 0.35, 3))}};
  testing::WriteModelBundle(dir, "crazyflie", dyn, w, metric, 2.0, nlohmann::json::object(),
                            DType::kF64, domain);
  return dir;
}

inline TubeConstants CrazyflieConstants() {  // chosen; phi and lambda the paper's; Theta w constant
  return {2.0, 0.0178, 0.0, 0.5, 1.0, kTestDeltaURadius, std::nullopt};
}

// The planar scenario: a wall with a gap, start left, goal right.
inline std::string PlanarScenarioText(const std::string& extra_obstacles = "",
                                      const std::string& start = "[-4, 0, 0, 0]",
                                      const std::string& goal = "[4, 0]") {
  return R"({"format": "safed-scenario/1", "name": "planar-gap", "system": "planar",
  "position_indices": [0, 1], "bounds": {"lower": [-5, -5], "upper": [5, 5]},
  "robot_radius_m": 0.1,
  "obstacles": [{"kind": "box", "lower": [-0.5, -5], "upper": [0.5, -0.8]},
                {"kind": "box", "lower": [-0.5, 0.8], "upper": [0.5, 5]},
                {"kind": "cylinder", "center": [2.5, 0.0], "radius_m": 0.5})" +
         extra_obstacles + R"(],
  "start": )" +
         start + R"(, "goal": {"indices": [0, 1], "center": )" + goal + R"(, "mu": 0.3},
  "eta0": 0.01, "input_set": {"lower": [-1, -1], "upper": [1, 1]},
  "regions": [{"name": "left half", "lower": [-5, -5], "upper": [0, 5]}],
  "planner": {"dt_s": 0.5, "substeps_per_edge": 5, "max_iterations": 5000,
              "nearest_indices": [0, 1, 2, 3], "nearest_weights": [1, 1, 0.5, 0.5]}}
)";
}

// A model bundle, a certificate for it signed with PlannerTestKey() and a scenario: everything
// `safed plan` loads, loaded the same way. `dir` holds the bundle (DIR/bundle unless
// `bundle_dir` is given) and DIR/scenario.json (unless `scenario_path` is given); the
// certificate is written to DIR/cert.json.
class CertifiedProblem {
 public:
  CertifiedProblem(const std::string& dir, const TubeConstants& constants,
                   const std::string& bundle_dir = "", const std::string& scenario_path = "")
      : dir(dir),
        bundle(bundle_dir.empty() ? dir + "/bundle" : bundle_dir),
        scenario_path(scenario_path.empty() ? dir + "/scenario.json" : scenario_path),
        key(PlannerTestKey()) {
    IssueTestCertificate(bundle, constants, dir + "/cert.json", key);
    WriteTestPublicKey(dir, key);
    Load();
    admitted.emplace(planner::AdmitCertificate(model, ReadFileBytes(dir + "/cert.json"),
                                               "cert.json", {key.public_key()}, kPlanTestNowUnix,
                                               0.0));
  }

  // A shipped bundle with the certificate `safed certify` issued for it, admitted at the
  // certificate's notBefore time (so that it still loads after the certificate expires).
  struct Shipped {
    std::string bundle_dir, certificate_path, public_key_path, scenario_path;
  };
  explicit CertifiedProblem(const Shipped& s)
      : bundle(s.bundle_dir), scenario_path(s.scenario_path), key(PlannerTestKey()) {
    Load();
    const std::string bytes = ReadFileBytes(s.certificate_path);
    certificates::DsseEnvelope envelope;
    std::string error;
    if (!certificates::ParseEnvelope(bytes, &envelope, &error)) {
      throw std::runtime_error(s.certificate_path + ": " + error);
    }
    const std::int64_t not_before = certificates::ParseRfc3339Utc(
        nlohmann::json::parse(envelope.payload)["predicate"]["notBefore"].get<std::string>(),
        s.certificate_path);
    admitted.emplace(planner::AdmitCertificate(model, bytes, s.certificate_path,
                                               {certificates::LoadPublicKey(s.public_key_path)},
                                               not_before, 0.0));
  }

  planner::PlanProblem Problem(planner::PlannerKind kind, std::uint64_t seed) const {
    const planner::StartGoal sg = planner::ResolveStartGoal(scenario, seed);
    planner::PlanProblem p;
    p.model = &model;
    p.domain = &admitted->domain;
    if (kind != planner::PlannerKind::kNaive) {
      p.tube = admitted->tube;
      p.certificate = admitted->certificate;
    }
    p.scenario = &scenario;
    p.start = sg.start;
    p.goal = sg.goal;
    p.input_lower = u_lower;
    p.input_upper = u_upper;
    p.seed = seed;
    p.model_sha256 = model.manifest_sha256;
    return p;
  }

  planner::PlannerOptions Options(planner::PlannerKind kind) const {
    planner::PlannerOptions d;
    d.kind = kind;
    return planner::PlannerOptionsFromJson(scenario.planner_options, scenario_path, d);
  }

  planner::PlanResult Run(planner::PlannerKind kind, std::uint64_t seed,
                          std::int64_t max_iterations = 0) const {
    planner::PlannerOptions o = Options(kind);
    if (max_iterations > 0) o.max_iterations = max_iterations;
    Rng rng(seed);
    return planner::PlanRrt(Problem(kind, seed), o, rng);
  }

  planner::CheckReport Check(const planner::Plan& plan, bool with_certificate = true) const {
    planner::CheckInputs in;
    in.model = &model;
    in.scenario = &scenario;
    in.input_lower = u_lower;
    in.input_upper = u_upper;
    if (with_certificate) {
      in.domain = &admitted->domain;
      in.tube = admitted->tube;
      in.certificate = admitted->certificate;
    }
    return planner::CheckPlan(plan, in, planner::CheckOptions());
  }

  std::string dir, bundle, scenario_path;
  certificates::SecretKey key;
  ModelBundle model;
  planner::Scenario scenario;
  Eigen::VectorXd u_lower, u_upper;
  std::optional<planner::AdmittedModel> admitted;

 private:
  void Load() {
    model = LoadModelBundle(bundle);
    scenario = planner::ReadScenario(scenario_path, model.nx, model.nu);
    if (scenario.input_set) {
      std::tie(u_lower, u_upper) = *scenario.input_set;
    } else {
      const Box u = MakeTrueSystem(model.system)->input_set();
      u_lower = u.lower;
      u_upper = u.upper;
    }
  }
};

// True when the report has a failure of `check`.
inline bool FailedCheck(const planner::CheckReport& r, const std::string& check) {
  for (const auto& f : r.failures) {
    if (f.check == check) return true;
  }
  return false;
}

}  // namespace safed::testing
