#include "verify/certificate_from_summary.h"

#include <map>

#include "certificates/gate.h"
#include "certificates/rfc3339.h"
#include "common/error.h"

namespace safed {
namespace {

namespace cert = safed::certificates;

cert::ConstantBound ToBound(const ConstantEstimate& c) {
  cert::ConstantBound b;
  b.value = c.value;
  b.sense = c.upper ? cert::BoundSense::kUpper : cert::BoundSense::kLower;
  b.confidence = c.confidence;
  b.method = c.method;
  if (c.method != "exact") {
    b.sample_plan = cert::SamplePlan{c.num_samples, c.num_batches, c.batch_size, c.sampler};
    b.gev = cert::GevParameters{c.mu, c.sigma, c.xi};
    b.gof_p_value = c.gof_pvalue;
    b.seed = c.seed;
  }
  return b;
}

cert::ConstantId IdOf(const std::string& name) {
  for (cert::ConstantId id : cert::kAllConstants) {
    if (name == cert::ConstantName(id)) return id;
  }
  SAFED_CHECK(false, "unknown constant " + name);
}

}  // namespace

bool CertificateIssueOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (valid_days < 1 || valid_days > 36500) {
    return fail("valid_days must be in [1, 36500], got " + std::to_string(valid_days));
  }
  if (validation_name.empty()) return fail("the validation file's name is empty");
  if (validation_sha256.size() != 64)
    return fail("validation_sha256 '" + validation_sha256 + "' is not 64 hex digits");
  if (tool_version.empty()) return fail("tool_version is empty");
  return true;
}

std::vector<cert::Subject> BundleSubjects(const ModelBundle& model, const std::string& dir) {
  std::vector<cert::Subject> subjects;
  std::map<std::string, std::string> expected = model.file_sha256;
  expected["model.json"] = model.manifest_sha256;
  for (const auto& f : cert::ModelDirectoryDigests(dir)) {
    const auto it = expected.find(f.name);
    if (it == expected.end() || it->second != f.sha256) {
      throw InputError(
          "file '" + f.name + "' is not part of the loaded bundle (or changed since it was loaded)",
          dir);
    }
    expected.erase(it);
    subjects.push_back({f.name, f.sha256});
  }
  if (!expected.empty()) {
    throw InputError("bundle file '" + expected.begin()->first + "' vanished since it was loaded",
                     dir);
  }
  return subjects;
}

cert::Certificate CertificateFromSummary(const ModelBundle& model, const TrustedDomain& domain,
                                         const CertifySummary& s,
                                         const std::vector<cert::Subject>& subjects,
                                         const CertificateIssueOptions& o,
                                         const cert::SecretKey& key) {
  SAFED_CHECK(s.status == CertifyStatus::kCertified, "a certificate only for a certified model");
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "certificate options");
  cert::Certificate c;
  c.serial = 1;
  c.issuer = "safed certify (key " + key.public_key().keyid.substr(0, 16) + ")";
  c.tool_version = o.tool_version;
  c.issued_at = cert::FormatRfc3339Utc(o.issued_at_unix_s);
  c.not_before = c.issued_at;
  c.expires_at = cert::FormatRfc3339Utc(o.issued_at_unix_s + 86400LL * o.valid_days);
  c.system = model.system;
  c.validation_data = {o.validation_name, o.validation_sha256, s.validation_rows_in_domain};
  c.domain.spec = model.domain;
  if (domain.x.is_box() && domain.u.is_box()) {
    auto v = [](const Eigen::VectorXd& e) {
      return std::vector<double>(e.data(), e.data() + e.size());
    };
    c.domain.box = cert::DomainBox{v(domain.x.lower()), v(domain.x.upper()), v(domain.u.lower()),
                                   v(domain.u.upper())};
  }
  c.lambda = model.lambda;
  c.delta_u_radius = s.delta_u_radius;
  if (s.projections) {
    const TubeProjections& p = *s.projections;
    c.controller = model.flat_gain ? cert::CertifiedController::kFlatGain
                                   : cert::CertifiedController::kLinearGain;
    c.disturbance_route = cert::RouteOf(c.controller);
    c.projections = cert::CertifiedProjections{
        std::vector<double>(p.state.data(), p.state.data() + p.state.size()),
        model.position_indices,
        p.position,
        std::vector<double>(p.input.data(), p.input.data() + p.input.size()),
        p.feedback_norm,
        std::vector<double>(p.flat_input.data(), p.flat_input.data() + p.flat_input.size())};
  }
  for (const auto& est : s.constants) c.constant(IdOf(est.name)) = ToBound(est);
  c.joint_confidence = {s.joint_confidence, cert::JointComposition::kProduct,
                        "product of the five confidences: independent sample streams per constant; "
                        "exact constants count 1"};
  c.seed = o.seed;
  c.ledger = o.ledger;
  c.certificate_id = cert::MakeCertificateId(c, subjects);
  return c;
}

}  // namespace safed
