// The validity gate and certificate issue: the security tests.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <ostream>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "certificates/canonical_json.h"
#include "certificates/certificate.h"
#include "certificates/dsse.h"
#include "certificates/gate.h"
#include "certificates/keys.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "tests/certificates/test_samples.h"

namespace safed::certificates {
namespace {

namespace fs = std::filesystem;

std::string TestDir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/safed_gate_" +
                          ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
                          name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string MakeModelDir(const std::string& name) {
  const std::string dir = TestDir(name);
  WriteFileAtomic(dir + "/model.json", "{\"components\":[]}\n");
  fs::create_directories(dir + "/weights");
  WriteFileAtomic(dir + "/weights/mean.safetensors", std::string("\x08\0\0\0\0\0\0\0{}      ", 16));
  return dir;
}

std::int64_t Now() { return ParseRfc3339Utc("2026-06-01T00:00:00Z", "test"); }

GatePolicy Policy(const PublicKey& key) {
  GatePolicy p;
  p.trusted_keys = {key};
  p.min_confidence = 0.9;
  p.now_unix_s = Now();
  return p;
}

Statement SampleStatement() {
  Statement s;
  s.subjects = {{"model.json", Sha256Hex("a")}, {"weights/mean.safetensors", Sha256Hex("b")}};
  s.certificate = SampleCertificate();
  return s;
}

// Signs arbitrary payload bytes with the test key (bypassing SignCertificate's refusals).
std::string SignRaw(const std::string& payload, const std::string& type = kPayloadType) {
  return SignEnvelope(type, payload, TestKey());
}

std::string SignStatement(const Statement& s) { return SignRaw(CanonicalStatementBytes(s)); }

void ExpectFails(const std::string& envelope, const GatePolicy& policy, GateCheck check) {
  const GateVerdict v = CheckCertificate(envelope, policy);
  EXPECT_EQ(v.status, GateStatus::kInvalid);
  EXPECT_EQ(v.failed_check, check) << "got " << v.check_name() << ": " << v.message;
  EXPECT_FALSE(v.statement.has_value());
  EXPECT_FALSE(v.message.empty());
}

TEST(Gate, IssuedCertificateVerifies) {
  const std::string dir = MakeModelDir("m");
  const std::string envelope = IssueCertificate(SampleCertificate(), dir, TestKey());
  GatePolicy policy = Policy(TestKey().public_key());
  policy.model_files = ModelDirectoryDigests(dir);
  policy.model_files_complete = true;
  policy.region = RequestedRegion{{-0.5}, {0.5}, {-1}, {1}};
  const GateVerdict v = CheckCertificate(envelope, policy);
  ASSERT_TRUE(v.valid()) << v.check_name() << ": " << v.message;
  EXPECT_EQ(v.failed_check, GateCheck::kNone);
  EXPECT_STREQ(v.check_name(), "none");
  EXPECT_EQ(v.signer_keyid, TestKey().public_key().keyid);
  ASSERT_TRUE(v.statement.has_value());
  ASSERT_EQ(v.statement->subjects.size(), 2u);
  EXPECT_EQ(v.statement->subjects[0].name, "model.json");
  EXPECT_EQ(v.statement->subjects[1].name, "weights/mean.safetensors");
  EXPECT_EQ(v.statement->subjects[1].sha256, Sha256HexOfFile(dir + "/weights/mean.safetensors"));
  // Everything round-trips.
  EXPECT_EQ(Canonicalize(CertificateToJson(v.statement->certificate)),
            Canonicalize(CertificateToJson(SampleCertificate())));
  const Certificate& c = v.statement->certificate;
  EXPECT_EQ(c.constant(ConstantId::kLambdaMinM).method, kMethodExact);
  EXPECT_FALSE(c.constant(ConstantId::kLambdaMinM).gev.has_value());
  EXPECT_EQ(*c.constant(ConstantId::kDeltaU).seed, 9u);
  // The payload is the statement's canonical bytes.
  DsseEnvelope env;
  std::string error;
  ASSERT_TRUE(ParseEnvelope(envelope, &env, &error));
  EXPECT_EQ(env.payload_type, "application/vnd.in-toto+json");
  EXPECT_EQ(v.payload_sha256, Sha256Hex(env.payload));
  EXPECT_NE(env.payload.find("\"predicateType\":\"https://safed.dev/certificate/v5\""),
            std::string::npos);
  EXPECT_EQ(envelope.back(), '\n');
}

TEST(Gate, CanonicalReissueGivesIdenticalBytes) {
  const std::string dir = MakeModelDir("m");
  const std::string first = IssueCertificate(SampleCertificate(), dir, TestKey());
  const std::string second = IssueCertificate(SampleCertificate(), dir, TestKey());
  EXPECT_EQ(first, second);
  // Re-issuing what was read back gives the same bytes too (strict read + canonical write).
  GatePolicy policy = Policy(TestKey().public_key());
  const GateVerdict v = CheckCertificate(first, policy);
  ASSERT_TRUE(v.valid()) << v.message;
  EXPECT_EQ(SignCertificate(v.statement->certificate, v.statement->subjects, TestKey()), first);
  // Subject order given does not matter.
  auto subjects = v.statement->subjects;
  std::reverse(subjects.begin(), subjects.end());
  EXPECT_EQ(SignCertificate(v.statement->certificate, subjects, TestKey()), first);
}

TEST(Gate, ContentDerivedCertificateId) {
  const Statement s = SampleStatement();
  const std::string id = MakeCertificateId(s.certificate, s.subjects);
  EXPECT_EQ(id.rfind("safed-", 0), 0u);
  EXPECT_EQ(id.size(), 6u + 32u);
  Certificate other_id = s.certificate;
  other_id.certificate_id = "anything";
  EXPECT_EQ(MakeCertificateId(other_id, s.subjects), id);  // independent of the old id
  Certificate changed = s.certificate;
  changed.lambda = 0.6;
  EXPECT_NE(MakeCertificateId(changed, s.subjects), id);
}

// Flip every byte of a small certificate to every other value. A single-byte change must
// make verification fail, except where the byte is insignificant JSON whitespace of the
// envelope: our envelopes have exactly one such byte, the final "\n" (RFC 8785 output has no
// whitespace). Changing it to another JSON whitespace byte (space, tab, CR) leaves the
// envelope's meaning, and so the signed payload, unchanged: the test then requires the verdict
// to be valid with the SAME payload digest. Everything else is refused: base64 is decoded
// strictly canonically, unknown or renamed members are refused, and a changed keyid (not
// signed) is refused because it no longer names the key that verifies.
TEST(Gate, EveryByteFlipOfACertificateFailsVerification) {
  const std::string dir = MakeModelDir("m");
  const std::string envelope = IssueCertificate(SampleCertificate(), dir, TestKey());
  const GatePolicy policy = Policy(TestKey().public_key());
  const GateVerdict original = CheckCertificate(envelope, policy);
  ASSERT_TRUE(original.valid());
  ASSERT_LT(envelope.size(), 4000u) << "keep the certificate small: the test is exhaustive";
  // Positions are split over a few threads (the gate is thread-safe); results are checked
  // here, on the test's thread.
  struct Survivor {
    size_t pos;
    int value;
    std::string payload_sha256;
  };
  const unsigned num_threads = std::max(1u, std::min(4u, std::thread::hardware_concurrency()));
  std::vector<std::vector<Survivor>> survivors(num_threads);
  std::vector<size_t> counts(num_threads, 0);
  std::vector<std::thread> threads;
  for (unsigned t = 0; t < num_threads; ++t) {
    threads.emplace_back([&, t] {
      for (size_t pos = t; pos < envelope.size(); pos += num_threads) {
        std::string mutated = envelope;
        for (int value = 0; value < 256; ++value) {
          if (static_cast<char>(value) == envelope[pos]) continue;
          mutated[pos] = static_cast<char>(value);
          ++counts[t];
          const GateVerdict v = CheckCertificate(mutated, policy);
          if (v.valid()) survivors[t].push_back({pos, value, v.payload_sha256});
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  size_t mutations = 0, still_valid = 0;
  for (unsigned t = 0; t < num_threads; ++t) {
    mutations += counts[t];
    for (const Survivor& s : survivors[t]) {
      ++still_valid;
      const bool whitespace = s.value == ' ' || s.value == '\t' || s.value == '\r';
      EXPECT_TRUE(s.pos == envelope.size() - 1 && whitespace)
          << "byte " << s.pos << " -> " << s.value << " still verifies";
      EXPECT_EQ(s.payload_sha256, original.payload_sha256);
    }
  }
  EXPECT_EQ(mutations, envelope.size() * 255);
  EXPECT_EQ(still_valid, 3u);  // the final newline as space, tab or carriage return
}

// The payload parser sees only signed bytes, but a signer's bug can still sign garbage. Sign
// random single-byte mutations of the canonical payload (fixed seed): the gate must never
// crash, and whatever it accepts must be exactly what re-serialises to the signed bytes.
TEST(Gate, SignedPayloadMutationsNeverCrashAndAcceptOnlyCanonicalCertificates) {
  const std::string payload = CanonicalStatementBytes(SampleStatement());
  const GatePolicy policy = Policy(TestKey().public_key());
  const SecretKey key = TestKey();
  std::mt19937_64 rng(20261213);
  size_t accepted = 0;
  constexpr int kTrials = 4000;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::string mutated = payload;
    const size_t pos = rng() % mutated.size();
    mutated[pos] = static_cast<char>(rng() % 256);
    const GateVerdict v = CheckCertificate(SignEnvelope(kPayloadType, mutated, key), policy);
    if (!v.valid()) continue;
    ++accepted;
    ASSERT_TRUE(v.statement.has_value());
    EXPECT_EQ(CanonicalStatementBytes(*v.statement), mutated) << "byte " << pos;
  }
  EXPECT_LT(accepted, static_cast<size_t>(kTrials));
}

TEST(Gate, WrongTrustedKeyFails) {
  const std::string envelope = SignStatement(SampleStatement());
  ExpectFails(envelope, Policy(OtherKey().public_key()), GateCheck::kSignature);
  // Pinning both keys is fine: the verifying one is found, whatever order.
  GatePolicy both = Policy(OtherKey().public_key());
  both.trusted_keys.push_back(TestKey().public_key());
  EXPECT_TRUE(CheckCertificate(envelope, both).valid());
  // Signed by an untrusted key but naming the trusted keyid: still refused.
  DsseEnvelope env;
  std::string error;
  ASSERT_TRUE(ParseEnvelope(
      SignEnvelope(kPayloadType, CanonicalStatementBytes(SampleStatement()), OtherKey()), &env,
      &error));
  env.signatures[0].keyid = TestKey().public_key().keyid;
  ExpectFails(SerializeEnvelope(env), Policy(TestKey().public_key()), GateCheck::kSignature);
}

TEST(Gate, KeyIdNamingAnotherKeyFails) {
  DsseEnvelope env;
  std::string error;
  ASSERT_TRUE(ParseEnvelope(SignStatement(SampleStatement()), &env, &error));
  env.signatures[0].keyid = OtherKey().public_key().keyid;
  ExpectFails(SerializeEnvelope(env), Policy(TestKey().public_key()), GateCheck::kSignature);
  env.signatures[0].keyid = "";  // unset keyid: allowed, the pinned key is found by trying
  EXPECT_TRUE(CheckCertificate(SerializeEnvelope(env), Policy(TestKey().public_key())).valid());
}

TEST(Gate, ChangedPayloadTypeFails) {
  DsseEnvelope env;
  std::string error;
  ASSERT_TRUE(ParseEnvelope(SignStatement(SampleStatement()), &env, &error));
  env.payload_type = "application/vnd.in-toto+jsonx";
  ExpectFails(SerializeEnvelope(env), Policy(TestKey().public_key()), GateCheck::kPayloadType);
  // Also when the signer signed that other type: the type is checked exactly.
  ExpectFails(SignRaw(CanonicalStatementBytes(SampleStatement()), "application/json"),
              Policy(TestKey().public_key()), GateCheck::kPayloadType);
  // And a payload type changed to the expected one after signing another fails the signature.
  ASSERT_TRUE(
      ParseEnvelope(SignRaw(CanonicalStatementBytes(SampleStatement()), "x"), &env, &error));
  env.payload_type = kPayloadType;
  ExpectFails(SerializeEnvelope(env), Policy(TestKey().public_key()), GateCheck::kSignature);
}

TEST(Gate, ModelFileChangedByOneByteFails) {
  const std::string dir = MakeModelDir("m");
  const std::string envelope = IssueCertificate(SampleCertificate(), dir, TestKey());
  std::string bytes = ReadFileBytes(dir + "/weights/mean.safetensors");
  bytes[9] ^= 0x01;
  WriteFileAtomic(dir + "/weights/mean.safetensors", bytes);
  GatePolicy policy = Policy(TestKey().public_key());
  policy.model_files = ModelDirectoryDigests(dir);
  policy.model_files_complete = true;
  ExpectFails(envelope, policy, GateCheck::kSubjectDigestMismatch);
}

TEST(Gate, MissingSubjectFails) {
  const std::string dir = MakeModelDir("m");
  const std::string envelope = IssueCertificate(SampleCertificate(), dir, TestKey());
  // A file the planner loads that the certificate does not name.
  GatePolicy policy = Policy(TestKey().public_key());
  policy.model_files = {{"weights/metric.safetensors", Sha256Hex("m")}};
  ExpectFails(envelope, policy, GateCheck::kSubjectMissing);
  // An extra file in a bundle checked as a whole.
  WriteFileAtomic(dir + "/extra.bin", "x");
  policy.model_files = ModelDirectoryDigests(dir);
  policy.model_files_complete = true;
  ExpectFails(envelope, policy, GateCheck::kSubjectMissing);
  // A subject whose file is gone from the bundle.
  fs::remove(dir + "/extra.bin");
  fs::remove(dir + "/model.json");
  policy.model_files = ModelDirectoryDigests(dir);
  ExpectFails(envelope, policy, GateCheck::kModelFileMissing);
  // ...which is fine when the caller checks only the files it loads.
  policy.model_files_complete = false;
  EXPECT_TRUE(CheckCertificate(envelope, policy).valid());
}

TEST(Gate, ExpiredAndNotYetValidFail) {
  const std::string envelope = SignStatement(SampleStatement());
  GatePolicy policy = Policy(TestKey().public_key());
  policy.now_unix_s = ParseRfc3339Utc("2027-01-01T00:00:00Z", "t");  // == expiresAt
  ExpectFails(envelope, policy, GateCheck::kExpired);
  policy.now_unix_s = *policy.now_unix_s - 1;
  EXPECT_TRUE(CheckCertificate(envelope, policy).valid());
  policy.now_unix_s = ParseRfc3339Utc("2025-12-31T23:59:59Z", "t");
  ExpectFails(envelope, policy, GateCheck::kNotYetValid);
  policy.now_unix_s = ParseRfc3339Utc("2026-01-01T00:00:00Z", "t");  // == notBefore
  EXPECT_TRUE(CheckCertificate(envelope, policy).valid());
}

TEST(Gate, DuplicateKeysInThePayloadFail) {
  std::string payload = CanonicalStatementBytes(SampleStatement());
  const std::string lambda = "\"lambda\":0.5,";
  const size_t at = payload.find(lambda);
  ASSERT_NE(at, std::string::npos);
  payload.insert(at, "\"lambda\":2,");  // nlohmann alone would keep the last value silently
  ExpectFails(SignRaw(payload), Policy(TestKey().public_key()), GateCheck::kPayloadDuplicateKey);
  // The payload is parsed only after the signature: a wrong key fails first.
  ExpectFails(SignEnvelope(kPayloadType, payload, OtherKey()), Policy(TestKey().public_key()),
              GateCheck::kSignature);
}

// A constant's value in the signed payload replaced by a non-finite JSON token.
struct NonFiniteToken {
  const char* name;  // the test's name
  const char* token;
};
std::ostream& operator<<(std::ostream& o, const NonFiniteToken& t) { return o << t.token; }

class GateNonFiniteConstant : public ::testing::TestWithParam<NonFiniteToken> {};

TEST_P(GateNonFiniteConstant, NonFiniteConstantFails) {
  std::string payload = CanonicalStatementBytes(SampleStatement());
  const std::string phi = "\"value\":0.01";
  const size_t at = payload.find(phi);
  ASSERT_NE(at, std::string::npos);
  payload.replace(at, phi.size(), std::string("\"value\":") + GetParam().token);
  ExpectFails(SignRaw(payload), Policy(TestKey().public_key()), GateCheck::kPayloadNonFinite);
}

INSTANTIATE_TEST_SUITE_P(Gate, GateNonFiniteConstant,
                         ::testing::Values(NonFiniteToken{"NaN", "NaN"},
                                           NonFiniteToken{"Infinity", "Infinity"},
                                           NonFiniteToken{"MinusInfinity", "-Infinity"},
                                           NonFiniteToken{"Overflow", "1e999"}),
                         [](const ::testing::TestParamInfo<NonFiniteToken>& i) {
                           return std::string(i.param.name);
                         });

TEST(Gate, NonFiniteConstantInACertificateIsRefused) {
  // A non-finite value that did reach a Certificate is refused by the value check, and the
  // issuer refuses to sign it.
  Certificate c = SampleCertificate();
  c.constant(ConstantId::kPhi).value = std::nan("");
  EXPECT_EQ(ValidateCertificateValues(c).problem, ValueProblem::kNotFinite);
  EXPECT_THROW(SignCertificate(c, SampleStatement().subjects, TestKey()), InputError);
}

TEST(Gate, OutOfRangeConstantsFailWithTheirReasons) {
  const GatePolicy policy = Policy(TestKey().public_key());
  auto with = [](auto edit) {
    Statement s = SampleStatement();
    edit(s.certificate);
    return SignStatement(s);
  };
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kC1bar).value = 0; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kC1bar).value = 0.2; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kLambdaMinM).value = 0; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kLambdaMinM).value = -1; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).value = -1e-9; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kDeltaU).value = -1; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kLThetaw).value = -1; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.lambda = 0; }), policy, GateCheck::kConstantOutOfRange);
  // The controller, its disturbance route and the projections must agree.
  const CertifiedProjections proj{{0.5, 0.5, 0.3}, {0, 1}, 0.5, {0.2}, 0.2, {}};
  auto gain = [&](auto edit) {
    return with([&](Certificate& c) {
      c.controller = CertifiedController::kLinearGain;
      c.disturbance_route = DisturbanceRoute::kInterval;
      c.projections = proj;
      edit(c);
    });
  };
  EXPECT_TRUE(CheckCertificate(gain([](Certificate&) {}), policy).valid());
  ExpectFails(gain([](Certificate& c) { c.projections.reset(); }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(gain([](Certificate& c) { c.disturbance_route = DisturbanceRoute::kLipschitz; }),
              policy, GateCheck::kConstantOutOfRange);
  ExpectFails(gain([](Certificate& c) { c.projections->position = 0; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(gain([](Certificate& c) { c.projections->input[0] = -0.1; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([&](Certificate& c) { c.projections = proj; }), policy,
              GateCheck::kConstantOutOfRange);
  // The flat-gain controller: the impulse-response route and the flat feedback's half-widths.
  auto flat = [&](auto edit) {
    return with([&](Certificate& c) {
      c.controller = CertifiedController::kFlatGain;
      c.disturbance_route = DisturbanceRoute::kImpulseResponse;
      c.projections = proj;
      c.projections->flat_input = {0.4};
      edit(c);
    });
  };
  EXPECT_TRUE(CheckCertificate(flat([](Certificate&) {}), policy).valid());
  ExpectFails(flat([](Certificate& c) { c.disturbance_route = DisturbanceRoute::kInterval; }),
              policy, GateCheck::kConstantOutOfRange);
  ExpectFails(flat([](Certificate& c) { c.projections->flat_input.clear(); }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(flat([](Certificate& c) { c.projections->flat_input = {-0.1}; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(gain([](Certificate& c) { c.projections->flat_input = {0.4}; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.delta_u_radius = 0; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.delta_u_radius = -0.05; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).gev->sigma = 0; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(with([](Certificate& c) { c.domain.box->x_lower = {2}; }), policy,
              GateCheck::kConstantOutOfRange);
  ExpectFails(
      with([](Certificate& c) { c.constant(ConstantId::kLambdaMinM).sense = BoundSense::kUpper; }),
      policy, GateCheck::kConstantSense);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).sense = BoundSense::kLower; }),
              policy, GateCheck::kConstantSense);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).confidence = 1.01; }), policy,
              GateCheck::kConfidenceOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).confidence = 0; }), policy,
              GateCheck::kConfidenceOutOfRange);
  ExpectFails(with([](Certificate& c) { c.constant(ConstantId::kPhi).gof_p_value = 1.5; }), policy,
              GateCheck::kConfidenceOutOfRange);
  ExpectFails(with([](Certificate& c) { c.joint_confidence.value = 0.99; }), policy,
              GateCheck::kJointConfidenceInconsistent);
  ExpectFails(with([](Certificate& c) {
                c.joint_confidence.composition = JointComposition::kBonferroni;
                c.joint_confidence.value = 0.961;  // 1 - 4 * 0.01 = 0.96
              }),
              policy, GateCheck::kJointConfidenceInconsistent);
  EXPECT_TRUE(CheckCertificate(with([](Certificate& c) {
                                 c.joint_confidence.composition = JointComposition::kBonferroni;
                                 c.joint_confidence.value = 0.96;
                               }),
                               policy)
                  .valid());
  // The issuer refuses to sign what the gate would refuse.
  Certificate c = SampleCertificate();
  c.constant(ConstantId::kC1bar).value = 0;
  EXPECT_THROW(SignCertificate(c, SampleStatement().subjects, TestKey()), InputError);
}

TEST(Gate, ConfidenceBelowPolicyFails) {
  const std::string envelope = SignStatement(SampleStatement());
  GatePolicy policy = Policy(TestKey().public_key());
  policy.min_confidence = 0.97;  // joint is 0.99^4 = 0.9606
  ExpectFails(envelope, policy, GateCheck::kConfidenceBelowPolicy);
  policy.min_confidence = 0.96;
  EXPECT_TRUE(CheckCertificate(envelope, policy).valid());
}

TEST(Gate, StatementAndPredicateTypesAreChecked) {
  const GatePolicy policy = Policy(TestKey().public_key());
  nlohmann::json j = StatementToJson(SampleStatement());
  j["_type"] = "https://in-toto.io/Statement/v0.1";
  ExpectFails(SignRaw(Canonicalize(j)), policy, GateCheck::kStatementType);
  j = StatementToJson(SampleStatement());
  j["predicateType"] =
      "https://safed.dev/certificate/v1";  // the superseded version (L_Thetaw of Theta w)
  ExpectFails(SignRaw(Canonicalize(j)), policy, GateCheck::kPredicateType);
  // v2: no deltaURadius, so its delta_u was applied at any distance.
  j["predicateType"] = "https://safed.dev/certificate/v2";
  j["predicate"].erase("deltaURadius");
  ExpectFails(SignRaw(Canonicalize(j)), policy, GateCheck::kPredicateType);
  // v3: no controller, no projections (every v3 constant held for the min-norm controller).
  j["predicateType"] = "https://safed.dev/certificate/v3";
  for (const char* k : {"controller", "disturbanceRoute", "tubeProjections"})
    j["predicate"].erase(k);
  {
    const GateVerdict v = CheckCertificate(SignRaw(Canonicalize(j)), policy);
    EXPECT_EQ(v.failed_check, GateCheck::kPredicateType);
    EXPECT_NE(v.message.find("regenerate it with `safed certify`"), std::string::npos) << v.message;
  }
  // v4: no ledger member (nothing said whether earlier attempts were made).
  j = StatementToJson(SampleStatement());
  j["predicateType"] = "https://safed.dev/certificate/v4";
  j["predicate"].erase("ledger");
  {
    const GateVerdict v = CheckCertificate(SignRaw(Canonicalize(j)), policy);
    EXPECT_EQ(v.failed_check, GateCheck::kPredicateType);
    EXPECT_NE(v.message.find("v4"), std::string::npos) << v.message;
    EXPECT_NE(v.message.find("regenerate it with `safed certify`"), std::string::npos) << v.message;
  }
  j.erase("predicateType");
  ExpectFails(SignRaw(Canonicalize(j)), policy, GateCheck::kPredicateType);
  ExpectFails(SignRaw("[1,2]"), policy, GateCheck::kStatementType);
}

TEST(Gate, SchemaIsStrict) {
  const GatePolicy policy = Policy(TestKey().public_key());
  auto edited = [](auto edit) {
    nlohmann::json j = StatementToJson(SampleStatement());
    edit(j);
    return SignRaw(Canonicalize(j));
  };
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["extra"] = 1; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"].erase("lambda"); }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["constants"].erase("phi"); }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["constants"]["psi"] = 1; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["lambda"] = "0.5"; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"].erase("deltaURadius"); }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["deltaURadius"] = nullptr; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["expiresAt"] = "2027-01-01"; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(
      edited([](nlohmann::json& j) { j["predicate"]["notBefore"] = "2026-02-30T00:00:00Z"; }),
      policy, GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["serial"] = 1.5; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["predicate"]["seed"] = 42; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["subject"] = nlohmann::json::array(); }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["subject"][0]["name"] = "../etc/passwd"; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) { j["subject"][1]["name"] = "model.json"; }), policy,
              GateCheck::kCertificateSchema);
  ExpectFails(
      edited([](nlohmann::json& j) { j["subject"][0]["digest"]["sha256"] = std::string(64, 'A'); }),
      policy, GateCheck::kCertificateSchema);
  // An EVT constant without its GEV, or an exact one with a GEV.
  ExpectFails(
      edited([](nlohmann::json& j) { j["predicate"]["constants"]["phi"]["gev"] = nullptr; }),
      policy, GateCheck::kCertificateSchema);
  ExpectFails(edited([](nlohmann::json& j) {
                j["predicate"]["constants"]["lambda_min_M"]["gofPValue"] = 0.5;
              }),
              policy, GateCheck::kCertificateSchema);
}

TEST(Gate, PayloadMustBeCanonical) {
  const nlohmann::json j = StatementToJson(SampleStatement());
  ExpectFails(SignRaw(j.dump(2)), Policy(TestKey().public_key()), GateCheck::kPayloadNotCanonical);
  ExpectFails(SignRaw(Canonicalize(j) + " "), Policy(TestKey().public_key()),
              GateCheck::kPayloadNotCanonical);
  ExpectFails(SignRaw("{\"a\""), Policy(TestKey().public_key()), GateCheck::kPayloadMalformed);
}

TEST(Gate, RegionMustLieInTheBoxDomain) {
  const std::string envelope = SignStatement(SampleStatement());
  GatePolicy policy = Policy(TestKey().public_key());
  policy.region = RequestedRegion{{-1}, {1}, {}, {}};  // closed box: the boundary is inside
  EXPECT_TRUE(CheckCertificate(envelope, policy).valid());
  policy.region = RequestedRegion{{-1}, {1.0001}, {}, {}};
  ExpectFails(envelope, policy, GateCheck::kRegionOutsideDomain);
  policy.region = RequestedRegion{{0}, {0.5}, {-3}, {0}};
  ExpectFails(envelope, policy, GateCheck::kRegionOutsideDomain);
  policy.region = RequestedRegion{{0, 0}, {0.5, 0.5}, {}, {}};
  ExpectFails(envelope, policy, GateCheck::kRegionOutsideDomain);
  Statement balls = SampleStatement();
  balls.certificate.domain.box.reset();
  balls.certificate.domain.spec = {{"kind", "balls"}, {"numCenters", 10}};
  policy.region = RequestedRegion{{0}, {0.5}, {}, {}};
  ExpectFails(SignStatement(balls), policy, GateCheck::kRegionNotBox);
}

TEST(Gate, PolicyAndSizeChecks) {
  const std::string envelope = SignStatement(SampleStatement());
  GatePolicy policy = Policy(TestKey().public_key());
  std::string error;
  EXPECT_TRUE(policy.IsValid(&error)) << error;
  GatePolicy no_keys = policy;
  no_keys.trusted_keys.clear();
  ExpectFails(envelope, no_keys, GateCheck::kPolicyInvalid);
  GatePolicy no_time = policy;
  no_time.now_unix_s.reset();
  ExpectFails(envelope, no_time, GateCheck::kPolicyInvalid);
  GatePolicy no_confidence = policy;
  no_confidence.min_confidence = -1;
  ExpectFails(envelope, no_confidence, GateCheck::kPolicyInvalid);
  GatePolicy bad_key = policy;
  bad_key.trusted_keys[0].keyid = std::string(64, '0');
  ExpectFails(envelope, bad_key, GateCheck::kPolicyInvalid);
  GatePolicy small = policy;
  small.max_envelope_bytes = envelope.size() - 1;
  ExpectFails(envelope, small, GateCheck::kEnvelopeTooLarge);
  ExpectFails("", policy, GateCheck::kEnvelopeMalformed);
  ExpectFails("not json", policy, GateCheck::kEnvelopeMalformed);
}

TEST(Gate, CheckNamesAreStableAndDistinct) {
  std::set<std::string> names;
  for (int i = 0; i <= static_cast<int>(GateCheck::kRegionOutsideDomain); ++i) {
    EXPECT_TRUE(names.insert(GateCheckName(static_cast<GateCheck>(i))).second) << i;
  }
  EXPECT_STREQ(GateCheckName(GateCheck::kSignature), "signature");
  EXPECT_STREQ(GateCheckName(GateCheck::kExpired), "expired");
  EXPECT_STREQ(GateCheckName(GateCheck::kConstantOutOfRange), "constant_out_of_range");
}

TEST(Gate, InspectionSaysWhetherTheSignatureWasChecked) {
  const std::string envelope = SignStatement(SampleStatement());
  Inspection unchecked = InspectCertificate(envelope, {});
  EXPECT_FALSE(unchecked.signature_checked);
  ASSERT_TRUE(unchecked.statement.has_value()) << unchecked.error;
  Inspection checked = InspectCertificate(envelope, {TestKey().public_key()});
  EXPECT_TRUE(checked.signature_checked);
  EXPECT_TRUE(checked.signature_valid);
  Inspection wrong = InspectCertificate(envelope, {OtherKey().public_key()});
  EXPECT_TRUE(wrong.signature_checked);
  EXPECT_FALSE(wrong.signature_valid);
  EXPECT_FALSE(wrong.statement.has_value());
}

TEST(Gate, PrintableTextEscapesControlsAndBadUtf8) {
  EXPECT_EQ(PrintableText("plain text \xC3\xA4 \xE2\x82\xAC \xF0\x9F\x98\x80"),
            "plain text \xC3\xA4 \xE2\x82\xAC \xF0\x9F\x98\x80");
  EXPECT_EQ(PrintableText("a\x1b[2Jb"), "a\\x1b[2Jb");
  EXPECT_EQ(PrintableText("\r\n\t\x7f"), "\\x0d\\x0a\\x09\\x7f");
  EXPECT_EQ(PrintableText("\xC2\x9B"), "\\xc2\\x9b");           // C1 CSI
  EXPECT_EQ(PrintableText("\xC2\xA0"), "\xC2\xA0");             // no-break space is fine
  EXPECT_EQ(PrintableText("\xFF\xC3"), "\\xff\\xc3");           // not UTF-8
  EXPECT_EQ(PrintableText("\xED\xA0\x80"), "\\xed\\xa0\\x80");  // surrogate
  // Gate messages quote payload text; they are made printable too.
  nlohmann::json j = StatementToJson(SampleStatement());
  j["predicate"]["\x1b[2J"] = 1;
  const GateVerdict v = CheckCertificate(SignRaw(Canonicalize(j)), Policy(TestKey().public_key()));
  EXPECT_EQ(v.failed_check, GateCheck::kCertificateSchema);
  EXPECT_EQ(v.message.find('\x1b'), std::string::npos) << v.message;
}

TEST(ModelDirectory, ListsRegularFilesAndRefusesLinks) {
  const std::string dir = MakeModelDir("m");
  const auto files = ModelDirectoryDigests(dir);
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0].name, "model.json");
  EXPECT_EQ(files[1].name, "weights/mean.safetensors");
  fs::create_symlink(dir + "/model.json", dir + "/link.json");
  EXPECT_THROW(ModelDirectoryDigests(dir), InputError);
  EXPECT_THROW(ModelDirectoryDigests(dir + "/nope"), InputError);
}

TEST(Keys, SecretKeyFileIsCreated0600AndNeverReplaced) {
  const std::string dir = TestDir("k");
  const mode_t old_mask = ::umask(0);  // even with a permissive umask
  const PublicKey pub = GenerateKeyFiles(dir + "/signer");
  ::umask(old_mask);
  struct stat st;
  ASSERT_EQ(::stat((dir + "/signer.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
  EXPECT_TRUE(S_ISREG(st.st_mode));
  const PublicKey loaded = LoadPublicKey(dir + "/signer.pub");
  EXPECT_EQ(loaded.keyid, pub.keyid);
  EXPECT_EQ(loaded.keyid, Sha256Hex(loaded.bytes));
  const SecretKey secret = LoadSecretKey(dir + "/signer.key");
  EXPECT_EQ(secret.public_key().bytes, pub.bytes);
  // The public file holds no secret material.
  const std::string pub_text = ReadFileBytes(dir + "/signer.pub");
  EXPECT_EQ(pub_text.find("seed"), std::string::npos);
  // Never replaced.
  const std::string before = ReadFileBytes(dir + "/signer.key");
  EXPECT_THROW(GenerateKeyFiles(dir + "/signer"), InputError);
  EXPECT_EQ(ReadFileBytes(dir + "/signer.key"), before);
  ::unlink((dir + "/signer.pub").c_str());
  EXPECT_THROW(GenerateKeyFiles(dir + "/signer"), InputError);  // the .key exists
  EXPECT_EQ(ReadFileBytes(dir + "/signer.key"), before);
}

TEST(Keys, LoadingIsStrict) {
  const std::string dir = TestDir("k");
  GenerateKeyFiles(dir + "/s");
  ASSERT_EQ(::chmod((dir + "/s.key").c_str(), 0644), 0);
  EXPECT_THROW(LoadSecretKey(dir + "/s.key"), InputError);
  ASSERT_EQ(::chmod((dir + "/s.key").c_str(), 0600), 0);
  EXPECT_NO_THROW(LoadSecretKey(dir + "/s.key"));
  // A secret key file is not a public key, and vice versa.
  EXPECT_THROW(LoadPublicKey(dir + "/s.key"), InputError);
  // A public key whose keyid is not its digest.
  std::string text = ReadFileBytes(dir + "/s.pub");
  const size_t at = text.find("\"keyid\":\"") + 9;
  text[at] = text[at] == '0' ? '1' : '0';
  EXPECT_THROW(ParsePublicKey(text, "t"), InputError);
  EXPECT_THROW(
      ParsePublicKey(R"({"keyid":"x","publicKey":"00","type":"safed-ed25519-public-key/v1"})", "t"),
      InputError);
  const PublicKey pk = TestKey().public_key();
  EXPECT_EQ(ParsePublicKey(SerializePublicKey(pk), "t").bytes, pk.bytes);
  std::string dup = SerializePublicKey(pk);
  dup.insert(1, "\"type\":\"x\",");
  EXPECT_THROW(ParsePublicKey(dup, "t"), InputError);
}

TEST(Rfc3339, StrictUtcSeconds) {
  std::int64_t t = 0;
  EXPECT_TRUE(TryParseRfc3339Utc("1970-01-01T00:00:00Z", &t));
  EXPECT_EQ(t, 0);
  EXPECT_TRUE(TryParseRfc3339Utc("2000-02-29T12:34:56Z", &t));
  EXPECT_EQ(t, 951827696);
  EXPECT_EQ(FormatRfc3339Utc(951827696), "2000-02-29T12:34:56Z");
  EXPECT_EQ(FormatRfc3339Utc(-1), "1969-12-31T23:59:59Z");
  for (const char* bad :
       {"1900-02-29T00:00:00Z", "2026-13-01T00:00:00Z", "2026-01-01T24:00:00Z",
        "2026-01-01T00:00:60Z", "2026-01-01t00:00:00Z", "2026-01-01T00:00:00z",
        "2026-01-01T00:00:00+00:00", "2026-01-01T00:00:00.5Z", "2026-1-01T00:00:00Z",
        "0000-01-01T00:00:00Z", " 2026-01-01T00:00:00Z", ""}) {
    EXPECT_FALSE(TryParseRfc3339Utc(bad, &t)) << bad;
  }
  for (std::int64_t s : {std::int64_t{0}, std::int64_t{1798761599}, std::int64_t{4102444800},
                         std::int64_t{-2208988800}}) {
    ASSERT_TRUE(TryParseRfc3339Utc(FormatRfc3339Utc(s), &t));
    EXPECT_EQ(t, s);
  }
}

}  // namespace
}  // namespace safed::certificates
