// The known-truth suite holds what it claims, and a reduced operating characteristic of the
// certifier on it (the full one: bench/certify_oc, docs/operating_characteristic.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tests/verify/known_truth_suite.h"
#include "verify/evt/calibration.h"
#include "verify/samples.h"

namespace safed::oc {
namespace {

// The dense computation is the supremum of what the certifier samples: no sample above it,
// and 20,000 random pairs come within 1 % of it.
TEST(KnownTruthSuite, DeltaUTruthIsTheSupremumOfTheSampledRatios) {
  const ModelBundle model = SuiteModel(Suite().front());
  const double truth = DeltaUTruth(model);
  SamplingOptions so;
  so.seed = 77;
  so.num_threads = 1;
  const std::vector<double> ratios = SampleDeltaU(model, SuiteDomain(), 20000, so);
  const double sampled = *std::max_element(ratios.begin(), ratios.end());
  EXPECT_LE(sampled, truth * (1 + 1e-9));
  EXPECT_GE(sampled, 0.99 * truth);
}

// Each case's excess max_k (|noise_k| - w_k) stays below its stated truth, comes close to it on
// a large draw, and is positive on the stated fraction of the rows (binomial bounds at 1e-6).
TEST(KnownTruthSuite, EachCaseHasTheExcessItStates) {
  constexpr int kRows = 200000;
  for (const SuiteCase& c : Suite()) {
    SCOPED_TRACE(c.name);
    const Dataset v = SuiteDraw(c, kRows, 4242);
    const ModelBundle model = SuiteModel(c);
    double largest = -1.0;
    int positive = 0;
    for (int r = 0; r < kRows; ++r) {
      const Eigen::VectorXd x = v.x.row(r).transpose(), u = v.u.row(r).transpose();
      const Eigen::VectorXd error = (v.xdot.row(r).transpose() - model.dynamics->Evaluate(x, u));
      const double excess = (error.cwiseAbs() - c.w).maxCoeff();
      largest = std::max(largest, excess);
      positive += excess > 0;
    }
    if (std::isfinite(c.phi_true)) {
      EXPECT_LE(largest, c.phi_true + 1e-12);
      EXPECT_GE(largest, c.phi_true - 0.02 * c.b.maxCoeff());
    } else {
      EXPECT_GT(largest, 100 * c.b.maxCoeff());  // an unbounded excess reaches far
    }
    const double p = c.unsafe_mass;
    const double sd = std::sqrt(kRows * p * (1 - p));
    EXPECT_NEAR(positive, kRows * p, 5 * sd + 1) << "fraction " << double(positive) / kRows;
    if (!c.safe) {
      EXPECT_GE(p, 0.05);  // a fair demand: the unsafe part holds >= 5 % of the rows
    }
  }
}

// A reduced run of the characteristic with the shipped options: on no case does the certifier
// state a bound below its truth more often than a 1 - psi = 1 % rate allows, and the safe cases
// certify at the target rate of 90 % (binomial bounds at level 1e-3 over the draws).
TEST(OperatingCharacteristic, SafeModelsCertifyAndFalseCertificatesStayWithinTheirRate) {
  constexpr int kDraws = 20;
  const int allowed = evt::MaxAllowedMisses(kDraws, 0.99, 1e-3);
  const int required = kDraws - evt::MaxAllowedMisses(kDraws, 0.90, 1e-3);
  const std::vector<SuiteCase> suite = Suite();
  const double delta_u_truth = DeltaUTruth(SuiteModel(suite.front()));
  for (std::size_t i = 0; i < suite.size(); ++i) {
    const SuiteCase& c = suite[i];
    const ModelBundle model = SuiteModel(c);
    int false_certificates = 0, certified = 0;
    for (int d = 1; d <= kDraws; ++d) {
      CertifyOptions o;
      o.seed = 900000 + static_cast<std::uint64_t>(d);
      o.num_threads = 1;
      const CertifySummary s =
          Certify(model, SuiteDomain(), SuiteDraw(c, 2200, 70000 * (i + 1) + d), o);
      const DrawOutcome out = Judge(c, s, delta_u_truth);
      false_certificates += out.false_certificate;
      certified += out.certified;
    }
    EXPECT_LE(false_certificates, allowed) << c.name << ": certified " << certified;
    if (c.safe) {
      EXPECT_GE(certified, required) << c.name;
    }
  }
}

}  // namespace
}  // namespace safed::oc
