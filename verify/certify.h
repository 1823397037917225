// The certification pipeline (docs/method.md items 3-5): from a model bundle,
// its trusted domain D and true-system validation data, bound the five constants that size
// the tracking tube, each by EVT at confidence psi from its own independent samples
// (verify/samples.h), and decide.
//
//   constant        sense   samples                         exact when
//   phi             upper   validation rows in D            never (needs data)
//   C1bar           upper   lambda_max(C1(x)), x ~ D_x      linear dynamics + constant metric
//   delta_u         upper   ||u_fb|| / ||x - x*||           never
//   L_Thetaw        upper   local Lipschitz constants (or   constant w + constant or
//                           slopes) of the disturbance       rotation-invariant metric (0)
//                           term b (controller/tube.h)
//   lambda_min_M    lower   lambda_min(M(x)), x ~ D_x       constant metric
//
// Each EVT constant: samples -> batch maxima (minima for lambda_min_M) -> GEV fit (Ceres) ->
// psi-confidence end-point bound (verify/evt/endpoint_bound.h) -> goodness of fit, whose
// gating p-value (parametric bootstrap) must be >= gof_min_pvalue where the gate applies
// (GofGate). A constant is certified only when its bound is finite and its fit is not
// rejected; C1bar must also be < 0. Exact
// constants have confidence 1. Joint confidence: the product of the five (independent sample
// streams). phi may come out negative (w already covers the error): the certified value is
// max(bound, 0), which only enlarges the tube.
//
// Also reported, not certified: the orthogonality residual (must be round-off), and the
// Lipschitz baseline of the paper's comparison (EVT on pairwise slopes of the model error over
// the validation data; its fitted shape xi and whether it yields a finite constant).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "controller/tube.h"
#include "datasets/dataset.h"
#include "domain/domain.h"
#include "models/bundle.h"
#include "verify/samples.h"

namespace safed {

struct SamplePlanOptions {
  std::int64_t num_batches = 100;  // N_s
  std::int64_t batch_size = 100;   // N_b
};

// Which GEV fits the goodness-of-fit gate can refuse (docs/operating_characteristic.md).
//   kInteriorFits (default): fits with xi > -1. A fit on the face xi = -1 means the maxima end
//     at least as steeply as the uniform, which no GEV of the fitted range represents (shape
//     -2 and steeper), so the KS test rejects it for a misfit in the safe direction: the
//     order-statistic bound floors its tail index at 1, which only enlarges the bound for a
//     steeper end (verify/evt/endpoint_bound.h). Those fits are not gated.
//   kAllFits: every fit (the behaviour before kInteriorFits; refuses most steep ends).
//   kNone: no goodness-of-fit gate (for the operating characteristic only).
enum class GofGate { kInteriorFits, kAllFits, kNone };
const char* GofGateName(GofGate gate);  // "interior", "all", "none"
// Throws InputError naming `where` for another name.
GofGate ParseGofGate(const std::string& name, const std::string& where);

struct CertifyOptions {
  double confidence = 0.99;  // psi, per constant
  std::uint64_t seed = 1;
  int num_threads = 2;
  std::int64_t phi_num_batches = 50;  // N_s for phi; N_b = floor(rows in D / N_s)
  // The sampled constants are properties of the models alone, so samples are cheap and many
  // batches tighten the profile interval of xi (about +-2.6 / sqrt(num_batches) at 0.995):
  // with 100 batches a shape of -0.2 cannot be told from 0.
  SamplePlanOptions c1{1000, 100};
  SamplePlanOptions delta_u{200, 100};
  SamplePlanOptions l_theta_w{1000, 100};
  SamplePlanOptions lambda_min_m{1000, 100};
  std::int64_t lipschitz_pairs = 20000;  // batches of 100
  double pair_radius = 0.05;             // L_Thetaw's pairs
  double delta_u_radius = 0.05;          // delta_u's pairs: |x - x*|_inf <= delta_u_radius
  double gof_min_pvalue = 0.05;
  GofGate gof_gate = GofGate::kInteriorFits;
  int gof_bootstrap = 199;
  double orthogonality_tolerance = 1e-9;
  std::int64_t orthogonality_samples = 1000;
  GeodesicOptions geodesic;
  bool IsValid(std::string* error) const;
};

enum class CertifyStatus { kCertified, kRejected };
const char* CertifyStatusName(CertifyStatus status);

struct ConstantEstimate {
  std::string name;   // phi, C1bar, delta_u, L_Thetaw, lambda_min_M
  bool upper = true;  // sense
  bool certified = false;
  std::string reason;  // why not certified (empty when certified)
  double value = 0.0;  // the certified value (bound), +-infinity when none
  double confidence = 1.0;
  std::string method;  // "exact" or the EVT bound method
  std::int64_t num_samples = 0, num_batches = 0, batch_size = 0;
  std::string sampler;
  bool has_gev = false;
  double mu = 0, sigma = 0, xi = 0;
  double sample_extreme = 0.0;  // largest (smallest) sample
  double ks_pvalue = 1.0;       // plain, exact
  double gof_pvalue = 1.0;      // gating
  bool gof_gated = false;       // whether the gate applies to this fit (GofGate: a fit on
                                // xi = -1 under kInteriorFits, or any under kNone, is not)
  std::uint64_t seed = 0;
  std::vector<double> maxima;  // the batch extremes fitted (for reports)
};

struct LipschitzBaseline {
  double xi = 0.0;
  bool finite = false;
  double bound = 0.0;  // +infinity unless finite
  std::string reason;
};

struct CertifySummary {
  CertifyStatus status = CertifyStatus::kRejected;
  std::vector<std::string> reasons;         // one per failed check
  std::vector<ConstantEstimate> constants;  // phi, C1bar, delta_u, L_Thetaw, lambda_min_M
  double joint_confidence = 0.0;
  double delta_u_radius = 0.0;  // delta_u holds for |x - x*|_inf <= this (its pairs' radius)
  std::string controller;       // ControllerKindName of the bundle's controller
  // The bounded-gain controller's exact tube projections per unit eta, or the flat-gain
  // controller's box tube (null for min-norm).
  std::optional<TubeProjections> projections;
  double orthogonality_residual = 0.0;
  std::int64_t validation_rows = 0, validation_rows_in_domain = 0;
  LipschitzBaseline lipschitz;
  std::string BriefReport() const;
  const ConstantEstimate& constant(const std::string& name) const;
};

// FormatDouble that also writes "inf", "-inf", "nan".
std::string FormatDoubleOrInf(double v);

// The summary as JSON for results files and reports. Each EVT constant carries its fit
// diagnostics computed with the fitted GEV (verify/evt/gev.h): sorted maxima, plotting
// positions i/(m+1), the model CDF at the maxima (probability plot), the model quantiles at the
// plotting positions (quantile plot), and the density on a grid (histogram overlay), all in the
// fitted units (negated for a lower bound).
nlohmann::json CertifySummaryToJson(const CertifySummary& summary);

// Builds D from the bundle's "domain" entry; throws InputError when it has none.
TrustedDomain DomainOfBundle(const ModelBundle& model);

CertifySummary Certify(const ModelBundle& model, const TrustedDomain& domain,
                       const Dataset& validation, const CertifyOptions& options);

}  // namespace safed
