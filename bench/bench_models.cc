// Batched network evaluation: the paper's quad10d w network (14 -> 3 x 256 -> 10,
// ReLU, softplus output) and the jackal metric networks (3 -> 256-512-256 -> 5 and -> 10),
// batches of 1,024 points, one core. Side by side in the same run: libtorch's CPU forward pass
// of the same networks (float64, one intra-op thread, no autograd) when the build has
// libtorch, and the machine's Eigen matrix-multiply rate (256 x 256 times 256 x 1024).
// Counters: points/s and GFLOP/s (2 * in * out per dense layer and point).
// Run: scripts/build bench_models && build/bench/bench_models
#include <benchmark/benchmark.h>

#include "common/rng.h"
#include "models/mlp.h"
#ifdef SAFED_WITH_TORCH
#include <torch/torch.h>
#endif

namespace {

using safed::Activation;

struct Arch {
  int in;
  std::vector<int> widths;
  Activation hidden;
  Activation out;
};

const Arch kQuadW{14, {256, 256, 256, 10}, Activation::kReLU, Activation::kSoftplus};
const Arch kJackalDiag{3, {256, 512, 256, 5}, Activation::kReLU, Activation::kSoftplus};
const Arch kJackalOff{3, {256, 512, 256, 10}, Activation::kReLU, Activation::kIdentity};
constexpr int kBatch = 1024;

double FlopsPerPoint(const Arch& a) {
  double flops = 0;
  int in = a.in;
  for (int w : a.widths) {
    flops += 2.0 * in * w;
    in = w;
  }
  return flops;
}

safed::Mlp MakeMlp(const Arch& a, safed::Rng& rng) {
  std::vector<safed::DenseLayer> layers;
  int in = a.in;
  for (std::size_t k = 0; k < a.widths.size(); ++k) {
    safed::DenseLayer l;
    const double bound = 1.0 / std::sqrt(in);
    l.weight =
        Eigen::MatrixXd::NullaryExpr(a.widths[k], in, [&]() { return rng.Uniform(-bound, bound); });
    l.bias =
        Eigen::VectorXd::NullaryExpr(a.widths[k], [&]() { return rng.Uniform(-bound, bound); });
    l.activation = k + 1 == a.widths.size() ? a.out : a.hidden;
    layers.push_back(std::move(l));
    in = a.widths[k];
  }
  return safed::Mlp(std::move(layers));
}

void Report(benchmark::State& state, const Arch& a) {
  const double points = static_cast<double>(state.iterations()) * kBatch;
  state.counters["points/s"] = benchmark::Counter(points, benchmark::Counter::kIsRate);
  state.counters["GFLOP/s"] =
      benchmark::Counter(points * FlopsPerPoint(a) * 1e-9, benchmark::Counter::kIsRate);
}

void EigenForward(benchmark::State& state, const Arch& a) {
  safed::Rng rng(1);
  const safed::Mlp net = MakeMlp(a, rng);
  const Eigen::MatrixXd x =
      Eigen::MatrixXd::NullaryExpr(a.in, kBatch, [&]() { return rng.Uniform(-1, 1); });
  for (auto _ : state) {
    Eigen::MatrixXd y = net.ForwardBatch(x);
    benchmark::DoNotOptimize(y.data());
  }
  Report(state, a);
}

void BM_Eigen_QuadW(benchmark::State& s) { EigenForward(s, kQuadW); }
void BM_Eigen_JackalMetricDiag(benchmark::State& s) { EigenForward(s, kJackalDiag); }
void BM_Eigen_JackalMetricOffdiag(benchmark::State& s) { EigenForward(s, kJackalOff); }
BENCHMARK(BM_Eigen_QuadW)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Eigen_JackalMetricDiag)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Eigen_JackalMetricOffdiag)->Unit(benchmark::kMicrosecond);

// The matrix-multiply peak this build of Eigen reaches on this core.
void BM_Eigen_Gemm256x256x1024(benchmark::State& state) {
  safed::Rng rng(2);
  const Eigen::MatrixXd w =
      Eigen::MatrixXd::NullaryExpr(256, 256, [&]() { return rng.Uniform(-1, 1); });
  const Eigen::MatrixXd x =
      Eigen::MatrixXd::NullaryExpr(256, kBatch, [&]() { return rng.Uniform(-1, 1); });
  Eigen::MatrixXd y(256, kBatch);
  for (auto _ : state) {
    y.noalias() = w * x;
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 2.0 * 256 * 256 * kBatch * 1e-9,
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Eigen_Gemm256x256x1024)->Unit(benchmark::kMicrosecond);

#ifdef SAFED_WITH_TORCH
void TorchForward(benchmark::State& state, const Arch& a) {
  torch::set_num_threads(1);
  torch::NoGradGuard no_grad;
  torch::manual_seed(1);
  torch::nn::Sequential seq;
  int in = a.in;
  for (std::size_t k = 0; k < a.widths.size(); ++k) {
    seq->push_back(torch::nn::Linear(in, a.widths[k]));
    const Activation act = k + 1 == a.widths.size() ? a.out : a.hidden;
    if (act == Activation::kReLU) seq->push_back(torch::nn::ReLU());
    if (act == Activation::kSoftplus) seq->push_back(torch::nn::Softplus());
    in = a.widths[k];
  }
  seq->to(torch::kFloat64);
  const torch::Tensor x = torch::rand({kBatch, a.in}, torch::kFloat64);
  for (auto _ : state) {
    torch::Tensor y = seq->forward(x);
    benchmark::DoNotOptimize(y.data_ptr<double>());
  }
  Report(state, a);
}
void BM_Torch_QuadW(benchmark::State& s) { TorchForward(s, kQuadW); }
void BM_Torch_JackalMetricDiag(benchmark::State& s) { TorchForward(s, kJackalDiag); }
void BM_Torch_JackalMetricOffdiag(benchmark::State& s) { TorchForward(s, kJackalOff); }
BENCHMARK(BM_Torch_QuadW)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Torch_JackalMetricDiag)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Torch_JackalMetricOffdiag)->Unit(benchmark::kMicrosecond);
#endif

}  // namespace

BENCHMARK_MAIN();
