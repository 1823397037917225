// The safed certificate: an in-toto Statement v1 (github.com/in-toto/attestation,
// spec/v1/statement.md) whose predicate is the SAFED certificate of one model bundle.
//
//   {"_type": "https://in-toto.io/Statement/v1",
//    "subject": [{"name": "<file path in the bundle>", "digest": {"sha256": "<hex>"}}, ...],
//    "predicateType": "https://safed.dev/certificate/v5",
//    "predicate": <Certificate>}
//
// The predicate (member names camelCase, as in-toto's):
//   certificateId, serial, issuer, toolVersion, issuedAt, notBefore, expiresAt (RFC 3339 UTC,
//   certificates/rfc3339.h), system, validationData {name, sha256, numSamples},
//   domain {spec: <any JSON object, kept as given>, box: null | {xLower, xUpper, uLower,
//   uUpper}}, lambda, deltaURadius, controller, disturbanceRoute, tubeProjections,
//   constants {phi, C1bar, delta_u, L_Thetaw, lambda_min_M}, each
//   {value, sense, confidence, method, samplePlan: null | {numSamples, numBatches, batchSize,
//   sampler}, gev: null | {mu, sigma, xi}, gofPValue: null | number, seed: null | "<decimal>"},
//   jointConfidence {value, composition: "product" | "bonferroni", note}, seed "<decimal>",
//   ledger: null | {attempt, chainHead, familywiseConfidence, modelDigest}.
// Seeds are decimal strings: JSON numbers are doubles in RFC 8785 and cannot hold every
// uint64. The GEV parameters use Coles' sign convention (xi < 0: bounded maximum).
// deltaURadius (v3): delta_u bounds ||u_fb|| / ||x - x*|| only over the pairs it was sampled on,
// |x - x*|_inf <= deltaURadius (state units; the min-norm feedback of a CCM is not bounded at
// every distance: on the shipped jackal the fitted shape of delta_u is positive from a radius
// of 2). A planner keeps the tube's Euclidean radius eta / sqrt(lambda_min_M) within it.
//
// controller, disturbanceRoute, tubeProjections (v4; docs/formats.md, docs/tracking.md): the
// controller the constants hold for, "min_norm" (the paper's; C1bar is the CCM condition on
// g_perp, the tube a ball, the disturbance term by the Lipschitz route, tubeProjections null)
// or "linear_gain" (the bounded-gain controller of the bundle's gain file; C1bar is the
// closed-loop condition, disturbanceRoute "interval": the term bounded over the tube's set,
// and tubeProjections {state: [n], positionIndices, position, input: [m], feedbackNorm},
// exact constants of the
// metric and the gain per unit Riemannian distance), or "flat_gain" (the flat-coordinate
// controller of models/flat_outputs.h; C1bar is its constant closed-loop condition,
// disturbanceRoute "impulse_response": the tube is the box (T1) of controller/flat_tube.h,
// and tubeProjections are that box itself, eta = 1). A planner or controller refuses a
// certificate made for another controller than its bundle's.
//
// ledger (v5; certificates/ledger.h): when the attempt was recorded in an attempt ledger, its
// attempt number on the model digest, the ledger's chain head after its line, and the
// family-wise confidence over the attempts so far (at most jointConfidence). A gate given the
// ledger finds the line by its chain head and checks it against the certificate.
//
// Reading is strict: every member required, none unknown (duplicates are refused earlier, by
// ParseStrictJson), types and formats checked; errors are InputError naming the JSON path
// ("predicate/constants/phi/value"). Value ranges (C1bar < 0, ...) are NOT checked by the
// reader: ValidateCertificateValues() does that, so that the validity gate can name each
// failure on its own. The statement's canonical bytes (RFC 8785) are what is signed.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace safed::certificates {

inline constexpr char kStatementType[] = "https://in-toto.io/Statement/v1";
inline constexpr char kPredicateType[] = "https://safed.dev/certificate/v5";
inline constexpr char kPredicateTypePrefix[] = "https://safed.dev/certificate/";
inline constexpr char kPayloadType[] = "application/vnd.in-toto+json";

// The five constants of the tracking tube (docs/method.md), in this fixed order.
enum class ConstantId { kPhi, kC1bar, kDeltaU, kLThetaw, kLambdaMinM };
inline constexpr int kNumConstants = 5;
// "phi", "C1bar", "delta_u", "L_Thetaw", "lambda_min_M": the member names in `constants`.
const char* ConstantName(ConstantId id);
inline constexpr std::array<ConstantId, kNumConstants> kAllConstants = {
    ConstantId::kPhi, ConstantId::kC1bar, ConstantId::kDeltaU, ConstantId::kLThetaw,
    ConstantId::kLambdaMinM};

enum class BoundSense { kUpper, kLower };  // "upper" / "lower"
// The sense each constant must have: lambda_min_M is bounded from below, the rest from above.
BoundSense RequiredSense(ConstantId id);

inline constexpr char kMethodExact[] = "exact";  // computed exactly, no sampling, no GEV

struct SamplePlan {
  std::int64_t num_samples = 0;  // samples drawn (or validation points used)
  std::int64_t num_batches = 0;  // N_s
  std::int64_t batch_size = 0;   // N_b
  std::string sampler;           // e.g. "validation data in D", "uniform on D"
};

struct GevParameters {  // Coles (2001) sign convention
  double mu = 0;
  double sigma = 0;
  double xi = 0;
};

struct ConstantBound {
  double value = 0;
  BoundSense sense = BoundSense::kUpper;
  double confidence = 0;                  // in (0, 1]
  std::string method;                     // kMethodExact, or the EVT method's name
  std::optional<SamplePlan> sample_plan;  // null for exact
  std::optional<GevParameters> gev;       // null for exact
  std::optional<double> gof_p_value;      // null for exact
  std::optional<std::uint64_t> seed;      // null for exact
};

enum class JointComposition { kProduct, kBonferroni };  // "product" / "bonferroni"

struct JointConfidence {
  double value = 0;
  JointComposition composition = JointComposition::kProduct;
  std::string note;  // how it was composed, in words
};

// A hyper-rectangular trusted domain D = D_x x D_u (closed boxes).
struct DomainBox {
  std::vector<double> x_lower, x_upper;
  std::vector<double> u_lower, u_upper;
};

struct Domain {
  nlohmann::json spec = nlohmann::json::object();  // the domain as its producer describes it
  std::optional<DomainBox> box;                    // set when D is a hyper-rectangle
};

struct ValidationData {
  std::string name;    // file name
  std::string sha256;  // hex
  std::int64_t num_samples = 0;
};

enum class CertifiedController {
  kMinNorm,
  kLinearGain,
  kFlatGain
};  // "min_norm" / "linear_gain" / "flat_gain"
enum class DisturbanceRoute {
  kLipschitz,
  kInterval,
  kImpulseResponse
};  // "lipschitz" / "interval" / "impulse_response"
const char* CertifiedControllerName(CertifiedController c);
const char* DisturbanceRouteName(DisturbanceRoute r);
// The disturbance route each controller's tube takes (the only one a certificate may name).
DisturbanceRoute RouteOf(CertifiedController c);

struct CertifiedProjections {  // per unit Riemannian distance eta (flat_gain: the box); exact
  std::vector<double> state;   // n
  std::vector<int> position_indices;  // the state coordinates `position` projects onto
  double position = 0;
  std::vector<double> input;  // m
  double feedback_norm = 0;
  std::vector<double> flat_input;  // m for flat_gain ("flatInput": |K e|), else empty (absent)
};

// The predicate's tubeProjections member (null when absent).
nlohmann::json ProjectionsToJson(const std::optional<CertifiedProjections>& projections);

struct LedgerRecord {
  std::int64_t attempt = 0;          // >= 1
  std::string chain_head;            // sha256 hex: the ledger's head after this attempt
  double familywise_confidence = 0;  // in [0, jointConfidence]
  std::string model_digest;          // sha256 hex (certificates/ledger.h ModelDigest)
};

// The predicate's ledger member (null when absent).
nlohmann::json LedgerToJson(const std::optional<LedgerRecord>& ledger);

struct Certificate {
  std::string certificate_id;
  std::int64_t serial = 0;  // >= 1
  std::string issuer;
  std::string tool_version;
  std::string issued_at;   // RFC 3339 UTC
  std::string not_before;  // RFC 3339 UTC
  std::string expires_at;  // RFC 3339 UTC
  std::string system;      // the true system the validation data came from
  ValidationData validation_data;
  Domain domain;
  double lambda = 0;          // contraction rate the constants are certified for
  double delta_u_radius = 0;  // delta_u holds for |x - x*|_inf <= this (> 0)
  CertifiedController controller = CertifiedController::kMinNorm;
  DisturbanceRoute disturbance_route = DisturbanceRoute::kLipschitz;
  std::optional<CertifiedProjections> projections;     // set exactly for kLinearGain and kFlatGain
  std::array<ConstantBound, kNumConstants> constants;  // indexed by ConstantId
  JointConfidence joint_confidence;
  std::uint64_t seed = 0;
  std::optional<LedgerRecord> ledger;  // set when the attempt was recorded in a ledger

  ConstantBound& constant(ConstantId id) { return constants[static_cast<int>(id)]; }
  const ConstantBound& constant(ConstantId id) const { return constants[static_cast<int>(id)]; }
};

struct Subject {
  std::string name;    // path of the file inside the model bundle, '/'-separated
  std::string sha256;  // lowercase hex
};

struct Statement {
  std::vector<Subject> subjects;
  Certificate certificate;
};

// JSON forms (see the top of this file). To*Json needs finite numbers to be canonicalisable.
nlohmann::json CertificateToJson(const Certificate& certificate);
nlohmann::json StatementToJson(const Statement& statement);
// Strict readers; throw InputError naming the JSON path under `where`.
Certificate CertificateFromJson(const nlohmann::json& j, const std::string& where);
Statement StatementFromJson(const nlohmann::json& j, const std::string& where);

// RFC 8785 canonical bytes of the statement: the DSSE payload. Throws InputError for values
// without a JSON form (NaN, infinities).
std::string CanonicalStatementBytes(const Statement& statement);

// A subject name is a relative '/'-separated path: non-empty components, none "." or "..",
// no backslash, no control characters, at most 255 bytes.
bool IsValidSubjectName(std::string_view name);

// Why a certificate's values are not acceptable (the gate reports each on its own).
enum class ValueProblem {
  kNone,
  kNotFinite,   // a number is NaN or infinite
  kSense,       // a constant has the wrong sense for its meaning
  kOutOfRange,  // projections inconsistent with the controller, C1bar >= 0, lambda_min_M <= 0,
                // phi/delta_u/L_Thetaw < 0, lambda <= 0, deltaURadius <= 0, GEV sigma <= 0, an
                // empty box, notBefore >= expiresAt ...
  kConfidence,  // a confidence outside (0, 1] or a p-value outside [0, 1]
  kJointInconsistent,  // the joint confidence exceeds what its composition gives, or the
                       // family-wise confidence exceeds the joint one
};

struct ValueCheck {
  ValueProblem problem = ValueProblem::kNone;
  std::string message;  // names the member and its value
  bool ok() const { return problem == ValueProblem::kNone; }
};

// Checks every value of a structurally valid certificate (see ValueProblem), in the order
// finite, sense, range, confidence, joint; returns the first problem.
ValueCheck ValidateCertificateValues(const Certificate& certificate);

}  // namespace safed::certificates
