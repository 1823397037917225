// The certification pipeline on a synthetic model whose true constants are known in closed
// form: the double integrator with a constant CCM and a constant disturbance bound, against
// a simulated truth with a known noise bound.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "common/error.h"
#include "common/file_io.h"
#include "tests/models/model_test_util.h"
#include "tests/verify/verify_test_util.h"
#include "verify/certify.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

using testing::DoubleIntegratorBundle;

TrustedDomain Domain() {
  return {Region::MakeBox(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1)),
          Region::MakeBox(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))};
}

// Validation data from the truth: xdot = A x + B u + noise(rng).
template <typename Noise>
Dataset Validation(const ModelBundle& b, int rows, std::uint64_t seed, Noise noise) {
  Dataset v;
  v.source = "synthetic.csv";
  v.x.resize(rows, 2);
  v.u.resize(rows, 1);
  v.xdot.resize(rows, 2);
  Rng rng(seed);
  for (int r = 0; r < rows; ++r) {
    const Eigen::Vector2d x(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, rng.Uniform(-1, 1));
    v.x.row(r) = x.transpose();
    v.u.row(r) = u.transpose();
    v.xdot.row(r) = (b.dynamics->Evaluate(x, u) + noise(rng)).transpose();
  }
  return v;
}

CertifyOptions FastOptions() {
  CertifyOptions o;
  o.seed = 3;
  o.gof_bootstrap = 99;
  o.lipschitz_pairs = 5000;
  o.orthogonality_samples = 50;
  // Batches of 20 ratios are too small for the GEV here (the gating KS test rejects them:
  // the ratio has an atom at 0 where the constraint is inactive); 100 per batch fit.
  o.delta_u = {50, 100};
  return o;
}

TEST(Certify, BoundsCoverTheKnownConstants) {
  const ModelBundle b = DoubleIntegratorBundle();
  // Truth: uniform noise on [-0.012, 0.012] x [-0.025, 0.025] against w = (0.01, 0.02):
  // Z = max_k (|noise_k| - w_k) has supremum max(0.002, 0.005) = 0.005.
  const Dataset v = Validation(b, 5000, 11, [](Rng& rng) {
    return Eigen::Vector2d(rng.Uniform(-0.012, 0.012), rng.Uniform(-0.025, 0.025));
  });
  // delta_u of a 2-state linear system with a constant metric depends on the direction of
  // x - x* only: a smooth function of one angle, whose maximum has survival ~ (x_F - x)^(1/2)
  // (GEV shape -2, outside the likelihood's range, xi >= -1). The gating KS test rejects the
  // boundary fit there (p ~ 0.01), so this test disables the gate; the order-statistic bound
  // (tail index floored at 1, conservative for steeper ends) is checked against fresh samples.
  CertifyOptions options = FastOptions();
  options.gof_min_pvalue = 0.0;
  const CertifySummary s = Certify(b, Domain(), v, options);
  ASSERT_EQ(s.status, CertifyStatus::kCertified) << s.BriefReport();
  EXPECT_GE(s.constant("phi").value, 0.005) << s.BriefReport();
  EXPECT_GE(s.constant("phi").value, s.constant("phi").sample_extreme);  // never below the data
  EXPECT_LT(s.constant("phi").value, 0.02) << s.BriefReport();
  EXPECT_EQ(s.constant("C1bar").method, "exact");
  EXPECT_NEAR(s.constant("C1bar").value, -1.0, 1e-14);
  EXPECT_EQ(s.constant("L_Thetaw").value, 0.0);
  EXPECT_EQ(s.constant("lambda_min_M").method, "exact");
  // The joint confidence counts only the two EVT bounds (phi, delta_u): 0.99^2.
  EXPECT_NEAR(s.joint_confidence, 0.99 * 0.99, 1e-15);
  // delta_u bounds fresh samples of the ratio from another seed.
  SamplingOptions so;
  so.seed = 999;
  const std::vector<double> fresh = SampleDeltaU(b, Domain(), 2000, so);
  EXPECT_LE(*std::max_element(fresh.begin(), fresh.end()), s.constant("delta_u").value);
  EXPECT_EQ(s.validation_rows, 5000);
  EXPECT_EQ(s.validation_rows_in_domain, 5000);
}

// A w that varies: L_Thetaw is sampled (not exact) on the disturbance term with the certified
// phi inside, and its sampler text names that phi.
TEST(Certify, LThetaWIsSampledWithTheCertifiedPhi) {
  ModelBundle b = DoubleIntegratorBundle();
  Rng rng(21);
  // w = softplus(small tanh features - 4), about 0.018 and varying by about 1 % on the box.
  DenseLayer hidden, out;
  hidden.weight = Eigen::MatrixXd::NullaryExpr(8, 3, [&]() { return rng.Uniform(-1, 1); });
  hidden.bias = Eigen::VectorXd::NullaryExpr(8, [&]() { return rng.Uniform(-1, 1); });
  hidden.activation = Activation::kTanh;
  out.weight = Eigen::MatrixXd::NullaryExpr(2, 8, [&]() { return rng.Uniform(-0.01, 0.01); });
  out.bias = Eigen::Vector2d::Constant(-4.0);
  out.activation = Activation::kSoftplus;
  b.disturbance = std::make_unique<NetworkDisturbanceBound>(Mlp({hidden, out}), 2, 1);
  // The truth's noise: uniform on [-0.02, 0.02], above w (0.0168 to 0.0197) in places, so
  // phi is certified above 0 and enters the disturbance term.
  const double half = 0.02;
  const Dataset v = Validation(b, 5000, 12, [half](Rng& r) {
    return Eigen::Vector2d(r.Uniform(-half, half), r.Uniform(-half, half));
  });
  CertifyOptions options = FastOptions();
  options.gof_min_pvalue = 0.0;
  const CertifySummary s = Certify(b, Domain(), v, options);
  const ConstantEstimate& phi = s.constant("phi");
  const ConstantEstimate& l = s.constant("L_Thetaw");
  EXPECT_NE(l.method, "exact");
  EXPECT_GT(l.sample_extreme, 0.0);
  ASSERT_TRUE(phi.certified) << s.BriefReport();
  EXPECT_GT(phi.value, 0.0);
  EXPECT_NE(l.sampler.find("(phi = " + FormatDouble(phi.value) + ")"), std::string::npos)
      << l.sampler;
}

// delta_u_radius must be finite and > 0; the message names the value, infinity included (it
// is refused as input, not an internal error).
TEST(Certify, DeltaURadiusMustBeFiniteAndPositive) {
  CertifyOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  for (double r : {0.0, -0.05, std::numeric_limits<double>::infinity(),
                   std::numeric_limits<double>::quiet_NaN()}) {
    o.delta_u_radius = r;
    EXPECT_FALSE(o.IsValid(&error)) << r;
    EXPECT_NE(error.find("delta_u_radius must be finite and > 0, got " + FormatDoubleOrInf(r)),
              std::string::npos)
        << error;
  }
}

TEST(Certify, GofGateNamesRoundTripAndUnknownOnesAreRefused) {
  for (GofGate g : {GofGate::kInteriorFits, GofGate::kAllFits, GofGate::kNone}) {
    EXPECT_EQ(ParseGofGate(GofGateName(g), "--gof-gate"), g);
  }
  try {
    ParseGofGate("bogus", "--gof-gate");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'bogus' (known: interior, all, none): --gof-gate"),
              std::string::npos)
        << e.what();
  }
}

TEST(Certify, UnboundedNoiseGivesNoCertificate) {
  const ModelBundle b = DoubleIntegratorBundle();
  // Cauchy noise: unbounded, heavy tail (xi = 1): there is no finite phi.
  const Dataset v = Validation(b, 5000, 12, [](Rng& rng) {
    return Eigen::Vector2d(0.005 * std::tan(kPi * (rng.Uniform01() - 0.5)),
                           0.005 * std::tan(kPi * (rng.Uniform01() - 0.5)));
  });
  const CertifySummary s = Certify(b, Domain(), v, FastOptions());
  EXPECT_EQ(s.status, CertifyStatus::kRejected);
  EXPECT_FALSE(s.constant("phi").certified);
  ASSERT_FALSE(s.reasons.empty());
  EXPECT_NE(s.reasons[0].find("phi"), std::string::npos);
  // The Lipschitz baseline of noisy data is unbounded, as in the paper.
  EXPECT_FALSE(s.lipschitz.finite);
}

TEST(Certify, AContractionRateTooLargeIsRefused) {
  ModelBundle b = DoubleIntegratorBundle();
  b.lambda = 2.0;  // C1 = 2 W12 + 2 lambda W11 = -3 + 4 = 1 > 0
  const Dataset v = Validation(b, 5000, 13, [](Rng& rng) {
    return Eigen::Vector2d(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.02, 0.02));
  });
  const CertifySummary s = Certify(b, Domain(), v, FastOptions());
  EXPECT_EQ(s.status, CertifyStatus::kRejected);
  bool named = false;
  for (const auto& r : s.reasons) named |= r.find("C1bar") != std::string::npos;
  EXPECT_TRUE(named) << s.BriefReport();
}

TEST(Certify, TooFewValidationRowsInTheDomain) {
  const ModelBundle b = DoubleIntegratorBundle();
  const Dataset v = Validation(b, 30, 14, [](Rng&) { return Eigen::Vector2d::Zero(); });
  const CertifySummary s = Certify(b, Domain(), v, FastOptions());
  EXPECT_EQ(s.status, CertifyStatus::kRejected);
  EXPECT_NE(s.constant("phi").reason.find("too few validation rows"), std::string::npos);
}

}  // namespace
}  // namespace safed
