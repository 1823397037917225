// Flat outputs of a known nominal model, and the controller and metric built on them
// (docs/tracking.md, "Flat coordinates").
//
// A model with flat outputs z = z(x) (n of them) and a flat input nu = N(x, u), invertible in
// u (linear for the quadrotor, N(x) u; nonlinear for the thrust-vector model), obeys, exactly,
// the linear system
//
//   zdot = A z + B nu      (nominal dynamics, no disturbance),
//
// and a disturbance d on xdot enters as Dz(x) d, Dz = dz/dx. The flat-gain controller
//
//   u = N(x, .)^-1 (N(x*, u*) + K (z(x) - z(x*)))                                    (F1)
//
// makes the error e = z(x) - z(x*) obey e' = (A + B K) e + Dz(x) d exactly, a linear system
// driven by a bounded input (controller/flat_tube.h bounds it by its impulse response). The
// metric M(x) = Dz(x)^T P Dz(x) is the pull-back of the constant P, so its contraction
// condition is the one constant matrix (A + B K)^T P + P (A + B K) + 2 lambda P <= 0.
//
// Contract: Dz is the identity on its first n - m rows (the unactuated flat outputs are
// states), so W's unactuated block is P^-1's, constant, and with g = [0; I] the metric's
// orthogonality condition holds exactly.
//
// The bounds that map the error box back to the model's own coordinates (state half-widths,
// feedback half-widths, the Lipschitz-type constants of delta_u) depend on the model; each
// implementation derives them in closed form (exact upper bounds, tested against sampling).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "models/components.h"

namespace safed {

// An axis-aligned box lower <= x <= upper (state or input coordinates).
struct CoordinateBox {
  Eigen::VectorXd lower, upper;
};

class FlatOutputs {
 public:
  virtual ~FlatOutputs() = default;
  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  virtual Eigen::VectorXd Z(const Eigen::VectorXd& x) const = 0;
  // z(x) - z(x*) with angle outputs wrapped into [-pi, pi).
  virtual Eigen::VectorXd Error(const Eigen::VectorXd& x, const Eigen::VectorXd& x_star) const = 0;
  virtual Eigen::MatrixXd Dz(const Eigen::VectorXd& x) const = 0;  // n x n
  // sum_k (d Dz / d x_k)(x) v_k.
  virtual Eigen::MatrixXd DzDirectional(const Eigen::VectorXd& x,
                                        const Eigen::VectorXd& v) const = 0;
  // The flat input nu = N(x, u) and its inverse in u: InputOfFlat(x, FlatInput(x, u)) = u.
  virtual Eigen::VectorXd FlatInput(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const = 0;
  virtual Eigen::VectorXd InputOfFlat(const Eigen::VectorXd& x,
                                      const Eigen::VectorXd& nu) const = 0;
  virtual const Eigen::MatrixXd& A() const = 0;  // n x n
  virtual const Eigen::MatrixXd& B() const = 0;  // n x m
  // The state coordinates Dz depends on (increasing).
  virtual std::vector<int> dz_inputs() const = 0;
  // (A, B) is a set of integrator chains (Brunovsky form): chain i lists the flat outputs
  // z_c0 -> z_c1 -> ... -> z_c(r-1) with z_c(k)' = z_c(k+1) and z_c(r-1)' = nu_i.
  virtual std::vector<std::vector<int>> chains() const = 0;

  // Throws InputError unless the flat map is regular on the box (it lists the offending
  // coordinate); the bounds below require a valid box.
  virtual void CheckBox(const CoordinateBox& x_box) const = 0;
  // Entrywise sup over the box of |Dz(x)| (n x n): |Dz d| <= DzAbsBound |d|.
  virtual Eigen::MatrixXd DzAbsBound(const CoordinateBox& x_box) const = 0;
  // Half-widths h_x with |x - x*| <= h_x (elementwise) for every x* in the box and every x in
  // the box with |Error(x, x*)| <= h_z. Throws InputError when h_z is too large for the map's
  // inverse to be bounded (it names the value).
  virtual Eigen::VectorXd StateHalfWidths(const Eigen::VectorXd& h_z,
                                          const CoordinateBox& x_box) const = 0;
  // Half-widths of the feedback u - u* of (F1) for every nominal x* in [nominal_lo, nominal_hi]
  // and every x in the box with |x - x*| <= h_x, given |K e| <= h_nu and |u*| <= u_abs
  // (elementwise). The whole box as the nominal range and U's largest |u| give a bound for
  // every nominal; a planner passes an edge's range and its u* for a tighter one. Infinite
  // when the nominal range leaves the box.
  virtual Eigen::VectorXd InputHalfWidths(const Eigen::VectorXd& h_nu, const Eigen::VectorXd& h_x,
                                          const Eigen::VectorXd& nominal_lo,
                                          const Eigen::VectorXd& nominal_hi,
                                          const Eigen::VectorXd& u_abs,
                                          const CoordinateBox& x_box) const = 0;
  // Entrywise sup over the box of |d/dt N(x(t), u)| for a held u, |u| <= u_abs, along the
  // model with a disturbance |d| <= d_abs on xdot (the rate of the applied flat input while u
  // is held).
  virtual Eigen::VectorXd InputMapRate(const Eigen::VectorXd& u_abs, const Eigen::VectorXd& d_abs,
                                       const CoordinateBox& x_box) const = 0;
  // The smallest and largest singular value of Dz over the box (bounds).
  virtual double DzSigmaMin(const CoordinateBox& x_box) const = 0;
  virtual double DzSigmaMax(const CoordinateBox& x_box) const = 0;
  // delta with ||u - u*|| <= delta ||x - x*|| for x, x* in the box, |u*| <= u_abs_max, given
  // ||K|| (the spectral norm of the flat gain).
  virtual double FeedbackLipschitz(double k_norm, const Eigen::VectorXd& u_abs_max,
                                   const CoordinateBox& x_box) const = 0;
};

// The thrust-attitude quadrotor (quad10d): x = (p, v, tau, roll, pitch, yaw), u = (tau_dot,
// roll_rate, pitch_rate, yaw_rate), v' = g e3 - tau b(roll, pitch) with
// b = (sin pitch, -cos pitch sin roll, cos pitch cos roll) (z down). Flat outputs
// z = (p, v, a = v', yaw), flat input nu = (jerk, yaw_rate) = (J(xi) u_123, u_4) with
// J = da/dxi, xi = (tau, roll, pitch). J = -R(roll, pitch) Pi diag(1, tau cos pitch, tau) with
// R = R_x(roll) R_y(pitch) a rotation and Pi a signed permutation, so its singular values are
// 1, tau cos pitch and tau (docs/tracking.md derives the bounds below from this).
class QuadrotorFlatOutputs final : public FlatOutputs {
 public:
  explicit QuadrotorFlatOutputs(double gravity_mps2);
  int state_dim() const override { return 10; }
  int input_dim() const override { return 4; }
  Eigen::VectorXd Z(const Eigen::VectorXd& x) const override;
  Eigen::VectorXd Error(const Eigen::VectorXd& x, const Eigen::VectorXd& x_star) const override;
  Eigen::MatrixXd Dz(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd DzDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override;
  Eigen::VectorXd FlatInput(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd InputOfFlat(const Eigen::VectorXd& x, const Eigen::VectorXd& nu) const override;
  // N(x): the flat input is linear in u, nu = N(x) u.
  Eigen::MatrixXd InputMap(const Eigen::VectorXd& x) const;
  const Eigen::MatrixXd& A() const override { return a_; }
  const Eigen::MatrixXd& B() const override { return b_; }
  std::vector<int> dz_inputs() const override { return {6, 7, 8}; }
  std::vector<std::vector<int>> chains() const override {
    return {{0, 3, 6}, {1, 4, 7}, {2, 5, 8}, {9}};
  }
  void CheckBox(const CoordinateBox& x_box) const override;
  Eigen::MatrixXd DzAbsBound(const CoordinateBox& x_box) const override;
  Eigen::VectorXd StateHalfWidths(const Eigen::VectorXd& h_z,
                                  const CoordinateBox& x_box) const override;
  Eigen::VectorXd InputHalfWidths(const Eigen::VectorXd& h_nu, const Eigen::VectorXd& h_x,
                                  const Eigen::VectorXd& nominal_lo,
                                  const Eigen::VectorXd& nominal_hi, const Eigen::VectorXd& u_abs,
                                  const CoordinateBox& x_box) const override;
  Eigen::VectorXd InputMapRate(const Eigen::VectorXd& u_abs, const Eigen::VectorXd& d_abs,
                               const CoordinateBox& x_box) const override;
  double DzSigmaMin(const CoordinateBox& x_box) const override;
  double DzSigmaMax(const CoordinateBox& x_box) const override;
  double FeedbackLipschitz(double k_norm, const Eigen::VectorXd& u_abs_max,
                           const CoordinateBox& x_box) const override;

  // J(xi) = da/dxi (3 x 3) and dJ/dxi_k.
  static Eigen::Matrix3d ThrustJacobian(double tau, double roll, double pitch);
  static Eigen::Matrix3d ThrustJacobianDerivative(double tau, double roll, double pitch, int k);

 private:
  double g_;
  Eigen::MatrixXd a_, b_;
};

// How the flat-gain controller runs: u is computed every control_period_s and held in
// between (0: continuously), for nominal inputs within |u*| <= nominal_input_abs (empty: any
// input of D_u). The box tube accounts for both (controller/flat_tube.h).
struct FlatSampling {
  double control_period_s = 0.0;
  Eigen::VectorXd nominal_input_abs;
};

// The flat-gain controller's K (m x n, acting on z - z*), checked against the outputs.
class FlatFeedbackGain {
 public:
  // Throws InputError unless k is finite, input_dim x state_dim of `outputs`, and
  // A + B K is Hurwitz (its largest real eigenvalue is named otherwise), and the sampling's
  // period is finite and >= 0 and its nominal bound empty or m values >= 0.
  FlatFeedbackGain(Eigen::MatrixXd k, const FlatOutputs& outputs, FlatSampling sampling = {});
  const Eigen::MatrixXd& k() const { return k_; }
  const FlatSampling& sampling() const { return sampling_; }
  const FlatOutputs& outputs() const { return outputs_; }
  Eigen::MatrixXd ClosedLoop() const { return outputs_.A() + outputs_.B() * k_; }
  // u of (F1).
  Eigen::VectorXd Control(const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                          const Eigen::VectorXd& x) const;

 private:
  Eigen::MatrixXd k_;
  const FlatOutputs& outputs_;
  FlatSampling sampling_;
};

// M(x) = Dz(x)^T P Dz(x), W = M^-1 = Dz^-1 P^-1 Dz^-T: the pull-back of a constant metric P
// on the flat outputs (its geodesics are straight lines in z, d(x, x*) = ||z - z*||_P).
class FlatMetric final : public Metric {
 public:
  void Accept(MetricVisitor& visitor) const override { visitor.Visit(*this); }
  const FlatMetric* as_flat() const override { return this; }
  // Throws InputError unless p is finite, symmetric positive definite and of the outputs' size.
  FlatMetric(Eigen::MatrixXd p, const FlatOutputs& outputs);
  std::string kind() const override { return "flat"; }
  int dim() const override { return static_cast<int>(p_.rows()); }
  Eigen::MatrixXd W(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd WDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override;
  Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd& x,
                                        const Eigen::VectorXd& v) const override;
  bool is_constant() const override { return false; }
  std::vector<int> input_indices() const override;
  const Eigen::MatrixXd& p() const { return p_; }
  const FlatOutputs& outputs() const { return outputs_; }

 private:
  Eigen::MatrixXd p_, p_inv_;
  const FlatOutputs& outputs_;
};

}  // namespace safed
