// Training configuration: per-system defaults, strict merge and validation.
//
// Where the defaults follow the paper and where this project chose (docs/training.md, "Training"):
//   crazyflie w: paper 5 x 1024; here 2 x 128 (repository size and 2-core training time).
//   jackal f: paper 128-256-128 ReLU; here softplus (C1 is built from df/dx, which a ReLU
//   network makes discontinuous). w: paper one hidden layer of 128 (kept, softplus).
//   jackal metric: "planar" by default (W = T(theta) P T(theta)^T by the robust SDP,
//   models/planar_metric.h; project choice, C1 < 0 on every sampled state at lambda 0.107);
//   "neural" is the paper's W from networks: diag and off-diagonal nets 64-64 here (paper
//   256-512-256; training time on 2 cores), lambda a constant 0.05 (a learned lambda(x)
//   collapsed towards 0 at its minimum, and lambda = 0.3 left 22 % of D_x violating C1),
//   tau -0.05 (paper -0.01; with -0.01 C1 < 0 on 99.46 % of D_x, with -0.05 on 99.906 %).
//   jackal network w: size penalty 0.05 and calibration to 90 % coverage (see the defaults).
//   quad10d: the paper learns w (3 x 256) and a neural CCM on the known nominal model over
//   the data domain; here w is a constant (per-component largest |xdot - hhat| on the rows in
//   D, times 1 + margin, with a floor) and W a constant CCM by the robust SDP, on a trusted domain
//   that is the near-hover part of the data domain (thrust in [0.8 g, 1.25 g], roll and pitch
//   within pi/6): over the data domain's +-pi/3 and [0.5 g, 2 g] no constant W contracts (lambda
//   collapses to 0). With W and w constant, Theta w is constant: L_Thetaw = 0 exactly.
//   "metric": "neural" trains the paper's neural CCM instead (neural_ccm; see the defaults).
//   jackal w: constant by default (w_kind, w_constant; see the defaults), the paper's hinge
//   network with "w_kind": "network".
//   Loss weights, learning rates and epochs: this project's choice.
#include <cmath>
#include <functional>
#include <set>
#include <string>

#include "common/error.h"
#include "learn/train.h"

namespace safed::learn {
namespace {

using nlohmann::json;

json Net(std::vector<int> hidden, int epochs, double lr, int batch) {
  return {{"hidden", hidden},
          {"activation", "relu"},
          {"epochs", epochs},
          {"lr", lr},
          {"batch_size", batch}};
}

// Reports a field's invalid value: throws the located InputError.
using Fail = std::function<void(const std::string&)>;

// Lists: layer widths, box bounds, rates, indices and targets; false for any other key.
bool CheckListValue(const std::string& key, const json& v, const Fail& fail) {
  if (key == "hidden" || key == "diag_hidden" || key == "offdiag_hidden" ||
      key == "lambda_hidden") {
    if (!v.is_array()) fail("must be a list of layer widths");
    for (const json& w : v) {
      if (!w.is_number_integer()) fail("layer widths must be integers");
      if (w.get<long long>() < 1) fail("layer width " + w.dump() + " must be at least 1");
      if (w.get<long long>() > 4096) fail("layer width " + w.dump() + " exceeds 4096");
    }
    return true;
  }
  if (key == "x_lower" || key == "x_upper") {
    if (!v.is_array() || v.empty()) fail("must be a non-empty list of numbers");
    for (const json& e : v) {
      if (!e.is_number() || !std::isfinite(e.get<double>())) fail("must list finite numbers");
    }
    return true;
  }
  if (key == "rates_per_s") {
    if (!v.is_array() || v.empty()) fail("must be a non-empty list of rates");
    for (const json& e : v) {
      if (!e.is_number() || !(e.get<double>() > 0) || !std::isfinite(e.get<double>())) {
        fail("must list finite rates > 0 (1/s)");
      }
    }
    return true;
  }
  if (key == "w_inputs" || key == "position_indices" || key == "state_targets" ||
      key == "input_targets" || key == "nominal_input_abs") {
    if (!v.is_array() || (v.empty() && key != "w_inputs")) fail("must be a non-empty list");
    for (const json& e : v) {
      const bool integer = key == "w_inputs" || key == "position_indices";
      if (integer ? !e.is_number_integer() || e.get<long long>() < 0
                  : !e.is_number() || !(e.get<double>() >= 0) || !std::isfinite(e.get<double>())) {
        fail(integer ? "must list state (or [x; u]) indices >= 0"
                     : "must list targets >= 0 (0: no target)");
      }
    }
    return true;
  }
  return false;
}

// Named choices: w_kind, dynamics, metric and activation; false for any other key.
bool CheckChoiceValue(const std::string& key, const json& v, const Fail& fail) {
  if (key == "w_kind") {
    if (!v.is_string() || (v.get<std::string>() != "constant" && v.get<std::string>() != "network"))
      fail(
          "must be \"constant\" (per-component largest |xdot - hhat| times 1 + margin) or "
          "\"network\" (hinge loss)");
    return true;
  }
  if (key == "dynamics") {
    const std::set<std::string> kinds = {"thrust_vector", "linear", "known_nominal",
                                         "network_f_constant_g"};
    if (!v.is_string() || !kinds.count(v.get<std::string>()))
      fail(
          "must be \"thrust_vector\" (the thrust direction known, the linear part by least "
          "squares), \"linear\" (A x + B u + c by least squares), \"known_nominal\" (the "
          "quadrotor's thrust-attitude model) or \"network_f_constant_g\" (a network f, "
          "g = [0; I])");
    return true;
  }
  if (key == "metric" && v.is_string() &&
      (v.get<std::string>() == "planar_gain" || v.get<std::string>() == "flat_gain")) {
    return true;
  }
  if (key == "metric") {
    if (!v.is_string() || (v.get<std::string>() != "planar" && v.get<std::string>() != "neural" &&
                           v.get<std::string>() != "constant"))
      fail(
          "must be \"planar\" (jackal: W = T(theta) P T(theta)^T by SDP), \"planar_gain\" (the "
          "same metric with the bounded-gain controller, by SDP), \"flat_gain\" (quad10d: "
          "the flat-coordinate controller and metric), \"constant\" (quad10d: constant W by "
          "SDP) or \"neural\" (the paper's networks)");
    return true;
  }
  if (key == "activation") {
    if (!v.is_string()) fail("must be a string");
    const std::string a = v.get<std::string>();
    if (a != "relu" && a != "tanh" && a != "softplus")
      fail("unknown activation '" + a + "' (relu, tanh, softplus)");
    return true;
  }
  return false;
}

// Integer counts (epochs, batch sizes, iterations, points, rounds); false for any other key.
bool CheckIntegerValue(const std::string& key, const json& v, const Fail& fail) {
  const std::set<std::string> integers = {"epochs",         "batch_size",        "points_per_epoch",
                                          "max_iterations", "max_centers",       "initial_points",
                                          "check_points",   "add_per_round",     "rounds",
                                          "lambda_grid",    "refine_iterations", "sweeps"};
  if (integers.count(key)) {
    if (!v.is_number_integer()) fail("must be an integer");
    const long long i = v.get<long long>();
    if (key == "epochs" && i < 0) fail("epochs " + v.dump() + " must not be negative");
    if (key != "epochs" && key != "refine_iterations" && i < 1) {
      fail(key + " " + v.dump() + " must be at least 1");
    }
    if (key == "refine_iterations" && i < 0) fail("refine_iterations must not be negative");
    return true;
  }
  return false;
}

// The range rule of a real-valued key (x its value); positive for every key not listed.
void CheckRangeValue(const std::string& key, const json& v, double x, const Fail& fail) {
  if (key == "tau") {
    if (x >= 0.0) fail("tau " + v.dump() + " must be negative");
    return;
  }
  if (key == "size_penalty") {
    if (!(x > 0.0 && x < 1.0)) fail("size_penalty " + v.dump() + " must be in (0, 1)");
    return;
  }
  if (key == "calibration_fraction") {
    if (!(x >= 0.0 && x <= 0.5)) fail("calibration_fraction " + v.dump() + " must be in [0, 0.5]");
    return;
  }
  if (key == "calibration_coverage") {
    if (!(x > 0.0 && x < 1.0)) fail("calibration_coverage " + v.dump() + " must be in (0, 1)");
    return;
  }
  if (key == "design_quantile") {
    if (!(x > 0.0 && x <= 1.0)) fail("design_quantile " + v.dump() + " must be in (0, 1]");
    return;
  }
  if (key == "design_phi") {
    if (!(x >= 0.0)) fail("design_phi " + v.dump() + " must not be negative");
    return;
  }
  if (key == "lambda_fraction") {
    if (!(x > 0.0 && x <= 1.0)) fail("lambda_fraction " + v.dump() + " must be in (0, 1]");
    return;
  }
  if (key == "cond_max") {
    if (!(x > 1.0)) fail("cond_max " + v.dump() + " must exceed 1");
    return;
  }
  if (key == "alpha1" || key == "alpha2" || key == "alpha3") {
    if (x < 0.0) fail(key + " " + v.dump() + " must not be negative");
    return;
  }
  if (key == "lambda_fixed") {
    if (x < 0.0) fail("lambda_fixed " + v.dump() + " must not be negative (0: learn lambda(x))");
    return;
  }
  // lr, margin, lambda_upper, lambda_tol, w_lb, lambda_cap: strictly positive.
  if (!(x > 0.0)) fail(key + " " + v.dump() + " must be positive");
}

// Numbers: finite, then the integer rule or the range rule of the key.
void CheckNumberValue(const std::string& key, const json& v, const Fail& fail) {
  if (!v.is_number()) fail("must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail("must be finite");
  if (CheckIntegerValue(key, v, fail)) return;
  CheckRangeValue(key, v, x, fail);
}

// Keys whose value is a list of widths, and the numeric range rules.
void CheckValue(const std::string& path, const std::string& key, const json& v,
                const std::string& where) {
  auto fail = [&](const std::string& why) {
    throw InputError(why, where + ": field '" + path + "'");
  };
  if (CheckListValue(key, v, fail)) return;
  if (CheckChoiceValue(key, v, fail)) return;
  CheckNumberValue(key, v, fail);
}

void Merge(json& base, const json& user, const std::string& prefix, const std::string& where) {
  if (!user.is_object()) {
    throw InputError("must be a JSON object",
                     where + (prefix.empty() ? "" : ": field '" + prefix + "'"));
  }
  for (auto it = user.begin(); it != user.end(); ++it) {
    const std::string path = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (!base.contains(it.key())) {
      std::string known;
      for (auto k = base.begin(); k != base.end(); ++k)
        known += (known.empty() ? "" : ", ") + k.key();
      throw InputError("unknown key '" + it.key() + "' (known: " + known + ")",
                       where + ": field '" + path + "'");
    }
    json& slot = base[it.key()];
    if (slot.is_object()) {
      Merge(slot, it.value(), path, where);
    } else {
      CheckValue(path, it.key(), it.value(), where);
      slot = it.value();
    }
  }
}

void CheckAll(const json& j, const std::string& prefix, const std::string& where) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string path = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it.value().is_object())
      CheckAll(it.value(), path, where);
    else
      CheckValue(path, it.key(), it.value(), where);
  }
}

// The crazyflie's defaults (w: the disturbance network's settings).
json CrazyflieDefaults(const json& w) {
  return {// The model its physics needs (models/thrust_vector.h): the thrust direction known,
          // the linear part (drag) by least squares, and the flat-gain controller with its
          // per-axis box tube on the trusted box "domain".x_lower .. x_upper (the ground
          // effect's noise grows below pz = 0.3 m). "linear" is the paper's: a linear model
          // by least squares, a constant CCM by SDP ("ccm"), the min-norm controller, the
          // network w ("w", with "w_kind": "network") and the union-of-balls domain
          // ("domain".max_centers).
          {"dynamics", "thrust_vector"},
          {"w_kind", "constant"},
          // Constant w, 1.1 times the largest |xdot - hhat| per component over the rows in
          // D: at 1.02 the velocities' rare exceedances near the box's low edge (pz = 0.3 m,
          // where the ground effect's noise peaks) made the upper tail of phi's Z a mixture,
          // and 1 of 3 fresh 10,800-row draws was refused (xi 0.18, KS p 0.005); at 1.1
          // every component's excess ends below 0 and phi certifies at 0.
          {"w_constant", {{"floor", 1e-3}, {"margin", 0.1}}},
          {"metric", "flat_gain"},
          {"flat_gain",
           {{"rates_per_s", {0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0}},
            {"position_indices", {0, 1, 2}},
            {"state_targets", {0.1, 0.1, 0.1, 0.3, 0.3, 0.3}},
            {"input_targets", {0.05, 0.05, 0.5}},
            {"nominal_input_abs", {0.3, 0.3, 2.5}},
            {"control_period_s", 0.01},
            {"design_phi", 0.003},
            {"lambda_fraction", 0.9},
            {"sweeps", 3}}},
          {"w", w},
          {"ccm",
           {{"cond_max", 50.0},
            {"margin", 0.01},
            {"lambda_upper", 10.0},
            {"lambda_tol", 1e-3},
            {"max_iterations", 500},
            {"lambda_fraction", 0.6}}},
          {"domain",
           {{"max_centers", 1000},
            {"x_lower", {-2.0, -2.0, 0.3, -1.0, -1.0, -1.0}},
            {"x_upper", {2.0, 2.0, 2.0, 1.0, 1.0, 1.0}}}}};
}

// The jackal's bounded-gain controller and metric ("metric": "planar_gain").
json JackalBoundedGainDefaults() {
  return {{"x_lower", {-4.2, -3.1, -M_PI, 0.3, -0.6}},
          {"x_upper", {3.2, 3.1, M_PI, 1.2, 0.6}},
          {"position_indices", {0, 1}},
          {"position_target", 0.4},
          {"state_targets", {0.0, 0.0, 0.0, 0.4, 0.8}},
          {"input_targets", {0.45, 0.6}},
          {"design_quantile", 0.5},
          {"design_phi", 0.003},
          {"lambda_fraction", 0.9},
          {"lambda_lo", 0.05},
          {"lambda_hi", 1.0},
          {"lambda_grid", 10},
          {"refine_iterations", 8},
          {"initial_points", 32},
          {"check_points", 4000},
          {"add_per_round", 16},
          {"rounds", 6}};
}

// The jackal's planar metric W = T(theta) P T(theta)^T by the robust SDP.
json JackalPlanarCcmDefaults() {
  return {{"cond_max", 20.0},     {"margin", 0.02},        {"lambda_upper", 2.0},
          {"lambda_tol", 1e-3},   {"max_iterations", 500}, {"lambda_fraction", 0.5},
          {"initial_points", 32}, {"check_points", 20000}, {"add_per_round", 16},
          {"rounds", 5}};
}

// The jackal's neural CCM ("metric": "neural"): the paper's W from networks.
json JackalNeuralCcmDefaults() {
  return {{"diag_hidden", {64, 64}},
          {"offdiag_hidden", {64, 64}},
          {"lambda_hidden", {32, 32}},
          {"activation", "relu"},
          {"w_lb", 0.1},
          {"tau", -0.05},
          {"alpha1", 1.0},
          {"alpha2", 0.001},
          {"alpha3", 0.1},
          {"lambda_cap", 2.0},
          {"lambda_fixed", 0.05},
          {"epochs", 300},
          {"points_per_epoch", 4096},
          {"batch_size", 256},
          {"lr", 2e-3}};
}

// The jackal's defaults.
json JackalDefaults() {
  json jw = Net({128}, 300, 2e-3, 256);
  jw["size_penalty"] = 0.05;
  jw["calibration_fraction"] = 0.2;
  // size_penalty 0.05 (w near the 95 % quantile of |xdot - hhat|) and coverage 0.9, not
  // 0.001 and 0.995: exceedances of w must be common enough that every batch of the phi EVT
  // holds some (with rare ones the batch maxima are a mixture that no GEV fits: the exact
  // rows v, omega pin Z at 0 from below); the certified band w + phi covers the rest.
  jw["calibration_coverage"] = 0.9;
  json f = Net({128, 256, 128}, 60, 1e-3, 256);
  f["activation"] = "softplus";
  jw["activation"] = "softplus";
  return {// xdot = f(x) + g u with f a network and g = [0; I] (the inputs drive the last
          // states: the jackal's accelerations).
          {"dynamics", "network_f_constant_g"},
          {"f", f},
          // w constant (project choice; the paper: one hidden layer of 128): per component
          // 1.02 times the largest |xdot - hhat| over the w rows (mixed terrain, so the rough
          // patch sets it), floor 0.1 for the exact rows v, omega. A network w that follows
          // the patch rises by about 0.4 at its edge, and its Lipschitz constant L_Thetaw
          // (about 25) makes the tube grow at some 300 /s; a constant w has L_Thetaw = 0
          // under the rotation-invariant metric (controller/tube.h). The floor: phi's
          // Z = max_k (|xdot - hhat| - w)_k is at least -floor on every row (the exact rows),
          // so a floor of 1e-3 pins every batch maximum there (the planar components stay
          // more than 2 % below w); at 0.1 the batch maxima come from the planar components.
          {"w_kind", "constant"},
          // w's inputs for "w_kind": "network": indices into [x; u] ([]: all of them);
          // [0, 1] (the position) makes w follow the rough patch as a place.
          {"w_inputs", json::array()},
          {"w_constant", {{"floor", 0.1}, {"margin", 0.02}}},
          {"w", jw},
          {"metric", "planar"},
          // "metric": "planar_gain": the bounded-gain controller (docs/tracking.md), the
          // metric and gain by one SDP against w, whose targets are the tube's steady
          // extents; on the trusted box x_lower .. x_upper (|omega| <= 0.6: over the data
          // domain's +-1.25 the feedback is about twice as large).
          {"bounded_gain", JackalBoundedGainDefaults()},
          {"planar_ccm", JackalPlanarCcmDefaults()},
          {"ccm", JackalNeuralCcmDefaults()}};
}

// The quad10d's neural CCM ("metric": "neural"; not the default).
json Quad10dNeuralCcmDefaults() {
  return {{"diag_hidden", {64, 64}},
          {"offdiag_hidden", {64, 64}},
          {"lambda_hidden", {32, 32}},
          {"activation", "relu"},
          {"w_lb", 0.1},
          {"tau", -0.1},
          {"alpha1", 1.0},
          {"alpha2", 0.001},
          {"alpha3", 0.1},
          {"lambda_cap", 2.0},
          {"lambda_fixed", 1.29},
          {"epochs", 1200},
          {"points_per_epoch", 4096},
          {"batch_size", 256},
          {"lr", 2e-3}};
}

// The quad10d's constant CCM by the robust SDP ("metric": "constant").
json Quad10dCcmDefaults() {
  return {{"cond_max", 200.0},    {"margin", 0.01},        {"lambda_upper", 5.0},
          {"lambda_tol", 1e-2},   {"max_iterations", 500}, {"lambda_fraction", 0.8},
          {"initial_points", 32}, {"check_points", 20000}, {"add_per_round", 16},
          {"rounds", 5}};
}

// The quad10d's defaults.
json Quad10dDefaults() {
  return {
      // The known nominal model (the paper's thrust-attitude quadrotor; nothing to train).
      {"dynamics", "known_nominal"},
      {"w_kind", "constant"},
      // A margin of 0.05 over the largest training residual: at 0.02 pitch's true noise
      // bound was 1.7 % above w and phi's fit was refused on 3 of 10 fresh draws (9 of 10
      // certify at 0.05, with 19 of 20 SAFED plans; models/README.md, "Fresh draws"). The
      // floor, twice the noisy components' smallest slack, keeps the exact yaw row from
      // setting the batch maxima of phi.
      {"w_constant", {{"floor", 0.002}, {"margin", 0.05}}},
      // The flat-coordinate controller (docs/tracking.md, "Flat coordinates"): poles per
      // axis chosen from rates_per_s for the smallest box tube against the targets
      // (x-coordinates: positions, velocities, thrust, roll, pitch, yaw; inputs). "constant"
      // gives the constant CCM by SDP with the min-norm controller (the paper's).
      {"metric", "flat_gain"},
      {"flat_gain",
       {{"rates_per_s", {0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0}},
        {"position_indices", {0, 1, 2}},
        {"state_targets", {0.15, 0.15, 0.15, 0.3, 0.3, 0.3, 0.5, 0.1, 0.1, 0.1}},
        {"input_targets", {1.8, 0.9, 0.9, 0.9}},
        // The nominal inputs the tube is certified for (the planner keeps
        // |u*| within them) and at which the input targets are judged.
        {"nominal_input_abs", {1.5, 0.8, 0.8, 0.8}},
        // The controller's hold: safed execute's default control period.
        {"control_period_s", 0.01},
        {"design_phi", 0.003},
        {"lambda_fraction", 0.9},
        {"sweeps", 3}}},
      // The paper's neural CCM (W of (vx, vy, vz); paper 3 x 256 networks, here 64-64
      // for 2-core training) at the paper's lambda = 1.29 (a constant), tau -0.1 (paper
      // -0.01), 1,200 epochs, on the trusted box, with "metric": "neural"; not the
      // default: it reaches C1 < 0 on 99.905 % of D_x (models/quad10d_neural), so C1bar
      // is positive somewhere and it cannot certify. At lambda 1.0 and the same
      // settings the training diverged (C1 < 0 nowhere); at 300 epochs, tau -0.05: 99.77 %.
      {"neural_ccm", Quad10dNeuralCcmDefaults()},
      {"ccm", Quad10dCcmDefaults()},
      // The trusted box: thrust and tilt near hover. The flat tube's jerk disturbance grows
      // with thrust times the sine of the tilt (the attitude noise turns the thrust), so
      // the default is 15 degrees and 0.85 g .. 1.15 g (the constant CCM shipped before
      // used 30 degrees and 0.8 g .. 1.25 g: {"thrust_min_over_g": 0.8, ...}).
      {"domain",
       {{"thrust_min_over_g", 0.85}, {"thrust_max_over_g", 1.15}, {"max_tilt_rad", M_PI / 12}}}};
}

}  // namespace

bool TrainSupported(const std::string& system) {
  return system == "crazyflie" || system == "jackal" || system == "quad10d";
}

nlohmann::json DefaultTrainConfig(const std::string& system) {
  json w = Net({128, 128}, 300, 2e-3, 256);
  w["size_penalty"] = 0.001;
  w["calibration_fraction"] = 0.2;
  w["calibration_coverage"] = 0.995;
  if (system == "crazyflie") return CrazyflieDefaults(w);
  if (system == "jackal") return JackalDefaults();
  if (system == "quad10d") return Quad10dDefaults();
  throw InputError("training is not implemented for system '" + system +
                       "' (supported: crazyflie, jackal, quad10d)",
                   "--system");
}

nlohmann::json MergeTrainConfig(const std::string& system, const nlohmann::json& user,
                                const std::string& where) {
  json config = DefaultTrainConfig(system);
  CheckAll(config, "", "defaults");
  if (!user.is_null()) Merge(config, user, "", where);
  return config;
}

}  // namespace safed::learn
