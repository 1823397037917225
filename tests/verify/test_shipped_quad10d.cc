// The shipped quad10d bundle (models/quad10d, models/README.md) against the truth it was
// learned from: with the known nominal model the only model error is the noise, so the true
// phi is sup over D of max_k (|noise_k| - w_k) = max_k sup_x (b_k(x) - w_k), negative exactly
// when the constant w covers the declared noise bound b(x) of datasets/systems.h on all of D_x;
// and its constant CCM must contract on D_x. Both are checked at fresh uniform points of D, so
// the certificate's phi <= 0 and C1bar < 0 are not the only evidence.
#include <gtest/gtest.h>

#include "common/rng.h"
#include "datasets/true_system.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "verify/ccm.h"

namespace safed {
namespace {

TEST(ShippedQuad10d, WCoversTheTrueNoiseBoundAndTheCcmContractsOnD) {
  const ModelBundle m = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/quad10d");
  ASSERT_EQ(m.system, "quad10d");
  ASSERT_EQ(m.disturbance->kind(), "constant");
  ASSERT_TRUE(m.metric->is_constant());
  const auto truth = MakeTrueSystem("quad10d");
  const TrustedDomain d{Region::FromJson(m.domain.at("x"), "x"), Region::FromJson(m.domain.at("u"), "u")};
  const Eigen::MatrixXd gp = AnnihilatorOfG(m.dynamics->G(Eigen::VectorXd::Zero(10)));
  Rng rng(2026);
  double worst_margin = -1e9, worst_c1 = -1e9, worst_nominal = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::VectorXd x = d.x.Sample(rng), u = d.u.Sample(rng);
    ASSERT_TRUE(d.Contains(x, u));
    const Eigen::VectorXd w = m.disturbance->Evaluate(x, u);
    worst_margin = std::max(worst_margin, (truth->NoiseBound(x) - w).maxCoeff());
    worst_nominal = std::max(worst_nominal,
                             (m.dynamics->Evaluate(x, u) - truth->Nominal(x, u)).cwiseAbs().maxCoeff());
    worst_c1 = std::max(worst_c1, MaxEigenvalueC1(*m.dynamics, *m.metric, m.lambda, x, gp));
  }
  EXPECT_LT(worst_margin, 0.0) << "w falls short of the noise bound somewhere in D";
  EXPECT_LT(worst_nominal, 1e-12);
  EXPECT_LT(worst_c1, 0.0);
}

}  // namespace
}  // namespace safed
