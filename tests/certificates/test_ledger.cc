// The attempt ledger: append, the chain, the attempt count and family-wise confidence, the
// detection of edited, removed, reordered and cut lines, and the gate's ledger policy.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "certificates/gate.h"
#include "certificates/ledger.h"
#include "certificates/rfc3339.h"
#include "certificates/signing.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "tests/certificates/test_samples.h"

namespace safed::certificates {
namespace {

namespace fs = std::filesystem;

std::string LedgerPath() {
  const std::string dir = ::testing::TempDir() + "/safed_ledger_" +
                          ::testing::UnitTest::GetInstance()->current_test_info()->name();
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir + "/ledger.jsonl";
}

LedgerAttempt Attempt(const std::string& model, std::uint64_t seed, double joint = 0.97,
                      AttemptVerdict verdict = AttemptVerdict::kRefused) {
  return {Sha256Hex(model), "2026-12-22T00:00:00Z", seed, Sha256Hex("validation"), joint, verdict};
}

// The file's lines (without their newlines).
std::vector<std::string> Lines(const std::string& bytes) {
  std::vector<std::string> lines;
  for (std::size_t start = 0; start < bytes.size();) {
    const std::size_t end = bytes.find('\n', start);
    lines.push_back(bytes.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

std::string Join(const std::vector<std::string>& lines) {
  std::string bytes;
  for (const auto& l : lines) bytes += l + "\n";
  return bytes;
}

// Refused at `line` ("line 3") with a message containing `fragment`.
void ExpectRefused(const std::string& bytes, const std::string& line, const std::string& fragment) {
  try {
    ParseLedger(bytes, "ledger.jsonl");
    ADD_FAILURE() << "accepted; expected a refusal with '" << fragment << "'";
  } catch (const InputError& e) {
    EXPECT_NE(e.location().find("ledger.jsonl: " + line), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(Ledger, AppendChainsTheLinesAndCountsAttemptsPerModel) {
  const std::string path = LedgerPath();
  EXPECT_TRUE(ReadLedgerFile(path).entries().empty());  // no file: an empty ledger
  const LedgerEntry a1 = AppendToLedger(path, Attempt("A", 1));
  const LedgerEntry b1 = AppendToLedger(path, Attempt("B", 2, 0.99));
  const LedgerEntry a2 = AppendToLedger(path, Attempt("A", 3, 0.95, AttemptVerdict::kCertified));
  EXPECT_EQ(a1.index, 1);
  EXPECT_EQ(a1.previous, kLedgerGenesis);
  EXPECT_EQ(b1.previous, a1.head);
  EXPECT_EQ(a2.previous, b1.head);
  EXPECT_EQ(a1.attempt_number, 1);
  EXPECT_EQ(b1.attempt_number, 1);
  EXPECT_EQ(a2.attempt_number, 2);
  // Bonferroni over the attempts on the model: 1 - (0.03 + 0.05).
  EXPECT_NEAR(a1.familywise_confidence, 0.97, 1e-15);
  EXPECT_NEAR(b1.familywise_confidence, 0.99, 1e-15);
  EXPECT_NEAR(a2.familywise_confidence, 0.92, 1e-15);

  const std::string bytes = ReadFileBytes(path);
  const std::vector<std::string> lines = Lines(bytes);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[2], a2.line);
  EXPECT_EQ(a2.head, Sha256Hex(lines[2]));
  EXPECT_NE(lines[2].find("\"verdict\":\"certified\""), std::string::npos) << lines[2];
  EXPECT_NE(lines[0].find("\"format\":\"safed-ledger/1\""), std::string::npos) << lines[0];
  const Ledger ledger = ReadLedgerFile(path);
  EXPECT_EQ(ledger.Head(), a2.head);
  ASSERT_NE(ledger.Find(b1.head), nullptr);
  EXPECT_EQ(ledger.Find(b1.head)->index, 2);
  EXPECT_EQ(ledger.Find(Sha256Hex("nothing")), nullptr);
}

TEST(Ledger, SixTriesAt97PercentLeaveAbout82PercentFamilyWise) {
  const std::string path = LedgerPath();
  LedgerEntry last;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) last = AppendToLedger(path, Attempt("M", seed));
  EXPECT_EQ(last.attempt_number, 6);
  EXPECT_NEAR(last.familywise_confidence, 1 - 6 * 0.03, 1e-14);
  // Past 1 / (1 - c) attempts the bound is 0, not negative.
  for (std::uint64_t seed = 7; seed <= 40; ++seed) last = AppendToLedger(path, Attempt("M", seed));
  EXPECT_EQ(last.familywise_confidence, 0.0);
}

TEST(Ledger, DetectsEditedRemovedReorderedAndCutLines) {
  const std::string path = LedgerPath();
  for (std::uint64_t seed = 1; seed <= 4; ++seed) AppendToLedger(path, Attempt("M", seed));
  const std::string bytes = ReadFileBytes(path);
  ASSERT_EQ(ParseLedger(bytes, "ledger.jsonl").entries().size(), 4u);
  std::vector<std::string> lines = Lines(bytes);

  std::vector<std::string> edited = lines;  // line 2's seed changed: line 3 no longer chains
  const std::size_t at = edited[1].find("\"seed\":\"2\"");
  ASSERT_NE(at, std::string::npos);
  edited[1].replace(at, 10, "\"seed\":\"9\"");
  ExpectRefused(Join(edited), "line 3", "is not the chain head");

  std::vector<std::string> removed = lines;
  removed.erase(removed.begin() + 1);
  ExpectRefused(Join(removed), "line 2", "index 3 where 2 was due");

  std::vector<std::string> reordered = lines;
  std::swap(reordered[1], reordered[2]);
  ExpectRefused(Join(reordered), "line 2", "index 3 where 2 was due");

  ExpectRefused(bytes.substr(0, bytes.size() - 1), "line 4", "has no final newline");
  ExpectRefused(bytes.substr(0, bytes.size() - 20), "line 4", "has no final newline");
}

TEST(Ledger, RefusesLinesThatAreNotWhatTheChainGives) {
  const std::string path = LedgerPath();
  AppendToLedger(path, Attempt("M", 1));
  const std::string line = Lines(ReadFileBytes(path))[0];
  auto with = [&line](const std::string& from, const std::string& to) {
    std::string l = line;
    const std::size_t at = l.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return l.replace(at, from.size(), to) + "\n";
  };
  ExpectRefused(with("\"attempt\":1", "\"attempt\":2"), "line 1", "attempt 2 with family-wise");
  ExpectRefused(with("\"familywiseConfidence\":0.97", "\"familywiseConfidence\":0.99"), "line 1",
                "where the lines before give attempt 1 and 0.97");
  ExpectRefused(with("\"format\":\"safed-ledger/1\"", "\"format\":\"safed-ledger/0\""), "line 1",
                "not 'safed-ledger/1'");
  ExpectRefused(with("\"verdict\":\"refused\"", "\"verdict\":\"maybe\""), "line 1", "neither");
  ExpectRefused(with("\"time\":\"2026-12-22T00:00:00Z\"", "\"time\":\"yesterday\""), "line 1",
                "RFC 3339");
  ExpectRefused(with("\"jointConfidence\":0.97", "\"jointConfidence\":1.5"), "line 1",
                "not in (0, 1]");
  ExpectRefused(with("{", "{ "), "line 1", "not its own RFC 8785 canonical form");
  ExpectRefused(with("{", "{\"attempt\":1,"), "line 1", "attempt");
  ExpectRefused(with("{", "{\"extra\":1,"), "line 1", "extra");
  ExpectRefused("not json\n", "line 1", "");
  EXPECT_TRUE(ParseLedger("", "ledger.jsonl").entries().empty());
}

TEST(Ledger, AppendRefusesABrokenLedgerAndWritesNothing) {
  const std::string path = LedgerPath();
  AppendToLedger(path, Attempt("M", 1));
  const std::string cut = ReadFileBytes(path).substr(0, 30);
  WriteFileAtomic(path, cut);
  EXPECT_THROW(AppendToLedger(path, Attempt("M", 2)), InputError);
  EXPECT_EQ(ReadFileBytes(path), cut);
  EXPECT_THROW(AppendToLedger(path + ".missing_dir/x", Attempt("M", 2)), InputError);
}

TEST(Ledger, ConcurrentAppendsKeepTheChain) {
  const std::string path = LedgerPath();
  auto append = [&path](const std::string& model) {
    for (std::uint64_t seed = 1; seed <= 20; ++seed) AppendToLedger(path, Attempt(model, seed));
  };
  // A reader under way meanwhile always sees whole lines (it reads under a shared lock).
  int reads = 0;
  std::thread t1(append, "A"), t2(append, "B"), reader([&path, &reads] {
    for (; reads < 200; ++reads) ParseLedger(ReadLedgerBytes(path), path);
  });
  t1.join();
  t2.join();
  reader.join();
  EXPECT_EQ(reads, 200);
  const Ledger ledger = ReadLedgerFile(path);
  ASSERT_EQ(ledger.entries().size(), 40u);
  int last_a = 0;
  for (const LedgerEntry& e : ledger.entries()) {
    if (e.attempt.model_digest == Sha256Hex("A")) last_a = static_cast<int>(e.attempt_number);
  }
  EXPECT_EQ(last_a, 20);
}

TEST(Ledger, ModelDigestIgnoresProvenanceOnly) {
  const nlohmann::json m = {{"format", "safed-model/3"},
                            {"files", {{"f.safetensors", Sha256Hex("f")}}},
                            {"provenance", {{"note", "trained on Tuesday"}}}};
  nlohmann::json other_note = m, other_file = m;
  other_note["provenance"]["note"] = "trained on Wednesday";
  other_file["files"]["f.safetensors"] = Sha256Hex("g");
  EXPECT_EQ(ModelDigest(m), ModelDigest(other_note));
  EXPECT_NE(ModelDigest(m), ModelDigest(other_file));
  EXPECT_THROW(ModelDigest(nlohmann::json::array()), InputError);
}

// ---- the gate with a ledger ------------------------------------------------------------------

class GateLedger : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = LedgerPath();
    AppendToLedger(path_, Attempt("other model", 1));
    cert_ = SampleCertificate();
    Record(&cert_);
  }

  // Appends the certificate's attempt on model "M" and records its line in the certificate.
  LedgerEntry Record(Certificate* c) {
    LedgerAttempt a = Attempt("M", c->seed, c->joint_confidence.value, AttemptVerdict::kCertified);
    a.time = c->issued_at;
    a.validation_sha256 = c->validation_data.sha256;
    const LedgerEntry e = AppendToLedger(path_, a);
    c->ledger = LedgerRecord{e.attempt_number, e.head, e.familywise_confidence, Sha256Hex("M")};
    return e;
  }

  GateVerdict Check(const Certificate& c, const std::string& ledger_bytes, bool first = false,
                    double min_familywise = 0) {
    Statement s;
    s.subjects = {{"model.json", Sha256Hex("a")}};
    s.certificate = c;
    GatePolicy p;
    p.trusted_keys = {TestKey().public_key()};
    p.min_confidence = 0.9;
    p.now_unix_s = ParseRfc3339Utc("2026-06-01T00:00:00Z", "test");
    p.ledger = LedgerPolicy{ledger_bytes, "ledger.jsonl", first, min_familywise};
    // Signed without SignCertificate's value checks, so that the gate sees bad values too.
    return CheckCertificate(SignEnvelope(kPayloadType, CanonicalStatementBytes(s), TestKey()), p);
  }

  std::string path_;
  Certificate cert_;
};

TEST_F(GateLedger, AcceptsACertificateRecordedInTheLedger) {
  const GateVerdict v = Check(cert_, ReadFileBytes(path_), /*first=*/true, 0.9);
  EXPECT_TRUE(v.valid()) << v.check_name() << ": " << v.message;
}

TEST_F(GateLedger, RefusesWhatTheLedgerDoesNotShow) {
  const std::string bytes = ReadFileBytes(path_);
  Certificate unrecorded = cert_;
  unrecorded.ledger.reset();
  EXPECT_STREQ(Check(unrecorded, bytes).check_name(), "ledger_missing");
  // The certificate's own line cut off the end (truncation): its head is gone.
  std::vector<std::string> lines = Lines(bytes);
  EXPECT_STREQ(Check(cert_, Join({lines[0]})).check_name(), "ledger_head_not_found");
  EXPECT_STREQ(Check(cert_, "").check_name(), "ledger_head_not_found");
  // The line before it edited: the ledger itself no longer holds.
  lines[0].replace(lines[0].find("\"seed\":\"1\""), 10, "\"seed\":\"2\"");
  EXPECT_STREQ(Check(cert_, Join(lines)).check_name(), "ledger_invalid");
  // The certificate differs from its line.
  Certificate other_seed = cert_;
  other_seed.seed += 1;
  EXPECT_STREQ(Check(other_seed, bytes).check_name(), "ledger_entry_mismatch");
  Certificate claims_first = cert_;  // attempt 1, pointing at attempt 2's line
  Record(&cert_);                    // a second attempt on M
  claims_first.ledger->chain_head = cert_.ledger->chain_head;
  EXPECT_STREQ(Check(claims_first, ReadFileBytes(path_)).check_name(), "ledger_entry_mismatch");
}

TEST_F(GateLedger, EnforcesFirstAttemptAndFamilyWiseConfidence) {
  Record(&cert_);  // attempt 2 on M: family-wise 1 - 2 (1 - joint)
  const std::string bytes = ReadFileBytes(path_);
  EXPECT_EQ(cert_.ledger->attempt, 2);
  EXPECT_TRUE(Check(cert_, bytes).valid());
  EXPECT_STREQ(Check(cert_, bytes, /*first=*/true).check_name(), "attempt_not_first");
  const double f = cert_.ledger->familywise_confidence;
  EXPECT_NEAR(f, 1 - 2 * (1 - cert_.joint_confidence.value), 1e-14);
  EXPECT_TRUE(Check(cert_, bytes, false, f).valid());
  EXPECT_STREQ(Check(cert_, bytes, false, f + 1e-9).check_name(), "familywise_below_policy");
}

// The policy counts every attempt on the model in the ledger, later ones included: attempt 1's
// certificate fails "first attempt" once a second attempt exists, and its family-wise
// confidence is the ledger's latest.
TEST_F(GateLedger, CountsLaterAttemptsOnTheModelToo) {
  const Certificate first = cert_;
  EXPECT_TRUE(Check(first, ReadFileBytes(path_), /*first=*/true).valid());
  Certificate second = cert_;
  Record(&second);
  const std::string bytes = ReadFileBytes(path_);
  const GateVerdict v = Check(first, bytes, /*first=*/true);
  EXPECT_STREQ(v.check_name(), "attempt_not_first");
  EXPECT_NE(v.message.find("attempt 1 of 2 on this model"), std::string::npos) << v.message;
  const double f2 = second.ledger->familywise_confidence;
  EXPECT_LT(f2, first.ledger->familywise_confidence);
  EXPECT_STREQ(Check(first, bytes, false, f2 + 1e-9).check_name(), "familywise_below_policy");
  EXPECT_TRUE(Check(first, bytes, false, f2).valid());
}

TEST_F(GateLedger, CertificateLedgerMemberIsReadStrictly) {
  nlohmann::json j = CertificateToJson(cert_);
  EXPECT_EQ(CertificateFromJson(j, "p").ledger->chain_head, cert_.ledger->chain_head);
  for (const auto& [key, value] : {std::pair<const char*, nlohmann::json>{"attempt", 0},
                                   {"chainHead", "ABC"},
                                   {"modelDigest", 7},
                                   {"extra", 1}}) {
    nlohmann::json bad = j;
    bad["ledger"][key] = value;
    EXPECT_THROW(CertificateFromJson(bad, "p"), InputError) << key;
  }
  j["ledger"] = nullptr;
  EXPECT_FALSE(CertificateFromJson(j, "p").ledger.has_value());
}

TEST_F(GateLedger, RefusesAFamilyWiseConfidenceAboveTheJointOne) {
  cert_.ledger->familywise_confidence = cert_.joint_confidence.value + 1e-6;
  EXPECT_STREQ(Check(cert_, ReadFileBytes(path_)).check_name(), "joint_confidence_inconsistent");
  cert_.ledger->familywise_confidence = -0.1;
  EXPECT_STREQ(Check(cert_, ReadFileBytes(path_)).check_name(), "confidence_out_of_range");
}

TEST_F(GateLedger, PolicyNeedsAFamilyWiseMinimumInTheUnitInterval) {
  const GateVerdict v = Check(cert_, ReadFileBytes(path_), false, 1.5);
  EXPECT_STREQ(v.check_name(), "policy_invalid");
  EXPECT_NE(v.message.find("1.5"), std::string::npos) << v.message;
}

}  // namespace
}  // namespace safed::certificates
