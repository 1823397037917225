// The four simulated true systems of docs/systems.md. Constructed directly in tests;
// elsewhere through MakeTrueSystem(name).
#pragma once

#include "datasets/true_system.h"
#include "physics/quadrotor.h"

namespace safed {

// toy1d (paper Figure 1): h = -0.5 x + sin(x) + u, b = 0.05 + 0.15 |sin(1.5 x)|.
class Toy1d final : public TrueSystem {
 public:
  std::string name() const override { return "toy1d"; }
  int state_dim() const override { return 1; }
  int input_dim() const override { return 1; }
  std::vector<std::string> state_names() const override { return {"x"}; }
  std::vector<std::string> input_names() const override { return {"u"}; }
  Box data_domain() const override;
  Box input_set() const override;
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd& x) const override;
  SystemDescription description() const override;
};

// quad10d (paper Sec. V-A, Singh et al. ICRA 2017), NED frame (z down):
// x = [px, py, pz, vx, vy, vz, tau, roll, pitch, yaw], u = [tau_dot, roll_rate, pitch_rate,
// yaw_rate]; p_dot = v, v_dot = g e3 - tau [sin(pitch), -cos(pitch) sin(roll),
// cos(pitch) cos(roll)], (tau, roll, pitch, yaw)_dot = u.
// b = [0.01, 0.01, 0.01, |0.05 sin x1|, |0.05 cos x2|, |0.05 sin x3|, |0.07 sin x7|,
// |0.07 cos x8|, |0.07 sin x9|, 0] with 1-based state indices (paper; yaw noiseless).
class Quad10d final : public TrueSystem {
 public:
  std::string name() const override { return "quad10d"; }
  int state_dim() const override { return 10; }
  int input_dim() const override { return 4; }
  std::vector<std::string> state_names() const override;
  std::vector<std::string> input_names() const override;
  Box data_domain() const override;
  Box input_set() const override;
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  // The drift Nominal(x, 0) into *out (size 10), allocating nothing: the same bits as Nominal.
  static void NominalDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out);
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd& x) const override;
  SystemDescription description() const override;
  bool nominal_known() const override { return true; }
  // The analytic state Jacobian dh/dx (h does not depend on x through u: dh/du = [0; I_4]).
  Eigen::MatrixXd NominalStateJacobian(const Eigen::VectorXd& x) const;
};

// crazyflie stand-in (paper Sec. V-B), z up: x = [px, py, pz, vx, vy, vz],
// u = [roll, pitch, a_T]; p_dot = v, v_dot = (g + a_T) [cos(roll) sin(pitch), -sin(roll),
// cos(roll) cos(pitch)] - g e3 - D v, D = diag(0.21, 0.21, 0.23) 1/s;
// b = [0.002, 0.002, 0.002, 0.03 + 0.05 |vx|, 0.03 + 0.05 |vy|, 0.05 + 0.25 exp(-pz/0.25)].
class Crazyflie final : public TrueSystem {
 public:
  std::string name() const override { return "crazyflie"; }
  int state_dim() const override { return 6; }
  int input_dim() const override { return 3; }
  std::vector<std::string> state_names() const override;
  std::vector<std::string> input_names() const override;
  Box data_domain() const override;
  Box input_set() const override;
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd& x) const override;
  SystemDescription description() const override;
};

// jackal stand-in (paper Sec. V-C): x = [px, py, theta, v, omega], u = [a, alpha];
// px_dot = k v cos(theta), py_dot = k v sin(theta), theta_dot = k_w omega, v_dot = a,
// omega_dot = alpha. Smooth floor: k = 0.97, k_w = 0.93, b = [0.01, 0.01, 0.02, 0, 0].
// Rough: k = 0.85, k_w = 0.80, b = [0.15, 0.15, 0.30, 0, 0]. With kMixed the rough patch is
// px in [-2.5, -1.25], py in [-2.1, 0.3] (closed); elsewhere the floor is smooth.
class Jackal final : public TrueSystem {
 public:
  explicit Jackal(JackalTerrain terrain = JackalTerrain::kMixed) : terrain_(terrain) {}
  std::string name() const override { return "jackal"; }
  int state_dim() const override { return 5; }
  int input_dim() const override { return 2; }
  std::vector<std::string> state_names() const override;
  std::vector<std::string> input_names() const override;
  Box data_domain() const override;
  Box input_set() const override;
  Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd NoiseBound(const Eigen::VectorXd& x) const override;
  SystemDescription description() const override;
  bool has_terrain() const override { return true; }
  JackalTerrain terrain() const { return terrain_; }
  // True where the floor under (px, py) is rough for this terrain.
  bool IsRough(double px_m, double py_m) const;

 private:
  JackalTerrain terrain_;
};

}  // namespace safed
