#include "verify/certify.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/confidence.h"
#include "common/error.h"
#include "common/file_io.h"
#include "controller/flat_tube.h"
#include "controller/tube_shape.h"
#include "verify/ccm.h"
#include "verify/evt/endpoint_bound.h"
#include "verify/evt/gev.h"
#include "verify/evt/gof.h"

namespace safed {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// EVT upper bound of the maximum of `samples` with batches of `batch_size`.
ConstantEstimate EvtUpper(const std::string& name, const std::vector<double>& samples,
                          std::int64_t batch_size, const std::string& sampler, std::uint64_t seed,
                          const CertifyOptions& o) {
  ConstantEstimate c;
  c.name = name;
  c.value = kInf;
  c.confidence = o.confidence;
  c.method = evt::ToString(evt::BoundMethod::kOrderStatistic);
  c.num_samples = static_cast<std::int64_t>(samples.size());
  c.batch_size = batch_size;
  c.sampler = sampler;
  c.seed = seed;
  for (double v : samples) {
    if (!std::isfinite(v)) {
      c.reason = "a sample is not finite (" + FormatDoubleOrInf(v) + ")";
      return c;
    }
  }
  try {
    const evt::BatchMaxima bm =
        evt::ComputeBatchMaxima(samples, static_cast<std::size_t>(batch_size));
    c.maxima = bm.maxima;
    c.num_batches = static_cast<std::int64_t>(bm.maxima.size());
    c.sample_extreme = *std::max_element(samples.begin(), samples.end());
    const evt::GevFitSummary fit = evt::FitGev(bm.maxima);
    c.has_gev = true;
    c.mu = fit.params.mu;
    c.sigma = fit.params.sigma;
    c.xi = fit.params.xi;
    if (fit.status == evt::FitStatus::kFailed) {
      c.reason = "GEV fit failed: " + fit.reason;
      return c;
    }
    evt::BoundOptions bo;
    bo.confidence = o.confidence;
    const evt::BoundSummary bound = evt::UpperBoundOfMaximum(bm.maxima, fit, bo);
    evt::GofOptions go;
    go.num_bootstrap = o.gof_bootstrap;
    go.seed = seed;
    const evt::GofSummary gof = evt::GevGoodnessOfFit(bm.maxima, fit, go);
    c.ks_pvalue = gof.plain.pvalue;
    c.gof_pvalue = gof.gating_pvalue;
    c.gof_gated = o.gof_gate == GofGate::kAllFits || (o.gof_gate == GofGate::kInteriorFits &&
                                                      fit.status == evt::FitStatus::kConverged);
    if (bound.status != evt::BoundStatus::kBounded) {
      c.reason = "no finite bound (xi = " + FormatDouble(fit.params.xi) + "): " + bound.reason;
      return c;
    }
    if (c.gof_gated && gof.gating_pvalue < o.gof_min_pvalue) {
      c.reason =
          "GEV goodness of fit rejected (bootstrap KS p = " + FormatDouble(gof.gating_pvalue) +
          " < " + FormatDouble(o.gof_min_pvalue) + ")";
      c.value = bound.upper_bound;
      return c;
    }
    // Never below an observed value: batch maxima drop the remainder of samples that do not
    // fill a batch, and the bound only has to exceed the largest batch maximum.
    c.value = std::max(bound.upper_bound, c.sample_extreme);
    c.certified = true;
  } catch (const InputError& e) {
    c.reason = e.problem();
  }
  return c;
}

ConstantEstimate EvtLower(const std::string& name, const std::vector<double>& samples,
                          std::int64_t batch_size, const std::string& sampler, std::uint64_t seed,
                          const CertifyOptions& o) {
  std::vector<double> negated(samples.size());
  std::transform(samples.begin(), samples.end(), negated.begin(), [](double v) { return -v; });
  ConstantEstimate c = EvtUpper(name, negated, batch_size, sampler + " (fitted to -x)", seed, o);
  c.upper = false;
  c.value = -c.value;
  c.sample_extreme = -c.sample_extreme;
  return c;
}

ConstantEstimate Exact(const std::string& name, bool upper, double value, const std::string& how) {
  ConstantEstimate c;
  c.name = name;
  c.upper = upper;
  c.value = value;
  c.certified = std::isfinite(value);
  c.confidence = 1.0;
  c.method = "exact";
  c.sampler = how;
  c.sample_extreme = value;
  return c;
}

std::uint64_t Stream(std::uint64_t seed, ConstantStream s) {
  return StreamSeed(seed, static_cast<std::uint64_t>(s), 0xC0FFEE);
}

}  // namespace

bool CertifyOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(confidence > 0 && confidence < 1)) {
    return fail("confidence must be in (0, 1), got " + std::to_string(confidence));
  }
  if (num_threads < 1) return fail("num_threads must be >= 1");
  if (num_threads > 256) return fail("num_threads must be <= 256");
  for (const SamplePlanOptions* p : {&c1, &delta_u, &l_theta_w, &lambda_min_m}) {
    if (p->num_batches < 10 || p->batch_size < 1) {
      return fail("sample plans need >= 10 batches of >= 1 sample");
    }
    if (p->num_batches > 1000000 || p->batch_size > 1000000 ||
        p->num_batches * p->batch_size > 100000000) {
      return fail("sample plans are limited to 10^6 batches, 10^6 per batch, 10^8 samples");
    }
  }
  if (phi_num_batches < 10) return fail("phi needs >= 10 batches");
  if (lipschitz_pairs < 1000) return fail("lipschitz_pairs must be >= 1000");
  if (!(pair_radius > 0)) return fail("pair_radius must be > 0");
  if (!(std::isfinite(delta_u_radius) && delta_u_radius > 0)) {
    return fail("delta_u_radius must be finite and > 0, got " + FormatDoubleOrInf(delta_u_radius));
  }
  if (!(gof_min_pvalue >= 0 && gof_min_pvalue < 1)) return fail("gof_min_pvalue must be in [0, 1)");
  return geodesic.IsValid(error);
}

const char* GofGateName(GofGate gate) {
  switch (gate) {
    case GofGate::kInteriorFits:
      return "interior";
    case GofGate::kAllFits:
      return "all";
    case GofGate::kNone:
      return "none";
  }
  return "?";
}

GofGate ParseGofGate(const std::string& name, const std::string& where) {
  for (GofGate g : {GofGate::kInteriorFits, GofGate::kAllFits, GofGate::kNone}) {
    if (name == GofGateName(g)) return g;
  }
  throw InputError("unknown goodness-of-fit gate '" + name + "' (known: interior, all, none)",
                   where);
}

const char* CertifyStatusName(CertifyStatus status) {
  return status == CertifyStatus::kCertified ? "certified" : "rejected";
}

const ConstantEstimate& CertifySummary::constant(const std::string& name) const {
  for (const auto& c : constants) {
    if (c.name == name) return c;
  }
  SAFED_CHECK(false, "unknown constant " + name);
}

std::string CertifySummary::BriefReport() const {
  std::ostringstream s;
  s << CertifyStatusName(status) << " (joint confidence " << joint_confidence << ")\n";
  for (const auto& c : constants) {
    s << "  " << c.name << (c.upper ? " <= " : " >= ") << c.value << "  [" << c.method << ", psi "
      << c.confidence;
    if (c.method != "exact") {
      s << ", " << c.num_batches << " x " << c.batch_size << ", xi " << c.xi << ", gof p "
        << c.gof_pvalue << (c.gof_gated ? "" : " (not gated)");
    }
    s << "]" << (c.certified ? "" : "  NOT CERTIFIED: " + c.reason) << "\n";
  }
  s << "  delta_u holds for |x - x*|_inf <= " << delta_u_radius << "\n";
  s << "  orthogonality residual " << orthogonality_residual << "\n";
  s << "  Lipschitz baseline: xi " << lipschitz.xi
    << (lipschitz.finite ? ", finite" : ", unbounded") << "\n";
  for (const auto& r : reasons) s << "  reason: " << r << "\n";
  return s.str();
}

std::string FormatDoubleOrInf(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return FormatDouble(v);
}

namespace {

nlohmann::json Finite(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json Diagnostics(const ConstantEstimate& c) {
  nlohmann::json d;
  std::vector<double> y = c.maxima;
  std::sort(y.begin(), y.end());
  const evt::GevParams p{c.mu, c.sigma, c.xi};
  const double m = static_cast<double>(y.size());
  std::vector<double> pp, cdf, q;
  for (std::size_t i = 0; i < y.size(); ++i) {
    pp.push_back((i + 1) / (m + 1));
    cdf.push_back(evt::GevCdf(p, y[i]));
    q.push_back(evt::GevQuantile(p, pp.back()));
  }
  std::vector<double> grid, density;
  const double lo = y.front(), hi = y.back(), pad = 0.05 * (hi - lo + 1e-300);
  for (int k = 0; k <= 100; ++k) {
    const double z = lo - pad + (hi - lo + 2 * pad) * k / 100.0;
    grid.push_back(z);
    density.push_back(std::exp(evt::GevLogPdf(p, z)));
  }
  d["maxima_sorted"] = y;
  d["plotting_positions"] = pp;
  d["model_cdf"] = cdf;
  d["model_quantiles"] = q;
  d["density_grid"] = grid;
  d["density"] = density;
  return d;
}

}  // namespace

nlohmann::json CertifySummaryToJson(const CertifySummary& s) {
  nlohmann::json j;
  j["status"] = CertifyStatusName(s.status);
  j["reasons"] = s.reasons;
  j["joint_confidence"] = s.joint_confidence;
  j["delta_u_radius"] = s.delta_u_radius;
  j["orthogonality_residual"] = s.orthogonality_residual;
  j["controller"] = s.controller;
  if (s.projections) {
    const TubeProjections& p = *s.projections;
    j["tube_projections"] = {
        {"state", std::vector<double>(p.state.data(), p.state.data() + p.state.size())},
        {"position", p.position},
        {"input", std::vector<double>(p.input.data(), p.input.data() + p.input.size())},
        {"feedback_norm", p.feedback_norm},
        {"method",
         s.controller == "flat_gain"
             ? "exact box of the impulse response (docs/tracking.md, \"The per-axis tube\")"
             : "exact (docs/tracking.md, \"Tube projections\")"}};
  }
  j["validation_rows"] = s.validation_rows;
  j["validation_rows_in_domain"] = s.validation_rows_in_domain;
  j["lipschitz_baseline"] = {{"xi", s.lipschitz.xi},
                             {"finite", s.lipschitz.finite},
                             {"bound", Finite(s.lipschitz.bound)},
                             {"reason", s.lipschitz.reason}};
  nlohmann::json cs = nlohmann::json::object();
  for (const auto& c : s.constants) {
    nlohmann::json e = {{"value", Finite(c.value)},   {"sense", c.upper ? "upper" : "lower"},
                        {"certified", c.certified},   {"reason", c.reason},
                        {"confidence", c.confidence}, {"method", c.method},
                        {"sampler", c.sampler},       {"sample_extreme", Finite(c.sample_extreme)}};
    if (c.method != "exact") {
      e["plan"] = {{"num_samples", c.num_samples},
                   {"num_batches", c.num_batches},
                   {"batch_size", c.batch_size}};
      e["seed"] = std::to_string(c.seed);
    }
    if (c.has_gev) {
      e["gev"] = {{"mu", c.mu}, {"sigma", c.sigma}, {"xi", c.xi}};
      e["ks_pvalue"] = c.ks_pvalue;
      e["gof_pvalue"] = c.gof_pvalue;
      e["gof_gated"] = c.gof_gated;
      if (c.maxima.size() >= 2) e["diagnostics"] = Diagnostics(c);
    }
    cs[c.name] = e;
  }
  j["constants"] = cs;
  return j;
}

TrustedDomain DomainOfBundle(const ModelBundle& model) {
  if (model.domain.is_null()) {
    throw InputError("the bundle names no trusted domain ('domain' in model.json)",
                     model.dir + "/model.json");
  }
  const std::string where = model.dir + "/model.json: domain";
  return {Region::FromJson(model.domain["x"], where + ".x"),
          Region::FromJson(model.domain["u"], where + ".u")};
}

namespace {

// delta_u and L_Thetaw of the bounded-gain controller, both exact: ||u_fb|| <= feedback_norm
// d(x*, x) <= feedback_norm sqrt(lambda_max(M)) ||x - x*|| (the controller's curve is never
// longer than the straight line), and the disturbance term is bounded over the tube's set
// (disturbanceRoute "interval"), so no Lipschitz constant enters the tube (0, not used).
void AppendExactGainConstants(const ModelBundle& model, const TubeProjections& p,
                              CertifySummary* s) {
  const double lmax_m = model.metric->MEigenvalues(Eigen::VectorXd::Zero(model.nx)).maxCoeff();
  s->constants.push_back(Exact("delta_u", true, p.feedback_norm * std::sqrt(lmax_m),
                               "sup ||K W^1/2|| sqrt(lambda_max(M)) of the linear gain"));
  s->constants.push_back(Exact("L_Thetaw", true, 0.0,
                               "not used: the disturbance term is bounded over the tube's set "
                               "(interval bound propagation of w)"));
}

// Every pair of D_x lies within this sup-norm distance (the box's largest width, or a ball
// union's bounding box): the linear gain's delta_u holds at every distance.
double DomainDiameterBound(const TrustedDomain& d) {
  if (d.x.is_box()) return (d.x.upper() - d.x.lower()).maxCoeff();
  const Eigen::MatrixXd& c = d.x.centers();
  return (c.colwise().maxCoeff() - c.colwise().minCoeff()).maxCoeff() + 2.0 * d.x.radius();
}

}  // namespace

namespace {

// Refuses a certified upper bound that a deterministic evaluation contradicts: C1 at a vertex
// of D_x above the EVT bound proves the bound false (a maximum on the boundary of the box,
// which block maxima of uniform samples can miss). Only ever turns a certificate into a
// refusal.
void RefuseBelowAVertex(const std::vector<double>& vertex_values, ConstantEstimate* c) {
  if (!c->certified) return;
  double largest = -kInf;
  for (double v : vertex_values) largest = std::isnan(v) || v > largest ? v : largest;
  if (std::isnan(largest)) {
    c->certified = false;
    c->reason = "C1 at a vertex of D_x is not a number (the condition cannot be evaluated there)";
  } else if (largest > c->value) {
    c->certified = false;
    c->reason = "C1 at a vertex of D_x is " + FormatDoubleOrInf(largest) +
                ", above the EVT bound " + FormatDouble(c->value) +
                " (a maximum on the boundary the samples missed)";
  }
}

// Appends C1bar: exact for linear dynamics with a constant metric, sampled otherwise.
void AppendC1bar(const ModelBundle& model, const TrustedDomain& domain, const CertifyOptions& o,
                 const SamplingOptions& so, const LinearFeedbackGain* gain, bool linear,
                 bool constant_metric, CertifySummary* s) {
  if (linear && constant_metric) {
    s->constants.push_back(
        Exact("C1bar", true, C1Probe(model)(Eigen::VectorXd::Zero(model.nx)),
              gain ? "one matrix inequality (linear dynamics, constant metric, closed loop)"
                   : "one matrix inequality (linear dynamics, constant metric)"));
  } else {
    SamplingOptions c1o = so;
    c1o.seed = Stream(o.seed, ConstantStream::kC1);
    ConstantEstimate c = EvtUpper(
        "C1bar", SampleC1(model, domain, o.c1.num_batches * o.c1.batch_size, c1o), o.c1.batch_size,
        gain ? "uniform on D_x, closed-loop condition" : "uniform on D_x", c1o.seed, o);
    RefuseBelowAVertex(C1AtVertices(model, domain), &c);
    s->constants.push_back(c);
  }
}

// Appends the min-norm controller's delta_u, sampled on the geodesic.
void AppendSampledDeltaU(const ModelBundle& model, const TrustedDomain& domain,
                         const CertifyOptions& o, const SamplingOptions& so, bool constant_metric,
                         CertifySummary* s) {
  SamplingOptions du = so;
  du.seed = Stream(o.seed, ConstantStream::kDeltaU);
  s->constants.push_back(EvtUpper(
      "delta_u", SampleDeltaU(model, domain, o.delta_u.num_batches * o.delta_u.batch_size, du),
      o.delta_u.batch_size,
      "x*, u* on D, x within delta_u_radius = " + FormatDouble(o.delta_u_radius) +
          " of x*; feedback on the geodesic of " +
          (constant_metric ? std::string("a constant metric (the straight line)")
                           : std::string(GeodesicMethodName(o.geodesic.method)) + ", degree " +
                                 std::to_string(o.geodesic.degree) + ", " +
                                 std::to_string(o.geodesic.num_nodes) +
                                 " nodes, <= " + std::to_string(o.geodesic.max_iterations) +
                                 " iterations, tolerance " + FormatDouble(o.geodesic.tolerance)),
      du.seed, o));
}

// Appends the min-norm controller's L_Thetaw, sampled with the certified phi.
void AppendSampledLThetaW(const ModelBundle& model, const TrustedDomain& domain,
                          const CertifyOptions& o, const SamplingOptions& so, CertifySummary* s) {
  // b(x, u) = sup over |d| <= w + phi of ||Theta d|| with the certified phi (0 when phi is
  // not certified: the certificate is refused then, and L_Thetaw is still reported).
  SamplingOptions lo = so;
  lo.seed = Stream(o.seed, ConstantStream::kLThetaW);
  const ConstantEstimate& phi_c = s->constants.front();
  SAFED_CHECK(phi_c.name == "phi", "phi is estimated first");
  lo.phi = phi_c.certified && std::isfinite(phi_c.value) ? phi_c.value : 0.0;
  const std::string term =
      "the tube's disturbance term b = sup over |d| <= w + phi (phi = " +
      (phi_c.certified ? FormatDouble(lo.phi) : std::string("0: phi not certified")) +
      ") of ||Theta d||";
  s->constants.push_back(EvtUpper(
      "L_Thetaw",
      SampleLThetaW(model, domain, o.l_theta_w.num_batches * o.l_theta_w.batch_size, lo),
      o.l_theta_w.batch_size,
      LThetaWIsLocal(model)
          ? "local Lipschitz constant of " + term + " (exact gradient) at (x, u) uniform on D"
          : "slopes of " + term + " over pairs in D within pair_radius = " +
                FormatDouble(o.pair_radius) + ", local length sqrt(dx^T M(mid) dx)",
      lo.seed, o));
}

// Appends lambda_min_M: exact for a constant or rotation-invariant metric, sampled otherwise.
void AppendLambdaMinM(const ModelBundle& model, const TrustedDomain& domain,
                      const CertifyOptions& o, const SamplingOptions& so, bool constant_metric,
                      CertifySummary* s) {
  if (constant_metric || model.metric->planar_frame().has_value()) {
    // A rotation-invariant metric M(x) = T(theta) P^-1 T(theta)^T has the eigenvalues of P^-1
    // at every x (models/planar_metric.h).
    s->constants.push_back(Exact(
        "lambda_min_M", false, model.metric->MEigenvalues(Eigen::VectorXd::Zero(model.nx))[0],
        constant_metric ? "constant metric" : "rotation-invariant metric (eigenvalues of P^-1)"));
  } else {
    SamplingOptions mo = so;
    mo.seed = Stream(o.seed, ConstantStream::kLambdaMinM);
    s->constants.push_back(EvtLower(
        "lambda_min_M",
        SampleLambdaMinM(model, domain, o.lambda_min_m.num_batches * o.lambda_min_m.batch_size, mo),
        o.lambda_min_m.batch_size, "uniform on D_x", mo.seed, o));
  }
}

// C1bar, delta_u, L_Thetaw and lambda_min_M of the min-norm and the bounded-gain controllers
// (after phi, which the L_Thetaw route reads).
void AppendCcmConstants(const ModelBundle& model, const TrustedDomain& domain,
                        const CertifyOptions& o, const SamplingOptions& so, CertifySummary* s) {
  const bool linear = model.dynamics->as_linear() != nullptr;
  const bool constant_metric = model.metric->is_constant();
  const bool constant_w = model.disturbance->is_constant();
  const LinearFeedbackGain* gain = model.gain.get();
  // C1bar.
  AppendC1bar(model, domain, o, so, gain, linear, constant_metric, s);
  if (gain) {
    // The bounded-gain controller's exact constants (docs/tracking.md, "Tube projections").
    s->projections = ExactTubeProjections(*model.metric, *gain, model.position_indices);
    AppendExactGainConstants(model, *s->projections, s);
  } else {
    AppendSampledDeltaU(model, domain, o, so, constant_metric, s);
  }
  if (gain) {
    // delta_u and L_Thetaw are in already (AppendExactGainConstants).
  } else if (constant_w && (constant_metric || model.metric->planar_frame().has_value())) {
    s->constants.push_back(Exact(
        "L_Thetaw", true, 0.0,
        constant_metric ? "the disturbance term is constant (constant metric and w)"
                        : "the disturbance term is constant (constant w; the rotation-invariant "
                          "metric's enclosure does not turn with theta)"));
  } else {
    AppendSampledLThetaW(model, domain, o, so, s);
  }
  AppendLambdaMinM(model, domain, o, so, constant_metric, s);
}

CoordinateBox BoxOf(const Region& r) { return {r.bounding_lower(), r.bounding_upper()}; }

// The flat-gain controller's constants, all exact (docs/tracking.md, "The per-axis tube"):
// C1bar the one constant closed-loop matrix, delta_u and lambda_min_M closed-form bounds over
// D_x, L_Thetaw 0 (not used: the tube bounds w over D by its interval bound), and the box tube
// (T1) from the certified phi (none when phi is not certified: the model is refused then).
void AppendFlatGainConstants(const ModelBundle& model, const TrustedDomain& domain,
                             CertifySummary* s) {
  const FlatFeedbackGain& gain = *model.flat_gain;
  const CoordinateBox x_box = BoxOf(domain.x), u_box = BoxOf(domain.u);
  const double c1 = FlatContractionC1(gain, model.flat_metric->p(), model.lambda);
  s->constants.push_back(
      Exact("C1bar", true, c1,
            "one constant matrix: lambda_max(P^-1/2 (A_cl^T P + P A_cl) P^-1/2) + "
            "2 lambda in the flat coordinates"));
  const FlatOutputs& flat = gain.outputs();
  const Eigen::VectorXd u_abs_max = u_box.lower.cwiseAbs().cwiseMax(u_box.upper.cwiseAbs());
  const double s_min = flat.DzSigmaMin(x_box);
  s->constants.push_back(Exact("delta_u", true,
                               flat.FeedbackLipschitz(gain.k().operatorNorm(), u_abs_max, x_box),
                               "closed-form bound of the flat controller over D"));
  s->constants.push_back(Exact("L_Thetaw", true, 0.0,
                               "not used: the tube bounds w over D_x x D_u (interval bound of w)"));
  s->constants.push_back(Exact(
      "lambda_min_M", false,
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(model.flat_metric->p()).eigenvalues()[0] *
          s_min * s_min,
      "lambda_min(P) sigma_min(Dz)^2 over D_x"));
  const ConstantEstimate& phi = s->constants.front();
  SAFED_CHECK(phi.name == "phi", "phi is estimated first");
  if (!phi.certified || !(c1 < 0)) return;
  try {
    s->projections = FlatTubeBounds(gain, *model.flat_metric, model.lambda, *model.disturbance,
                                    phi.value, x_box, u_box, model.position_indices)
                         .projections;
  } catch (const InputError& e) {
    s->reasons.push_back("flat tube: " + e.problem());
  }
}

// The sampling options shared by the sampled constants and the checks.
SamplingOptions SamplingOptionsOf(const CertifyOptions& o) {
  SamplingOptions so;
  so.seed = o.seed;
  so.num_threads = o.num_threads;
  so.pair_radius = o.pair_radius;
  so.delta_u_radius = o.delta_u_radius;
  so.geodesic = o.geodesic;
  return so;
}

// Appends phi, bounded from the validation rows in D, to *s (and counts those rows).
void AppendPhi(const ModelBundle& model, const TrustedDomain& domain, const Dataset& validation,
               const CertifyOptions& o, CertifySummary* s) {
  const PhiSamples phi = SamplePhi(model, validation, domain);
  s->validation_rows_in_domain = static_cast<std::int64_t>(phi.values.size());
  const std::int64_t phi_batch = s->validation_rows_in_domain / o.phi_num_batches;
  if (phi_batch < 1) {
    ConstantEstimate c;
    c.name = "phi";
    c.value = kInf;
    c.confidence = o.confidence;
    c.method = evt::ToString(evt::BoundMethod::kOrderStatistic);
    c.reason = "too few validation rows inside D (" + std::to_string(phi.values.size()) + ") for " +
               std::to_string(o.phi_num_batches) + " batches";
    s->constants.push_back(c);
  } else {
    // Batches over a seeded permutation of the rows: rollout data in file order is correlated
    // within a trajectory, and batches must not be stretches of one trajectory.
    std::vector<double> shuffled = phi.values;
    Rng shuffle(StreamSeed(o.seed, /*stream=*/7, 0));
    for (std::size_t i = shuffled.size(); i > 1; --i) {
      std::swap(shuffled[i - 1], shuffled[shuffle.UniformIndex(i)]);
    }
    ConstantEstimate c =
        EvtUpper("phi", shuffled, phi_batch, "validation rows in D, seeded permutation", o.seed, o);
    if (c.certified) c.value = std::max(c.value, 0.0);
    s->constants.push_back(c);
  }
}

// Sets the joint confidence, reasons, delta_u radius, orthogonality residual and status.
void Decide(const ModelBundle& model, const TrustedDomain& domain, const CertifyOptions& o,
            const SamplingOptions& so, CertifySummary* s) {
  std::vector<double> confidences;
  for (const auto& c : s->constants) {
    confidences.push_back(c.confidence);
    if (!c.certified) s->reasons.push_back(c.name + ": " + c.reason);
  }
  s->joint_confidence = JointConfidence(confidences, Composition::kIndependent);
  const ConstantEstimate& c1 = s->constant("C1bar");
  if (c1.certified && !(c1.value < 0)) {
    s->reasons.push_back("C1bar: " + FormatDoubleOrInf(c1.value) +
                         " >= 0, the contraction condition is not verified for lambda = " +
                         FormatDouble(model.lambda));
  }
  const ConstantEstimate& lm = s->constant("lambda_min_M");
  if (lm.certified && !(lm.value > 0)) {
    s->reasons.push_back("lambda_min_M: bound " + FormatDoubleOrInf(lm.value) + " is not positive");
  }
  const bool exact_feedback = ControllerKindOf(model) != ControllerKind::kMinNorm;
  s->delta_u_radius = exact_feedback ? DomainDiameterBound(domain) : o.delta_u_radius;
  // The flat-gain controller does not use the condition: its error dynamics (E) are exact in
  // the flat coordinates (docs/tracking.md, "Flat coordinates").
  s->orthogonality_residual =
      model.flat_gain ? 0.0 : MaxOrthogonalityResidual(model, domain, o.orthogonality_samples, so);
  if (s->orthogonality_residual > o.orthogonality_tolerance) {
    s->reasons.push_back("orthogonality condition violated (residual " +
                         FormatDouble(s->orthogonality_residual) + ")");
  }
  s->status = s->reasons.empty() ? CertifyStatus::kCertified : CertifyStatus::kRejected;
}

// Sets the Lipschitz baseline of *s when at least two validation rows lie in D.
void SetLipschitzBaseline(const ModelBundle& model, const TrustedDomain& domain,
                          const Dataset& validation, const CertifyOptions& o, CertifySummary* s) {
  std::vector<Eigen::Index> rows;
  for (Eigen::Index r = 0; r < validation.size(); ++r) {
    if (domain.Contains(validation.x.row(r).transpose(), validation.u.row(r).transpose()))
      rows.push_back(r);
  }
  if (rows.size() >= 2) {
    auto error_at = [&](Eigen::Index r) {
      return Eigen::VectorXd(validation.xdot.row(r).transpose() -
                             model.dynamics->Evaluate(validation.x.row(r).transpose(),
                                                      validation.u.row(r).transpose()));
    };
    const std::vector<double> slopes =
        ParallelSamples(o.lipschitz_pairs, o.seed, /*stream=*/6, o.num_threads, [&](Rng& rng) {
          const Eigen::Index a = rows[rng.UniformIndex(rows.size())];
          Eigen::Index b = rows[rng.UniformIndex(rows.size())];
          while (b == a) b = rows[rng.UniformIndex(rows.size())];
          Eigen::VectorXd za(model.nx + model.nu), zb(model.nx + model.nu);
          za << validation.x.row(a).transpose(), validation.u.row(a).transpose();
          zb << validation.x.row(b).transpose(), validation.u.row(b).transpose();
          const double dz = (za - zb).norm();
          return dz > 0 ? (error_at(a) - error_at(b)).norm() / dz : 0.0;
        });
    const ConstantEstimate l = EvtUpper("lipschitz", slopes, 100, "validation pairs", o.seed, o);
    s->lipschitz.xi = l.xi;
    s->lipschitz.finite = l.certified;
    s->lipschitz.bound = l.certified ? l.value : kInf;
    s->lipschitz.reason = l.reason;
  }
}

}  // namespace

CertifySummary Certify(const ModelBundle& model, const TrustedDomain& domain,
                       const Dataset& validation, const CertifyOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "certify options");
  if (!model.flat_gain && !model.dynamics->g_is_constant()) {  // the flat gain reads no g
    throw InputError("certification needs dynamics with a constant g", model.dir);
  }
  const SamplingOptions so = SamplingOptionsOf(o);

  CertifySummary s;
  s.validation_rows = validation.size();
  s.controller = ControllerKindName(ControllerKindOf(model));

  // phi from the validation data.
  AppendPhi(model, domain, validation, o, &s);

  if (model.flat_gain) {
    AppendFlatGainConstants(model, domain, &s);
  } else {
    AppendCcmConstants(model, domain, o, so, &s);
  }

  // Decision.
  Decide(model, domain, o, so, &s);

  // Lipschitz baseline: EVT on slopes of the model error between random pairs of validation
  // rows in D (Chou et al. 2021; the paper's comparison).
  SetLipschitzBaseline(model, domain, validation, o, &s);
  return s;
}

}  // namespace safed
