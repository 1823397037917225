#include "datasets/systems.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

Box MakeBox(std::initializer_list<double> lower, std::initializer_list<double> upper) {
  Box box;
  box.lower = Eigen::Map<const Eigen::VectorXd>(lower.begin(), lower.size());
  box.upper = Eigen::Map<const Eigen::VectorXd>(upper.begin(), upper.size());
  return box;
}

}  // namespace

SystemDescription TrueSystem::Describe(const std::vector<std::string>& state_units,
                                       const std::vector<std::string>& input_units,
                                       const std::vector<int>& angle_indices,
                                       const std::vector<int>& position_indices) const {
  SystemDescription d;
  d.name = name();
  const std::vector<std::string> states = state_names(), inputs = input_names();
  SAFED_CHECK(states.size() == state_units.size() && inputs.size() == input_units.size(),
              "one unit per state and per input");
  for (std::size_t i = 0; i < states.size(); ++i) d.states.push_back({states[i], state_units[i]});
  for (std::size_t i = 0; i < inputs.size(); ++i) d.inputs.push_back({inputs[i], input_units[i]});
  for (const int i : angle_indices) d.states[i].angle = true;
  d.data_domain = data_domain();
  d.input_set = input_set();
  d.position_indices = position_indices;
  d.Validate("built-in system " + d.name);
  return d;
}

SystemDescription Toy1d::description() const { return Describe({"1"}, {"1"}, {}, {}); }

SystemDescription Quad10d::description() const {
  return Describe({"m", "m", "m", "m/s", "m/s", "m/s", "m/s^2", "rad", "rad", "rad"},
                  {"m/s^3", "rad/s", "rad/s", "rad/s"}, {7, 8, 9}, {0, 1, 2});
}

SystemDescription Crazyflie::description() const {
  return Describe({"m", "m", "m", "m/s", "m/s", "m/s"}, {"rad", "rad", "m/s^2"}, {}, {0, 1, 2});
}

SystemDescription Jackal::description() const {
  return Describe({"m", "m", "rad", "m/s", "rad/s"}, {"m/s^2", "rad/s^2"}, {2}, {0, 1});
}

Eigen::VectorXd TrueSystem::SampleNoise(const Eigen::VectorXd& x, Rng& rng) const {
  const Eigen::VectorXd b = NoiseBound(x);
  Eigen::VectorXd eps(b.size());
  for (int k = 0; k < b.size(); ++k) eps[k] = b[k] * (2.0 * rng.Uniform01() - 1.0);
  return eps;
}

// ---------------------------------------------------------------------------- toy1d
Box Toy1d::data_domain() const { return MakeBox({-3.0}, {3.0}); }
Box Toy1d::input_set() const { return MakeBox({-1.0}, {1.0}); }

Eigen::VectorXd Toy1d::Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  Eigen::VectorXd xdot(1);
  xdot[0] = -0.5 * x[0] + std::sin(x[0]) + u[0];
  return xdot;
}

Eigen::VectorXd Toy1d::NoiseBound(const Eigen::VectorXd& x) const {
  Eigen::VectorXd b(1);
  b[0] = 0.05 + 0.15 * std::abs(std::sin(1.5 * x[0]));
  return b;
}

// ---------------------------------------------------------------------------- quad10d
std::vector<std::string> Quad10d::state_names() const {
  return {"px", "py", "pz", "vx", "vy", "vz", "tau", "roll", "pitch", "yaw"};
}
std::vector<std::string> Quad10d::input_names() const {
  return {"tau_dot", "roll_rate", "pitch_rate", "yaw_rate"};
}

Box Quad10d::data_domain() const {
  const double g = kGravity_mps2, a = kPi / 3;
  return MakeBox({-5, -5, -5, -1.5, -1.5, -1.5, 0.5 * g, -a, -a, -kPi},
                 {5, 5, 5, 1.5, 1.5, 1.5, 2 * g, a, a, kPi});
}
Box Quad10d::input_set() const { return MakeBox({-3, -1.5, -1.5, -1.5}, {3, 1.5, 1.5, 1.5}); }

void Quad10d::NominalDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out) {
  QuadrotorNominalDrift(x, out);
}

Eigen::VectorXd Quad10d::Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  Eigen::VectorXd xdot(10);
  NominalDrift(x, &xdot);
  xdot.segment<4>(6) = u.head<4>();
  return xdot;
}

Eigen::MatrixXd Quad10d::NominalStateJacobian(const Eigen::VectorXd& x) const {
  return QuadrotorNominalStateJacobian(x);
}

Eigen::VectorXd Quad10d::NoiseBound(const Eigen::VectorXd& x) const {
  // Paper's 1-based indices: x1 = px, x2 = py, x3 = pz, x7 = tau, x8 = roll, x9 = pitch.
  Eigen::VectorXd b(10);
  b << 0.01, 0.01, 0.01, std::abs(0.05 * std::sin(x[0])), std::abs(0.05 * std::cos(x[1])),
      std::abs(0.05 * std::sin(x[2])), std::abs(0.07 * std::sin(x[6])),
      std::abs(0.07 * std::cos(x[7])), std::abs(0.07 * std::sin(x[8])), 0.0;
  return b;
}

// ---------------------------------------------------------------------------- crazyflie
std::vector<std::string> Crazyflie::state_names() const {
  return {"px", "py", "pz", "vx", "vy", "vz"};
}
std::vector<std::string> Crazyflie::input_names() const { return {"roll", "pitch", "a_T"}; }

Box Crazyflie::data_domain() const {
  return MakeBox({-2, -2, 0.1, -1, -1, -1}, {2, 2, 2, 1, 1, 1});
}
Box Crazyflie::input_set() const { return MakeBox({-0.35, -0.35, -3}, {0.35, 0.35, 3}); }

Eigen::VectorXd Crazyflie::Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  static constexpr double kDrag_per_s[3] = {0.21, 0.21, 0.23};
  const Eigen::Vector3d thrust = ThrustAcceleration(u, kGravity_mps2);
  Eigen::VectorXd xdot(6);
  xdot.head<3>() = x.segment<3>(3);
  for (int i = 0; i < 3; ++i) xdot[3 + i] = thrust[i] - kDrag_per_s[i] * x[3 + i];
  return xdot;
}

Eigen::VectorXd Crazyflie::NoiseBound(const Eigen::VectorXd& x) const {
  Eigen::VectorXd b(6);
  b << 0.002, 0.002, 0.002, 0.03 + 0.05 * std::abs(x[3]), 0.03 + 0.05 * std::abs(x[4]),
      0.05 + 0.25 * std::exp(-x[2] / 0.25);
  return b;
}

// ---------------------------------------------------------------------------- jackal
std::vector<std::string> Jackal::state_names() const { return {"px", "py", "theta", "v", "omega"}; }
std::vector<std::string> Jackal::input_names() const { return {"a", "alpha"}; }

Box Jackal::data_domain() const {
  return MakeBox({-4.2, -3.1, -kPi, 0.3, -1.25}, {3.2, 3.1, kPi, 1.2, 1.25});
}
Box Jackal::input_set() const { return MakeBox({-0.6, -0.8}, {0.6, 0.8}); }

bool Jackal::IsRough(double px_m, double py_m) const {
  switch (terrain_) {
    case JackalTerrain::kSmooth:
      return false;
    case JackalTerrain::kRough:
      return true;
    case JackalTerrain::kMixed:
      return px_m >= -2.5 && px_m <= -1.25 && py_m >= -2.1 && py_m <= 0.3;
  }
  SAFED_CHECK(false, "unknown JackalTerrain");
}

Eigen::VectorXd Jackal::Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
  const bool rough = IsRough(x[0], x[1]);
  const double k = rough ? 0.85 : 0.97, k_w = rough ? 0.80 : 0.93;
  Eigen::VectorXd xdot(5);
  xdot << k * x[3] * std::cos(x[2]), k * x[3] * std::sin(x[2]), k_w * x[4], u[0], u[1];
  return xdot;
}

Eigen::VectorXd Jackal::NoiseBound(const Eigen::VectorXd& x) const {
  Eigen::VectorXd b(5);
  if (IsRough(x[0], x[1])) {
    b << 0.15, 0.15, 0.30, 0.0, 0.0;
  } else {
    b << 0.01, 0.01, 0.02, 0.0, 0.0;
  }
  return b;
}

// ---------------------------------------------------------------------------- registry
std::vector<std::string> TrueSystemNames() { return {"toy1d", "quad10d", "crazyflie", "jackal"}; }

std::unique_ptr<TrueSystem> MakeTrueSystem(const std::string& name, JackalTerrain terrain) {
  if (name == "toy1d") return std::make_unique<Toy1d>();
  if (name == "quad10d") return std::make_unique<Quad10d>();
  if (name == "crazyflie") return std::make_unique<Crazyflie>();
  if (name == "jackal") return std::make_unique<Jackal>(terrain);
  throw InputError("unknown system '" + name + "' (known: " + JoinNames(TrueSystemNames()) + ")",
                   "--system");
}

std::unique_ptr<TrueSystem> MakeSimulatorFor(const std::string& command, const std::string& name,
                                             const std::string& where, JackalTerrain terrain) {
  const std::vector<std::string> known = TrueSystemNames();
  if (std::find(known.begin(), known.end(), name) == known.end()) {
    throw InputError("safed " + command + " runs on a simulator, and system '" + name +
                         "' has none (simulators: " + JoinNames(known) + ")",
                     where);
  }
  return MakeTrueSystem(name, terrain);
}

JackalTerrain ParseJackalTerrain(const std::string& text, const std::string& where) {
  if (text == "smooth") return JackalTerrain::kSmooth;
  if (text == "mixed") return JackalTerrain::kMixed;
  if (text == "rough") return JackalTerrain::kRough;
  throw InputError("unknown terrain '" + text + "' (known: smooth, mixed, rough)", where);
}

std::string JackalTerrainName(JackalTerrain terrain) {
  switch (terrain) {
    case JackalTerrain::kSmooth:
      return "smooth";
    case JackalTerrain::kMixed:
      return "mixed";
    case JackalTerrain::kRough:
      return "rough";
  }
  SAFED_CHECK(false, "unknown JackalTerrain");
}

}  // namespace safed
