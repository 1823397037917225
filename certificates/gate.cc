#include "certificates/gate.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "certificates/canonical_json.h"
#include "certificates/dsse.h"
#include "certificates/ledger.h"
#include "certificates/rfc3339.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"

namespace safed::certificates {
namespace {

GateVerdict Fail(GateVerdict v, GateCheck check, std::string message) {
  v.status = GateStatus::kInvalid;
  v.failed_check = check;
  v.message = PrintableText(message);
  v.statement.reset();
  return v;
}

bool BoxValid(const std::vector<double>& lo, const std::vector<double>& hi, bool allow_empty) {
  if (lo.size() != hi.size() || (!allow_empty && lo.empty())) return false;
  for (size_t i = 0; i < lo.size(); ++i) {
    if (!std::isfinite(lo[i]) || !std::isfinite(hi[i]) || lo[i] > hi[i]) return false;
  }
  return true;
}

// The certificate's attempt found in the ledger and matching it, and the ledger policy met.
std::pair<GateCheck, std::string> CheckLedger(const Certificate& c, const LedgerPolicy& policy) {
  Ledger ledger;
  try {
    ledger = ParseLedger(policy.bytes, policy.name);
  } catch (const InputError& e) {
    return {GateCheck::kLedgerInvalid, e.what()};
  }
  if (!c.ledger) return {GateCheck::kLedgerMissing, "the certificate records no ledger attempt"};
  const LedgerRecord& r = *c.ledger;
  const LedgerEntry* e = ledger.Find(r.chain_head);
  if (e == nullptr) {
    return {GateCheck::kLedgerHeadNotFound,
            "chain head " + r.chain_head + " is not in " + policy.name + " (" +
                std::to_string(ledger.entries().size()) +
                " lines): its line was cut off, or this is another ledger"};
  }
  const LedgerAttempt& a = e->attempt;
  const bool same = a.model_digest == r.model_digest && e->attempt_number == r.attempt &&
                    e->familywise_confidence == r.familywise_confidence &&
                    a.joint_confidence == c.joint_confidence.value && a.seed == c.seed &&
                    a.validation_sha256 == c.validation_data.sha256 && a.time == c.issued_at &&
                    a.verdict == AttemptVerdict::kCertified;
  if (!same) {
    return {GateCheck::kLedgerEntryMismatch,
            "line " + std::to_string(e->index) + " of " + policy.name +
                " does not record this certificate's attempt: " + e->line};
  }
  // The policy holds for every attempt on the model so far, not only those before this one:
  // whichever certificate is used, any of the attempts may be the one whose bound fails.
  const LedgerEntry* last = e;
  for (const LedgerEntry& later : ledger.entries()) {
    if (later.attempt.model_digest == r.model_digest) last = &later;
  }
  const std::string attempts = "attempt " + std::to_string(r.attempt) + " of " +
                               std::to_string(last->attempt_number) + " on this model";
  if (policy.require_first_attempt && last->attempt_number != 1) {
    return {GateCheck::kAttemptNotFirst,
            attempts + "; a model certified at attempt 1 of 1 is required"};
  }
  if (last->familywise_confidence < policy.min_familywise_confidence) {
    return {GateCheck::kFamilywiseBelowPolicy, "family-wise confidence " +
                                                   FormatDouble(last->familywise_confidence) +
                                                   " (" + attempts + ") is below the required " +
                                                   FormatDouble(policy.min_familywise_confidence)};
  }
  return {GateCheck::kNone, ""};
}

// Signature stage shared by the gate and the inspection: the pinned key that verifies every
// signature, or an error.
bool VerifySignatures(const DsseEnvelope& envelope, const std::vector<PublicKey>& keys,
                      std::string* signer, std::string* error) {
  const std::string pae = Pae(envelope.payload_type, envelope.payload);
  signer->clear();
  for (size_t i = 0; i < envelope.signatures.size(); ++i) {
    const DsseSignature& s = envelope.signatures[i];
    const PublicKey* by = nullptr;
    for (const PublicKey& key : keys) {
      if (Ed25519Verify(key.bytes, pae, s.sig)) {
        by = &key;
        break;
      }
    }
    const std::string which = "signatures[" + std::to_string(i) + "]";
    if (by == nullptr) {
      *error = which + " (keyid '" + s.keyid + "') is not a valid signature by any of the " +
               std::to_string(keys.size()) + " trusted key(s)";
      return false;
    }
    if (!s.keyid.empty() && s.keyid != by->keyid) {
      *error = which + " verifies with trusted key " + by->keyid + " but names keyid '" + s.keyid +
               "' (tampered envelope)";
      return false;
    }
    if (signer->empty()) *signer = by->keyid;
  }
  return true;
}

GateCheck FromValueProblem(ValueProblem p) {
  switch (p) {
    case ValueProblem::kNone:
      return GateCheck::kNone;
    case ValueProblem::kNotFinite:
      return GateCheck::kConstantNotFinite;
    case ValueProblem::kSense:
      return GateCheck::kConstantSense;
    case ValueProblem::kOutOfRange:
      return GateCheck::kConstantOutOfRange;
    case ValueProblem::kConfidence:
      return GateCheck::kConfidenceOutOfRange;
    case ValueProblem::kJointInconsistent:
      return GateCheck::kJointConfidenceInconsistent;
  }
  return GateCheck::kConstantOutOfRange;
}

// Strictly parses the verified payload into *parsed and checks that its bytes are canonical.
std::pair<GateCheck, std::string> ParsePayload(const std::string& payload,
                                               StrictJsonResult* parsed) {
  *parsed = ParseStrictJson(payload);
  switch (parsed->error) {
    case StrictJsonError::kNone:
      break;
    case StrictJsonError::kNonFinite:
      return {GateCheck::kPayloadNonFinite, "payload: " + parsed->message};
    case StrictJsonError::kDuplicateKey:
      return {GateCheck::kPayloadDuplicateKey, "payload: " + parsed->message};
    case StrictJsonError::kSyntax:
    case StrictJsonError::kTooDeep:
      return {GateCheck::kPayloadMalformed, "payload: " + parsed->message};
  }
  const nlohmann::json& j = parsed->value;
  std::string canonical;
  try {
    canonical = Canonicalize(j, "payload");
  } catch (const InputError& e) {
    return {GateCheck::kPayloadMalformed, e.what()};
  }
  if (canonical != payload) {
    return {GateCheck::kPayloadNotCanonical, "payload bytes are not in RFC 8785 canonical form"};
  }
  return {GateCheck::kNone, ""};
}

// Checks the statement type and predicate type, then reads the statement into *statement.
std::pair<GateCheck, std::string> ParseStatement(const nlohmann::json& j, Statement* statement) {
  if (!j.is_object() || !j.contains("_type") || j["_type"] != kStatementType) {
    return {GateCheck::kStatementType,
            std::string("_type is not '") + kStatementType + "'" +
                (j.is_object() && j.contains("_type") ? " but " + j["_type"].dump() : "")};
  }
  if (!j.contains("predicateType") || j["predicateType"] != kPredicateType) {
    const std::string got = j.contains("predicateType") ? j["predicateType"].dump() : "missing";
    const bool other_version =
        j.contains("predicateType") && j["predicateType"].is_string() &&
        j["predicateType"].get<std::string>().rfind(kPredicateTypePrefix, 0) == 0;
    return {GateCheck::kPredicateType,
            std::string("predicateType is not '") + kPredicateType + "' but " + got +
                (other_version ? " (another version of the safed certificate format: "
                                 "regenerate it with `safed certify`)"
                               : "")};
  }
  try {
    *statement = StatementFromJson(j, "payload");
  } catch (const InputError& e) {
    return {GateCheck::kCertificateSchema, e.problem() + ": " + e.location()};
  }
  return {GateCheck::kNone, ""};
}

// The policy's model files are subjects with their digests (complete bundles: and vice versa).
std::pair<GateCheck, std::string> CheckSubjects(const Statement& statement,
                                                const GatePolicy& policy) {
  std::map<std::string, std::string> subjects;
  for (const Subject& s : statement.subjects) subjects[s.name] = s.sha256;
  for (const ModelFileDigest& f : policy.model_files) {
    const auto it = subjects.find(f.name);
    if (it == subjects.end()) {
      return {GateCheck::kSubjectMissing,
              "model file '" + f.name + "' is not a subject of the certificate"};
    }
    if (it->second != f.sha256) {
      return {GateCheck::kSubjectDigestMismatch, "model file '" + f.name + "' has sha256 " +
                                                     f.sha256 + ", the certificate certifies " +
                                                     it->second};
    }
  }
  if (policy.model_files_complete) {
    std::set<std::string> have;
    for (const ModelFileDigest& f : policy.model_files) have.insert(f.name);
    for (const Subject& s : statement.subjects) {
      if (!have.count(s.name)) {
        return {GateCheck::kModelFileMissing,
                "subject '" + s.name + "' is not among the model files"};
      }
    }
  }
  return {GateCheck::kNone, ""};
}

// `now` lies in the certificate's validity window [notBefore, expiresAt).
std::pair<GateCheck, std::string> CheckValidityWindow(const Certificate& c, std::int64_t now) {
  const std::int64_t not_before = ParseRfc3339Utc(c.not_before, "notBefore");
  const std::int64_t expires_at = ParseRfc3339Utc(c.expires_at, "expiresAt");
  if (now < not_before) {
    return {GateCheck::kNotYetValid, "not valid before " + c.not_before};
  }
  if (now >= expires_at) {
    return {GateCheck::kExpired, "expired at " + c.expires_at};
  }
  return {GateCheck::kNone, ""};
}

// Why the box [lo, hi] (named `what`) is not inside the domain's box [dlo, dhi]; empty if it is.
std::string BoxOutside(const std::vector<double>& lo, const std::vector<double>& hi,
                       const std::vector<double>& dlo, const std::vector<double>& dhi,
                       const char* what) {
  if (lo.size() != dlo.size()) {
    return std::string(what) + " box has " + std::to_string(lo.size()) +
           " dimensions, the domain " + std::to_string(dlo.size());
  }
  for (size_t i = 0; i < lo.size(); ++i) {
    if (lo[i] < dlo[i] || hi[i] > dhi[i]) {
      return std::string(what) + "[" + std::to_string(i) + "] = [" + FormatDouble(lo[i]) + ", " +
             FormatDouble(hi[i]) + "] is not inside [" + FormatDouble(dlo[i]) + ", " +
             FormatDouble(dhi[i]) + "]";
    }
  }
  return "";
}

// The requested region's state (and input) box inside the certified domain's box.
std::pair<GateCheck, std::string> CheckRegion(const Certificate& c, const RequestedRegion& r) {
  if (!c.domain.box) {
    return {GateCheck::kRegionNotBox,
            "a region was requested but the certified domain is not a box"};
  }
  const DomainBox& b = *c.domain.box;
  std::string outside = BoxOutside(r.x_lower, r.x_upper, b.x_lower, b.x_upper, "x");
  if (outside.empty() && !r.u_lower.empty()) {
    outside = BoxOutside(r.u_lower, r.u_upper, b.u_lower, b.u_upper, "u");
  }
  if (!outside.empty()) return {GateCheck::kRegionOutsideDomain, outside};
  return {GateCheck::kNone, ""};
}

}  // namespace

const char* GateCheckName(GateCheck check) {
  switch (check) {
    case GateCheck::kNone:
      return "none";
    case GateCheck::kPolicyInvalid:
      return "policy_invalid";
    case GateCheck::kEnvelopeTooLarge:
      return "envelope_too_large";
    case GateCheck::kEnvelopeMalformed:
      return "envelope_malformed";
    case GateCheck::kPayloadType:
      return "payload_type";
    case GateCheck::kSignature:
      return "signature";
    case GateCheck::kPayloadNonFinite:
      return "payload_non_finite";
    case GateCheck::kPayloadDuplicateKey:
      return "payload_duplicate_key";
    case GateCheck::kPayloadMalformed:
      return "payload_malformed";
    case GateCheck::kPayloadNotCanonical:
      return "payload_not_canonical";
    case GateCheck::kStatementType:
      return "statement_type";
    case GateCheck::kPredicateType:
      return "predicate_type";
    case GateCheck::kCertificateSchema:
      return "certificate_schema";
    case GateCheck::kSubjectMissing:
      return "subject_missing";
    case GateCheck::kSubjectDigestMismatch:
      return "subject_digest_mismatch";
    case GateCheck::kModelFileMissing:
      return "model_file_missing";
    case GateCheck::kNotYetValid:
      return "not_yet_valid";
    case GateCheck::kExpired:
      return "expired";
    case GateCheck::kConstantNotFinite:
      return "constant_not_finite";
    case GateCheck::kConstantSense:
      return "constant_sense";
    case GateCheck::kConstantOutOfRange:
      return "constant_out_of_range";
    case GateCheck::kConfidenceOutOfRange:
      return "confidence_out_of_range";
    case GateCheck::kJointConfidenceInconsistent:
      return "joint_confidence_inconsistent";
    case GateCheck::kConfidenceBelowPolicy:
      return "confidence_below_policy";
    case GateCheck::kLedgerInvalid:
      return "ledger_invalid";
    case GateCheck::kLedgerMissing:
      return "ledger_missing";
    case GateCheck::kLedgerHeadNotFound:
      return "ledger_head_not_found";
    case GateCheck::kLedgerEntryMismatch:
      return "ledger_entry_mismatch";
    case GateCheck::kAttemptNotFirst:
      return "attempt_not_first";
    case GateCheck::kFamilywiseBelowPolicy:
      return "familywise_below_policy";
    case GateCheck::kRegionNotBox:
      return "region_not_box";
    case GateCheck::kRegionOutsideDomain:
      return "region_outside_domain";
  }
  return "unknown";
}

bool GatePolicy::IsValid(std::string* error) const {
  if (trusted_keys.empty()) {
    *error = "no trusted public key pinned";
    return false;
  }
  for (const PublicKey& key : trusted_keys) {
    if (key.bytes.size() != kEd25519PublicKeyBytes || key.keyid != KeyIdOf(key.bytes)) {
      *error = "trusted key '" + key.keyid + "' is not a 32-byte key with its sha256 keyid";
      return false;
    }
  }
  if (!(min_confidence >= 0 && min_confidence <= 1)) {
    *error = "min_confidence " + std::to_string(min_confidence) + " is not set in [0, 1]";
    return false;
  }
  if (!now_unix_s) {
    *error = "now_unix_s is not set";
    return false;
  }
  std::set<std::string> names;
  for (const ModelFileDigest& f : model_files) {
    if (!IsValidSubjectName(f.name) || !IsSha256Hex(f.sha256) || !names.insert(f.name).second) {
      *error = "model file '" + f.name + "': invalid or repeated name, or not a sha256 hex";
      return false;
    }
  }
  if (model_files_complete && model_files.empty()) {
    *error = "model_files_complete with no model files";
    return false;
  }
  if (region && (!BoxValid(region->x_lower, region->x_upper, /*allow_empty=*/false) ||
                 !BoxValid(region->u_lower, region->u_upper, /*allow_empty=*/true))) {
    *error = "requested region is not a finite box with lower <= upper";
    return false;
  }
  if (ledger &&
      !(ledger->min_familywise_confidence >= 0 && ledger->min_familywise_confidence <= 1)) {
    *error = "ledger min_familywise_confidence " + FormatDouble(ledger->min_familywise_confidence) +
             " is not in [0, 1]";
    return false;
  }
  if (max_envelope_bytes == 0) {
    *error = "max_envelope_bytes is 0";
    return false;
  }
  return true;
}

GateVerdict CheckCertificate(std::string_view envelope_bytes, const GatePolicy& policy) {
  GateVerdict v;
  std::string error;
  if (!policy.IsValid(&error)) return Fail(v, GateCheck::kPolicyInvalid, error);
  // 1. size cap and strict envelope parse
  if (envelope_bytes.size() > policy.max_envelope_bytes) {
    return Fail(v, GateCheck::kEnvelopeTooLarge,
                std::to_string(envelope_bytes.size()) + " bytes, more than the cap of " +
                    std::to_string(policy.max_envelope_bytes));
  }
  DsseEnvelope envelope;
  if (!ParseEnvelope(envelope_bytes, &envelope, &error)) {
    return Fail(v, GateCheck::kEnvelopeMalformed, error);
  }
  // 2. exact payload type
  if (envelope.payload_type != kPayloadType) {
    return Fail(v, GateCheck::kPayloadType,
                "payloadType '" + envelope.payload_type + "' is not '" + kPayloadType + "'");
  }
  // 3. signature over PAE of the exact decoded bytes, by a pinned key
  if (!VerifySignatures(envelope, policy.trusted_keys, &v.signer_keyid, &error)) {
    v.signer_keyid.clear();
    return Fail(v, GateCheck::kSignature, error);
  }
  v.payload_sha256 = Sha256Hex(envelope.payload);
  // 4. only now parse the (verified) payload, strictly
  StrictJsonResult parsed;
  if (const auto [check, message] = ParsePayload(envelope.payload, &parsed);
      check != GateCheck::kNone) {
    return Fail(v, check, message);
  }
  // 5. statement type and predicate type (with version)
  Statement statement;
  if (const auto [check, message] = ParseStatement(parsed.value, &statement);
      check != GateCheck::kNone) {
    return Fail(v, check, message);
  }
  // 6. subjects against the model files
  if (const auto [check, message] = CheckSubjects(statement, policy); check != GateCheck::kNone) {
    return Fail(v, check, message);
  }
  // 7. validity window
  const Certificate& c = statement.certificate;
  if (const auto [check, message] = CheckValidityWindow(c, *policy.now_unix_s);
      check != GateCheck::kNone) {
    return Fail(v, check, message);
  }
  // 8. every value finite and valid
  const ValueCheck values = ValidateCertificateValues(c);
  if (!values.ok()) return Fail(v, FromValueProblem(values.problem), values.message);
  // 9. confidence at least the caller's
  if (c.joint_confidence.value < policy.min_confidence) {
    return Fail(v, GateCheck::kConfidenceBelowPolicy,
                "joint confidence " + FormatDouble(c.joint_confidence.value) +
                    " is below the required " + FormatDouble(policy.min_confidence));
  }
  // 10. recorded in the caller's attempt ledger
  if (policy.ledger) {
    const auto [check, message] = CheckLedger(c, *policy.ledger);
    if (check != GateCheck::kNone) return Fail(v, check, message);
  }
  // 11. the requested operating region inside the certified domain
  if (policy.region) {
    const auto [check, message] = CheckRegion(c, *policy.region);
    if (check != GateCheck::kNone) return Fail(v, check, message);
  }
  v.status = GateStatus::kValid;
  v.failed_check = GateCheck::kNone;
  v.message = "valid";
  v.statement = std::move(statement);
  return v;
}

namespace {
Inspection InspectUnsanitised(std::string_view envelope_bytes,
                              const std::vector<PublicKey>& trusted_keys);
}  // namespace

Inspection InspectCertificate(std::string_view envelope_bytes,
                              const std::vector<PublicKey>& trusted_keys) {
  Inspection out = InspectUnsanitised(envelope_bytes, trusted_keys);
  out.error = PrintableText(out.error);
  return out;
}

std::string PrintableText(std::string_view text) {
  static const char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  auto escape = [&](unsigned char c) {
    out += "\\x";
    out.push_back(kHex[c >> 4]);
    out.push_back(kHex[c & 0xF]);
  };
  size_t i = 0;
  while (i < text.size()) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7F) {
      escape(c);
      ++i;
      continue;
    }
    if (c < 0x80) {
      out.push_back(static_cast<char>(c));
      ++i;
      continue;
    }
    // A well-formed UTF-8 sequence, not a C1 control, is kept; anything else is escaped.
    int len = c >= 0xC2 && c <= 0xDF   ? 2
              : c >= 0xE0 && c <= 0xEF ? 3
              : c >= 0xF0 && c <= 0xF4 ? 4
                                       : 0;
    bool ok = len > 0 && i + static_cast<size_t>(len) <= text.size();
    for (int k = 1; ok && k < len; ++k) {
      ok = (static_cast<unsigned char>(text[i + k]) & 0xC0) == 0x80;
    }
    if (ok && len == 2 && c == 0xC2 && static_cast<unsigned char>(text[i + 1]) < 0xA0) ok = false;
    if (ok && len == 3) {
      const unsigned char c1 = static_cast<unsigned char>(text[i + 1]);
      if ((c == 0xE0 && c1 < 0xA0) || (c == 0xED && c1 > 0x9F)) ok = false;  // overlong, surrogate
    }
    if (ok && len == 4) {
      const unsigned char c1 = static_cast<unsigned char>(text[i + 1]);
      if ((c == 0xF0 && c1 < 0x90) || (c == 0xF4 && c1 > 0x8F)) ok = false;
    }
    if (!ok) {
      escape(c);
      ++i;
      continue;
    }
    out.append(text.substr(i, static_cast<size_t>(len)));
    i += static_cast<size_t>(len);
  }
  return out;
}

namespace {

Inspection InspectUnsanitised(std::string_view envelope_bytes,
                              const std::vector<PublicKey>& trusted_keys) {
  Inspection out;
  DsseEnvelope envelope;
  std::string error;
  if (envelope_bytes.size() > (std::size_t{1} << 20)) {
    out.error = "envelope larger than 1 MiB";
    return out;
  }
  if (!ParseEnvelope(envelope_bytes, &envelope, &error)) {
    out.error = error;
    return out;
  }
  out.payload_type = envelope.payload_type;
  if (!trusted_keys.empty()) {
    out.signature_checked = true;
    out.signature_valid = VerifySignatures(envelope, trusted_keys, &out.signer_keyid, &error);
    if (!out.signature_valid) {
      out.error = error;
      return out;
    }
  }
  StrictJsonResult parsed = ParseStrictJson(envelope.payload);
  if (!parsed.ok()) {
    out.error = "payload: " + parsed.message;
    return out;
  }
  try {
    out.statement = StatementFromJson(parsed.value, "payload");
  } catch (const InputError& e) {
    out.error = e.what();
  }
  return out;
}

}  // namespace

std::vector<ModelFileDigest> ModelDirectoryDigests(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(fs::symlink_status(dir, ec))) {
    throw InputError("not a directory (or a symbolic link to one)", dir);
  }
  std::vector<ModelFileDigest> out;
  fs::recursive_directory_iterator it(dir, fs::directory_options::none, ec);
  if (ec) throw InputError("cannot list directory (" + ec.message() + ")", dir);
  for (; it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) throw InputError("cannot list directory (" + ec.message() + ")", dir);
    const fs::file_status st = it->symlink_status(ec);
    const std::string path = it->path().string();
    if (fs::is_directory(st)) continue;
    if (!fs::is_regular_file(st)) {
      throw InputError("not a regular file (symbolic link, device, socket?)", path);
    }
    const std::string name = it->path().lexically_relative(dir).generic_string();
    if (!IsValidSubjectName(name)) {
      throw InputError("file name '" + name + "' cannot be a certificate subject", path);
    }
    out.push_back({name, Sha256HexOfFile(path)});
  }
  if (ec) throw InputError("cannot list directory (" + ec.message() + ")", dir);
  std::sort(out.begin(), out.end(),
            [](const ModelFileDigest& a, const ModelFileDigest& b) { return a.name < b.name; });
  return out;
}

}  // namespace safed::certificates
