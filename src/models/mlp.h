// Multilayer perceptrons on Eigen in float64, matching PyTorch nn.Sequential of nn.Linear and
// activation modules:  z_k = W_k a_{k-1} + b_k,  a_k = act_k(z_k),  a_0 = x.
//
// Activations: identity, ReLU, tanh, softplus. Softplus is PyTorch's default
// (beta = 1, threshold = 20): softplus(z) = z for z > 20, log1p(exp(z)) otherwise.
// Derivatives are exact (forward mode through the layers). At ReLU's kink z = 0 the
// derivative is the one-sided value 0 (PyTorch autograd's choice: relu'(z) = [z > 0]), so
// Jacobians here equal torch.autograd's everywhere, and equal the finite-difference
// derivative wherever no pre-activation is within the step of 0.
//
// Storage in safetensors: tensors "<i>.weight" (out x in, row-major) and "<i>.bias" (out) with
// i the nn.Sequential index of the Linear module, and the metadata key "safed_architecture"
// holding JSON {"format": "safed-mlp/1", "input_dim": d, "layers": [{"index": i, "out": o,
// "activation": "relu"|"tanh"|"softplus"|"identity"}, ...]}. The architecture is checked
// against the tensors' shapes, and every weight must be finite.
//
// Thread safety: an Mlp is immutable; all methods are const and reentrant.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "models/network_kernel.h"
#include "models/safetensors.h"

namespace safed {

enum class Activation { kIdentity, kReLU, kTanh, kSoftplus };
const char* ActivationName(Activation a);
Activation ParseActivation(const std::string& name, const std::string& where);

struct DenseLayer {
  Eigen::MatrixXd weight;  // out x in
  Eigen::VectorXd bias;    // out
  Activation activation = Activation::kIdentity;
};

class Mlp {
 public:
  // Throws InputError if layer shapes do not chain or a weight is non-finite.
  explicit Mlp(std::vector<DenseLayer> layers, const std::string& source = "network");

  int input_dim() const { return static_cast<int>(layers_.front().weight.cols()); }
  int output_dim() const { return static_cast<int>(layers_.back().weight.rows()); }
  const std::vector<DenseLayer>& layers() const { return layers_; }
  Activation output_activation() const { return layers_.back().activation; }

  Eigen::VectorXd Forward(const Eigen::VectorXd& x) const;
  // Forward(x) into *out (resized when its size differs) by `kernel` (models/network_kernel.h):
  // kReference gives Forward's bits, kAvx2Fma differs by rounding only (bounded there). The
  // kernel must be supported by this processor (NetworkKernelSupported).
  void ForwardInto(const Eigen::VectorXd& x, Eigen::VectorXd* out, NetworkKernel kernel) const;
  // The columns of x (input_dim x m) into the columns of *out (output_dim x m, resized when
  // its shape differs), each with the bits ForwardInto gives for it; kAvx2Fma reads each
  // weight once for up to 6 columns.
  void ForwardColumnsInto(const Eigen::MatrixXd& x, Eigen::MatrixXd* out,
                          NetworkKernel kernel) const;
  // Batched: columns of `x` (input_dim x N) are points; returns output_dim x N.
  Eigen::MatrixXd ForwardBatch(const Eigen::MatrixXd& x) const;
  // Input Jacobian dy/dx (output_dim x input_dim); optionally the output too.
  Eigen::MatrixXd Jacobian(const Eigen::VectorXd& x, Eigen::VectorXd* y = nullptr) const;
  // Jacobian-vector product (dy/dx) v by forward mode; optionally the output too.
  Eigen::VectorXd Jvp(const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                      Eigen::VectorXd* y = nullptr) const;

  // Vector-Jacobian product (dy/dx)^T c by reverse mode: the gradient of c^T y(x).
  Eigen::VectorXd Vjp(const Eigen::VectorXd& x, const Eigen::VectorXd& c) const;

  // Reads/writes the nn.Sequential safetensors layout described above.
  static Mlp FromSafetensors(const SafetensorsFile& file, const std::string& source);
  SafetensorsFile ToSafetensors(DType dtype = DType::kF64) const;

 private:
  static constexpr int kMaxColumns = 6;  // kernels::DenseBatchAvx2Fma's limit
  // m <= kMaxColumns column-major points x into out by the AVX2/FMA kernels.
  void ForwardAvx2(const double* x, int m, double* out) const;

  std::vector<DenseLayer> layers_;
};

// The activation and its derivative, elementwise (exposed for the metric's softplus).
double Activate(Activation a, double z);
double ActivateDerivative(Activation a, double z);

}  // namespace safed
