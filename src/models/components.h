// The learned components that the certifier, controller and planner evaluate
// (docs/method.md, "The chain", item 2):
//   - mean dynamics  hhat(x, u) = f(x) + g(x) u            (Dynamics; or a known nonlinear
//                                                            input map, models/thrust_vector.h)
//   - disturbance bound  w(x, u) >= 0, |h - hhat| <= w      (DisturbanceBound)
//   - dual contraction metric W(x), M = W^-1, Theta = chol(M) with Theta^T Theta = M  (Metric)
// Each interface is small; implementations are immutable and their const methods reentrant.
// All inputs are checked by SAFED_CHECK (dimensions are validated once, at construction or
// bundle load, so a mismatch later is a programming error).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "models/mlp.h"

namespace safed {

class FlatOutputs;  // models/flat_outputs.h

// ---------------------------------------------------------------- dynamics
class Dynamics;
class LinearDynamics;
class Quad10dNominalDynamics;
class NetworkConstantGDynamics;
class NetworkDynamics;
class ThrustVectorDynamics;  // models/thrust_vector.h

// Double dispatch over the kinds of dynamics (a bundle writes each kind's files): a model calls
// the overload of its own type from Accept; a model of another type calls VisitOther.
class DynamicsVisitor {
 public:
  virtual ~DynamicsVisitor() = default;
  virtual void Visit(const LinearDynamics& dynamics) = 0;
  virtual void Visit(const Quad10dNominalDynamics& dynamics) = 0;
  virtual void Visit(const NetworkConstantGDynamics& dynamics) = 0;
  virtual void Visit(const NetworkDynamics& dynamics) = 0;
  virtual void Visit(const ThrustVectorDynamics& dynamics) = 0;
  virtual void VisitOther(const Dynamics& dynamics) = 0;
};

class Dynamics {
 public:
  virtual ~Dynamics() = default;
  virtual std::string kind() const = 0;
  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  virtual Eigen::VectorXd F(const Eigen::VectorXd& x) const = 0;
  // F(x) into *out (resized to n when its size differs), the same bits as F: a model may
  // override it to allocate nothing (the planner's and the executor's integrators call it).
  virtual void FInto(const Eigen::VectorXd& x, Eigen::VectorXd* out) const { *out = F(x); }
  // FInto by a network kernel (models/network_kernel.h): a network f with a constant g
  // (NetworkConstantGDynamics) evaluates with it, every other model ignores it (kReference
  // gives FInto's bits).
  virtual void FIntoKernel(const Eigen::VectorXd& x, Eigen::VectorXd* out, NetworkKernel) const {
    FInto(x, out);
  }
  // F of each column of x (n x m) into the columns of *out (resized when its shape differs),
  // each with FIntoKernel's bits for it; a model that evaluates them together (reading its
  // weights once for all columns) says so by evaluates_columns_together.
  virtual void FColumnsIntoKernel(const Eigen::MatrixXd& x, Eigen::MatrixXd* out,
                                  NetworkKernel kernel) const;
  virtual bool evaluates_columns_together() const { return false; }
  virtual Eigen::MatrixXd G(const Eigen::VectorXd& x) const = 0;  // n x m
  virtual Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const = 0;
  // True if G does not depend on x (then G(x) may be called with any x).
  virtual bool g_is_constant() const = 0;
  // This model as linear dynamics f = A x + c, g = B, or null when it is not one.
  virtual const LinearDynamics* as_linear() const { return nullptr; }
  // The model's flat outputs (models/flat_outputs.h) when it is a known model that has them.
  virtual const FlatOutputs* flat_outputs() const { return nullptr; }
  // False for a model whose input enters nonlinearly (models/thrust_vector.h): then F is the
  // model at u = 0, G is undefined (calling it is a programming error), and only the
  // flat-gain controller, which inverts the model's own input map, applies (bundle load
  // refuses the others).
  virtual bool control_affine() const { return true; }
  // hhat(x, u): F(x) + G(x) u for a control-affine model.
  virtual Eigen::VectorXd Evaluate(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const {
    return F(x) + G(x) * u;
  }
  // visitor.Visit(*this) for the kinds DynamicsVisitor names, VisitOther otherwise.
  virtual void Accept(DynamicsVisitor& visitor) const { visitor.VisitOther(*this); }
};

// xdot = A x + B u + c (crazyflie's learned model).
class LinearDynamics final : public Dynamics {
 public:
  void Accept(DynamicsVisitor& visitor) const override { visitor.Visit(*this); }
  LinearDynamics(Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::VectorXd c);
  std::string kind() const override { return "linear"; }
  int state_dim() const override { return static_cast<int>(a_.rows()); }
  int input_dim() const override { return static_cast<int>(b_.cols()); }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override { return a_ * x + c_; }
  Eigen::MatrixXd G(const Eigen::VectorXd&) const override { return b_; }
  Eigen::MatrixXd DfDx(const Eigen::VectorXd&) const override { return a_; }
  bool g_is_constant() const override { return true; }
  const LinearDynamics* as_linear() const override { return this; }
  const Eigen::MatrixXd& a() const { return a_; }
  const Eigen::MatrixXd& b() const { return b_; }
  const Eigen::VectorXd& c() const { return c_; }

 private:
  Eigen::MatrixXd a_, b_;
  Eigen::VectorXd c_;
};

// The known nominal model of quad10d (paper Sec. V-A), f(x) = h(x, 0), g = [0_{6x4}; I_4],
// with the analytic Jacobian of datasets/systems.h; its flat outputs are the quadrotor's
// (p, v, acceleration, yaw).
class Quad10dNominalDynamics final : public Dynamics {
 public:
  void Accept(DynamicsVisitor& visitor) const override { visitor.Visit(*this); }
  Quad10dNominalDynamics();
  ~Quad10dNominalDynamics() override;
  const FlatOutputs* flat_outputs() const override { return flat_.get(); }
  std::string kind() const override { return "known_nominal"; }
  int state_dim() const override { return 10; }
  int input_dim() const override { return 4; }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override;
  void FInto(const Eigen::VectorXd& x, Eigen::VectorXd* out) const override;
  Eigen::MatrixXd G(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const override;
  bool g_is_constant() const override { return true; }

 private:
  std::unique_ptr<const FlatOutputs> flat_;
};

// f(x) a network on the full state, g constant (jackal: g = [0_{3x2}; I_2]).
class NetworkConstantGDynamics final : public Dynamics {
 public:
  void Accept(DynamicsVisitor& visitor) const override { visitor.Visit(*this); }
  NetworkConstantGDynamics(Mlp f, Eigen::MatrixXd g);
  std::string kind() const override { return "network_f_constant_g"; }
  int state_dim() const override { return f_.input_dim(); }
  int input_dim() const override { return static_cast<int>(g_.cols()); }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override { return f_.Forward(x); }
  void FIntoKernel(const Eigen::VectorXd& x, Eigen::VectorXd* out,
                   NetworkKernel kernel) const override {
    f_.ForwardInto(x, out, kernel);
  }
  void FColumnsIntoKernel(const Eigen::MatrixXd& x, Eigen::MatrixXd* out,
                          NetworkKernel kernel) const override {
    f_.ForwardColumnsInto(x, out, kernel);
  }
  bool evaluates_columns_together() const override { return true; }
  Eigen::MatrixXd G(const Eigen::VectorXd&) const override { return g_; }
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const override { return f_.Jacobian(x); }
  bool g_is_constant() const override { return true; }
  const Mlp& f() const { return f_; }
  const Eigen::MatrixXd& g() const { return g_; }

 private:
  Mlp f_;
  Eigen::MatrixXd g_;
};

// f(x) and g(x) networks on the full state; g's n*m outputs are reshaped row-major to n x m
// (PyTorch's `.view(n, m)`).
class NetworkDynamics final : public Dynamics {
 public:
  void Accept(DynamicsVisitor& visitor) const override { visitor.Visit(*this); }
  NetworkDynamics(Mlp f, Mlp g, int input_dim);
  std::string kind() const override { return "network_f_network_g"; }
  int state_dim() const override { return f_.input_dim(); }
  int input_dim() const override { return m_; }
  Eigen::VectorXd F(const Eigen::VectorXd& x) const override { return f_.Forward(x); }
  Eigen::MatrixXd G(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd DfDx(const Eigen::VectorXd& x) const override { return f_.Jacobian(x); }
  bool g_is_constant() const override { return false; }
  const Mlp& f() const { return f_; }
  const Mlp& g() const { return g_; }

 private:
  Mlp f_, g_;
  int m_;
};

// ---------------------------------------------------------------- disturbance bound
class DisturbanceBound;
class NetworkDisturbanceBound;
class ConstantDisturbanceBound;

// Double dispatch over the kinds of disturbance bound (as DynamicsVisitor).
class DisturbanceVisitor {
 public:
  virtual ~DisturbanceVisitor() = default;
  virtual void Visit(const NetworkDisturbanceBound& bound) = 0;
  virtual void Visit(const ConstantDisturbanceBound& bound) = 0;
  virtual void VisitOther(const DisturbanceBound& bound) = 0;
};

class DisturbanceBound {
 public:
  virtual ~DisturbanceBound() = default;
  virtual std::string kind() const = 0;
  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  virtual Eigen::VectorXd Evaluate(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const = 0;
  // An elementwise upper bound of w(x, u) over the box x_lower <= x <= x_upper,
  // u_lower <= u <= u_upper: never below the box's true maximum, of Evaluate (floating point,
  // round-off included) or of the exact-arithmetic w. A network bound propagates the box by
  // sound interval arithmetic (models/interval.h), so it may exceed the maximum. Throws
  // InputError for a box of the wrong size, a non-finite bound or a lower bound above its upper.
  virtual Eigen::VectorXd UpperBoundOverBox(const Eigen::VectorXd& x_lower,
                                            const Eigen::VectorXd& x_upper,
                                            const Eigen::VectorXd& u_lower,
                                            const Eigen::VectorXd& u_upper) const = 0;
  // The coordinates of the concatenated [x; u] (indices 0 .. n + m - 1, increasing) that w
  // depends on (empty for a constant bound).
  virtual std::vector<int> input_indices() const = 0;
  // w is one vector, the same at every (x, u).
  virtual bool is_constant() const { return false; }
  // dw / d[x; u] (n x (n + m), zero columns for coordinates w does not read); w at (x, u)
  // into `w` unless it is null.
  virtual Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                   Eigen::VectorXd* w) const = 0;
  // visitor.Visit(*this) for the kinds DisturbanceVisitor names, VisitOther otherwise.
  virtual void Accept(DisturbanceVisitor& visitor) const { visitor.VisitOther(*this); }
};

// w(x, u) = net(s), s = [x; u] or the selected coordinates [x; u][input_indices]; the output
// activation must be ReLU or softplus so w >= 0.
class NetworkDisturbanceBound final : public DisturbanceBound {
 public:
  void Accept(DisturbanceVisitor& visitor) const override { visitor.Visit(*this); }
  // w = net([x; u]): the net maps n + m to n.
  NetworkDisturbanceBound(Mlp net, int state_dim, int input_dim);
  // w = net([x; u][input_indices]): indices into [x; u] (0 .. n + m - 1), strictly increasing;
  // empty (or all n + m of them) means all of [x; u], as the constructor above. The net maps
  // the selection's size to n. Throws InputError naming an offending index or dimension.
  NetworkDisturbanceBound(Mlp net, int state_dim, int input_dim, std::vector<int> input_indices);
  std::string kind() const override { return "network"; }
  int state_dim() const override { return n_; }
  int input_dim() const override { return m_; }
  Eigen::VectorXd Evaluate(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const override;
  // Batched: x (n x N), u (m x N) -> n x N.
  Eigen::MatrixXd EvaluateBatch(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u) const;
  // The upper end of the net's interval bound (models/interval.h) over the selected
  // coordinates' intervals.
  Eigen::VectorXd UpperBoundOverBox(const Eigen::VectorXd& x_lower, const Eigen::VectorXd& x_upper,
                                    const Eigen::VectorXd& u_lower,
                                    const Eigen::VectorXd& u_upper) const override;
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                           Eigen::VectorXd* w) const override;
  // All of 0 .. n + m - 1 unless a selection was given.
  std::vector<int> input_indices() const override;
  // The selection as stored: empty when the net reads all of [x; u] (bundles then write no
  // "inputs").
  const std::vector<int>& selected_inputs() const { return idx_; }
  const Mlp& net() const { return net_; }

 private:
  // The net's input at (x, u): [x; u], or its selected coordinates.
  Eigen::VectorXd Select(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const;
  Mlp net_;
  int n_, m_;
  std::vector<int> idx_;  // empty: all of [x; u]
};

// w(x, u) = b, a constant non-negative vector.
class ConstantDisturbanceBound final : public DisturbanceBound {
 public:
  void Accept(DisturbanceVisitor& visitor) const override { visitor.Visit(*this); }
  ConstantDisturbanceBound(Eigen::VectorXd b, int input_dim);
  std::string kind() const override { return "constant"; }
  bool is_constant() const override { return true; }
  int state_dim() const override { return static_cast<int>(b_.size()); }
  int input_dim() const override { return m_; }
  Eigen::VectorXd Evaluate(const Eigen::VectorXd&, const Eigen::VectorXd&) const override {
    return b_;
  }
  // b (after checking the box, as every DisturbanceBound does).
  Eigen::VectorXd UpperBoundOverBox(const Eigen::VectorXd& x_lower, const Eigen::VectorXd& x_upper,
                                    const Eigen::VectorXd& u_lower,
                                    const Eigen::VectorXd& u_upper) const override;
  std::vector<int> input_indices() const override { return {}; }
  // Zero: b does not depend on (x, u).
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                           Eigen::VectorXd* w) const override;
  const Eigen::VectorXd& b() const { return b_; }

 private:
  Eigen::VectorXd b_;
  int m_;
};

// ---------------------------------------------------------------- metric
// The frame of a metric invariant under planar rigid motions (models/planar_metric.h): the
// rotation T(theta) by theta = x[angle] in the plane of the coordinates (px, py), the identity
// elsewhere.
struct PlanarFrame {
  int px = 0, py = 1, angle = 2;
  Eigen::MatrixXd p;  // the constant body-frame dual metric: W(x) = T P T^T
  Eigen::MatrixXd T(const Eigen::VectorXd& x, int n) const;  // n x n, orthogonal
};

// What one batched metric evaluation (Metric::WBatch) keeps: W at every point and, for network
// metrics, the forward pass that Metric::QuadraticFormGradientBatch runs backwards. Reuse one
// object across calls of the same size: its buffers persist, so repeated evaluations (the
// geodesic solver's iterations) allocate nothing. Not shared between threads.
struct MetricBatch {
  Eigen::MatrixXd points;  // n x N, the points of the last WBatch
  Eigen::MatrixXd w;       // n x (n N): columns k n .. k n + n - 1 hold W(points_k)
  int size() const { return static_cast<int>(points.cols()); }
  Eigen::Block<const Eigen::MatrixXd, Eigen::Dynamic, Eigen::Dynamic, true> W(int k) const {
    return w.middleCols(static_cast<Eigen::Index>(k) * points.rows(), points.rows());
  }
  // The implementation's record of the forward pass (pre-activations, factors); opaque.
  std::vector<Eigen::MatrixXd> tape;
};

class Metric;
class ConstantMetric;
class CholeskyNetworkMetric;
class FlatMetric;            // models/flat_outputs.h
class PlanarRotationMetric;  // models/planar_metric.h

// Double dispatch over the kinds of metric (as DynamicsVisitor).
class MetricVisitor {
 public:
  virtual ~MetricVisitor() = default;
  virtual void Visit(const ConstantMetric& metric) = 0;
  virtual void Visit(const CholeskyNetworkMetric& metric) = 0;
  virtual void Visit(const FlatMetric& metric) = 0;
  virtual void Visit(const PlanarRotationMetric& metric) = 0;
  virtual void VisitOther(const Metric& metric) = 0;
};

// The dual metric W(x) (symmetric positive definite), M = W^-1, Theta upper triangular with
// Theta^T Theta = M (so ||Theta v||^2 = v^T M v).
class Metric {
 public:
  virtual ~Metric() = default;
  virtual std::string kind() const = 0;
  virtual int dim() const = 0;
  virtual Eigen::MatrixXd W(const Eigen::VectorXd& x) const = 0;
  // The directional derivative sum_k (dW/dx_k)(x) v_k (paper: "partial_v W").
  virtual Eigen::MatrixXd WDirectional(const Eigen::VectorXd& x,
                                       const Eigen::VectorXd& v) const = 0;
  // The gradient with respect to x of v^T W(x) v, v held fixed (reverse mode). With
  // dM = -M dW M this gives the state gradient of the geodesic energy integrand:
  // d/dx (gamma_s^T M(x) gamma_s) = -QuadraticFormGradient(x, M(x) gamma_s).
  virtual Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd& x,
                                                const Eigen::VectorXd& v) const = 0;
  virtual bool is_constant() const = 0;
  // The state coordinates W depends on (empty for a constant metric).
  virtual std::vector<int> input_indices() const = 0;
  // The planar frame of a rotation-invariant metric W(x) = T P T^T, or none.
  virtual std::optional<PlanarFrame> planar_frame() const { return std::nullopt; }
  // This metric as the flat metric of known flat outputs (models/flat_outputs.h), or null.
  virtual const FlatMetric* as_flat() const { return nullptr; }
  // visitor.Visit(*this) for the kinds MetricVisitor names, VisitOther otherwise.
  virtual void Accept(MetricVisitor& visitor) const { visitor.VisitOther(*this); }

  // Batched: W at every column of `x` (n x N) into batch->w, in one pass (a network metric
  // runs each network once, as a matrix product over all N points, and keeps the
  // pre-activations for the reverse pass). The default loops over W.
  virtual void WBatch(const Eigen::MatrixXd& x, MetricBatch* batch) const;
  // Batched QuadraticFormGradient at points first .. first + J - 1 of the last WBatch on
  // `batch` (J = v.cols()): column j of *grad (n x J) is the gradient with respect to x of
  // v_j^T W(x) v_j at x = points_{first + j}. A network metric reuses the recorded forward pass
  // (one reverse pass per network over those J points, no second forward pass). The default
  // loops over QuadraticFormGradient.
  virtual void QuadraticFormGradientBatch(const MetricBatch& batch, const Eigen::MatrixXd& v,
                                          Eigen::MatrixXd* grad, int first = 0) const;

  Eigen::MatrixXd M(const Eigen::VectorXd& x) const;
  Eigen::MatrixXd Theta(const Eigen::VectorXd& x) const;
  Eigen::VectorXd MEigenvalues(const Eigen::VectorXd& x) const;  // ascending
};

class ConstantMetric final : public Metric {
 public:
  void Accept(MetricVisitor& visitor) const override { visitor.Visit(*this); }
  // Throws InputError unless `w` is square, finite, symmetric and positive definite.
  explicit ConstantMetric(Eigen::MatrixXd w);
  std::string kind() const override { return "constant"; }
  int dim() const override { return static_cast<int>(w_.rows()); }
  Eigen::MatrixXd W(const Eigen::VectorXd&) const override { return w_; }
  Eigen::MatrixXd WDirectional(const Eigen::VectorXd&, const Eigen::VectorXd&) const override {
    return Eigen::MatrixXd::Zero(w_.rows(), w_.cols());
  }
  Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd&,
                                        const Eigen::VectorXd&) const override {
    return Eigen::VectorXd::Zero(w_.rows());
  }
  bool is_constant() const override { return true; }
  std::vector<int> input_indices() const override { return {}; }
  void QuadraticFormGradientBatch(const MetricBatch& batch, const Eigen::MatrixXd& v,
                                  Eigen::MatrixXd* grad, int first = 0) const override;

 private:
  Eigen::MatrixXd w_;
};

// W(x) = L(s) L(s)^T + w_lb I with s = x[input_indices], L lower triangular:
// L_ii = diag_net(s)_i (the net's output activation must be softplus, so L_ii > 0) and the
// strictly lower entries (1,0), (2,0), (2,1), (3,0), ... (row-major) = offdiag_net(s).
// If input_indices are all unactuated states (indices < n - m with g = [0; I]), the
// orthogonality condition holds by construction (bundle load checks this).
class CholeskyNetworkMetric final : public Metric {
 public:
  void Accept(MetricVisitor& visitor) const override { visitor.Visit(*this); }
  CholeskyNetworkMetric(Mlp diag, Mlp offdiag, std::vector<int> input_indices, int dim,
                        double w_lb);
  std::string kind() const override { return "cholesky_network"; }
  int dim() const override { return n_; }
  Eigen::MatrixXd W(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd WDirectional(const Eigen::VectorXd& x, const Eigen::VectorXd& v) const override;
  Eigen::VectorXd QuadraticFormGradient(const Eigen::VectorXd& x,
                                        const Eigen::VectorXd& v) const override;
  bool is_constant() const override { return false; }
  std::vector<int> input_indices() const override { return idx_; }
  void WBatch(const Eigen::MatrixXd& x, MetricBatch* batch) const override;
  void QuadraticFormGradientBatch(const MetricBatch& batch, const Eigen::MatrixXd& v,
                                  Eigen::MatrixXd* grad, int first = 0) const override;
  // L(x) and, when v is given, its directional derivative along v.
  Eigen::MatrixXd CholeskyFactor(const Eigen::VectorXd& x, const Eigen::VectorXd* v = nullptr,
                                 Eigen::MatrixXd* l_dot = nullptr) const;
  const Mlp& diag() const { return diag_; }
  const Mlp& offdiag() const { return offdiag_; }
  double w_lb() const { return w_lb_; }

 private:
  Eigen::VectorXd Select(const Eigen::VectorXd& x) const;
  Mlp diag_, offdiag_;
  std::vector<int> idx_;
  int n_;
  double w_lb_;
};

}  // namespace safed
