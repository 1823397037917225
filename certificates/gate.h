// The validity gate: what a planner or controller checks before it uses a model
// (docs/method.md, "The certificate gate"). Library safed::gate:
// depends on safed::common, nlohmann_json and libsodium only (no Ceres, no libtorch).
//
// CheckCertificate() runs these checks in this order and stops at the first failure; every
// failure has a stable name (GateCheckName) that callers and tests may rely on:
//   policy_invalid            the caller's GatePolicy fails IsValid
//   envelope_too_large        more than policy.max_envelope_bytes
//   envelope_malformed        not a strict DSSE JSON envelope (certificates/dsse.h)
//   payload_type              payloadType is not exactly "application/vnd.in-toto+json"
//   signature                 no signature verifies over PAE(payloadType, payload bytes) with
//                             a pinned trusted key (keyid is only a hint: every pinned key is
//                             tried; a verifying signature whose non-empty keyid names a
//                             different key is refused as tampered); every listed signature
//                             must verify with some pinned key
//   payload_non_finite        (after the signature only) the payload holds NaN/Infinity or a
//                             number that overflows a double: no constant can be finite
//   payload_duplicate_key     the payload names a member twice
//   payload_malformed         the payload is not JSON (or nested too deeply)
//   payload_not_canonical     the payload bytes are not their own RFC 8785 form
//   statement_type            _type is not "https://in-toto.io/Statement/v1"
//   predicate_type            predicateType is not "https://safed.dev/certificate/v5"
//                             (another version of this project's format included)
//   certificate_schema        a member missing, unknown, of the wrong type or format
//   subject_missing           a model file the caller checks is not among the subjects
//   subject_digest_mismatch   a model file's sha256 differs from its subject's
//   model_file_missing        (complete bundles only) a subject names a file the caller lacks
//   not_yet_valid             now < notBefore
//   expired                   now >= expiresAt
//   constant_not_finite       a number in the certificate is NaN or infinite (JSON has no
//                             such numbers, so a payload reaches this only through a bug;
//                             NaN/Infinity written into a payload is payload_non_finite)
//   constant_sense            a constant has the wrong bound sense (lambda_min_M is "lower")
//   constant_out_of_range     C1bar >= 0, lambda_min_M <= 0, phi, delta_u or L_Thetaw < 0,
//                             lambda <= 0, deltaURadius <= 0, a GEV scale <= 0, a box with
//                             lower > upper
//   confidence_out_of_range   a confidence outside (0, 1] or a p-value outside [0, 1]
//   joint_confidence_inconsistent  the joint confidence exceeds its stated composition
//   confidence_below_policy   jointConfidence.value < policy.min_confidence
//   ledger_invalid            (policy.ledger only) the given attempt ledger does not hold: a
//                             line edited, removed, reordered or cut (certificates/ledger.h)
//   ledger_missing            the certificate records no ledger attempt
//   ledger_head_not_found     no line of the ledger has the certificate's chain head (its line
//                             was cut off the end, or the ledger is another one)
//   ledger_entry_mismatch     the line differs from the certificate (model digest, attempt,
//                             family-wise or joint confidence, seed, validation digest, time,
//                             or a verdict other than certified)
//   attempt_not_first         policy.ledger requires attempt 1 and the ledger holds more than one
//                             attempt on the model (this certificate's or a later one)
//   familywise_below_policy   the family-wise confidence over all the ledger's attempts on the
//                             model is below the policy's minimum
//   region_not_box            a region was requested but the domain is not a box
//   region_outside_domain     the requested state (and input) box is not inside D's box
// Deny by default: a verdict is valid only when every check ran and passed.
// Thread-safe; no I/O except the file helpers at the bottom.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "certificates/certificate.h"
#include "certificates/keys.h"

namespace safed::certificates {

enum class GateStatus { kValid, kInvalid };

enum class GateCheck {
  kNone,  // valid
  kPolicyInvalid,
  kEnvelopeTooLarge,
  kEnvelopeMalformed,
  kPayloadType,
  kSignature,
  kPayloadNonFinite,
  kPayloadDuplicateKey,
  kPayloadMalformed,
  kPayloadNotCanonical,
  kStatementType,
  kPredicateType,
  kCertificateSchema,
  kSubjectMissing,
  kSubjectDigestMismatch,
  kModelFileMissing,
  kNotYetValid,
  kExpired,
  kConstantNotFinite,
  kConstantSense,
  kConstantOutOfRange,
  kConfidenceOutOfRange,
  kJointConfidenceInconsistent,
  kConfidenceBelowPolicy,
  kLedgerInvalid,
  kLedgerMissing,
  kLedgerHeadNotFound,
  kLedgerEntryMismatch,
  kAttemptNotFirst,
  kFamilywiseBelowPolicy,
  kRegionNotBox,
  kRegionOutsideDomain,
};

// The stable name of a check, e.g. "signature", "expired"; "none" for kNone.
const char* GateCheckName(GateCheck check);

// A model file as the caller has it: the name its subject must carry and the sha256 of the
// exact bytes the caller loads (hash what you load, not what is on disk later).
struct ModelFileDigest {
  std::string name;
  std::string sha256;
};

// A requested operating region: a state box, and optionally an input box (empty vectors:
// not checked). Closed boxes; inside means lower >= D's lower and upper <= D's upper.
struct RequestedRegion {
  std::vector<double> x_lower, x_upper;
  std::vector<double> u_lower, u_upper;
};

// An attempt ledger the certificate must be recorded in (certificates/ledger.h).
struct LedgerPolicy {
  std::string bytes;  // the ledger file's bytes as the caller read them
  std::string name;   // names it in messages (e.g. its path)
  bool require_first_attempt = false;
  double min_familywise_confidence = 0;  // in [0, 1]
};

struct GatePolicy {
  std::vector<PublicKey> trusted_keys;       // pinned; at least one
  double min_confidence = -1;                // required joint confidence, in [0, 1]; must be set
  std::optional<std::int64_t> now_unix_s;    // must be set (never read from the clock here)
  std::vector<ModelFileDigest> model_files;  // each must match a subject
  // When true, `model_files` is the whole bundle: every subject must be among them too.
  bool model_files_complete = false;
  std::optional<RequestedRegion> region;
  std::optional<LedgerPolicy> ledger;  // when set, the certificate must be in this ledger
  std::size_t max_envelope_bytes = std::size_t{1} << 20;  // 1 MiB

  bool IsValid(std::string* error) const;
};

struct GateVerdict {
  GateStatus status = GateStatus::kInvalid;  // deny by default
  GateCheck failed_check = GateCheck::kNone;
  std::string message;                 // what failed, with the offending value
  std::string signer_keyid;            // the pinned key that verified, once the signature passed
  std::string payload_sha256;          // of the verified payload bytes, once the signature passed
  std::optional<Statement> statement;  // set only when status == kValid

  bool valid() const { return status == GateStatus::kValid; }
  const char* check_name() const { return GateCheckName(failed_check); }
};

// Runs the gate on the bytes of a certificate file (a DSSE envelope).
GateVerdict CheckCertificate(std::string_view envelope_bytes, const GatePolicy& policy);

// For display only (safed cert show): the envelope's statement and whether its signature was
// checked. With no trusted keys the signature is not checked and `signature_checked` is
// false: the contents are then UNVERIFIED. Never use an inspection to decide anything; use
// CheckCertificate.
struct Inspection {
  bool signature_checked = false;
  bool signature_valid = false;
  std::string signer_keyid;
  std::string payload_type;
  std::string error;  // why the statement could not be read (empty when it could)
  std::optional<Statement> statement;
};
Inspection InspectCertificate(std::string_view envelope_bytes,
                              const std::vector<PublicKey>& trusted_keys);

// Every regular file under `dir` (recursively, sorted by name), named by its '/'-separated
// path relative to `dir`, with its sha256. Throws InputError naming the path for anything
// that is not a regular file or directory (symbolic links included), an unreadable file, or a
// name that IsValidSubjectName refuses.
std::vector<ModelFileDigest> ModelDirectoryDigests(const std::string& dir);

// `text` made safe to print on a terminal: control bytes (below 0x20, 0x7F), C1 control
// characters (UTF-8 C2 80..C2 9F) and bytes that are not valid UTF-8 become "\xNN" escapes, so
// that an unverified certificate cannot rewrite the screen (hide a warning, fake a verdict) with
// escape sequences. Verdict messages and inspection errors are already made safe with it.
std::string PrintableText(std::string_view text);

}  // namespace safed::certificates
