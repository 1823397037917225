// safed certify: audit a model bundle on true-system validation data, and sign a certificate
// of the five constants when every one is certified (exit 0), or refuse with the reasons
// (exit 3, no certificate).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "certificates/canonical_json.h"
#include "certificates/gate.h"
#include "certificates/ledger.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "cli/audit.h"
#include "cli/commands.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/dataset.h"
#include "datasets/true_system.h"
#include "models/bundle.h"
#include "reports/certification_report.h"
#include "verify/certificate_from_summary.h"
#include "verify/certify.h"

namespace safed::cli {
namespace {

namespace cert = safed::certificates;

// "--plan delta_u=100x200": N_s batches of N_b samples for one sampled constant.
void ApplyPlan(const std::string& text, CertifyOptions* o) {
  const auto eq = text.find('='), x = text.find('x', eq == std::string::npos ? 0 : eq);
  SamplePlanOptions plan;
  const std::string name = text.substr(0, eq);
  try {
    if (eq == std::string::npos || x == std::string::npos) throw std::invalid_argument("");
    std::size_t used = 0;
    plan.num_batches = std::stoll(text.substr(eq + 1, x - eq - 1), &used);
    if (used != x - eq - 1) throw std::invalid_argument("");
    plan.batch_size = std::stoll(text.substr(x + 1), &used);
    if (used != text.size() - x - 1) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw InputError("plan '" + text + "' is not NAME=BATCHESxSIZE (e.g. delta_u=100x200)",
                     "--plan");
  }
  SamplePlanOptions* target = name == "C1bar"          ? &o->c1
                              : name == "delta_u"      ? &o->delta_u
                              : name == "L_Thetaw"     ? &o->l_theta_w
                              : name == "lambda_min_M" ? &o->lambda_min_m
                                                       : nullptr;
  if (target == nullptr) {
    throw InputError("plan names '" + name + "' (known: C1bar, delta_u, L_Thetaw, lambda_min_M)",
                     "--plan");
  }
  *target = plan;
}

std::string Basename(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

nlohmann::json Provenance(const ModelBundle& model, const CertifyArgs& args,
                          const std::string& validation_sha) {
  return {{"system", model.system},
          {"model_dir", model.dir},
          {"model_sha256", model.manifest_sha256},
          {"files", model.file_sha256},
          {"validation", {{"path", args.validation}, {"sha256", validation_sha}}},
          {"seed", std::to_string(args.seed)},
          {"confidence", args.confidence},
          {"tool_version", std::string("safed ") + SAFED_VERSION}};
}

// The digest of the bundle's manifest as loaded (certificates/ledger.h ModelDigest).
std::string ModelDigestOf(const ModelBundle& model, const std::string& dir) {
  const std::string path = dir + "/model.json";
  const std::string bytes = ReadFileBytes(path);
  if (Sha256Hex(bytes) != model.manifest_sha256) {
    throw InputError("model.json changed since the bundle was loaded", path);
  }
  return cert::ModelDigest(cert::ParseStrictJsonOrThrow(bytes, path));
}

// The attempt's line, appended before any other output so that no attempt goes unrecorded.
cert::LedgerEntry RecordAttempt(const CertifyArgs& args, const std::string& model_digest,
                                const CertifySummary& s, const std::string& validation_sha,
                                std::int64_t issued_at) {
  cert::LedgerAttempt a;
  a.model_digest = model_digest;
  a.time = cert::FormatRfc3339Utc(issued_at);
  a.seed = args.seed;
  a.validation_sha256 = validation_sha;
  a.joint_confidence = s.joint_confidence;
  a.verdict = s.status == CertifyStatus::kCertified ? cert::AttemptVerdict::kCertified
                                                    : cert::AttemptVerdict::kRefused;
  return cert::AppendToLedger(args.ledger, a);
}

// Throws InputError when the certificate, the report or the ledger would be in the bundle.
void CheckOutputsOutsideBundle(const CertifyArgs& args) {
  // Outputs may not go inside the bundle (the certificate's subjects are its files).
  const auto inside_model = [&](const std::string& path) {
    const auto dir = std::filesystem::weakly_canonical(args.model);
    const auto parent =
        std::filesystem::weakly_canonical(std::filesystem::absolute(path)).parent_path();
    const auto mismatch = std::mismatch(dir.begin(), dir.end(), parent.begin(), parent.end());
    return mismatch.first == dir.end();
  };
  if (inside_model(args.out))
    throw InputError("the certificate may not be written inside the bundle", args.out);
  if (!args.report.empty() && inside_model(args.report)) {
    throw InputError("the report may not be written inside the bundle", args.report);
  }
  if (!args.ledger.empty() && inside_model(args.ledger)) {
    throw InputError("the ledger may not be kept inside the bundle", args.ledger);
  }
}

// The certification options of the command line; throws InputError when they are invalid.
CertifyOptions CertifyOptionsOf(const CertifyArgs& args) {
  CertifyOptions options;
  options.confidence = args.confidence;
  options.seed = args.seed;
  options.num_threads = args.threads;
  for (const auto& plan : args.plans) ApplyPlan(plan, &options);
  options.phi_num_batches = args.phi_batches;
  options.delta_u_radius = args.delta_u_radius;
  options.gof_gate = ParseGofGate(args.gof_gate, "--gof-gate");
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "command line");
  return options;
}

// Signs and writes the certificate of the certified summary s; records it in *outcome.
void WriteSignedCertificate(const CertifyArgs& args, const ModelBundle& model,
                            const TrustedDomain& domain, const CertifySummary& s,
                            const std::vector<cert::Subject>& subjects, const cert::SecretKey& key,
                            const std::string& model_digest, const std::string& validation_sha,
                            std::int64_t issued_at, CertifyOutcome* outcome) {
  CertificateIssueOptions io{Basename(args.validation),
                             validation_sha,
                             issued_at,
                             args.valid_days,
                             args.seed,
                             std::string("safed ") + SAFED_VERSION,
                             std::nullopt};
  if (outcome->ledger_entry) {
    const cert::LedgerEntry& e = *outcome->ledger_entry;
    io.ledger = cert::LedgerRecord{e.attempt_number, e.head, e.familywise_confidence, model_digest};
  }
  const cert::Certificate c = CertificateFromSummary(model, domain, s, subjects, io, key);
  WriteFileAtomic(args.out, cert::SignCertificate(c, subjects, key));
  outcome->certified = true;
  outcome->certificate_id = c.certificate_id;
}

}  // namespace

CertifyOutcome CertifyAndSign(const CertifyArgs& args,
                              const std::function<void(const CertifyOutcome&)>& on_summary) {
  const ModelBundle model = LoadModelBundle(args.model);
  const Dataset validation = ReadDataset(args.validation, model.description);
  const TrustedDomain domain = DomainOfBundle(model);
  CheckWritablePath(args.out);
  if (!args.report.empty()) CheckWritablePath(args.report);
  CheckOutputsOutsideBundle(args);
  // Read and check the ledger and the model's digest before the work, so that a broken ledger
  // fails fast.
  std::string model_digest;
  if (!args.ledger.empty()) {
    CheckWritablePath(args.ledger);
    cert::ReadLedgerFile(args.ledger);
    model_digest = ModelDigestOf(model, args.model);
  }
  const auto subjects = BundleSubjects(model, args.model);
  if (args.valid_days < 1 || args.valid_days > 36500) {
    throw InputError("--valid-days must be in [1, 36500]", "--valid-days");
  }
  const std::int64_t issued_at = args.issued_at.empty()
                                     ? static_cast<std::int64_t>(std::time(nullptr))
                                     : cert::ParseRfc3339Utc(args.issued_at, "--issued-at");
  // Load the key before the work, so a bad key fails fast.
  const cert::SecretKey key = cert::LoadSecretKey(args.key);

  const CertifyOptions options = CertifyOptionsOf(args);
  const CertifySummary s = Certify(model, domain, validation, options);
  CertifyOutcome outcome;
  outcome.summary = CertifySummaryToJson(s);
  outcome.brief_report = s.BriefReport();
  const std::string validation_sha = Sha256HexOfFile(args.validation);
  if (!args.ledger.empty()) {
    outcome.ledger_entry = RecordAttempt(args, model_digest, s, validation_sha, issued_at);
  }
  if (on_summary) on_summary(outcome);
  if (!args.report.empty()) {
    WriteFileAtomic(args.report,
                    reports::RenderCertificationReport(CertifySummaryToJson(s),
                                                       Provenance(model, args, validation_sha)));
  }

  if (s.status != CertifyStatus::kCertified) return outcome;

  WriteSignedCertificate(args, model, domain, s, subjects, key, model_digest, validation_sha,
                         issued_at, &outcome);
  return outcome;
}

namespace {

void PrintOutcome(const CertifyArgs& args, const CertifyOutcome& r) {
  std::printf("%s", r.brief_report.c_str());
  if (!r.ledger_entry) return;
  const cert::LedgerEntry& e = *r.ledger_entry;
  std::printf(
      "ledger %s: line %lld, attempt %lld on this model, family-wise confidence %s "
      "(chain head %s)\n",
      args.ledger.c_str(), static_cast<long long>(e.index),
      static_cast<long long>(e.attempt_number), FormatDouble(e.familywise_confidence).c_str(),
      e.head.c_str());
}

void RunCertify(const CertifyArgs& args) {
  const CertifyOutcome o =
      CertifyAndSign(args, [&args](const CertifyOutcome& r) { PrintOutcome(args, r); });
  if (!o.certified) {
    std::string reasons;
    for (const auto& r : o.summary.at("reasons"))
      reasons += (reasons.empty() ? "" : "; ") + r.get<std::string>();
    throw CheckRefused("certification refused (" + reasons + ")", args.model);
  }
  std::printf("wrote %s (certificate %s)\n", args.out.c_str(), o.certificate_id.c_str());
}

}  // namespace

void RegisterCertifyCommand(CLI::App& app) {
  auto args = std::make_shared<CertifyArgs>();
  auto* c = app.add_subcommand(
      "certify", "Bound the five constants of a model bundle by EVT and sign a certificate");
  c->add_option("--model", args->model, "Model bundle folder")->required();
  c->add_option("--validation", args->validation, "True-system validation data (CSV)")->required();
  c->add_option("--key", args->key, "Signing key PREFIX.key")->required();
  c->add_option("--out", args->out, "Certificate to write (only when certified)")->required();
  c->add_option("--confidence", args->confidence, "psi per constant")->capture_default_str();
  c->add_option("--seed", args->seed, "Seed of every sample stream (recorded)")
      ->capture_default_str();
  c->add_option("--report", args->report, "HTML report, written in both outcomes");
  c->add_option("--ledger", args->ledger,
                "Attempt ledger (JSON lines, created when missing): every attempt on the model is "
                "appended, and the certificate states its attempt number and family-wise "
                "confidence");
  c->add_option("--valid-days", args->valid_days, "Validity period")->capture_default_str();
  c->add_option("--issued-at", args->issued_at,
                "Issue time (RFC 3339 UTC, e.g. 2026-12-13T00:00:00Z) instead of now, for "
                "reproducible certificates");
  const CertifyOptions defaults;
  auto plan = [](const char* name, const SamplePlanOptions& p) {
    return std::string(name) + "=" + std::to_string(p.num_batches) + "x" +
           std::to_string(p.batch_size);
  };
  c->add_option("--plan", args->plans,
                "Sample plan of a sampled constant, NAME=BATCHESxSIZE (repeatable; defaults: " +
                    plan("C1bar", defaults.c1) + " " + plan("delta_u", defaults.delta_u) + " " +
                    plan("L_Thetaw", defaults.l_theta_w) + " " +
                    plan("lambda_min_M", defaults.lambda_min_m) + ")");
  c->add_option("--phi-batches", args->phi_batches,
                "N_s for phi: the validation rows in D are split into this many batches of "
                "floor(rows / N_s)")
      ->capture_default_str();
  c->add_option("--delta-u-radius", args->delta_u_radius,
                "delta_u is sampled on pairs with |x - x*|_inf <= this and holds only there; "
                "the certificate records it and planners keep the tube within it")
      ->capture_default_str();
  c->add_option("--gof-gate", args->gof_gate,
                "Which GEV fits the goodness-of-fit gate may refuse: interior (xi > -1; fits on "
                "xi = -1 are steep ends the order-statistic bound covers), all, or none")
      ->capture_default_str();
  c->add_option("--threads", args->threads, "Sampling threads (results do not depend on it)")
      ->capture_default_str();
  c->callback([args] { RunCertify(*args); });
}

}  // namespace safed::cli
