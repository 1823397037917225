// Eigen MLPs: Jacobians and JVPs against central finite differences, batching, the ReLU
// kink convention, safetensors round trips and architecture checks.
#include <gtest/gtest.h>

#include "common/error.h"
#include "models/mlp.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::JacobiansAgree;
using testing::NumericJacobian;
using testing::RandomMlp;
using testing::RandomVector;

// Central differences with h = 1e-6 have truncation error ~h^2 |f'''| and rounding error
// ~eps/h ~ 1e-10; 1e-6 leaves a wide margin without hiding a wrong derivative (which is O(1)).
constexpr double kFdTol = 1e-6;

Mlp MixedNet(Rng& rng) {
  return RandomMlp(
      {4, 16, 16, 16, 3},
      {Activation::kTanh, Activation::kSoftplus, Activation::kReLU, Activation::kIdentity}, rng);
}

TEST(Mlp, JacobianMatchesFiniteDifferences) {
  Rng rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Mlp net = MixedNet(rng);
    const Eigen::VectorXd x = RandomVector(4, -2, 2, rng);
    Eigen::VectorXd y;
    const Eigen::MatrixXd jac = net.Jacobian(x, &y);
    EXPECT_TRUE(y.isApprox(net.Forward(x), 1e-15));
    EXPECT_TRUE(JacobiansAgree(
        jac, NumericJacobian([&](const Eigen::VectorXd& p) { return net.Forward(p); }, x), kFdTol));
  }
}

TEST(Mlp, JvpEqualsJacobianTimesVector) {
  Rng rng(2);
  const Mlp net = MixedNet(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(4, -2, 2, rng), v = RandomVector(4, -1, 1, rng);
    Eigen::VectorXd y;
    const Eigen::VectorXd jv = net.Jvp(x, v, &y);
    EXPECT_LT((jv - net.Jacobian(x) * v).norm(), 1e-13 * (1 + jv.norm()));
    EXPECT_TRUE(y.isApprox(net.Forward(x), 1e-15));
  }
}

TEST(Mlp, VjpEqualsJacobianTransposeTimesVector) {
  Rng rng(12);
  const Mlp net = MixedNet(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd x = RandomVector(4, -2, 2, rng), c = RandomVector(3, -1, 1, rng);
    const Eigen::VectorXd vjp = net.Vjp(x, c);
    EXPECT_LT((vjp - net.Jacobian(x).transpose() * c).norm(), 1e-13 * (1 + vjp.norm()));
  }
}

TEST(Mlp, SoftplusFollowsPyTorchThreshold) {
  EXPECT_EQ(Activate(Activation::kSoftplus, 25.0), 25.0);
  EXPECT_NEAR(Activate(Activation::kSoftplus, 0.0), std::log(2.0), 1e-16);
  // log1p(e^z) = e^z - e^{2z}/2 + O(e^{3z}).
  EXPECT_NEAR(Activate(Activation::kSoftplus, -30.0), std::exp(-30.0) - std::exp(-60.0) / 2, 1e-29);
  EXPECT_EQ(ActivateDerivative(Activation::kSoftplus, 25.0), 1.0);
  EXPECT_NEAR(ActivateDerivative(Activation::kSoftplus, 0.0), 0.5, 1e-16);
}

TEST(Mlp, ReluKinkUsesTheOneSidedZeroDerivative) {
  // y = relu(x0 - x1): at x0 == x1 the pre-activation is exactly 0, and the derivative is the
  // one-sided 0 (PyTorch autograd's convention), not the finite-difference average 1/2.
  DenseLayer l;
  l.weight = Eigen::MatrixXd(1, 2);
  l.weight << 1, -1;
  l.bias = Eigen::VectorXd::Zero(1);
  l.activation = Activation::kReLU;
  const Mlp net({l});
  const Eigen::MatrixXd jac = net.Jacobian(Eigen::Vector2d(0.5, 0.5));
  EXPECT_EQ(jac(0, 0), 0.0);
  EXPECT_EQ(jac(0, 1), 0.0);
  // Just on the positive side the derivative is (1, -1).
  const Eigen::MatrixXd right = net.Jacobian(Eigen::Vector2d(0.5 + 1e-9, 0.5));
  EXPECT_EQ(right(0, 0), 1.0);
  EXPECT_EQ(right(0, 1), -1.0);
}

TEST(Mlp, BatchEqualsSinglePoints) {
  Rng rng(3);
  const Mlp net = MixedNet(rng);
  const Eigen::MatrixXd xs =
      Eigen::MatrixXd::NullaryExpr(4, 37, [&]() { return rng.Uniform(-2, 2); });
  const Eigen::MatrixXd ys = net.ForwardBatch(xs);
  for (int i = 0; i < xs.cols(); ++i) {
    EXPECT_TRUE(CompareMatrices(ys.col(i), net.Forward(xs.col(i)), 1e-13));
  }
}

TEST(Mlp, SafetensorsRoundTrip) {
  Rng rng(4);
  const Mlp net = MixedNet(rng);
  const SafetensorsFile file = net.ToSafetensors();
  // nn.Sequential naming: Linear 0, Tanh 1, Linear 2, Softplus 3, Linear 4, ReLU 5, Linear 6.
  for (const char* name : {"0.weight", "0.bias", "2.weight", "4.bias", "6.weight"}) {
    EXPECT_TRUE(file.tensors.count(name)) << name;
  }
  EXPECT_EQ(file.tensors.at("0.weight").shape, (std::vector<std::int64_t>{16, 4}));
  const Mlp back = Mlp::FromSafetensors(ParseSafetensors(SerializeSafetensors(file), "t"), "t");
  const Eigen::VectorXd x = RandomVector(4, -1, 1, rng);
  EXPECT_EQ(back.Forward(x), net.Forward(x));  // F64: bit for bit
  const Mlp back32 = Mlp::FromSafetensors(
      ParseSafetensors(SerializeSafetensors(net.ToSafetensors(DType::kF32)), "t"), "t");
  EXPECT_TRUE(CompareMatrices(back32.Forward(x), net.Forward(x), 1e-5));
}

TEST(Mlp, ArchitectureMustMatchTensors) {
  Rng rng(5);
  const Mlp net = RandomMlp({3, 8, 2}, {Activation::kReLU, Activation::kIdentity}, rng);
  auto expect_refused = [](SafetensorsFile f, const std::string& fragment) {
    try {
      Mlp::FromSafetensors(f, "net.safetensors");
      FAIL() << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  SafetensorsFile f = net.ToSafetensors();
  f.metadata.clear();
  expect_refused(f, "no 'safed_architecture'");

  f = net.ToSafetensors();
  f.metadata["safed_architecture"] =
      R"({"format":"safed-mlp/1","input_dim":4,"layers":[{"index":0,"out":8,"activation":"relu"},{"index":2,"out":2,"activation":"identity"}]})";
  expect_refused(f, "wrong shape");

  f = net.ToSafetensors();
  f.tensors.erase("2.bias");
  expect_refused(f, "'2.bias' is missing");

  f = net.ToSafetensors();
  f.tensors["9.weight"] = {DType::kF64, {1}, {0}};
  expect_refused(f, "tensors the architecture does not name");

  f = net.ToSafetensors();
  f.tensors["0.weight"].values[3] = std::nan("");
  expect_refused(f, "non-finite");

  f = net.ToSafetensors();
  f.metadata["safed_architecture"] =
      R"({"format":"safed-mlp/1","input_dim":3,"layers":[{"index":0,"out":8,"activation":"gelu"},{"index":2,"out":2,"activation":"identity"}]})";
  expect_refused(f, "unknown activation 'gelu'");

  f = net.ToSafetensors();
  f.metadata["safed_architecture"] = "{";
  expect_refused(f, "not valid JSON");
}

TEST(Mlp, ConstructorRejectsBadLayers) {
  DenseLayer a;
  a.weight = Eigen::MatrixXd::Ones(3, 2);
  a.bias = Eigen::VectorXd::Ones(2);  // wrong size
  EXPECT_THROW(Mlp({a}), InputError);
  a.bias = Eigen::VectorXd::Ones(3);
  DenseLayer b;
  b.weight = Eigen::MatrixXd::Ones(1, 4);  // does not chain with 3 outputs
  b.bias = Eigen::VectorXd::Ones(1);
  EXPECT_THROW(Mlp({a, b}), InputError);
  EXPECT_THROW(Mlp(std::vector<DenseLayer>{}), InputError);
}

// Without libtorch in the build: a network built, initialised and evaluated by libtorch
// (tests/models/test_torch_interop.cc wrote tests/data/torch_mlp*.safetensors and checks them
// against live torch), with torch's outputs and autograd Jacobians at 8 points.
TEST(Mlp, TorchReference) {
  const std::string dir = std::string(SAFED_SOURCE_DIR) + "/tests/data";
  const Mlp net =
      Mlp::FromSafetensors(ReadSafetensors(dir + "/torch_mlp.safetensors"), "torch_mlp");
  const SafetensorsFile io = ReadSafetensors(dir + "/torch_mlp_io.safetensors");
  const auto& x = io.tensors.at("x");
  const auto& y = io.tensors.at("y");
  const auto& jac = io.tensors.at("jacobian");
  const int points = static_cast<int>(x.shape[0]), in = net.input_dim(), out = net.output_dim();
  ASSERT_EQ(x.shape[1], in);
  for (int p = 0; p < points; ++p) {
    const Eigen::VectorXd xp = Eigen::Map<const Eigen::VectorXd>(&x.values[p * in], in);
    Eigen::VectorXd yp;
    const Eigen::MatrixXd jp = net.Jacobian(xp, &yp);
    for (int i = 0; i < out; ++i) {
      EXPECT_NEAR(yp[i], y.values[p * out + i], 1e-12 * std::max(1.0, std::abs(yp[i])));
      for (int j = 0; j < in; ++j) {
        EXPECT_NEAR(jp(i, j), jac.values[(p * out + i) * in + j],
                    1e-12 * std::max(1.0, std::abs(jp(i, j))));
      }
    }
  }
}

}  // namespace
}  // namespace safed
