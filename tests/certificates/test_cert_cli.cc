// safed key generate / cert verify / cert show, as a user runs them: exit codes (0 valid, 2 bad
// input, 3 refused with the failed check named), one-line errors, the 0600 key file, and the
// loud "unverified" banner of show without --trust.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "certificates/certificate.h"
#include "certificates/dsse.h"
#include "certificates/signing.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "tests/cli_test_util.h"

namespace safed::certificates {
namespace {

namespace fs = std::filesystem;

using safed::testing::CliResult;
using safed::testing::RunSafed;
using Result = CliResult;
using safed::testing::ExpectErrorLine;

std::string TestName() { return ::testing::UnitTest::GetInstance()->current_test_info()->name(); }

std::string Dir() {
  const std::string dir = ::testing::TempDir() + "/safed_cert_cli_" + TestName();
  return dir;
}

Certificate CliCertificate() {
  Certificate c;
  c.certificate_id = "cli-0001";
  c.serial = 3;
  c.issuer = "safed cli test";
  c.tool_version = "safed 0.1.0";
  c.issued_at = "2026-01-01T00:00:00Z";
  c.not_before = "2026-01-01T00:00:00Z";
  c.expires_at = "2027-01-01T00:00:00Z";
  c.system = "jackal";
  c.validation_data = {"val.csv", Sha256Hex("val"), 5000};
  c.domain.spec = {{"kind", "box"}};
  c.domain.box = DomainBox{{-1, -1}, {1, 1}, {-2}, {2}};
  c.lambda = 0.7;
  c.delta_u_radius = 0.05;
  const double values[] = {0.02, -0.3, 1.5, 0.4, 0.25};
  for (ConstantId id : kAllConstants) {
    ConstantBound& k = c.constant(id);
    k.value = values[static_cast<int>(id)];
    k.sense = RequiredSense(id);
    k.confidence = 0.99;
    k.method = "evt-gev-endpoint";
    k.sample_plan = SamplePlan{10000, 100, 100, "uniform on D"};
    k.gev = GevParameters{0.1, 0.01, -0.4};
    k.gof_p_value = 0.3;
    k.seed = 100 + static_cast<std::uint64_t>(id);
  }
  c.joint_confidence = {0.99 * 0.99 * 0.99 * 0.99 * 0.99, JointComposition::kProduct,
                        "psi^5, independent samples"};
  c.seed = 1;
  return c;
}

class CertCli : public ::testing::Test {
 protected:
  void SetUp() override {
    fs::remove_all(Dir());
    fs::create_directories(Dir() + "/bundle");
    WriteFileAtomic(Dir() + "/bundle/model.json", "{}\n");
    WriteFileAtomic(Dir() + "/bundle/mean.safetensors", "weights");
    const Result r = RunSafed("key generate --out " + Dir() + "/signer");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    cert_ = Dir() + "/cert.json";
    WriteFileAtomic(cert_, IssueCertificate(CliCertificate(), Dir() + "/bundle",
                                            LoadSecretKey(Dir() + "/signer.key")));
    trust_ = " --trust " + Dir() + "/signer.pub";
  }
  std::string cert_, trust_;
};

TEST_F(CertCli, KeyGenerateWritesA0600SecretAndNeverPrintsIt) {
  struct stat st;
  ASSERT_EQ(::stat((Dir() + "/signer.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
  const Result r = RunSafed("key generate --out " + Dir() + "/k2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(ReadFileBytes(Dir() + "/k2.key"));
  const std::string seed = j["seed"].get<std::string>();
  EXPECT_EQ(r.out.find(seed), std::string::npos);
  EXPECT_EQ(r.err.find(seed), std::string::npos);
  EXPECT_NE(r.out.find(j["keyid"].get<std::string>()), std::string::npos);
  // Never replaces an existing key.
  ExpectErrorLine(RunSafed("key generate --out " + Dir() + "/k2"), 2, "k2");
}

TEST_F(CertCli, VerifyAcceptsAValidCertificate) {
  Result r = RunSafed("cert verify " + cert_ + trust_ + " --model " + Dir() +
                      "/bundle --now 2026-06-01T00:00:00Z");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("valid"), std::string::npos);
  EXPECT_NE(r.out.find("all 2 files match"), std::string::npos) << r.out;
  r = RunSafed("cert verify " + cert_ + trust_ + " --json --now 2026-06-01T00:00:00Z");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["valid"], true);
  EXPECT_EQ(j["check"], "none");
  EXPECT_EQ(j["constants"]["C1bar"], -0.3);
  EXPECT_EQ(j["deltaURadius"], 0.05);
}

TEST_F(CertCli, VerifyRefusesWithTheFailedCheckNamed) {
  const std::string now = " --now 2026-06-01T00:00:00Z";
  // expired
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --now 2027-01-01T00:00:00Z"), 3,
                  "(expired)");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --now 2025-01-01T00:00:00Z"), 3,
                  "(not_yet_valid)");
  // wrong key
  ASSERT_EQ(RunSafed("key generate --out " + Dir() + "/other").exit_code, 0);
  ExpectErrorLine(RunSafed("cert verify " + cert_ + " --trust " + Dir() + "/other.pub" + now), 3,
                  "(signature)");
  // a model file changed by one byte
  WriteFileAtomic(Dir() + "/bundle/mean.safetensors", "weightS");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --model " + Dir() + "/bundle" + now),
                  3, "(subject_digest_mismatch)");
  WriteFileAtomic(Dir() + "/bundle/mean.safetensors", "weights");
  // an extra file in the bundle
  WriteFileAtomic(Dir() + "/bundle/extra.txt", "x");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --model " + Dir() + "/bundle" + now),
                  3, "(subject_missing)");
  fs::remove(Dir() + "/bundle/extra.txt");
  // a subject missing from the bundle
  fs::remove(Dir() + "/bundle/model.json");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --model " + Dir() + "/bundle" + now),
                  3, "(model_file_missing)");
  // confidence policy
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --min-confidence 0.99" + now), 3,
                  "(confidence_below_policy)");
  // --json still names the check and exits 3
  Result r = RunSafed("cert verify " + cert_ + trust_ + " --json --now 2030-01-01T00:00:00Z");
  EXPECT_EQ(r.exit_code, 3);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["valid"], false);
  EXPECT_EQ(j["check"], "expired");
  // a tampered byte in the file
  std::string bytes = ReadFileBytes(cert_);
  bytes[bytes.size() / 2] ^= 0x04;
  WriteFileAtomic(Dir() + "/tampered.json", bytes);
  r = RunSafed("cert verify " + Dir() + "/tampered.json" + trust_ + now);
  EXPECT_EQ(r.exit_code, 3) << r.err;
}

TEST_F(CertCli, VerifyBadInputIsExit2) {
  ExpectErrorLine(RunSafed("cert verify " + cert_), 2, "trust");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + " --trust " + Dir() + "/nope.pub"), 2,
                  "nope.pub");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + " --trust " + Dir() + "/signer.key"), 2,
                  "signer.key");
  ExpectErrorLine(RunSafed("cert verify " + cert_ + trust_ + " --now yesterday"), 2, "--now");
  ExpectErrorLine(RunSafed("cert verify " + Dir() + "/missing.json" + trust_), 2, "missing.json");
}

TEST_F(CertCli, ShowSaysLoudlyWhetherTheSignatureWasChecked) {
  Result r = RunSafed("cert show " + cert_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("UNVERIFIED"), std::string::npos);
  EXPECT_NE(r.out.find("NOT CHECKED"), std::string::npos);
  EXPECT_NE(r.err.find("UNVERIFIED"), std::string::npos);
  EXPECT_NE(r.out.find("C1bar"), std::string::npos);
  EXPECT_NE(r.out.find("lambda_min_M"), std::string::npos);
  EXPECT_NE(r.out.find("-0.3"), std::string::npos);
  EXPECT_NE(r.out.find("mean.safetensors"), std::string::npos);
  r = RunSafed("cert show " + cert_ + trust_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.find("UNVERIFIED"), std::string::npos);
  EXPECT_NE(r.out.find("verified: signed by trusted key"), std::string::npos);
  ASSERT_EQ(RunSafed("key generate --out " + Dir() + "/other").exit_code, 0);
  ExpectErrorLine(RunSafed("cert show " + cert_ + " --trust " + Dir() + "/other.pub"), 3,
                  "(signature)");
}

TEST_F(CertCli, ShowCannotRewriteTheTerminal) {
  // An unverified certificate whose strings carry escape sequences (clear screen, C1 CSI) must
  // not reach the terminal raw: they could hide the UNVERIFIED banner.
  Certificate c = CliCertificate();
  c.issuer = "evil\x1b[2J\x1b[H";
  c.system =
      "sys\xc2\x9b"
      "2J";
  c.joint_confidence.note = "note\r\x07";
  WriteFileAtomic(Dir() + "/evil.json",
                  IssueCertificate(c, Dir() + "/bundle", LoadSecretKey(Dir() + "/signer.key")));
  const Result r = RunSafed("cert show " + Dir() + "/evil.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.find('\x1b'), std::string::npos);
  EXPECT_EQ(r.out.find("\xc2\x9b"), std::string::npos);
  EXPECT_EQ(r.out.find('\r'), std::string::npos);
  EXPECT_EQ(r.out.find('\x07'), std::string::npos);
  EXPECT_NE(r.out.find("evil\\x1b[2J"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("UNVERIFIED"), std::string::npos);
}

TEST_F(CertCli, HelpListsTheCommands) {
  Result r = RunSafed("cert --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("verify"), std::string::npos);
  EXPECT_NE(r.out.find("show"), std::string::npos);
  r = RunSafed("key generate --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--out"), std::string::npos);
}

}  // namespace
}  // namespace safed::certificates
