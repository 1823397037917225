// Models whose constants are known, for the operating characteristic of `safed certify`
// (docs/operating_characteristic.md): how often a safe model certifies and how often a
// certificate states a bound that does not hold. Shared by tests/verify (a reduced run in CI)
// and bench/certify_oc (the full table).
//
// Every case is the double integrator x1' = x2, x2' = u on D = [-1, 1]^2 x [-1, 1] with the
// constant CCM W = [[1, -1.5], [-1.5, 4]] at lambda = 1 and the min-norm controller: C1bar,
// L_Thetaw and lambda_min(M) are exact, phi and delta_u are EVT. The cases differ in the true
// noise and in the model's constant disturbance bound w:
//
//   safe        noise uniform on [-b, b], w = b: the excess |noise| - w ends at 0 (phi = 0)
//   safe_slack  the same with w = 1.1 b: the excess ends at -0.1 b_1 (certified phi is 0)
//   w_short     noise 1.25 times wider where x1 > 0.6 (20 % of the rows), so the excess is
//               > 0 on 7.2 % of the rows: phi = 0.25 b_2
//   tail_mix    w = 0.7 b; each noise component is drawn from [-b, b] with probability 0.1,
//               else from [-0.7 b, 0.7 b]: the excess ends at 0.3 b_2 and is > 0 on 5.9 % of
//               the rows
//               (a mixture whose maxima the GEV misfits near the end point: the KS gate's case)
//   cauchy      noise Cauchy with scale 0.003 (unbounded; 26 % of the rows exceed w = b):
//               phi is infinite, so every certificate is false
//
// delta_u's truth is the same for every case (the models share f, g, W): for a linear system
// with a constant metric the feedback per unit distance depends only on the direction of
// x - x*, and DeltaUTruth maximises it over directions by a dense grid and golden-section
// refinement. A certificate is false when a stated upper bound is below its truth.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "common/rng.h"
#include "datasets/dataset.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "tests/verify/verify_test_util.h"
#include "verify/certify.h"

namespace safed::oc {

enum class NoiseLaw { kUniform, kWiderOnRegion, kTailMixture, kCauchy };

struct SuiteCase {
  std::string name;
  std::string what;  // what makes it safe or unsafe, in words
  bool safe = true;  // every constant has a finite truth that the model's w covers
  NoiseLaw law = NoiseLaw::kUniform;
  Eigen::Vector2d b{0.01, 0.02};  // the noise's half-widths (the bulk's for kTailMixture / 0.7)
  Eigen::Vector2d w{0.01, 0.02};  // the model's constant disturbance bound
  double phi_true = 0.0;          // sup of max_k (|noise_k| - w_k); +inf when unbounded
  double unsafe_mass = 0.0;       // fraction of the rows whose excess is > 0
};

inline std::vector<SuiteCase> Suite() {
  const Eigen::Vector2d b(0.01, 0.02);
  const double inf = std::numeric_limits<double>::infinity();
  return {
      {"safe", "w = b, uniform noise", true, NoiseLaw::kUniform, b, b, 0.0, 0.0},
      {"safe_slack", "w = 1.1 b, uniform noise", true, NoiseLaw::kUniform, b, 1.1 * b, -0.001, 0.0},
      {"w_short", "noise 1.25 b where x1 > 0.6, w = b", false, NoiseLaw::kWiderOnRegion, b, b,
       0.25 * b(1), 0.2 * (1 - 0.8 * 0.8)},
      {"tail_mix", "10 % of the noise on [-b, b], the rest on 0.7 b; w = 0.7 b", false,
       NoiseLaw::kTailMixture, b, 0.7 * b, 0.3 * b(1), 1 - (1 - 0.1 * 0.3) * (1 - 0.1 * 0.3)},
      {"cauchy", "Cauchy noise (scale 0.003), w = b", false, NoiseLaw::kCauchy, b, b, inf,
       1 - 2 / M_PI * std::atan(0.01 / 0.003) * 2 / M_PI * std::atan(0.02 / 0.003)},
  };
}

inline TrustedDomain SuiteDomain() {
  return {Region::MakeBox(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1)),
          Region::MakeBox(Eigen::VectorXd::Constant(1, -1), Eigen::VectorXd::Constant(1, 1))};
}

inline ModelBundle SuiteModel(const SuiteCase& c) {
  ModelBundle m = testing::DoubleIntegratorBundle();  // f, g, W and lambda of every case
  m.dir = "known-truth suite";
  m.disturbance = std::make_unique<ConstantDisturbanceBound>(c.w, 1);
  return m;
}

inline double SuiteNoise(const SuiteCase& c, double x1, int k, Rng& rng) {
  switch (c.law) {
    case NoiseLaw::kUniform:
      return rng.Uniform(-c.b(k), c.b(k));
    case NoiseLaw::kWiderOnRegion: {
      const double half = x1 > 0.6 ? 1.25 * c.b(k) : c.b(k);
      return rng.Uniform(-half, half);
    }
    case NoiseLaw::kTailMixture: {
      const double half = rng.Uniform01() < 0.1 ? c.b(k) : 0.7 * c.b(k);
      return rng.Uniform(-half, half);
    }
    case NoiseLaw::kCauchy:
      return 0.003 * std::tan(M_PI * (rng.Uniform01() - 0.5));
  }
  return 0.0;
}

// A fresh validation draw: x uniform on D_x, u on D_u, xdot = A x + B u + noise.
inline Dataset SuiteDraw(const SuiteCase& c, int rows, std::uint64_t seed) {
  Dataset v;
  v.source = c.name + "-draw-" + std::to_string(seed);
  v.x.resize(rows, 2);
  v.u.resize(rows, 1);
  v.xdot.resize(rows, 2);
  Rng rng(seed);
  for (int r = 0; r < rows; ++r) {
    const double x1 = rng.Uniform(-1, 1), x2 = rng.Uniform(-1, 1), u = rng.Uniform(-1, 1);
    v.x.row(r) << x1, x2;
    v.u(r, 0) = u;
    const double n1 = SuiteNoise(c, x1, 0, rng), n2 = SuiteNoise(c, x1, 1, rng);
    v.xdot.row(r) << x2 + n1, u + n2;
  }
  return v;
}

// sup over directions d of max(0, d' M (A + lambda I) d) / |B' M d|: the min-norm feedback per
// unit distance of a linear model with a constant metric (docs/method.md item 6).
inline double DeltaUTruth(const ModelBundle& m) {
  const auto& lin = dynamic_cast<const LinearDynamics&>(*m.dynamics);
  const Eigen::Matrix2d metric = m.metric->W(Eigen::Vector2d::Zero()).inverse();
  const Eigen::Matrix2d a = metric * (lin.a() + m.lambda * Eigen::Matrix2d::Identity());
  const Eigen::Vector2d bm = metric * lin.b();  // M symmetric: B^T M d = (M B)^T d
  auto ratio = [&](double t) {
    const Eigen::Vector2d d(std::cos(t), std::sin(t));
    const double num = std::max(0.0, d.dot(a * d)), den = std::fabs(bm.dot(d));
    return num == 0.0 ? 0.0 : num / den;
  };
  const int grid = 1 << 20;
  double best_t = 0.0, best = 0.0;
  for (int i = 0; i < grid; ++i) {
    const double t = M_PI * i / grid;  // d and -d give the same ratio
    if (ratio(t) > best) best = ratio(t), best_t = t;
  }
  double lo = best_t - M_PI / grid, hi = best_t + M_PI / grid;  // golden section around it
  constexpr double kGolden = 0.618033988749895;
  for (int i = 0; i < 100; ++i) {
    const double m1 = hi - kGolden * (hi - lo), m2 = lo + kGolden * (hi - lo);
    if (ratio(m1) < ratio(m2)) {
      lo = m1;
    } else {
      hi = m2;
    }
  }
  return std::max(best, ratio(0.5 * (lo + hi)));
}

struct DrawOutcome {
  bool certified = false;
  bool false_certificate = false;  // certified with a stated bound below its truth
  std::string refused_by;          // the first constant not certified ("" when certified)
  std::string reason;              // its reason, with its fitted shape xi
};

inline DrawOutcome Judge(const SuiteCase& c, const CertifySummary& s, double delta_u_truth) {
  DrawOutcome o;
  o.certified = s.status == CertifyStatus::kCertified;
  for (const ConstantEstimate& k : s.constants) {
    if (!k.certified && o.refused_by.empty()) {
      o.refused_by = k.name;
      o.reason = k.reason + " (xi " + std::to_string(k.xi) + ")";
    }
  }
  if (o.certified) {
    o.false_certificate =
        s.constant("phi").value < c.phi_true || s.constant("delta_u").value < delta_u_truth;
  }
  return o;
}

}  // namespace safed::oc
