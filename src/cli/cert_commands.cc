// safed key generate; safed cert verify; safed cert show. Thin: parse, call the
// certificate libraries (certificates/), print.
#include <sys/stat.h>

#include <cstdio>
#include <ctime>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "certificates/certificate.h"
#include "certificates/gate.h"
#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "cli/audit.h"
#include "cli/commands.h"
#include "common/error.h"
#include "common/file_io.h"

namespace safed::cli {
namespace {

using certificates::Certificate;
using certificates::ConstantBound;
using certificates::ConstantId;

// Untrusted text (a certificate's strings, unverified ones included) made safe to print: no
// terminal escape sequences (certificates/gate.h, PrintableText).
std::string Safe(const std::string& text) { return certificates::PrintableText(text); }

constexpr std::size_t kMaxCertificateBytes = std::size_t{1} << 20;

// Reads a certificate file, refusing (exit 3, as the gate would) one above the size cap
// before reading it.
std::string ReadCertificateFile(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) &&
      static_cast<std::size_t>(st.st_size) > kMaxCertificateBytes) {
    throw CheckRefused("certificate invalid (envelope_too_large): " + std::to_string(st.st_size) +
                           " bytes, more than the cap of " + std::to_string(kMaxCertificateBytes),
                       path);
  }
  return ReadFileBytes(path);
}

std::vector<certificates::PublicKey> LoadTrust(const std::vector<std::string>& paths) {
  std::vector<certificates::PublicKey> keys;
  for (const auto& p : paths) keys.push_back(certificates::LoadPublicKey(p));
  return keys;
}

std::string Vector(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + FormatDouble(v[i]);
  return s + "]";
}

// ---- safed key generate -------------------------------------------------------------------

void RunKeyGenerate(const std::string& prefix) {
  const certificates::PublicKey pub = certificates::GenerateKeyFiles(prefix);
  std::printf("wrote %s.key (secret signing key, mode 0600: keep it private, never share it)\n",
              prefix.c_str());
  std::printf("wrote %s.pub (public key: give it to whoever verifies certificates)\n",
              prefix.c_str());
  std::printf("keyid %s\n", pub.keyid.c_str());
}

// ---- safed cert verify --------------------------------------------------------------------

struct Verdict {
  certificates::GatePolicy policy;
  certificates::GateVerdict v;
};

Verdict RunGate(const VerifyArgs& args) {
  Verdict r;
  certificates::GatePolicy& policy = r.policy;
  policy.trusted_keys = LoadTrust(args.trust);
  policy.min_confidence = args.min_confidence;
  policy.now_unix_s = args.now.empty() ? static_cast<std::int64_t>(std::time(nullptr))
                                       : certificates::ParseRfc3339Utc(args.now, "--now");
  if (!args.model_dir.empty()) {
    policy.model_files = certificates::ModelDirectoryDigests(args.model_dir);
    if (policy.model_files.empty()) throw InputError("model bundle has no files", "--model");
    policy.model_files_complete = true;  // DIR is the whole bundle: exactly the subjects
  }
  policy.ledger = LedgerPolicyOf(args.ledger);
  std::string error;
  if (!policy.IsValid(&error)) throw InputError(error, "command line");
  r.v = certificates::CheckCertificate(ReadCertificateFile(args.cert), policy);
  return r;
}

// "attempt 2 on model <digest>, family-wise confidence 0.94 (ledger chain head <hex>)", or
// that no ledger recorded it.
std::string LedgerText(const Certificate& c) {
  if (!c.ledger) return "none: the attempts on this model were not recorded";
  return "attempt " + std::to_string(c.ledger->attempt) + " on model " + c.ledger->model_digest +
         ", family-wise confidence " + FormatDouble(c.ledger->familywise_confidence) +
         " (ledger chain head " + c.ledger->chain_head + ")";
}

nlohmann::json VerdictJson(const VerifyArgs& args, const Verdict& r) {
  const certificates::GateVerdict& v = r.v;
  nlohmann::json out = {{"certificate", args.cert},
                        {"valid", v.valid()},
                        {"check", v.valid() ? "none" : v.check_name()},
                        {"message", v.message},
                        {"signerKeyid", v.signer_keyid},
                        {"payloadSha256", v.payload_sha256},
                        {"now", certificates::FormatRfc3339Utc(*r.policy.now_unix_s)},
                        {"modelFilesChecked", r.policy.model_files.size()}};
  if (v.valid()) {
    const Certificate& c = v.statement->certificate;
    out["certificateId"] = c.certificate_id;
    out["serial"] = c.serial;
    out["expiresAt"] = c.expires_at;
    out["jointConfidence"] = c.joint_confidence.value;
    nlohmann::json constants = nlohmann::json::object();
    for (ConstantId id : certificates::kAllConstants) {
      constants[certificates::ConstantName(id)] = c.constant(id).value;
    }
    out["constants"] = constants;
    out["deltaURadius"] = c.delta_u_radius;
    out["controller"] = certificates::CertifiedControllerName(c.controller);
    out["disturbanceRoute"] = certificates::DisturbanceRouteName(c.disturbance_route);
    if (c.projections) out["tubeProjections"] = certificates::ProjectionsToJson(c.projections);
    out["ledger"] = certificates::LedgerToJson(c.ledger);
  }
  return out;
}

void RunVerify(const VerifyArgs& args) {
  const Verdict r = RunGate(args);
  const certificates::GateVerdict& v = r.v;
  const certificates::GatePolicy& policy = r.policy;
  if (args.json) std::printf("%s\n", VerdictJson(args, r).dump(2).c_str());
  if (!v.valid()) {
    throw CheckRefused(std::string("certificate invalid (") + v.check_name() + "): " + v.message,
                       args.cert);
  }
  if (!args.json) {
    const Certificate& c = v.statement->certificate;
    std::printf("valid: %s\n", args.cert.c_str());
    std::printf("  certificate %s, serial %lld, signed by trusted key %s\n",
                Safe(c.certificate_id).c_str(), static_cast<long long>(c.serial),
                v.signer_keyid.c_str());
    std::printf("  valid %s to %s (checked at %s)\n", c.not_before.c_str(), c.expires_at.c_str(),
                certificates::FormatRfc3339Utc(*policy.now_unix_s).c_str());
    std::printf("  joint confidence %s (required %s)\n",
                FormatDouble(c.joint_confidence.value).c_str(),
                FormatDouble(args.min_confidence).c_str());
    std::printf("  attempts      %s%s\n", LedgerText(c).c_str(),
                args.ledger.ledger.empty() ? "" : (", found in " + args.ledger.ledger).c_str());
    if (args.model_dir.empty()) {
      std::printf("  model files NOT checked (no --model DIR): the certificate names %zu\n",
                  v.statement->subjects.size());
    } else {
      std::printf("  model bundle %s: all %zu files match the certificate's subjects\n",
                  args.model_dir.c_str(), policy.model_files.size());
    }
  }
}

// ---- safed cert show ----------------------------------------------------------------------

struct ShowArgs {
  std::string cert;
  std::vector<std::string> trust;
};

void PrintConstant(const char* name, const ConstantBound& k) {
  std::printf(
      "  %-13s %-5s %14s  confidence %-8s method %s\n", name,
      k.sense == certificates::BoundSense::kUpper ? "<=" : ">=", FormatDouble(k.value).c_str(),
      FormatDouble(k.confidence).c_str(), Safe(k.method).c_str());
  if (k.gev) {
    std::printf("  %-13s GEV mu %s, sigma %s, xi %s; goodness of fit p = %s\n", "",
                FormatDouble(k.gev->mu).c_str(), FormatDouble(k.gev->sigma).c_str(),
                FormatDouble(k.gev->xi).c_str(),
                k.gof_p_value ? FormatDouble(*k.gof_p_value).c_str() : "-");
  }
  if (k.sample_plan) {
    std::printf("  %-13s %lld samples (%s), %lld batches of %lld, seed %llu\n", "",
                static_cast<long long>(k.sample_plan->num_samples),
                Safe(k.sample_plan->sampler).c_str(),
                static_cast<long long>(k.sample_plan->num_batches),
                static_cast<long long>(k.sample_plan->batch_size),
                static_cast<unsigned long long>(k.seed ? *k.seed : 0));
  }
}

void RunShow(const ShowArgs& args) {
  const auto keys = LoadTrust(args.trust);
  const std::string bytes = ReadCertificateFile(args.cert);
  const certificates::Inspection in = certificates::InspectCertificate(bytes, keys);
  const char* kUnverified =
      "!!! UNVERIFIED: the signature was NOT checked (no --trust given). Anyone could have "
      "written what follows; use 'safed cert verify --trust KEY.pub' before relying on it. !!!";
  if (in.signature_checked && !in.signature_valid) {
    throw CheckRefused("certificate invalid (signature): " + in.error, args.cert);
  }
  if (!in.statement) {
    throw InputError("cannot read the certificate (" + in.error + ")", args.cert);
  }
  if (!in.signature_checked) {
    std::fprintf(stderr, "safed: warning: %s\n", kUnverified);
    std::printf("%s\n\n", kUnverified);
  }
  const certificates::Statement& s = *in.statement;
  const Certificate& c = s.certificate;
  std::printf("certificate %s (serial %lld)\n", Safe(c.certificate_id).c_str(),
              static_cast<long long>(c.serial));
  if (in.signature_checked) {
    std::printf("  signature     verified: signed by trusted key %s\n", in.signer_keyid.c_str());
  } else {
    std::printf("  signature     NOT CHECKED\n");
  }
  std::printf("  issuer        %s (%s)\n", Safe(c.issuer).c_str(), Safe(c.tool_version).c_str());
  std::printf("  issued        %s; valid from %s until %s\n", c.issued_at.c_str(),
              c.not_before.c_str(), c.expires_at.c_str());
  std::printf("  system        %s\n", Safe(c.system).c_str());
  std::printf("  validation    %s, %lld samples, sha256 %s\n", Safe(c.validation_data.name).c_str(),
              static_cast<long long>(c.validation_data.num_samples),
              c.validation_data.sha256.c_str());
  if (c.domain.box) {
    std::printf("  domain D_x    %s .. %s\n", Vector(c.domain.box->x_lower).c_str(),
                Vector(c.domain.box->x_upper).c_str());
    std::printf("  domain D_u    %s .. %s\n", Vector(c.domain.box->u_lower).c_str(),
                Vector(c.domain.box->u_upper).c_str());
  }
  std::printf("  domain spec   %s\n", Safe(c.domain.spec.dump()).c_str());
  std::printf("  lambda        %s\n", FormatDouble(c.lambda).c_str());
  std::printf("  delta_u holds for |x - x*|_inf <= %s\n", FormatDouble(c.delta_u_radius).c_str());
  std::printf("  controller    %s (disturbance term: %s route)\n",
              certificates::CertifiedControllerName(c.controller),
              certificates::DisturbanceRouteName(c.disturbance_route));
  if (c.projections) {
    std::printf(
        "  tube per unit eta: states %s, position %s (states %s), inputs %s, "
        "||u_fb|| %s\n",
        Vector(c.projections->state).c_str(), FormatDouble(c.projections->position).c_str(),
        Vector(std::vector<double>(c.projections->position_indices.begin(),
                                   c.projections->position_indices.end()))
            .c_str(),
        Vector(c.projections->input).c_str(), FormatDouble(c.projections->feedback_norm).c_str());
  }
  std::printf("  seed          %llu\n", static_cast<unsigned long long>(c.seed));
  std::printf("constants\n");
  for (ConstantId id : certificates::kAllConstants) {
    PrintConstant(certificates::ConstantName(id), c.constant(id));
  }
  std::printf("joint confidence %s (%s: %s)\n", FormatDouble(c.joint_confidence.value).c_str(),
              c.joint_confidence.composition == certificates::JointComposition::kProduct
                  ? "product"
                  : "bonferroni",
              Safe(c.joint_confidence.note).c_str());
  std::printf("attempts %s\n", LedgerText(c).c_str());
  std::printf("model files (%zu)\n", s.subjects.size());
  for (const auto& sub : s.subjects) {
    std::printf("  %s  %s\n", sub.sha256.c_str(), Safe(sub.name).c_str());
  }
  const certificates::ValueCheck values = certificates::ValidateCertificateValues(c);
  if (!values.ok()) std::printf("values NOT valid: %s\n", Safe(values.message).c_str());
  std::printf("(validity window and model files are checked by 'safed cert verify')\n");
  if (!in.signature_checked) std::printf("\n%s\n", kUnverified);
}

}  // namespace

nlohmann::json VerifyCertificateFile(const VerifyArgs& args) {
  return VerdictJson(args, RunGate(args));
}

void RegisterCertCommands(CLI::App& app) {
  auto* key = app.add_subcommand("key", "Signing keys for certificates");
  key->require_subcommand(1);
  auto prefix = std::make_shared<std::string>();
  auto* generate = key->add_subcommand(
      "generate", "Create an Ed25519 key pair: PREFIX.key (secret, mode 0600) and PREFIX.pub");
  generate->add_option("--out", *prefix, "Path prefix of the two files")->required();
  generate->callback([prefix] { RunKeyGenerate(*prefix); });

  auto* cert = app.add_subcommand("cert", "Verify and show model certificates");
  cert->require_subcommand(1);

  auto verify_args = std::make_shared<VerifyArgs>();
  auto* verify = cert->add_subcommand(
      "verify",
      "Run the validity gate on a certificate: exit 0 when valid, 3 naming the failed check");
  verify->add_option("certificate", verify_args->cert, "Certificate file (DSSE envelope)")
      ->required();
  verify
      ->add_option("--trust", verify_args->trust,
                   "Trusted public key file (PREFIX.pub); repeatable")
      ->required();
  verify->add_option("--model", verify_args->model_dir,
                     "Model bundle folder: every file in it must be a subject with the same "
                     "sha256, and every subject must be in it");
  verify->add_flag("--json", verify_args->json, "Print the verdict as JSON on stdout");
  verify
      ->add_option("--min-confidence", verify_args->min_confidence,
                   "Required joint confidence (default 0: any)")
      ->check(CLI::Range(0.0, 1.0));
  verify->add_option("--now", verify_args->now,
                     "Check the validity window at this time (YYYY-MM-DDTHH:MM:SSZ; default: now)");
  AddLedgerOptions(verify, &verify_args->ledger);
  verify->callback([verify_args] { RunVerify(*verify_args); });

  auto show_args = std::make_shared<ShowArgs>();
  auto* show = cert->add_subcommand(
      "show", "Print a certificate's constants and provenance (unverified unless --trust)");
  show->add_option("certificate", show_args->cert, "Certificate file (DSSE envelope)")->required();
  show->add_option("--trust", show_args->trust,
                   "Trusted public key file: check the signature first; repeatable");
  show->callback([show_args] { RunShow(*show_args); });
}

}  // namespace safed::cli
