#include "certificates/certificate.h"

#include <charconv>
#include <cmath>
#include <set>

#include "certificates/canonical_json.h"
#include "certificates/rfc3339.h"
#include "common/confidence.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"

namespace safed::certificates {
namespace {

using nlohmann::json;

// ---- strict reading helpers -----------------------------------------------------------------

void ExpectObject(const json& j, const std::string& where,
                  std::initializer_list<const char*> keys) {
  if (!j.is_object()) throw InputError("expected a JSON object", where);
  std::set<std::string> allowed(keys.begin(), keys.end());
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!allowed.count(it.key())) throw InputError("unknown member '" + it.key() + "'", where);
  }
  for (const char* key : keys) {
    if (!j.contains(key)) throw InputError(std::string("missing member '") + key + "'", where);
  }
}

std::string GetString(const json& j, const char* key, const std::string& where,
                      bool allow_empty = false) {
  const json& v = j.at(key);
  if (!v.is_string()) throw InputError("expected a string", where + "/" + key);
  std::string s = v.get<std::string>();
  if (!allow_empty && s.empty()) throw InputError("empty string", where + "/" + key);
  return s;
}

double GetNumber(const json& j, const char* key, const std::string& where) {
  const json& v = j.at(key);
  if (!v.is_number()) throw InputError("expected a number", where + "/" + key);
  return v.get<double>();
}

std::optional<double> GetOptionalNumber(const json& j, const char* key, const std::string& where) {
  if (j.at(key).is_null()) return std::nullopt;
  return GetNumber(j, key, where);
}

std::int64_t GetInteger(const json& j, const char* key, const std::string& where,
                        std::int64_t min_value) {
  const json& v = j.at(key);
  constexpr std::int64_t kMaxExact = std::int64_t{1} << 53;
  std::int64_t n;
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(kMaxExact)) {
      throw InputError("integer " + std::to_string(u) + " above 2^53", where + "/" + key);
    }
    n = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    n = v.get<std::int64_t>();
  } else {
    throw InputError("expected an integer", where + "/" + key);
  }
  if (n < min_value || n > kMaxExact) {
    throw InputError(
        "integer " + std::to_string(n) + " below " + std::to_string(min_value) + " or above 2^53",
        where + "/" + key);
  }
  return n;
}

bool ParseDecimalU64(const std::string& s, std::uint64_t* value) {
  if (s.empty() || s.size() > 20 || (s.size() > 1 && s[0] == '0')) return false;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
  }
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *value);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::uint64_t SeedFromJson(const json& v, const std::string& where) {
  std::uint64_t seed = 0;
  if (!v.is_string() || !ParseDecimalU64(v.get<std::string>(), &seed)) {
    throw InputError("a seed is a decimal string of a 64-bit unsigned integer", where);
  }
  return seed;
}

std::string GetTime(const json& j, const char* key, const std::string& where) {
  const std::string s = GetString(j, key, where);
  ParseRfc3339Utc(s, where + "/" + key);
  return s;
}

std::string GetSha256(const json& j, const char* key, const std::string& where) {
  const std::string s = GetString(j, key, where);
  if (!IsSha256Hex(s)) {
    throw InputError("not a sha256 digest (64 lowercase hex digits): '" + s + "'",
                     where + "/" + key);
  }
  return s;
}

std::vector<double> GetNumberArray(const json& j, const char* key, const std::string& where) {
  const json& v = j.at(key);
  if (!v.is_array()) throw InputError("expected an array of numbers", where + "/" + key);
  std::vector<double> out;
  for (size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number()) {
      throw InputError("expected a number", where + "/" + key + "/" + std::to_string(i));
    }
    out.push_back(v[i].get<double>());
  }
  return out;
}

json NumberArray(const std::vector<double>& values) {
  json a = json::array();
  for (double v : values) a.push_back(v);
  return a;
}

const char* SenseName(BoundSense s) { return s == BoundSense::kUpper ? "upper" : "lower"; }
const char* CompositionName(JointComposition c) {
  return c == JointComposition::kProduct ? "product" : "bonferroni";
}

json ConstantToJson(const ConstantBound& c) {
  json j;
  j["value"] = c.value;
  j["sense"] = SenseName(c.sense);
  j["confidence"] = c.confidence;
  j["method"] = c.method;
  if (c.sample_plan) {
    j["samplePlan"] = {{"numSamples", c.sample_plan->num_samples},
                       {"numBatches", c.sample_plan->num_batches},
                       {"batchSize", c.sample_plan->batch_size},
                       {"sampler", c.sample_plan->sampler}};
  } else {
    j["samplePlan"] = nullptr;
  }
  if (c.gev) {
    j["gev"] = {{"mu", c.gev->mu}, {"sigma", c.gev->sigma}, {"xi", c.gev->xi}};
  } else {
    j["gev"] = nullptr;
  }
  j["gofPValue"] = c.gof_p_value ? json(*c.gof_p_value) : json(nullptr);
  j["seed"] = c.seed ? json(std::to_string(*c.seed)) : json(nullptr);
  return j;
}

ConstantBound ConstantFromJson(const json& j, const std::string& where) {
  ExpectObject(
      j, where,
      {"value", "sense", "confidence", "method", "samplePlan", "gev", "gofPValue", "seed"});
  ConstantBound c;
  c.value = GetNumber(j, "value", where);
  const std::string sense = GetString(j, "sense", where);
  if (sense == "upper") {
    c.sense = BoundSense::kUpper;
  } else if (sense == "lower") {
    c.sense = BoundSense::kLower;
  } else {
    throw InputError("sense '" + sense + "' is neither 'upper' nor 'lower'", where + "/sense");
  }
  c.confidence = GetNumber(j, "confidence", where);
  c.method = GetString(j, "method", where);
  if (!j["samplePlan"].is_null()) {
    const std::string w = where + "/samplePlan";
    const json& p = j["samplePlan"];
    ExpectObject(p, w, {"numSamples", "numBatches", "batchSize", "sampler"});
    c.sample_plan = SamplePlan{GetInteger(p, "numSamples", w, 1), GetInteger(p, "numBatches", w, 1),
                               GetInteger(p, "batchSize", w, 1), GetString(p, "sampler", w)};
  }
  if (!j["gev"].is_null()) {
    const std::string w = where + "/gev";
    ExpectObject(j["gev"], w, {"mu", "sigma", "xi"});
    c.gev = GevParameters{GetNumber(j["gev"], "mu", w), GetNumber(j["gev"], "sigma", w),
                          GetNumber(j["gev"], "xi", w)};
  }
  c.gof_p_value = GetOptionalNumber(j, "gofPValue", where);
  if (!j["seed"].is_null()) c.seed = SeedFromJson(j["seed"], where + "/seed");
  // Exact constants carry no sampling; every other method carries all of its provenance.
  const bool exact = c.method == kMethodExact;
  const bool any = c.sample_plan || c.gev || c.gof_p_value || c.seed;
  const bool all = c.sample_plan && c.gev && c.gof_p_value && c.seed;
  if (exact && any) {
    throw InputError("method 'exact' takes null samplePlan, gev, gofPValue and seed", where);
  }
  if (!exact && !all) {
    throw InputError("method '" + c.method +
                         "' needs samplePlan, gev, gofPValue and seed (only 'exact' has none)",
                     where);
  }
  return c;
}

std::string SubjectWhere(const std::string& where, size_t i) {
  return where + "/subject/" + std::to_string(i);
}

}  // namespace

const char* ConstantName(ConstantId id) {
  switch (id) {
    case ConstantId::kPhi:
      return "phi";
    case ConstantId::kC1bar:
      return "C1bar";
    case ConstantId::kDeltaU:
      return "delta_u";
    case ConstantId::kLThetaw:
      return "L_Thetaw";
    case ConstantId::kLambdaMinM:
      return "lambda_min_M";
  }
  return "?";
}

BoundSense RequiredSense(ConstantId id) {
  return id == ConstantId::kLambdaMinM ? BoundSense::kLower : BoundSense::kUpper;
}

bool IsValidSubjectName(std::string_view name) {
  if (name.empty() || name.size() > 255) return false;
  size_t start = 0;
  while (true) {
    const size_t slash = name.find('/', start);
    const std::string_view part = name.substr(
        start, slash == std::string_view::npos ? std::string_view::npos : slash - start);
    if (part.empty() || part == "." || part == "..") return false;
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  for (char c : name) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F || c == '\\') return false;
  }
  return true;
}

const char* CertifiedControllerName(CertifiedController c) {
  switch (c) {
    case CertifiedController::kMinNorm:
      return "min_norm";
    case CertifiedController::kLinearGain:
      return "linear_gain";
    case CertifiedController::kFlatGain:
      return "flat_gain";
  }
  SAFED_CHECK(false, "controller kind");
}
const char* DisturbanceRouteName(DisturbanceRoute r) {
  switch (r) {
    case DisturbanceRoute::kLipschitz:
      return "lipschitz";
    case DisturbanceRoute::kInterval:
      return "interval";
    case DisturbanceRoute::kImpulseResponse:
      return "impulse_response";
  }
  SAFED_CHECK(false, "disturbance route");
}

// The disturbance route each controller's tube takes.
DisturbanceRoute RouteOf(CertifiedController c) {
  switch (c) {
    case CertifiedController::kMinNorm:
      return DisturbanceRoute::kLipschitz;
    case CertifiedController::kLinearGain:
      return DisturbanceRoute::kInterval;
    case CertifiedController::kFlatGain:
      return DisturbanceRoute::kImpulseResponse;
  }
  SAFED_CHECK(false, "controller kind");
}

json ProjectionsToJson(const std::optional<CertifiedProjections>& p) {
  if (!p) return nullptr;
  json idx = json::array();
  for (int i : p->position_indices) idx.push_back(i);
  json out = {{"state", NumberArray(p->state)},
              {"positionIndices", idx},
              {"position", p->position},
              {"input", NumberArray(p->input)},
              {"feedbackNorm", p->feedback_norm}};
  if (!p->flat_input.empty()) out["flatInput"] = NumberArray(p->flat_input);
  return out;
}

namespace {

std::optional<CertifiedProjections> ProjectionsFromJson(const json& j, const std::string& w) {
  if (j.is_null()) return std::nullopt;
  const bool flat = j.is_object() && j.contains("flatInput");
  if (flat) {
    ExpectObject(j, w,
                 {"state", "positionIndices", "position", "input", "feedbackNorm", "flatInput"});
  } else {
    ExpectObject(j, w, {"state", "positionIndices", "position", "input", "feedbackNorm"});
  }
  CertifiedProjections p;
  if (flat) p.flat_input = GetNumberArray(j, "flatInput", w);
  p.state = GetNumberArray(j, "state", w);
  const json& idx = j["positionIndices"];
  if (!idx.is_array() || idx.empty())
    throw InputError("expected a non-empty array", w + "/positionIndices");
  for (std::size_t k = 0; k < idx.size(); ++k) {
    if (!idx[k].is_number_integer() || idx[k].get<std::int64_t>() < 0 ||
        idx[k].get<std::int64_t>() >= static_cast<std::int64_t>(p.state.size())) {
      throw InputError("expected a state index below " + std::to_string(p.state.size()),
                       w + "/positionIndices/" + std::to_string(k));
    }
    p.position_indices.push_back(idx[k].get<int>());
  }
  p.position = GetNumber(j, "position", w);
  p.input = GetNumberArray(j, "input", w);
  p.feedback_norm = GetNumber(j, "feedbackNorm", w);
  return p;
}

template <class E>
E GetEnum(const json& j, const char* key, const std::string& where,
          std::initializer_list<std::pair<const char*, E>> names) {
  const std::string v = GetString(j, key, where);
  std::string known;
  for (const auto& [name, value] : names) {
    if (v == name) return value;
    known += (known.empty() ? "" : ", ") + std::string(name);
  }
  throw InputError("unknown value '" + v + "' (known: " + known + ")", where + "/" + key);
}

// Reads the certificate's "validationData" member.
ValidationData ValidationDataFromJson(const json& j, const std::string& where) {
  const std::string w = where + "/validationData";
  const json& v = j["validationData"];
  ExpectObject(v, w, {"name", "sha256", "numSamples"});
  ValidationData data;
  data.name = GetString(v, "name", w);
  data.sha256 = GetSha256(v, "sha256", w);
  data.num_samples = GetInteger(v, "numSamples", w, 1);
  return data;
}

// Reads a domain box (member `box` of the domain object `d`); its bounds must pair up.
DomainBox DomainBoxFromJson(const json& d, const std::string& wb) {
  ExpectObject(d["box"], wb, {"xLower", "xUpper", "uLower", "uUpper"});
  DomainBox box;
  box.x_lower = GetNumberArray(d["box"], "xLower", wb);
  box.x_upper = GetNumberArray(d["box"], "xUpper", wb);
  box.u_lower = GetNumberArray(d["box"], "uLower", wb);
  box.u_upper = GetNumberArray(d["box"], "uUpper", wb);
  if (box.x_lower.empty() || box.x_lower.size() != box.x_upper.size() ||
      box.u_lower.size() != box.u_upper.size()) {
    throw InputError(
        "box bounds: xLower/xUpper (non-empty) and uLower/uUpper must have "
        "equal lengths",
        wb);
  }
  return box;
}

// Reads the certificate's "domain" member: its spec and, when not null, its box.
Domain DomainFromJson(const json& j, const std::string& where) {
  const std::string w = where + "/domain";
  const json& d = j["domain"];
  ExpectObject(d, w, {"spec", "box"});
  if (!d["spec"].is_object()) throw InputError("expected a JSON object", w + "/spec");
  Domain domain;
  domain.spec = d["spec"];
  if (!d["box"].is_null()) domain.box = DomainBoxFromJson(d, w + "/box");
  return domain;
}

// Reads the certificate's "constants" member into the constants of *c.
void ConstantsFromJson(const json& j, const std::string& where, Certificate* c) {
  const std::string w = where + "/constants";
  const json& k = j["constants"];
  ExpectObject(k, w, {"phi", "C1bar", "delta_u", "L_Thetaw", "lambda_min_M"});
  for (ConstantId id : kAllConstants) {
    c->constant(id) = ConstantFromJson(k[ConstantName(id)], w + "/" + ConstantName(id));
  }
}

// Reads the certificate's "jointConfidence" member.
JointConfidence JointConfidenceFromJson(const json& j, const std::string& where) {
  const std::string w = where + "/jointConfidence";
  const json& jc = j["jointConfidence"];
  ExpectObject(jc, w, {"value", "composition", "note"});
  JointConfidence joint;
  joint.value = GetNumber(jc, "value", w);
  const std::string comp = GetString(jc, "composition", w);
  if (comp == "product") {
    joint.composition = JointComposition::kProduct;
  } else if (comp == "bonferroni") {
    joint.composition = JointComposition::kBonferroni;
  } else {
    throw InputError("composition '" + comp + "' is neither 'product' nor 'bonferroni'",
                     w + "/composition");
  }
  joint.note = GetString(jc, "note", w, /*allow_empty=*/true);
  return joint;
}

// Reads the certificate's "ledger" member; nullopt when it is null.
std::optional<LedgerRecord> LedgerFromJson(const json& j, const std::string& where) {
  if (j["ledger"].is_null()) return std::nullopt;
  const std::string w = where + "/ledger";
  const json& l = j["ledger"];
  ExpectObject(l, w, {"attempt", "chainHead", "familywiseConfidence", "modelDigest"});
  return LedgerRecord{GetInteger(l, "attempt", w, 1), GetSha256(l, "chainHead", w),
                      GetNumber(l, "familywiseConfidence", w), GetSha256(l, "modelDigest", w)};
}

}  // namespace

json LedgerToJson(const std::optional<LedgerRecord>& ledger) {
  if (!ledger) return nullptr;
  return {{"attempt", ledger->attempt},
          {"chainHead", ledger->chain_head},
          {"familywiseConfidence", ledger->familywise_confidence},
          {"modelDigest", ledger->model_digest}};
}

json CertificateToJson(const Certificate& c) {
  json j;
  j["certificateId"] = c.certificate_id;
  j["serial"] = c.serial;
  j["issuer"] = c.issuer;
  j["toolVersion"] = c.tool_version;
  j["issuedAt"] = c.issued_at;
  j["notBefore"] = c.not_before;
  j["expiresAt"] = c.expires_at;
  j["system"] = c.system;
  j["validationData"] = {{"name", c.validation_data.name},
                         {"sha256", c.validation_data.sha256},
                         {"numSamples", c.validation_data.num_samples}};
  json domain;
  domain["spec"] = c.domain.spec;
  if (c.domain.box) {
    domain["box"] = {{"xLower", NumberArray(c.domain.box->x_lower)},
                     {"xUpper", NumberArray(c.domain.box->x_upper)},
                     {"uLower", NumberArray(c.domain.box->u_lower)},
                     {"uUpper", NumberArray(c.domain.box->u_upper)}};
  } else {
    domain["box"] = nullptr;
  }
  j["domain"] = domain;
  j["lambda"] = c.lambda;
  j["deltaURadius"] = c.delta_u_radius;
  j["controller"] = CertifiedControllerName(c.controller);
  j["disturbanceRoute"] = DisturbanceRouteName(c.disturbance_route);
  j["tubeProjections"] = ProjectionsToJson(c.projections);
  json constants = json::object();
  for (ConstantId id : kAllConstants) constants[ConstantName(id)] = ConstantToJson(c.constant(id));
  j["constants"] = constants;
  j["jointConfidence"] = {{"value", c.joint_confidence.value},
                          {"composition", CompositionName(c.joint_confidence.composition)},
                          {"note", c.joint_confidence.note}};
  j["seed"] = std::to_string(c.seed);
  j["ledger"] = LedgerToJson(c.ledger);
  return j;
}

Certificate CertificateFromJson(const json& j, const std::string& where) {
  ExpectObject(
      j, where,
      {"certificateId", "serial", "issuer", "toolVersion", "issuedAt", "notBefore", "expiresAt",
       "system", "validationData", "domain", "lambda", "deltaURadius", "controller",
       "disturbanceRoute", "tubeProjections", "constants", "jointConfidence", "seed", "ledger"});
  Certificate c;
  c.certificate_id = GetString(j, "certificateId", where);
  c.serial = GetInteger(j, "serial", where, 1);
  c.issuer = GetString(j, "issuer", where);
  c.tool_version = GetString(j, "toolVersion", where);
  c.issued_at = GetTime(j, "issuedAt", where);
  c.not_before = GetTime(j, "notBefore", where);
  c.expires_at = GetTime(j, "expiresAt", where);
  c.system = GetString(j, "system", where);
  c.validation_data = ValidationDataFromJson(j, where);
  c.domain = DomainFromJson(j, where);
  c.lambda = GetNumber(j, "lambda", where);
  c.delta_u_radius = GetNumber(j, "deltaURadius", where);
  c.controller = GetEnum<CertifiedController>(j, "controller", where,
                                              {{"min_norm", CertifiedController::kMinNorm},
                                               {"linear_gain", CertifiedController::kLinearGain},
                                               {"flat_gain", CertifiedController::kFlatGain}});
  c.disturbance_route =
      GetEnum<DisturbanceRoute>(j, "disturbanceRoute", where,
                                {{"lipschitz", DisturbanceRoute::kLipschitz},
                                 {"interval", DisturbanceRoute::kInterval},
                                 {"impulse_response", DisturbanceRoute::kImpulseResponse}});
  c.projections = ProjectionsFromJson(j["tubeProjections"], where + "/tubeProjections");
  ConstantsFromJson(j, where, &c);
  c.joint_confidence = JointConfidenceFromJson(j, where);
  c.seed = SeedFromJson(j["seed"], where + "/seed");
  c.ledger = LedgerFromJson(j, where);
  return c;
}

json StatementToJson(const Statement& s) {
  json subjects = json::array();
  for (const auto& sub : s.subjects) {
    subjects.push_back({{"name", sub.name}, {"digest", {{"sha256", sub.sha256}}}});
  }
  return {{"_type", kStatementType},
          {"subject", subjects},
          {"predicateType", kPredicateType},
          {"predicate", CertificateToJson(s.certificate)}};
}

Statement StatementFromJson(const json& j, const std::string& where) {
  ExpectObject(j, where, {"_type", "subject", "predicateType", "predicate"});
  if (GetString(j, "_type", where) != kStatementType) {
    throw InputError("_type is not '" + std::string(kStatementType) + "'", where + "/_type");
  }
  if (GetString(j, "predicateType", where) != kPredicateType) {
    throw InputError("predicateType is not '" + std::string(kPredicateType) + "'",
                     where + "/predicateType");
  }
  Statement s;
  const json& subjects = j["subject"];
  if (!subjects.is_array() || subjects.empty()) {
    throw InputError("expected a non-empty array of subjects", where + "/subject");
  }
  std::set<std::string> names;
  for (size_t i = 0; i < subjects.size(); ++i) {
    const std::string w = SubjectWhere(where, i);
    ExpectObject(subjects[i], w, {"name", "digest"});
    Subject sub;
    sub.name = GetString(subjects[i], "name", w);
    if (!IsValidSubjectName(sub.name)) {
      throw InputError("subject name '" + sub.name + "' is not a relative path inside a bundle",
                       w + "/name");
    }
    ExpectObject(subjects[i]["digest"], w + "/digest", {"sha256"});
    sub.sha256 = GetSha256(subjects[i]["digest"], "sha256", w + "/digest");
    if (!names.insert(sub.name).second) {
      throw InputError("subject '" + sub.name + "' listed twice", w + "/name");
    }
    s.subjects.push_back(std::move(sub));
  }
  s.certificate = CertificateFromJson(j["predicate"], where + "/predicate");
  return s;
}

std::string CanonicalStatementBytes(const Statement& statement) {
  return Canonicalize(StatementToJson(statement), "statement");
}

namespace {

// The controller, the disturbance route and the projections agree: linear_gain with the
// interval route and projections (state, input non-negative, position > 0), flat_gain with
// the impulse-response route and projections, min_norm with the Lipschitz route and none.
ValueCheck CheckProjections(const Certificate& c) {
  auto fail = [](const std::string& m) { return ValueCheck{ValueProblem::kOutOfRange, m}; };
  const bool gain = c.controller != CertifiedController::kMinNorm;
  if (c.disturbance_route != RouteOf(c.controller)) {
    return fail(std::string("disturbanceRoute '") + DisturbanceRouteName(c.disturbance_route) +
                "' does not go with controller '" + CertifiedControllerName(c.controller) + "'");
  }
  if (gain != c.projections.has_value()) {
    return fail(std::string("tubeProjections must be ") + (gain ? "given" : "null") +
                " for controller '" + CertifiedControllerName(c.controller) + "'");
  }
  if (!gain) return ValueCheck{};
  const CertifiedProjections& p = *c.projections;
  if (p.state.empty() || p.input.empty()) return fail("tubeProjections: empty state or input");
  for (double v : p.state) {
    if (!(v >= 0)) return fail("tubeProjections/state has " + FormatDouble(v) + " < 0");
  }
  for (double v : p.input) {
    if (!(v >= 0)) return fail("tubeProjections/input has " + FormatDouble(v) + " < 0");
  }
  if (!(p.position > 0) || !(p.feedback_norm >= 0)) {
    return fail("tubeProjections: position " + FormatDouble(p.position) +
                " must be > 0 and feedbackNorm " + FormatDouble(p.feedback_norm) + " >= 0");
  }
  const bool flat = c.controller == CertifiedController::kFlatGain;
  if (flat != !p.flat_input.empty() || (flat && p.flat_input.size() != p.input.size())) {
    return fail(std::string("tubeProjections/flatInput must ") +
                (flat ? "list one value per input" : "be absent") + " for controller '" +
                CertifiedControllerName(c.controller) + "'");
  }
  for (double v : p.flat_input) {
    if (!(v >= 0)) return fail("tubeProjections/flatInput has " + FormatDouble(v) + " < 0");
  }
  return ValueCheck{};
}

// A refused value: its problem and the message naming it.
ValueCheck ValueFailure(ValueProblem problem, const std::string& message) {
  return ValueCheck{problem, message};
}

// Every number of the certificate is finite; the first one that is not is reported.
ValueCheck CheckFinite(const Certificate& c) {
  std::vector<std::pair<std::string, double>> numbers = {
      {"lambda", c.lambda},
      {"deltaURadius", c.delta_u_radius},
      {"jointConfidence/value", c.joint_confidence.value}};
  if (c.ledger) numbers.push_back({"ledger/familywiseConfidence", c.ledger->familywise_confidence});
  for (ConstantId id : kAllConstants) {
    const std::string n = std::string("constants/") + ConstantName(id);
    const ConstantBound& k = c.constant(id);
    numbers.push_back({n + "/value", k.value});
    numbers.push_back({n + "/confidence", k.confidence});
    if (k.gev) {
      numbers.push_back({n + "/gev/mu", k.gev->mu});
      numbers.push_back({n + "/gev/sigma", k.gev->sigma});
      numbers.push_back({n + "/gev/xi", k.gev->xi});
    }
    if (k.gof_p_value) numbers.push_back({n + "/gofPValue", *k.gof_p_value});
  }
  if (c.domain.box) {
    const DomainBox& b = *c.domain.box;
    for (const auto* v : {&b.x_lower, &b.x_upper, &b.u_lower, &b.u_upper}) {
      for (double x : *v) numbers.push_back({"domain/box", x});
    }
  }
  if (c.projections) {
    numbers.push_back({"tubeProjections/position", c.projections->position});
    numbers.push_back({"tubeProjections/feedbackNorm", c.projections->feedback_norm});
    for (double x : c.projections->state) numbers.push_back({"tubeProjections/state", x});
    for (double x : c.projections->input) numbers.push_back({"tubeProjections/input", x});
  }
  for (const auto& [name, value] : numbers) {
    if (!std::isfinite(value)) {
      return ValueFailure(ValueProblem::kNotFinite,
                          name + " is not finite (" + std::to_string(value) + ")");
    }
  }
  return ValueCheck{};
}

// Every constant has the bound sense its meaning requires.
ValueCheck CheckSenses(const Certificate& c) {
  for (ConstantId id : kAllConstants) {
    if (c.constant(id).sense != RequiredSense(id)) {
      return ValueFailure(ValueProblem::kSense,
                          std::string("constants/") + ConstantName(id) + " must be an " +
                              (RequiredSense(id) == BoundSense::kUpper ? "upper" : "lower") +
                              " bound");
    }
  }
  return ValueCheck{};
}

// The five constants, lambda and deltaURadius are in their ranges.
ValueCheck CheckConstantRanges(const Certificate& c) {
  const double phi = c.constant(ConstantId::kPhi).value;
  const double c1 = c.constant(ConstantId::kC1bar).value;
  const double du = c.constant(ConstantId::kDeltaU).value;
  const double lt = c.constant(ConstantId::kLThetaw).value;
  const double lm = c.constant(ConstantId::kLambdaMinM).value;
  if (!(c1 < 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "constants/C1bar = " + FormatDouble(c1) + " is not < 0 (no contraction)");
  }
  if (!(lm > 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "constants/lambda_min_M = " + FormatDouble(lm) + " is not > 0");
  }
  if (!(phi >= 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "constants/phi = " + FormatDouble(phi) + " is < 0");
  }
  if (!(du >= 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "constants/delta_u = " + FormatDouble(du) + " is < 0");
  }
  if (!(lt >= 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "constants/L_Thetaw = " + FormatDouble(lt) + " is < 0");
  }
  if (!(c.lambda > 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "lambda = " + FormatDouble(c.lambda) + " is not > 0");
  }
  if (!(c.delta_u_radius > 0)) {
    return ValueFailure(ValueProblem::kOutOfRange,
                        "deltaURadius = " + FormatDouble(c.delta_u_radius) + " is not > 0");
  }
  return ValueCheck{};
}

// Every GEV scale is > 0 and every box bound has lower <= upper.
ValueCheck CheckGevScalesAndBox(const Certificate& c) {
  for (ConstantId id : kAllConstants) {
    const ConstantBound& k = c.constant(id);
    if (k.gev && !(k.gev->sigma > 0)) {
      return ValueFailure(ValueProblem::kOutOfRange,
                          std::string("constants/") + ConstantName(id) +
                              "/gev/sigma = " + FormatDouble(k.gev->sigma) + " is not > 0");
    }
  }
  if (c.domain.box) {
    const DomainBox& b = *c.domain.box;
    for (size_t i = 0; i < b.x_lower.size(); ++i) {
      if (!(b.x_lower[i] <= b.x_upper[i])) {
        return ValueFailure(ValueProblem::kOutOfRange, "domain/box: xLower[" + std::to_string(i) +
                                                           "] > xUpper[" + std::to_string(i) + "]");
      }
    }
    for (size_t i = 0; i < b.u_lower.size(); ++i) {
      if (!(b.u_lower[i] <= b.u_upper[i])) {
        return ValueFailure(ValueProblem::kOutOfRange, "domain/box: uLower[" + std::to_string(i) +
                                                           "] > uUpper[" + std::to_string(i) + "]");
      }
    }
  }
  return ValueCheck{};
}

// Every constant's confidence is in (0, 1] and p-value in [0, 1]; so is the joint confidence.
ValueCheck CheckConfidences(const Certificate& c) {
  for (ConstantId id : kAllConstants) {
    const ConstantBound& k = c.constant(id);
    const std::string n = std::string("constants/") + ConstantName(id);
    if (!(k.confidence > 0 && k.confidence <= 1)) {
      return ValueFailure(ValueProblem::kConfidence,
                          n + "/confidence = " + FormatDouble(k.confidence) + " is not in (0, 1]");
    }
    if (k.gof_p_value && !(*k.gof_p_value >= 0 && *k.gof_p_value <= 1)) {
      return ValueFailure(ValueProblem::kConfidence,
                          n + "/gofPValue = " + FormatDouble(*k.gof_p_value) + " is not in [0, 1]");
    }
  }
  const double joint = c.joint_confidence.value;
  if (!(joint > 0 && joint <= 1)) {
    return ValueFailure(ValueProblem::kConfidence,
                        "jointConfidence/value = " + FormatDouble(joint) + " is not in (0, 1]");
  }
  return ValueCheck{};
}

// The joint confidence within its composition, the ledger's family-wise one within the joint.
ValueCheck CheckJointConsistency(const Certificate& c) {
  const double joint = c.joint_confidence.value;
  std::vector<double> confidences;
  for (ConstantId id : kAllConstants) confidences.push_back(c.constant(id).confidence);
  const double composed = safed::JointConfidence(
      confidences, c.joint_confidence.composition == JointComposition::kProduct
                       ? Composition::kIndependent
                       : Composition::kBonferroni);
  constexpr double kRelativeTolerance = 1e-12;  // round-off of five products or sums
  if (joint > composed * (1 + kRelativeTolerance)) {
    return ValueFailure(ValueProblem::kJointInconsistent,
                        "jointConfidence/value = " + FormatDouble(joint) + " exceeds the " +
                            CompositionName(c.joint_confidence.composition) +
                            " of the five confidences (" + FormatDouble(composed) + ")");
  }
  if (c.ledger) {
    const double f = c.ledger->familywise_confidence;
    if (!(f >= 0 && f <= 1)) {
      return ValueFailure(ValueProblem::kConfidence,
                          "ledger/familywiseConfidence = " + FormatDouble(f) + " is not in [0, 1]");
    }
    if (f > joint * (1 + kRelativeTolerance)) {
      return ValueFailure(ValueProblem::kJointInconsistent,
                          "ledger/familywiseConfidence = " + FormatDouble(f) +
                              " exceeds the joint confidence " + FormatDouble(joint));
    }
  }
  return ValueCheck{};
}

}  // namespace

ValueCheck ValidateCertificateValues(const Certificate& c) {
  // 1. finite
  if (ValueCheck v = CheckFinite(c); !v.ok()) return v;
  // 2. sense
  if (ValueCheck v = CheckSenses(c); !v.ok()) return v;
  // 3. range
  if (ValueCheck v = CheckConstantRanges(c); !v.ok()) return v;
  if (const ValueCheck p = CheckProjections(c); !p.ok()) return p;
  if (ValueCheck v = CheckGevScalesAndBox(c); !v.ok()) return v;
  // 4. confidences
  if (ValueCheck v = CheckConfidences(c); !v.ok()) return v;
  // 5. joint: may not claim more than its composition of the five gives.
  return CheckJointConsistency(c);
}

}  // namespace safed::certificates
