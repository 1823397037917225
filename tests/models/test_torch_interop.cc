// Interoperability with PyTorch (built only with SAFED_WITH_TORCH): networks built and
// initialised by libtorch, their state_dict written as safetensors under PyTorch's names,
// loaded by the Eigen runtime, must reproduce libtorch's outputs and autograd Jacobians to
// 1e-12 relative in F64 and 1e-6 in F32.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include "common/file_io.h"
#include "models/mlp.h"

namespace safed {
namespace {

struct Spec {
  int in;
  std::vector<std::pair<int, Activation>> layers;  // width, activation after it
};

torch::nn::Sequential Build(const Spec& spec) {
  torch::nn::Sequential seq;
  int in = spec.in;
  for (const auto& [out, act] : spec.layers) {
    seq->push_back(torch::nn::Linear(in, out));
    if (act == Activation::kReLU) seq->push_back(torch::nn::ReLU());
    if (act == Activation::kTanh) seq->push_back(torch::nn::Tanh());
    if (act == Activation::kSoftplus) seq->push_back(torch::nn::Softplus());
    in = out;
  }
  return seq;
}

// The state_dict as safetensors, exactly the names and row-major layout PyTorch saves.
SafetensorsFile StateDict(const torch::nn::Sequential& seq, const Spec& spec, DType dtype) {
  SafetensorsFile file;
  for (const auto& item : seq->named_parameters()) {
    torch::Tensor t = item.value().detach().to(torch::kFloat64).contiguous();
    Tensor out;
    out.dtype = dtype;
    for (auto d : t.sizes()) out.shape.push_back(d);
    out.values.assign(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
    file.tensors[item.key()] = std::move(out);
  }
  nlohmann::json layers = nlohmann::json::array();
  int index = 0;
  for (const auto& [out, act] : spec.layers) {
    layers.push_back({{"index", index}, {"out", out}, {"activation", ActivationName(act)}});
    index += act == Activation::kIdentity ? 1 : 2;
  }
  file.metadata["safed_architecture"] =
      nlohmann::json{{"format", "safed-mlp/1"}, {"input_dim", spec.in}, {"layers", layers}}.dump();
  return file;
}

void CheckAgainstTorch(const Spec& spec, torch::Dtype torch_dtype, DType dtype, double tol) {
  torch::manual_seed(1234);
  torch::nn::Sequential seq = Build(spec);
  seq->to(torch_dtype);
  const Mlp mlp = Mlp::FromSafetensors(
      ParseSafetensors(SerializeSafetensors(StateDict(seq, spec, dtype)), "torch"), "torch");
  const int out_dim = spec.layers.back().first;
  for (int trial = 0; trial < 10; ++trial) {
    torch::Tensor x = torch::randn({spec.in}, torch::TensorOptions().dtype(torch_dtype)) * 1.5;
    x.set_requires_grad(true);
    torch::Tensor y = seq->forward(x);
    Eigen::VectorXd xe(spec.in);
    const torch::Tensor xd = x.detach().to(torch::kFloat64);
    for (int i = 0; i < spec.in; ++i) xe[i] = xd[i].item<double>();
    Eigen::VectorXd ye;
    const Eigen::MatrixXd jac = mlp.Jacobian(xe, &ye);
    const torch::Tensor yd = y.detach().to(torch::kFloat64);
    const double yscale = std::max(1.0, ye.cwiseAbs().maxCoeff());
    for (int i = 0; i < out_dim; ++i) {
      EXPECT_NEAR(ye[i], yd[i].item<double>(), tol * yscale) << "output " << i;
      const torch::Tensor g =
          torch::autograd::grad({y[i]}, {x}, {}, /*retain_graph=*/true)[0].to(torch::kFloat64);
      for (int j = 0; j < spec.in; ++j) {
        EXPECT_NEAR(jac(i, j), g[j].item<double>(), tol * std::max(1.0, std::abs(jac(i, j))))
            << "d y" << i << " / d x" << j;
      }
    }
  }
}

const Spec kSpecs[] = {
    {5,
     {{32, Activation::kReLU},
      {64, Activation::kReLU},
      {32, Activation::kReLU},
      {5, Activation::kIdentity}}},
    {3, {{32, Activation::kTanh}, {16, Activation::kSoftplus}, {5, Activation::kSoftplus}}},
    {7, {{16, Activation::kIdentity}, {16, Activation::kTanh}, {5, Activation::kReLU}}},
};

TEST(TorchInterop, Float64MatchesTo1e12) {
  for (const Spec& spec : kSpecs) CheckAgainstTorch(spec, torch::kFloat64, DType::kF64, 1e-12);
}

TEST(TorchInterop, Float32MatchesTo1e6) {
  // The F32 file holds torch's float32 weights exactly; torch computes in float32, we in
  // float64, so the difference is float32 rounding of the forward pass (~1e-7 relative).
  for (const Spec& spec : kSpecs) CheckAgainstTorch(spec, torch::kFloat32, DType::kF32, 1e-6);
}

// The stored reference used when the build has no libtorch (tests/models/test_mlp.cc,
// TorchReference): regenerated with SAFED_WRITE_TORCH_REFERENCE=DIR, and always checked here
// against live libtorch so it cannot drift from what PyTorch computes.
TEST(TorchInterop, StoredReferenceMatchesLiveTorch) {
  const Spec& spec = kSpecs[1];
  torch::manual_seed(99);
  torch::nn::Sequential seq = Build(spec);
  seq->to(torch::kFloat64);
  const SafetensorsFile net = StateDict(seq, spec, DType::kF64);
  constexpr int kPoints = 8;
  const int out_dim = spec.layers.back().first;
  // Uniform draws (scalar kernel on every CPU) rather than randn (vectorised per CPU).
  torch::Tensor xs = torch::rand({kPoints, spec.in}, torch::kFloat64) * 4.0 - 2.0;
  SafetensorsFile io;
  io.tensors["x"] = {DType::kF64, {kPoints, spec.in}, {}};
  io.tensors["y"] = {DType::kF64, {kPoints, out_dim}, {}};
  io.tensors["jacobian"] = {DType::kF64, {kPoints, out_dim, spec.in}, {}};
  for (int p = 0; p < kPoints; ++p) {
    torch::Tensor x = xs[p].clone();
    x.set_requires_grad(true);
    torch::Tensor y = seq->forward(x);
    for (int j = 0; j < spec.in; ++j) io.tensors["x"].values.push_back(x[j].item<double>());
    for (int i = 0; i < out_dim; ++i) {
      io.tensors["y"].values.push_back(y[i].item<double>());
      const torch::Tensor g = torch::autograd::grad({y[i]}, {x}, {}, true)[0];
      for (int j = 0; j < spec.in; ++j)
        io.tensors["jacobian"].values.push_back(g[j].item<double>());
    }
  }
  const std::string dir = std::string(SAFED_SOURCE_DIR) + "/tests/data";
  if (const char* out = std::getenv("SAFED_WRITE_TORCH_REFERENCE")) {
    WriteFileAtomic(std::string(out) + "/torch_mlp.safetensors", SerializeSafetensors(net));
    WriteFileAtomic(std::string(out) + "/torch_mlp_io.safetensors", SerializeSafetensors(io));
  }
  EXPECT_EQ(ReadFileBytes(dir + "/torch_mlp.safetensors"), SerializeSafetensors(net));
  const SafetensorsFile stored = ReadSafetensors(dir + "/torch_mlp_io.safetensors");
  for (const char* name : {"x", "y", "jacobian"}) {
    ASSERT_EQ(stored.tensors.at(name).values.size(), io.tensors.at(name).values.size());
    for (std::size_t k = 0; k < io.tensors.at(name).values.size(); ++k) {
      EXPECT_NEAR(stored.tensors.at(name).values[k], io.tensors.at(name).values[k], 1e-15) << name;
    }
  }
}

}  // namespace
}  // namespace safed
