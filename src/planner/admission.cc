#include "planner/admission.h"

#include "common/file_io.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "certificates/certificate.h"
#include "certificates/gate.h"
#include "common/error.h"
#include "common/sha256.h"
#include "controller/flat_tube.h"
#include "controller/tube_shape.h"

namespace safed::planner {

namespace cert = safed::certificates;

TrustedDomain DomainFromSpec(const nlohmann::json& spec, const std::string& where) {
  if (!spec.is_object() || !spec.contains("x") || !spec.contains("u")) {
    throw InputError("a domain needs members 'x' and 'u'", where);
  }
  return {Region::FromJson(spec["x"], where + ".x"), Region::FromJson(spec["u"], where + ".u")};
}

TrustedDomain BundleDomain(const ModelBundle& model) {
  if (model.domain.is_null()) {
    throw InputError(
        "the bundle names no trusted domain ('domain' in model.json), which the "
        "planners sample",
        model.dir + "/model.json");
  }
  return DomainFromSpec(model.domain, model.dir + "/model.json: domain");
}

namespace {

bool Close(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

cert::CertifiedController CertifiedKindOf(const ModelBundle& model) {
  switch (ControllerKindOf(model)) {
    case ControllerKind::kMinNorm:
      return cert::CertifiedController::kMinNorm;
    case ControllerKind::kLinearGain:
      return cert::CertifiedController::kLinearGain;
    case ControllerKind::kFlatGain:
      return cert::CertifiedController::kFlatGain;
  }
  SAFED_CHECK(false, "controller kind");
}

// The exact projections of the bundle's controller: per unit eta from the metric and the gain
// (controller/tube_shape.h), or the flat-gain controller's box tube from the certified phi on
// the certified domain (controller/flat_tube.h); none for min-norm.
std::optional<TubeProjections> ExactProjections(const ModelBundle& model, const TrustedDomain& d,
                                                double phi) {
  if (model.gain) return ExactTubeProjections(*model.metric, *model.gain, model.position_indices);
  if (!model.flat_gain) return std::nullopt;
  return FlatTubeBounds(*model.flat_gain, *model.flat_metric, model.lambda, *model.disturbance, phi,
                        {d.x.bounding_lower(), d.x.bounding_upper()},
                        {d.u.bounding_lower(), d.u.bounding_upper()}, model.position_indices)
      .projections;
}

// The certificate was made for the bundle's controller, and its projections are the exact
// ones (recomputed); the recomputed values are used. `refuse(check, message)` throws.
template <class Refuse>
std::optional<TubeProjections> AdmittedProjections(const ModelBundle& model, const TrustedDomain& d,
                                                   const cert::Certificate& c, Refuse refuse) {
  const cert::CertifiedController bundle_kind = CertifiedKindOf(model);
  if (c.controller != bundle_kind) {
    refuse("controller", std::string("the certificate holds for the '") +
                             cert::CertifiedControllerName(c.controller) +
                             "' controller, the model bundle's is '" +
                             cert::CertifiedControllerName(bundle_kind) + "'");
  }
  std::optional<TubeProjections> exact;
  try {
    exact = ExactProjections(model, d, c.constant(cert::ConstantId::kPhi).value);
  } catch (const InputError& e) {
    refuse("projections", e.problem());
  }
  if (!exact) return exact;
  const cert::CertifiedProjections& p = *c.projections;
  bool same = p.position_indices == model.position_indices &&
              p.state.size() == static_cast<std::size_t>(exact->state.size()) &&
              p.input.size() == static_cast<std::size_t>(exact->input.size()) &&
              Close(p.position, exact->position) && Close(p.feedback_norm, exact->feedback_norm);
  for (std::size_t i = 0; same && i < p.state.size(); ++i)
    same = Close(p.state[i], exact->state[i]);
  for (std::size_t i = 0; same && i < p.input.size(); ++i)
    same = Close(p.input[i], exact->input[i]);
  same = same && p.flat_input.size() == static_cast<std::size_t>(exact->flat_input.size());
  for (std::size_t i = 0; same && i < p.flat_input.size(); ++i) {
    same = Close(p.flat_input[i], exact->flat_input[i]);
  }
  if (!same) {
    refuse("projections",
           "the certificate's tube projections are not those of the bundle's "
           "metric and gain");
  }
  return exact;
}

}  // namespace

AdmittedModel AdmitCertificate(const ModelBundle& model, const std::string& bytes,
                               const std::string& path,
                               const std::vector<cert::PublicKey>& trusted_keys,
                               std::int64_t now_unix_s, double min_confidence,
                               const std::optional<cert::LedgerPolicy>& ledger) {
  cert::GatePolicy policy;
  policy.ledger = ledger;
  policy.trusted_keys = trusted_keys;
  policy.min_confidence = min_confidence;
  policy.now_unix_s = now_unix_s;
  policy.model_files.push_back({"model.json", model.manifest_sha256});
  for (const auto& [name, sha] : model.file_sha256) policy.model_files.push_back({name, sha});
  policy.model_files_complete = true;
  std::string error;
  if (!policy.IsValid(&error)) throw InputError(error, "certificate policy");
  const cert::GateVerdict v = cert::CheckCertificate(bytes, policy);
  auto refuse = [&path](const std::string& check, const std::string& message) {
    throw CheckRefused("certificate invalid (" + check + "): " + message, path);
  };
  if (!v.valid()) refuse(v.check_name(), v.message);
  const cert::Certificate& c = v.statement->certificate;
  if (c.system != model.system) {
    refuse("system", "the certificate is for system '" + cert::PrintableText(c.system) +
                         "', the model bundle is '" + model.system + "'");
  }
  std::optional<TrustedDomain> domain;
  try {
    domain.emplace(DomainFromSpec(c.domain.spec, path + ": predicate/domain/spec"));
  } catch (const InputError& e) {
    refuse("domain", e.what());
  }
  if (domain->x.dim() != model.nx || domain->u.dim() != model.nu) {
    refuse("domain", "the certified domain's dimensions differ from the model's");
  }
  // The constants were certified for the bundle's contraction rate (C1bar at model.lambda,
  // delta_u with the controller at model.lambda): a certificate stating another rate does not
  // describe this controller.
  if (c.lambda != model.lambda) {
    refuse("lambda", "the certificate's lambda " + FormatDouble(c.lambda) +
                         " is not the model bundle's " + FormatDouble(model.lambda));
  }
  TubeConstants tube;
  tube.projections = AdmittedProjections(model, *domain, c, refuse);
  tube.stationary = model.flat_gain != nullptr;
  if (tube.projections) tube.delta_u_radius = std::numeric_limits<double>::infinity();
  tube.lambda = c.lambda;
  tube.phi = c.constant(cert::ConstantId::kPhi).value;
  tube.l_theta_w = c.constant(cert::ConstantId::kLThetaw).value;
  tube.delta_u = c.constant(cert::ConstantId::kDeltaU).value;
  tube.lambda_min_m = c.constant(cert::ConstantId::kLambdaMinM).value;
  if (!tube.projections) tube.delta_u_radius = c.delta_u_radius;
  if (!tube.IsValid(&error)) refuse("constant_out_of_range", error);
  AdmittedModel a{tube,
                  std::move(*domain),
                  {Sha256Hex(bytes), c.certificate_id},
                  c.joint_confidence.value,
                  v.signer_keyid,
                  c.expires_at};
  return a;
}

}  // namespace safed::planner
