#include "models/components.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "common/error.h"
#include "models/flat_outputs.h"
#include "models/interval.h"
#include "physics/quadrotor.h"

namespace safed {

void Dynamics::FColumnsIntoKernel(const Eigen::MatrixXd& x, Eigen::MatrixXd* out,
                                  NetworkKernel kernel) const {
  if (out->rows() != x.rows() || out->cols() != x.cols()) out->resize(x.rows(), x.cols());
  Eigen::VectorXd xc(x.rows()), fc(x.rows());
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    xc = x.col(c);
    FIntoKernel(xc, &fc, kernel);
    out->col(c) = fc;
  }
}
namespace {

std::string Dims(Eigen::Index r, Eigen::Index c) {
  return std::to_string(r) + " x " + std::to_string(c);
}

void CheckBatchColumns(const MetricBatch& batch, const Eigen::MatrixXd& v, int n, int first) {
  SAFED_CHECK(v.rows() == n && first >= 0 && first + v.cols() <= batch.size(),
              "metric batch: vectors for points outside the last WBatch");
}

// ---- batched network passes that record the pre-activations (for the batched metric)
void ActivateBatch(Activation a, const Eigen::MatrixXd& z, Eigen::MatrixXd* out) {
  switch (a) {
    case Activation::kIdentity:
      *out = z;
      return;
    case Activation::kReLU:
      *out = z.cwiseMax(0.0);
      return;
    default:
      *out = z.unaryExpr([a](double v) { return Activate(a, v); });
      return;
  }
}

// g <- act'(z) .* g, elementwise (ReLU's derivative at 0 is 0, as in Mlp::Vjp).
void MultiplyByActivationDerivative(Activation a, const Eigen::Ref<const Eigen::MatrixXd>& z,
                                    Eigen::MatrixXd* g) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kReLU:
      *g = (z.array() > 0.0).select(g->array(), 0.0);
      return;
    default:
      g->array() *= z.unaryExpr([a](double v) { return ActivateDerivative(a, v); }).array();
      return;
  }
}

// The forward pass of `net` over the columns of `in` as one matrix product per layer;
// pre[k] receives layer k's pre-activation (out_k x N). Returns the output (output_dim x N).
void ForwardRecorded(const Mlp& net, const Eigen::MatrixXd& in, Eigen::MatrixXd* pre,
                     Eigen::MatrixXd* out) {
  const std::vector<DenseLayer>& layers = net.layers();
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const DenseLayer& l = layers[k];
    if (k == 0) {
      pre[k].noalias() = l.weight * in;
    } else {
      pre[k].noalias() = l.weight * *out;
    }
    pre[k].colwise() += l.bias;
    ActivateBatch(l.activation, pre[k], out);
  }
}

// The reverse pass over points first .. first + J - 1 of a recorded forward pass: column j of
// the result is (dy/dx at point first + j)^T c_j, with c (output_dim x J) the cotangents.
Eigen::MatrixXd VjpRecorded(const Mlp& net, const Eigen::MatrixXd* pre, int first,
                            Eigen::MatrixXd c) {
  const std::vector<DenseLayer>& layers = net.layers();
  Eigen::MatrixXd next;
  for (std::size_t k = layers.size(); k-- > 0;) {
    MultiplyByActivationDerivative(layers[k].activation, pre[k].middleCols(first, c.cols()), &c);
    next.noalias() = layers[k].weight.transpose() * c;
    c.swap(next);
  }
  return c;
}

}  // namespace

// ---------------------------------------------------------------- dynamics
LinearDynamics::LinearDynamics(Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::VectorXd c)
    : a_(std::move(a)), b_(std::move(b)), c_(std::move(c)) {
  const Eigen::Index n = a_.rows();
  if (n == 0 || a_.cols() != n)
    throw InputError("A must be square, is " + Dims(n, a_.cols()), "linear dynamics");
  if (b_.rows() != n || b_.cols() == 0) {
    throw InputError("B must be " + std::to_string(n) + " x m, is " + Dims(b_.rows(), b_.cols()),
                     "linear dynamics");
  }
  if (c_.size() == 0) c_ = Eigen::VectorXd::Zero(n);
  if (c_.size() != n)
    throw InputError("c must have " + std::to_string(n) + " entries", "linear dynamics");
  if (!a_.allFinite() || !b_.allFinite() || !c_.allFinite()) {
    throw InputError("non-finite entry in A, B or c", "linear dynamics");
  }
}

Quad10dNominalDynamics::Quad10dNominalDynamics()
    : flat_(std::make_unique<QuadrotorFlatOutputs>(kGravity_mps2)) {}
Quad10dNominalDynamics::~Quad10dNominalDynamics() = default;

Eigen::VectorXd Quad10dNominalDynamics::F(const Eigen::VectorXd& x) const {
  Eigen::VectorXd out(10);
  FInto(x, &out);
  return out;
}

void Quad10dNominalDynamics::FInto(const Eigen::VectorXd& x, Eigen::VectorXd* out) const {
  SAFED_CHECK(x.size() == 10, "quad10d state size");
  if (out->size() != 10) out->resize(10);
  QuadrotorNominalDrift(x, out);
}

Eigen::MatrixXd Quad10dNominalDynamics::G(const Eigen::VectorXd&) const {
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(10, 4);
  g.bottomRows<4>().setIdentity();
  return g;
}

Eigen::MatrixXd Quad10dNominalDynamics::DfDx(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == 10, "quad10d state size");
  return QuadrotorNominalStateJacobian(x);
}

NetworkConstantGDynamics::NetworkConstantGDynamics(Mlp f, Eigen::MatrixXd g)
    : f_(std::move(f)), g_(std::move(g)) {
  if (f_.output_dim() != f_.input_dim()) {
    throw InputError("f network maps " + std::to_string(f_.input_dim()) + " to " +
                         std::to_string(f_.output_dim()) + " (must be n to n)",
                     "dynamics f");
  }
  if (g_.rows() != f_.input_dim() || g_.cols() == 0 || !g_.allFinite()) {
    throw InputError("g must be a finite " + std::to_string(f_.input_dim()) + " x m matrix, is " +
                         Dims(g_.rows(), g_.cols()),
                     "dynamics g");
  }
}

NetworkDynamics::NetworkDynamics(Mlp f, Mlp g, int input_dim)
    : f_(std::move(f)), g_(std::move(g)), m_(input_dim) {
  const int n = f_.input_dim();
  if (f_.output_dim() != n) throw InputError("f network must map n to n", "dynamics f");
  if (m_ <= 0 || g_.input_dim() != n || g_.output_dim() != n * m_) {
    throw InputError("g network must map " + std::to_string(n) +
                         " to n*m = " + std::to_string(n * m_) + ", maps " +
                         std::to_string(g_.input_dim()) + " to " + std::to_string(g_.output_dim()),
                     "dynamics g");
  }
}

Eigen::MatrixXd NetworkDynamics::G(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd flat = g_.Forward(x);
  return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      flat.data(), state_dim(), m_);
}

// ---------------------------------------------------------------- disturbance bound
namespace {

constexpr const char* kDisturbanceWhere = "disturbance bound";

// Throws InputError unless [x_lower, x_upper] x [u_lower, u_upper] is a valid n x m box.
void CheckDisturbanceBox(const Eigen::VectorXd& x_lower, const Eigen::VectorXd& x_upper,
                         const Eigen::VectorXd& u_lower, const Eigen::VectorXd& u_upper, int n,
                         int m) {
  CheckIntervalBox(x_lower, x_upper, n, "disturbance bound box: x");
  CheckIntervalBox(u_lower, u_upper, m, "disturbance bound box: u");
}

}  // namespace

NetworkDisturbanceBound::NetworkDisturbanceBound(Mlp net, int state_dim, int input_dim)
    : NetworkDisturbanceBound(std::move(net), state_dim, input_dim, {}) {}

NetworkDisturbanceBound::NetworkDisturbanceBound(Mlp net, int state_dim, int input_dim,
                                                 std::vector<int> input_indices)
    : net_(std::move(net)), n_(state_dim), m_(input_dim), idx_(std::move(input_indices)) {
  const int total = n_ + m_;
  for (std::size_t i = 0; i < idx_.size(); ++i) {
    if (idx_[i] < 0 || idx_[i] >= total || (i > 0 && idx_[i] <= idx_[i - 1])) {
      throw InputError("input_indices must increase within [0, n + m = " + std::to_string(total) +
                           "), got " + std::to_string(idx_[i]) + " at position " +
                           std::to_string(i),
                       kDisturbanceWhere);
    }
  }
  if (static_cast<int>(idx_.size()) == total) idx_.clear();  // all of [x; u], in order
  const int in = idx_.empty() ? total : static_cast<int>(idx_.size());
  if (net_.input_dim() != in || net_.output_dim() != n_) {
    const std::string from = idx_.empty() ? "n + m = " + std::to_string(in)
                                          : std::to_string(in) + " (the selected inputs)";
    throw InputError("w network must map " + from + " to n = " + std::to_string(n_) + ", maps " +
                         std::to_string(net_.input_dim()) + " to " +
                         std::to_string(net_.output_dim()),
                     kDisturbanceWhere);
  }
  const Activation out = net_.output_activation();
  if (out != Activation::kReLU && out != Activation::kSoftplus) {
    throw InputError(std::string("w network's output activation is '") + ActivationName(out) +
                         "'; it must be relu or softplus so that w >= 0",
                     kDisturbanceWhere);
  }
}

Eigen::VectorXd NetworkDisturbanceBound::Select(const Eigen::VectorXd& x,
                                                const Eigen::VectorXd& u) const {
  if (idx_.empty()) {
    Eigen::VectorXd xu(n_ + m_);
    xu << x, u;
    return xu;
  }
  Eigen::VectorXd s(idx_.size());
  for (std::size_t i = 0; i < idx_.size(); ++i) s[i] = idx_[i] < n_ ? x[idx_[i]] : u[idx_[i] - n_];
  return s;
}

Eigen::VectorXd NetworkDisturbanceBound::Evaluate(const Eigen::VectorXd& x,
                                                  const Eigen::VectorXd& u) const {
  SAFED_CHECK(x.size() == n_ && u.size() == m_, "disturbance bound input sizes");
  return net_.Forward(Select(x, u));
}

Eigen::MatrixXd NetworkDisturbanceBound::EvaluateBatch(const Eigen::MatrixXd& x,
                                                       const Eigen::MatrixXd& u) const {
  SAFED_CHECK(x.rows() == n_ && u.rows() == m_ && x.cols() == u.cols(),
              "disturbance bound batch sizes");
  if (idx_.empty()) {
    Eigen::MatrixXd xu(n_ + m_, x.cols());
    xu.topRows(n_) = x;
    xu.bottomRows(m_) = u;
    return net_.ForwardBatch(xu);
  }
  Eigen::MatrixXd s(idx_.size(), x.cols());
  for (std::size_t i = 0; i < idx_.size(); ++i) {
    const Eigen::Index row = static_cast<Eigen::Index>(i);
    s.row(row) = idx_[i] < n_ ? x.row(idx_[i]) : u.row(idx_[i] - n_);
  }
  return net_.ForwardBatch(s);
}

Eigen::VectorXd NetworkDisturbanceBound::UpperBoundOverBox(const Eigen::VectorXd& x_lower,
                                                           const Eigen::VectorXd& x_upper,
                                                           const Eigen::VectorXd& u_lower,
                                                           const Eigen::VectorXd& u_upper) const {
  CheckDisturbanceBox(x_lower, x_upper, u_lower, u_upper, n_, m_);
  return PropagateInterval(net_, Select(x_lower, u_lower), Select(x_upper, u_upper)).upper;
}

Eigen::MatrixXd NetworkDisturbanceBound::Jacobian(const Eigen::VectorXd& x,
                                                  const Eigen::VectorXd& u,
                                                  Eigen::VectorXd* w) const {
  SAFED_CHECK(x.size() == n_ && u.size() == m_, "disturbance bound input sizes");
  const Eigen::MatrixXd js = net_.Jacobian(Select(x, u), w);
  if (idx_.empty()) return js;
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(n_, n_ + m_);
  for (std::size_t i = 0; i < idx_.size(); ++i) {
    j.col(idx_[i]) = js.col(static_cast<Eigen::Index>(i));
  }
  return j;
}

std::vector<int> NetworkDisturbanceBound::input_indices() const {
  if (!idx_.empty()) return idx_;
  std::vector<int> all(static_cast<std::size_t>(n_ + m_));
  for (int i = 0; i < n_ + m_; ++i) all[static_cast<std::size_t>(i)] = i;
  return all;
}

Eigen::VectorXd ConstantDisturbanceBound::UpperBoundOverBox(const Eigen::VectorXd& x_lower,
                                                            const Eigen::VectorXd& x_upper,
                                                            const Eigen::VectorXd& u_lower,
                                                            const Eigen::VectorXd& u_upper) const {
  CheckDisturbanceBox(x_lower, x_upper, u_lower, u_upper, state_dim(), m_);
  return b_;
}

Eigen::MatrixXd ConstantDisturbanceBound::Jacobian(const Eigen::VectorXd& x,
                                                   const Eigen::VectorXd& u,
                                                   Eigen::VectorXd* w) const {
  SAFED_CHECK(x.size() == state_dim() && u.size() == m_, "disturbance bound input sizes");
  if (w != nullptr) *w = b_;
  return Eigen::MatrixXd::Zero(state_dim(), state_dim() + m_);
}

ConstantDisturbanceBound::ConstantDisturbanceBound(Eigen::VectorXd b, int input_dim)
    : b_(std::move(b)), m_(input_dim) {
  if (b_.size() == 0 || !b_.allFinite() || (b_.array() < 0).any()) {
    throw InputError("constant disturbance bound must be finite and non-negative",
                     "disturbance bound");
  }
}

// ---------------------------------------------------------------- metric
Eigen::MatrixXd Metric::M(const Eigen::VectorXd& x) const {
  const Eigen::MatrixXd w = W(x);
  Eigen::LLT<Eigen::MatrixXd> llt(w);
  if (llt.info() != Eigen::Success || !w.allFinite()) {
    throw InputError("W(x) is not (numerically) positive definite", kind() + " metric");
  }
  return llt.solve(Eigen::MatrixXd::Identity(w.rows(), w.cols()));
}

Eigen::MatrixXd Metric::Theta(const Eigen::VectorXd& x) const {
  const Eigen::MatrixXd m = M(x);
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() != Eigen::Success || !m.allFinite()) {
    throw InputError("M(x) is not (numerically) positive definite", kind() + " metric");
  }
  return llt.matrixU();  // M = U^T U
}

Eigen::VectorXd Metric::MEigenvalues(const Eigen::VectorXd& x) const {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(M(x), Eigen::EigenvaluesOnly);
  return es.eigenvalues();
}

void Metric::WBatch(const Eigen::MatrixXd& x, MetricBatch* batch) const {
  const int n = dim();
  SAFED_CHECK(x.rows() == n, "metric batch state size");
  batch->points = x;
  batch->w.resize(n, n * x.cols());
  for (Eigen::Index k = 0; k < x.cols(); ++k) batch->w.middleCols(k * n, n) = W(x.col(k));
}

void Metric::QuadraticFormGradientBatch(const MetricBatch& batch, const Eigen::MatrixXd& v,
                                        Eigen::MatrixXd* grad, int first) const {
  CheckBatchColumns(batch, v, dim(), first);
  grad->resize(dim(), v.cols());
  for (Eigen::Index k = 0; k < v.cols(); ++k) {
    grad->col(k) = QuadraticFormGradient(batch.points.col(first + k), v.col(k));
  }
}

void ConstantMetric::QuadraticFormGradientBatch(const MetricBatch& batch, const Eigen::MatrixXd& v,
                                                Eigen::MatrixXd* grad, int first) const {
  CheckBatchColumns(batch, v, dim(), first);
  grad->setZero(dim(), v.cols());
}

ConstantMetric::ConstantMetric(Eigen::MatrixXd w) : w_(std::move(w)) {
  if (w_.rows() == 0 || w_.rows() != w_.cols() || !w_.allFinite()) {
    throw InputError("W must be a finite square matrix, is " + Dims(w_.rows(), w_.cols()),
                     "constant metric");
  }
  const double asym = (w_ - w_.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-12 * std::max(1.0, w_.cwiseAbs().maxCoeff())) {
    throw InputError("W is not symmetric (largest |W - W^T| = " + std::to_string(asym) + ")",
                     "constant metric");
  }
  w_ = 0.5 * (w_ + w_.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(w_, Eigen::EigenvaluesOnly);
  if (!(es.eigenvalues()[0] > 0)) {
    throw InputError("W is not positive definite (smallest eigenvalue " +
                         std::to_string(es.eigenvalues()[0]) + ")",
                     "constant metric");
  }
}

CholeskyNetworkMetric::CholeskyNetworkMetric(Mlp diag, Mlp offdiag, std::vector<int> input_indices,
                                             int dim, double w_lb)
    : diag_(std::move(diag)),
      offdiag_(std::move(offdiag)),
      idx_(std::move(input_indices)),
      n_(dim),
      w_lb_(w_lb) {
  const std::string where = "cholesky metric";
  if (n_ < 1) throw InputError("dimension must be >= 1", where);
  if (idx_.empty()) throw InputError("input_indices is empty (use a constant metric)", where);
  for (std::size_t i = 0; i < idx_.size(); ++i) {
    if (idx_[i] < 0 || idx_[i] >= n_ || (i > 0 && idx_[i] <= idx_[i - 1])) {
      throw InputError("input_indices must increase within [0, " + std::to_string(n_) + "), got " +
                           std::to_string(idx_[i]),
                       where);
    }
  }
  const int s = static_cast<int>(idx_.size());
  if (diag_.input_dim() != s || diag_.output_dim() != n_) {
    throw InputError("diag network must map " + std::to_string(s) + " to " + std::to_string(n_),
                     where);
  }
  if (diag_.output_activation() != Activation::kSoftplus) {
    throw InputError("diag network's output activation must be softplus", where);
  }
  if (n_ > 1 && (offdiag_.input_dim() != s || offdiag_.output_dim() != n_ * (n_ - 1) / 2)) {
    throw InputError("offdiag network must map " + std::to_string(s) +
                         " to n(n-1)/2 = " + std::to_string(n_ * (n_ - 1) / 2),
                     where);
  }
  if (!(w_lb_ >= 0.0) || !std::isfinite(w_lb_)) {
    throw InputError("w_lb must be finite and >= 0, got " + std::to_string(w_lb_), where);
  }
}

Eigen::VectorXd CholeskyNetworkMetric::Select(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == n_, "metric state size");
  Eigen::VectorXd s(idx_.size());
  for (std::size_t i = 0; i < idx_.size(); ++i) s[i] = x[idx_[i]];
  return s;
}

Eigen::MatrixXd CholeskyNetworkMetric::CholeskyFactor(const Eigen::VectorXd& x,
                                                      const Eigen::VectorXd* v,
                                                      Eigen::MatrixXd* l_dot) const {
  const Eigen::VectorXd s = Select(x);
  Eigen::VectorXd d, o, d_dot, o_dot;
  if (v) {
    const Eigen::VectorXd sv = [&] {
      Eigen::VectorXd t(idx_.size());
      for (std::size_t i = 0; i < idx_.size(); ++i) t[i] = (*v)[idx_[i]];
      return t;
    }();
    d_dot = diag_.Jvp(s, sv, &d);
    if (n_ > 1) o_dot = offdiag_.Jvp(s, sv, &o);
  } else {
    d = diag_.Forward(s);
    if (n_ > 1) o = offdiag_.Forward(s);
  }
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n_, n_);
  if (l_dot) l_dot->setZero(n_, n_);
  int k = 0;
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < i; ++j, ++k) {
      l(i, j) = o[k];
      if (l_dot) (*l_dot)(i, j) = o_dot[k];
    }
    l(i, i) = d[i];
    if (l_dot) (*l_dot)(i, i) = d_dot[i];
  }
  return l;
}

Eigen::MatrixXd CholeskyNetworkMetric::W(const Eigen::VectorXd& x) const {
  const Eigen::MatrixXd l = CholeskyFactor(x);
  Eigen::MatrixXd w = l * l.transpose();
  w.diagonal().array() += w_lb_;
  return w;
}

Eigen::MatrixXd CholeskyNetworkMetric::WDirectional(const Eigen::VectorXd& x,
                                                    const Eigen::VectorXd& v) const {
  SAFED_CHECK(v.size() == n_, "metric direction size");
  Eigen::MatrixXd l_dot;
  const Eigen::MatrixXd l = CholeskyFactor(x, &v, &l_dot);
  const Eigen::MatrixXd p = l_dot * l.transpose();
  return p + p.transpose();
}

Eigen::VectorXd CholeskyNetworkMetric::QuadraticFormGradient(const Eigen::VectorXd& x,
                                                             const Eigen::VectorXd& v) const {
  SAFED_CHECK(v.size() == n_, "metric vector size");
  // q = ||L^T v||^2 + w_lb ||v||^2, dq/dL_ij = 2 v_i (L^T v)_j for i >= j.
  const Eigen::VectorXd s = Select(x);
  const Eigen::MatrixXd l = CholeskyFactor(x);
  const Eigen::VectorXd ltv = l.transpose() * v;
  Eigen::VectorXd c_diag(n_), c_off(n_ * (n_ - 1) / 2);
  int k = 0;
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < i; ++j, ++k) c_off[k] = 2.0 * v[i] * ltv[j];
    c_diag[i] = 2.0 * v[i] * ltv[i];
  }
  Eigen::VectorXd grad_s = diag_.Vjp(s, c_diag);
  if (n_ > 1) grad_s += offdiag_.Vjp(s, c_off);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(n_);
  for (std::size_t i = 0; i < idx_.size(); ++i) grad[idx_[i]] = grad_s[i];
  return grad;
}

// Tape layout: the diag network's pre-activations, then the offdiag network's, then the
// factors L_k (n x n N, block k lower triangular).
void CholeskyNetworkMetric::WBatch(const Eigen::MatrixXd& x, MetricBatch* batch) const {
  SAFED_CHECK(x.rows() == n_, "metric batch state size");
  const Eigen::Index count = x.cols();
  const std::size_t nd = diag_.layers().size(), no = n_ > 1 ? offdiag_.layers().size() : 0;
  batch->points = x;
  batch->tape.resize(nd + no + 1);
  Eigen::MatrixXd s(idx_.size(), count);
  for (std::size_t i = 0; i < idx_.size(); ++i)
    s.row(static_cast<Eigen::Index>(i)) = x.row(idx_[i]);
  Eigen::MatrixXd d, o;
  ForwardRecorded(diag_, s, batch->tape.data(), &d);
  if (n_ > 1) ForwardRecorded(offdiag_, s, batch->tape.data() + nd, &o);
  Eigen::MatrixXd& factors = batch->tape[nd + no];
  factors.setZero(n_, n_ * count);
  batch->w.resize(n_, n_ * count);
  for (Eigen::Index p = 0; p < count; ++p) {
    auto l = factors.middleCols(p * n_, n_);
    int k = 0;
    for (int i = 0; i < n_; ++i) {
      for (int j = 0; j < i; ++j, ++k) l(i, j) = o(k, p);
      l(i, i) = d(i, p);
    }
    auto w = batch->w.middleCols(p * n_, n_);
    w.noalias() = l * l.transpose();
    w.diagonal().array() += w_lb_;
  }
}

void CholeskyNetworkMetric::QuadraticFormGradientBatch(const MetricBatch& batch,
                                                       const Eigen::MatrixXd& v,
                                                       Eigen::MatrixXd* grad, int first) const {
  CheckBatchColumns(batch, v, n_, first);
  const Eigen::Index count = v.cols();
  const std::size_t nd = diag_.layers().size(), no = n_ > 1 ? offdiag_.layers().size() : 0;
  SAFED_CHECK(batch.tape.size() == nd + no + 1 && batch.tape[nd + no].cols() == n_ * batch.size(),
              "metric batch: QuadraticFormGradientBatch needs this metric's WBatch");
  // As QuadraticFormGradient: q = ||L^T v||^2 + w_lb ||v||^2, dq/dL_ij = 2 v_i (L^T v)_j.
  const Eigen::MatrixXd& factors = batch.tape[nd + no];
  Eigen::MatrixXd c_diag(n_, count), c_off(n_ * (n_ - 1) / 2, count);
  for (Eigen::Index p = 0; p < count; ++p) {
    const Eigen::VectorXd ltv = factors.middleCols((first + p) * n_, n_).transpose() * v.col(p);
    int k = 0;
    for (int i = 0; i < n_; ++i) {
      for (int j = 0; j < i; ++j, ++k) c_off(k, p) = 2.0 * v(i, p) * ltv[j];
      c_diag(i, p) = 2.0 * v(i, p) * ltv[i];
    }
  }
  Eigen::MatrixXd grad_s = VjpRecorded(diag_, batch.tape.data(), first, std::move(c_diag));
  if (n_ > 1) grad_s += VjpRecorded(offdiag_, batch.tape.data() + nd, first, std::move(c_off));
  grad->setZero(n_, count);
  for (std::size_t i = 0; i < idx_.size(); ++i)
    grad->row(idx_[i]) = grad_s.row(static_cast<Eigen::Index>(i));
}

}  // namespace safed
