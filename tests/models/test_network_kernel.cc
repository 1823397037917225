// The network kernels (models/network_kernel.h): softplus against libm, the dense product
// against Eigen's within the dot-product rounding bound, the batched product bit for bit
// against the single one, and Mlp::ForwardInto / ForwardColumnsInto against Forward.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "common/error.h"
#include "models/mlp.h"
#include "models/network_kernel.h"
#include "tests/matrix_compare.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

using testing::CompareMatrices;
using testing::RandomMlp;
using testing::RandomVector;

constexpr double kUnitRoundoff = 0x1p-53;

#define SKIP_WITHOUT_AVX2_FMA()                                                  \
  if (!NetworkKernelSupported(NetworkKernel::kAvx2Fma)) {                        \
    GTEST_SKIP() << "this processor has no AVX2 and FMA: the kernel is not run"; \
  }

double ReferenceSoftplus(double z) { return Activate(Activation::kSoftplus, z); }

// Over [-700, 20] at 10^6 points and at the branch points of the range reduction, the
// relative error against libm's log1p(exp(z)) stays below 1e-15 (about 4.5 ulp; the
// polynomials' own error is below 5e-18, the rest is the rounding of some 30 operations).
TEST(NetworkKernel, SoftplusMatchesLibm) {
  SKIP_WITHOUT_AVX2_FMA();
  std::vector<double> z;
  for (int i = 0; i <= 1000000; ++i) z.push_back(-700.0 + 720.0 * i / 1000000.0);
  for (double s : {0.0, -0.0, 1e-300, -1e-300, 0.34657359, -0.34657359, 0.8813735870195430,
                   -0.8813735870195430, 19.999999999, 20.0, -699.99999}) {
    z.push_back(s);
  }
  std::vector<double> v = z;
  kernels::SoftplusAvx2Fma(v.data(), static_cast<int>(v.size()));
  double worst = 0.0;
  for (std::size_t i = 0; i < z.size(); ++i) {
    const double ref = ReferenceSoftplus(z[i]);
    worst = std::max(worst, std::abs(v[i] - ref) / ref);
  }
  EXPECT_LT(worst, 1e-15);
}

TEST(NetworkKernel, ReluIsExactAndKeepsNaN) {
  SKIP_WITHOUT_AVX2_FMA();
  std::vector<double> v = {-2.0,
                           3.5,
                           -1e-300,
                           1e-300,
                           std::numeric_limits<double>::quiet_NaN(),
                           -std::numeric_limits<double>::infinity(),
                           7.0};
  kernels::ReluAvx2(v.data(), static_cast<int>(v.size()));  // one register and a tail of 3
  EXPECT_EQ(v[0], 0.0);
  EXPECT_EQ(v[1], 3.5);
  EXPECT_EQ(v[2], 0.0);
  EXPECT_EQ(v[3], 1e-300);
  EXPECT_TRUE(std::isnan(v[4]));
  EXPECT_EQ(v[5], 0.0);
  EXPECT_EQ(v[6], 7.0);
}

TEST(NetworkKernel, SoftplusEdgesMatchPyTorch) {
  SKIP_WITHOUT_AVX2_FMA();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> v = {
      20.5, 1e300, inf, -701.0, -1e300, -inf, std::numeric_limits<double>::quiet_NaN()};
  kernels::SoftplusAvx2Fma(v.data(), static_cast<int>(v.size()));
  EXPECT_EQ(v[0], 20.5);  // the threshold: z itself
  EXPECT_EQ(v[1], 1e300);
  EXPECT_EQ(v[2], inf);
  EXPECT_EQ(v[3], 0.0);  // below -700: exp(z) < 1e-304
  EXPECT_LT(ReferenceSoftplus(-701.0), 1e-304);
  EXPECT_EQ(v[4], 0.0);
  EXPECT_EQ(v[5], 0.0);
  EXPECT_TRUE(std::isnan(v[6]));
}

// |z - z_ref| <= 2 n u (|b| + sum_j |W_ij a_j|): both products are within n u of the exact one.
TEST(NetworkKernel, DenseMatchesEigenWithinTheDotProductBound) {
  SKIP_WITHOUT_AVX2_FMA();
  Rng rng(7);
  for (int rows : {1, 3, 4, 5, 8, 15, 16, 17, 33, 128}) {
    for (int cols : {1, 2, 5, 31, 256}) {
      const Eigen::MatrixXd w =
          Eigen::MatrixXd::NullaryExpr(rows, cols, [&] { return rng.Uniform(-1, 1); });
      const Eigen::VectorXd b = RandomVector(rows, -1, 1, rng), a = RandomVector(cols, -2, 2, rng);
      Eigen::VectorXd z(rows);
      kernels::DenseAvx2Fma(w.data(), b.data(), a.data(), rows, cols, z.data());
      const Eigen::VectorXd ref = w * a + b;
      const Eigen::VectorXd scale = b.cwiseAbs() + w.cwiseAbs() * a.cwiseAbs();
      for (int i = 0; i < rows; ++i) {
        EXPECT_LE(std::abs(z[i] - ref[i]), 2.0 * (cols + 1) * kUnitRoundoff * scale[i])
            << rows << " x " << cols << " row " << i;
      }
    }
  }
}

TEST(NetworkKernel, BatchedDenseGivesTheSingleKernelsBits) {
  SKIP_WITHOUT_AVX2_FMA();
  Rng rng(8);
  for (int rows : {1, 5, 7, 8, 12, 20, 128}) {
    const int cols = 37;
    const Eigen::MatrixXd w =
        Eigen::MatrixXd::NullaryExpr(rows, cols, [&] { return rng.Uniform(-1, 1); });
    const Eigen::VectorXd b = RandomVector(rows, -1, 1, rng);
    for (int m = 1; m <= 6; ++m) {
      const Eigen::MatrixXd a =
          Eigen::MatrixXd::NullaryExpr(cols, m, [&] { return rng.Uniform(-2, 2); });
      Eigen::MatrixXd z(rows, m);
      kernels::DenseBatchAvx2Fma(w.data(), b.data(), a.data(), rows, cols, m, z.data());
      for (int c = 0; c < m; ++c) {
        Eigen::VectorXd single(rows);
        kernels::DenseAvx2Fma(w.data(), b.data(), a.col(c).data(), rows, cols, single.data());
        EXPECT_EQ(z.col(c), single) << rows << " rows, " << m << " columns, column " << c;
      }
    }
  }
}

Mlp PlannerShapedNet(Rng& rng) {  // the jackal's f: 5 -> 128 -> 256 -> 128 -> 5, softplus
  return RandomMlp(
      {5, 128, 256, 128, 5},
      {Activation::kSoftplus, Activation::kSoftplus, Activation::kSoftplus, Activation::kIdentity},
      rng);
}

TEST(NetworkKernel, ReferenceKernelGivesForwardsBits) {
  Rng rng(9);
  const Mlp net = PlannerShapedNet(rng);
  Eigen::MatrixXd xs(5, 9), ys;
  for (int c = 0; c < 9; ++c) xs.col(c) = RandomVector(5, -3, 3, rng);
  net.ForwardColumnsInto(xs, &ys, NetworkKernel::kReference);
  for (int c = 0; c < 9; ++c) {
    Eigen::VectorXd y;
    net.ForwardInto(xs.col(c), &y, NetworkKernel::kReference);
    EXPECT_EQ(y, net.Forward(xs.col(c)));
    EXPECT_EQ(ys.col(c), y);
  }
}

// The AVX2/FMA forward pass: columns together give each column's bits alone (groups of 6 and
// a remainder), and every output is within 1e-12 of the reference for weights of the
// default initialisation's size (the softplus and dot-product bounds compound over 4 layers
// to about 1e-14 here).
TEST(NetworkKernel, Avx2ForwardStaysWithinRoundingOfTheReference) {
  SKIP_WITHOUT_AVX2_FMA();
  Rng rng(10);
  const Mlp mixed = RandomMlp(
      {4, 16, 16, 16, 3},
      {Activation::kTanh, Activation::kSoftplus, Activation::kReLU, Activation::kIdentity}, rng);
  for (const Mlp& net : {PlannerShapedNet(rng), mixed}) {
    const int n = net.input_dim();
    Eigen::MatrixXd xs(n, 13), ys;
    for (int c = 0; c < 13; ++c) xs.col(c) = RandomVector(n, -3, 3, rng);
    net.ForwardColumnsInto(xs, &ys, NetworkKernel::kAvx2Fma);
    for (int c = 0; c < 13; ++c) {
      Eigen::VectorXd y;
      net.ForwardInto(xs.col(c), &y, NetworkKernel::kAvx2Fma);
      EXPECT_EQ(ys.col(c), y);
      const Eigen::VectorXd ref = net.Forward(xs.col(c));
      EXPECT_TRUE(CompareMatrices(y, ref, 1e-12 * (1.0 + ref.cwiseAbs().maxCoeff())));
    }
  }
}

TEST(NetworkKernel, NamesRoundTripAndUnknownOnesAreRefused) {
  for (NetworkKernel k : {NetworkKernel::kReference, NetworkKernel::kAvx2Fma}) {
    EXPECT_EQ(ParseNetworkKernel(NetworkKernelName(k), "test"), k);
  }
  EXPECT_TRUE(NetworkKernelSupported(NetworkKernel::kReference));
  EXPECT_TRUE(NetworkKernelSupported(FastestNetworkKernel()));
  try {
    ParseNetworkKernel("avx512", "--kernel");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'avx512'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--kernel"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace safed
