#include "models/mlp.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/strict_parse.h"

namespace safed {
namespace {

constexpr double kSoftplusThreshold = 20.0;  // PyTorch's default
constexpr const char* kArchitectureKey = "safed_architecture";
constexpr const char* kMlpFormat = "safed-mlp/1";

void ApplyInPlace(Activation a, Eigen::Ref<Eigen::MatrixXd> z) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kReLU:
      z = z.cwiseMax(0.0);
      return;
    case Activation::kTanh:
      z = z.array().tanh();
      return;
    case Activation::kSoftplus:
      z = z.unaryExpr([](double v) { return Activate(Activation::kSoftplus, v); });
      return;
  }
}

}  // namespace

const char* ActivationName(Activation a) {
  switch (a) {
    case Activation::kIdentity:
      return "identity";
    case Activation::kReLU:
      return "relu";
    case Activation::kTanh:
      return "tanh";
    case Activation::kSoftplus:
      return "softplus";
  }
  return "?";
}

Activation ParseActivation(const std::string& name, const std::string& where) {
  for (Activation a :
       {Activation::kIdentity, Activation::kReLU, Activation::kTanh, Activation::kSoftplus}) {
    if (name == ActivationName(a)) return a;
  }
  throw InputError("unknown activation '" + name + "' (known: identity, relu, tanh, softplus)",
                   where);
}

double Activate(Activation a, double z) {
  switch (a) {
    case Activation::kIdentity:
      return z;
    case Activation::kReLU:
      return z > 0.0 ? z : 0.0;
    case Activation::kTanh:
      return std::tanh(z);
    case Activation::kSoftplus:
      return z > kSoftplusThreshold ? z : std::log1p(std::exp(z));
  }
  return z;
}

double ActivateDerivative(Activation a, double z) {
  switch (a) {
    case Activation::kIdentity:
      return 1.0;
    case Activation::kReLU:
      return z > 0.0 ? 1.0 : 0.0;
    case Activation::kTanh: {
      const double t = std::tanh(z);
      return 1.0 - t * t;
    }
    case Activation::kSoftplus: {
      if (z > kSoftplusThreshold) return 1.0;
      const double e = std::exp(z);
      return e / (e + 1.0);
    }
  }
  return 1.0;
}

Mlp::Mlp(std::vector<DenseLayer> layers, const std::string& source) : layers_(std::move(layers)) {
  if (layers_.empty()) throw InputError("network has no layers", source);
  for (std::size_t k = 0; k < layers_.size(); ++k) {
    const DenseLayer& l = layers_[k];
    const std::string where = source + ": layer " + std::to_string(k);
    if (l.weight.rows() == 0 || l.weight.cols() == 0) throw InputError("empty weight", where);
    if (l.bias.size() != l.weight.rows()) {
      throw InputError("bias has " + std::to_string(l.bias.size()) + " entries, weight has " +
                           std::to_string(l.weight.rows()) + " rows",
                       where);
    }
    if (k > 0 && l.weight.cols() != layers_[k - 1].weight.rows()) {
      throw InputError("weight has " + std::to_string(l.weight.cols()) +
                           " columns, previous layer outputs " +
                           std::to_string(layers_[k - 1].weight.rows()),
                       where);
    }
    if (!l.weight.allFinite() || !l.bias.allFinite()) {
      throw InputError("non-finite weight or bias", where);
    }
  }
}

Eigen::VectorXd Mlp::Forward(const Eigen::VectorXd& x) const {
  SAFED_CHECK(x.size() == input_dim(), "Mlp::Forward input size");
  Eigen::VectorXd a = x;
  for (const DenseLayer& l : layers_) {
    Eigen::VectorXd z = l.weight * a + l.bias;
    ApplyInPlace(l.activation, z);
    a.swap(z);
  }
  return a;
}

namespace {

// The activation in place over n values by the vector kernels (tanh by libm).
void ActivateAvx2(Activation a, double* z, int n) {
  switch (a) {
    case Activation::kIdentity:
      return;
    case Activation::kReLU:
      kernels::ReluAvx2(z, n);
      return;
    case Activation::kTanh:
      for (int i = 0; i < n; ++i) z[i] = std::tanh(z[i]);
      return;
    case Activation::kSoftplus:
      kernels::SoftplusAvx2Fma(z, n);
      return;
  }
}

}  // namespace

void Mlp::ForwardInto(const Eigen::VectorXd& x, Eigen::VectorXd* out, NetworkKernel kernel) const {
  SAFED_CHECK(x.size() == input_dim(), "Mlp::ForwardInto input size");
  if (kernel == NetworkKernel::kReference) {
    *out = Forward(x);
    return;
  }
  if (out->size() != output_dim()) out->resize(output_dim());
  ForwardAvx2(x.data(), 1, out->data());
}

void Mlp::ForwardColumnsInto(const Eigen::MatrixXd& x, Eigen::MatrixXd* out,
                             NetworkKernel kernel) const {
  SAFED_CHECK(x.rows() == input_dim(), "Mlp::ForwardColumnsInto input rows");
  if (out->rows() != output_dim() || out->cols() != x.cols()) out->resize(output_dim(), x.cols());
  if (kernel == NetworkKernel::kReference) {
    for (Eigen::Index c = 0; c < x.cols(); ++c) out->col(c) = Forward(x.col(c));
    return;
  }
  for (Eigen::Index c = 0; c < x.cols(); c += kMaxColumns) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kMaxColumns, x.cols() - c));
    ForwardAvx2(x.data() + c * x.rows(), m, out->data() + c * output_dim());
  }
}

void Mlp::ForwardAvx2(const double* x, int m, double* out) const {
  SAFED_CHECK(NetworkKernelSupported(NetworkKernel::kAvx2Fma) && m >= 1 && m <= kMaxColumns,
              "Mlp::ForwardAvx2 needs AVX2 and FMA and 1 to 6 columns");
  // The activations in two per-thread buffers that persist across calls (no allocation).
  thread_local std::vector<double> buffers[2];
  const double* in = x;
  for (std::size_t k = 0; k < layers_.size(); ++k) {
    const DenseLayer& l = layers_[k];
    const int rows = static_cast<int>(l.weight.rows());
    std::vector<double>& z = buffers[k % 2];
    const std::size_t size = static_cast<std::size_t>(rows) * static_cast<std::size_t>(m);
    if (z.size() < size) z.resize(size);
    if (m == 1) {
      kernels::DenseAvx2Fma(l.weight.data(), l.bias.data(), in, rows,
                            static_cast<int>(l.weight.cols()), z.data());
    } else {
      kernels::DenseBatchAvx2Fma(l.weight.data(), l.bias.data(), in, rows,
                                 static_cast<int>(l.weight.cols()), m, z.data());
    }
    ActivateAvx2(l.activation, z.data(), rows * m);
    in = z.data();
  }
  std::copy(in, in + static_cast<std::ptrdiff_t>(output_dim()) * m, out);
}

Eigen::MatrixXd Mlp::ForwardBatch(const Eigen::MatrixXd& x) const {
  SAFED_CHECK(x.rows() == input_dim(), "Mlp::ForwardBatch input rows");
  // The hidden activations live in two per-thread buffers that persist across calls: a fresh
  // multi-megabyte allocation per layer costs page faults (glibc returns such blocks to the
  // kernel on free) that doubled the time of a 3 x 256 network on 1,024 points.
  thread_local std::vector<double> buffers[2];
  const Eigen::Index n = x.cols();
  Eigen::Index width = 0;
  for (const DenseLayer& l : layers_) width = std::max(width, l.weight.rows());
  for (auto& b : buffers) {
    if (b.size() < static_cast<std::size_t>(width * n))
      b.resize(static_cast<std::size_t>(width * n));
  }
  Eigen::Map<const Eigen::MatrixXd> in(x.data(), x.rows(), n);
  for (std::size_t k = 0; k < layers_.size(); ++k) {
    const DenseLayer& l = layers_[k];
    Eigen::Map<Eigen::MatrixXd> z(buffers[k % 2].data(), l.weight.rows(), n);
    if (k == 0) {
      z.noalias() = l.weight * in;
    } else {
      const Eigen::Map<const Eigen::MatrixXd> a(buffers[(k - 1) % 2].data(), l.weight.cols(), n);
      z.noalias() = l.weight * a;
    }
    z.colwise() += l.bias;
    ApplyInPlace(l.activation, z);
  }
  return Eigen::Map<const Eigen::MatrixXd>(buffers[(layers_.size() - 1) % 2].data(), output_dim(),
                                           n);
}

Eigen::MatrixXd Mlp::Jacobian(const Eigen::VectorXd& x, Eigen::VectorXd* y) const {
  SAFED_CHECK(x.size() == input_dim(), "Mlp::Jacobian input size");
  Eigen::VectorXd a = x;
  Eigen::MatrixXd jac = Eigen::MatrixXd::Identity(input_dim(), input_dim());
  for (const DenseLayer& l : layers_) {
    const Eigen::VectorXd z = l.weight * a + l.bias;
    Eigen::MatrixXd next = l.weight * jac;
    for (Eigen::Index i = 0; i < z.size(); ++i) {
      next.row(i) *= ActivateDerivative(l.activation, z[i]);
    }
    a = z.unaryExpr([&](double v) { return Activate(l.activation, v); });
    jac.swap(next);
  }
  if (y) *y = a;
  return jac;
}

Eigen::VectorXd Mlp::Jvp(const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                         Eigen::VectorXd* y) const {
  SAFED_CHECK(x.size() == input_dim() && v.size() == input_dim(), "Mlp::Jvp input size");
  Eigen::VectorXd a = x, t = v;
  for (const DenseLayer& l : layers_) {
    const Eigen::VectorXd z = l.weight * a + l.bias;
    Eigen::VectorXd dz = l.weight * t;
    for (Eigen::Index i = 0; i < z.size(); ++i) dz[i] *= ActivateDerivative(l.activation, z[i]);
    a = z.unaryExpr([&](double s) { return Activate(l.activation, s); });
    t.swap(dz);
  }
  if (y) *y = a;
  return t;
}

Eigen::VectorXd Mlp::Vjp(const Eigen::VectorXd& x, const Eigen::VectorXd& c) const {
  SAFED_CHECK(x.size() == input_dim() && c.size() == output_dim(), "Mlp::Vjp sizes");
  std::vector<Eigen::VectorXd> pre(layers_.size());
  Eigen::VectorXd a = x;
  for (std::size_t k = 0; k < layers_.size(); ++k) {
    pre[k] = layers_[k].weight * a + layers_[k].bias;
    a = pre[k].unaryExpr([&](double v) { return Activate(layers_[k].activation, v); });
  }
  Eigen::VectorXd g = c;
  for (std::size_t k = layers_.size(); k-- > 0;) {
    for (Eigen::Index i = 0; i < g.size(); ++i) {
      g[i] *= ActivateDerivative(layers_[k].activation, pre[k][i]);
    }
    g = layers_[k].weight.transpose() * g;
  }
  return g;
}

Mlp Mlp::FromSafetensors(const SafetensorsFile& file, const std::string& source) {
  const auto meta = file.metadata.find(kArchitectureKey);
  if (meta == file.metadata.end()) {
    throw InputError(std::string("no '") + kArchitectureKey + "' in __metadata__", source);
  }
  StrictJsonResult parsed = ParseStrictJson(meta->second);
  if (!parsed.ok()) {
    throw InputError(std::string("architecture is not valid JSON (") + parsed.message + ")",
                     source);
  }
  nlohmann::json arch = std::move(parsed.value);
  const std::string where = source + ": " + kArchitectureKey;
  if (!arch.is_object() || arch.value("format", "") != kMlpFormat || !arch.contains("input_dim") ||
      !arch["input_dim"].is_number_unsigned() || !arch.contains("layers") ||
      !arch["layers"].is_array() || arch["layers"].empty()) {
    throw InputError(std::string("architecture must be {\"format\": \"") + kMlpFormat +
                         "\", \"input_dim\": d, \"layers\": [...]}",
                     where);
  }
  std::vector<DenseLayer> layers;
  std::int64_t in = arch["input_dim"].get<std::int64_t>();
  std::size_t used_tensors = 0;
  std::int64_t last_index = -1;
  for (const auto& spec : arch["layers"]) {
    if (!spec.is_object() || !spec.contains("index") || !spec["index"].is_number_unsigned() ||
        !spec.contains("out") || !spec["out"].is_number_unsigned() ||
        !spec.contains("activation") || !spec["activation"].is_string()) {
      throw InputError("layer entry " + spec.dump() + " needs index, out, activation", where);
    }
    const std::int64_t index = spec["index"].get<std::int64_t>();
    const std::int64_t out = spec["out"].get<std::int64_t>();
    if (index <= last_index) throw InputError("layer indices must increase", where);
    last_index = index;
    const std::string wname = std::to_string(index) + ".weight";
    const std::string bname = std::to_string(index) + ".bias";
    const auto w = file.tensors.find(wname), b = file.tensors.find(bname);
    if (w == file.tensors.end() || b == file.tensors.end()) {
      throw InputError("architecture names layer " + std::to_string(index) + " but tensor '" +
                           (w == file.tensors.end() ? wname : bname) + "' is missing",
                       source);
    }
    if (w->second.shape != std::vector<std::int64_t>{out, in}) {
      throw InputError("tensor '" + wname + "' has the wrong shape for " + std::to_string(out) +
                           " x " + std::to_string(in),
                       source);
    }
    if (b->second.shape != std::vector<std::int64_t>{out}) {
      throw InputError("tensor '" + bname + "' has the wrong shape for " + std::to_string(out),
                       source);
    }
    DenseLayer layer;
    layer.weight =
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            w->second.values.data(), out, in);
    layer.bias = Eigen::Map<const Eigen::VectorXd>(b->second.values.data(), out);
    layer.activation = ParseActivation(spec["activation"].get<std::string>(),
                                       where + ": layer " + std::to_string(index));
    layers.push_back(std::move(layer));
    used_tensors += 2;
    in = out;
  }
  if (used_tensors != file.tensors.size()) {
    throw InputError("file has " + std::to_string(file.tensors.size() - used_tensors) +
                         " tensors the architecture does not name",
                     source);
  }
  return Mlp(std::move(layers), source);
}

SafetensorsFile Mlp::ToSafetensors(DType dtype) const {
  SafetensorsFile file;
  nlohmann::json arch = {{"format", kMlpFormat}, {"input_dim", input_dim()}};
  nlohmann::json specs = nlohmann::json::array();
  // nn.Sequential indices: a Linear, then its activation module unless identity.
  int index = 0;
  for (const DenseLayer& l : layers_) {
    specs.push_back(
        {{"index", index}, {"out", l.weight.rows()}, {"activation", ActivationName(l.activation)}});
    Tensor w, b;
    w.dtype = b.dtype = dtype;
    w.shape = {l.weight.rows(), l.weight.cols()};
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rm = l.weight;
    w.values.assign(rm.data(), rm.data() + rm.size());
    b.shape = {l.bias.size()};
    b.values.assign(l.bias.data(), l.bias.data() + l.bias.size());
    file.tensors[std::to_string(index) + ".weight"] = std::move(w);
    file.tensors[std::to_string(index) + ".bias"] = std::move(b);
    index += l.activation == Activation::kIdentity ? 1 : 2;
  }
  arch["layers"] = specs;
  file.metadata[kArchitectureKey] = arch.dump();
  return file;
}

}  // namespace safed
