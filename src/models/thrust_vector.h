// The thrust-vector model of a multirotor commanded by attitude and collective thrust
// (docs/tracking.md, "The thrust-vector model"), z up:
//
//   x = (p, v),  u = (roll, pitch, a_T),
//   p' = v,
//   v' = T(u) + A_v x + c_v,   T(u) = (g + a_T) b(roll, pitch) - g e3,
//   b = (cos roll sin pitch, -sin roll, cos roll cos pitch),
//
// with the thrust direction b and gravity g known (the physics) and the linear part A_v
// (3 x 6: drag and whatever else is linear in the state) and c_v learned by least squares. The
// input enters through T, not affinely: the model is not control-affine, so its controller is
// the flat-gain one, which inverts T (ThrustVectorFlatOutputs).
//
// Flat outputs: z = x itself, three chains p_i -> v_i driven by the flat input
// nu = N(x, u) = T(u) + A_v x + c_v (= v'). The inverse is, with t = nu - A_v x - c_v + g e3,
//
//   a_T = |t| - g,   roll = -asin(t_y / |t|),   pitch = atan2(t_x, t_z),
//
// defined where t_z > 0 (then |pitch| < pi/2 and cos roll > 0, so it inverts T exactly).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "models/components.h"
#include "models/flat_outputs.h"

namespace safed {

class ThrustVectorFlatOutputs;

class ThrustVectorDynamics final : public Dynamics {
 public:
  void Accept(DynamicsVisitor& visitor) const override { visitor.Visit(*this); }
  // Throws InputError unless a_v is a finite 3 x 6 matrix, c_v a finite 3-vector and
  // gravity_mps2 finite and > 0.
  ThrustVectorDynamics(Eigen::MatrixXd a_v, Eigen::VectorXd c_v, double gravity_mps2);
  ~ThrustVectorDynamics() override;
  std::string kind() const override { return "thrust_vector"; }
  int state_dim() const override { return 6; }
  int input_dim() const override { return 3; }
  bool control_affine() const override { return false; }
  Eigen::VectorXd Evaluate(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override;     // Evaluate(x, 0)
  Eigen::MatrixXd G(const Eigen::VectorXd& x) const override;     // aborts: not control-affine
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const override;  // dhhat/dx, the same for every u
  bool g_is_constant() const override { return false; }
  const FlatOutputs* flat_outputs() const override;

  const Eigen::MatrixXd& a_v() const { return a_v_; }
  const Eigen::VectorXd& c_v() const { return c_v_; }
  double gravity_mps2() const { return g_; }
  // T(u).
  static Eigen::Vector3d Thrust(const Eigen::VectorXd& u, double gravity_mps2);

 private:
  Eigen::MatrixXd a_v_;
  Eigen::VectorXd c_v_;
  double g_;
  std::unique_ptr<const ThrustVectorFlatOutputs> flat_;
};

// The flat outputs of ThrustVectorDynamics. Dz is the identity, so the state half-widths are
// the box's and the disturbance enters unchanged; the bounds of the feedback come from the
// inverse map's gradients: |grad a_T| = 1, |grad roll| = 1 / |t| (the latitude of t),
// |grad pitch| = 1 / sqrt(t_x^2 + t_z^2) (its longitude about the y axis).
class ThrustVectorFlatOutputs final : public FlatOutputs {
 public:
  ThrustVectorFlatOutputs(Eigen::MatrixXd a_v, Eigen::VectorXd c_v, double gravity_mps2);
  int state_dim() const override { return 6; }
  int input_dim() const override { return 3; }
  Eigen::VectorXd Z(const Eigen::VectorXd& x) const override { return x; }
  Eigen::VectorXd Error(const Eigen::VectorXd& x, const Eigen::VectorXd& x_star) const override {
    return x - x_star;
  }
  Eigen::MatrixXd Dz(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd DzDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override;
  Eigen::VectorXd FlatInput(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  Eigen::VectorXd InputOfFlat(const Eigen::VectorXd& x, const Eigen::VectorXd& nu) const override;
  const Eigen::MatrixXd& A() const override { return a_; }
  const Eigen::MatrixXd& B() const override { return b_; }
  std::vector<int> dz_inputs() const override { return {}; }
  std::vector<std::vector<int>> chains() const override { return {{0, 3}, {1, 4}, {2, 5}}; }
  void CheckBox(const CoordinateBox& x_box) const override;
  Eigen::MatrixXd DzAbsBound(const CoordinateBox& x_box) const override;
  Eigen::VectorXd StateHalfWidths(const Eigen::VectorXd& h_z,
                                  const CoordinateBox& x_box) const override;
  // u - u* = T^-1(t* + Delta) - T^-1(t*) with Delta = K e - A_v (x - x*), |Delta| <= h_nu +
  // |A_v| h_x: each input moves by at most sup |grad| ||Delta|| along the segment, which stays
  // where t_z > 0 when ||Delta|| is below the nominal's smallest t_z (the nominal thrust
  // direction from |u*| <= u_abs); infinite otherwise. The nominal's state range is not read.
  Eigen::VectorXd InputHalfWidths(const Eigen::VectorXd& h_nu, const Eigen::VectorXd& h_x,
                                  const Eigen::VectorXd& nominal_lo,
                                  const Eigen::VectorXd& nominal_hi, const Eigen::VectorXd& u_abs,
                                  const CoordinateBox& x_box) const override;
  // d/dt N(x(t), u) = A_v xdot for a held u.
  Eigen::VectorXd InputMapRate(const Eigen::VectorXd& u_abs, const Eigen::VectorXd& d_abs,
                               const CoordinateBox& x_box) const override;
  double DzSigmaMin(const CoordinateBox&) const override { return 1.0; }
  double DzSigmaMax(const CoordinateBox&) const override { return 1.0; }
  // For u and u* both within |u| <= u_abs_max (the planner keeps the controller's output in
  // U): the segment between t and t* keeps t_z above its smallest value over that set, m, so
  // ||u - u*|| <= sqrt(1 + 2 / m^2) (||K|| + ||A_v||) ||x - x*||.
  double FeedbackLipschitz(double k_norm, const Eigen::VectorXd& u_abs_max,
                           const CoordinateBox& x_box) const override;

 private:
  // Entrywise sup of |T(u)| for |u| <= u_abs: in closed form for |roll|, |pitch| < pi/2 and
  // |a_T| < g, else (g + a_max) (1, 1, 1) + (0, 0, g).
  Eigen::Vector3d ThrustAbsBound(const Eigen::VectorXd& u_abs) const;
  // The smallest t_z = (g + a_T) cos roll cos pitch over |u| <= u_abs.
  double SmallestVerticalThrust(const Eigen::VectorXd& u_abs) const;

  Eigen::MatrixXd a_v_;
  Eigen::VectorXd c_v_;
  double g_;
  Eigen::MatrixXd a_, b_;
};

}  // namespace safed
