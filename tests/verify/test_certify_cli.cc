// safed certify end to end on a bundle built here: the crazyflie stand-in with a linear model
// fitted by least squares to its data, a constant disturbance bound, and a constant CCM chosen
// by hand (W = [[I, -1.5 I], [-1.5 I, 4 I]]: with p' = v and B = [0; B2], C1 = W12 + W21 +
// 2 lambda W11 = (2 lambda - 3) I, negative for lambda = 1). delta_u's ratio has a spiky
// tail here (a few directions of x - x* need large corrections): batches of 20 leave xi >= 0
// possible (no bound), so the test asks for 1000 batches of 500 (5 x 10^5 samples). Then `safed
// cert verify` accepts the certificate; with lambda = 2 the contraction condition fails and certify
// refuses (exit 3).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <Eigen/QR>
#include <filesystem>

#include "common/file_io.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/systems.h"
#include "models/bundle.h"
#include "tests/cli_test_util.h"
#include "tests/system_test_util.h"
#include "tests/verify/verify_test_util.h"

namespace safed {
namespace {

std::string Dir(const std::string& name) {
  const std::string d = testing::TestTmpPath(name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

Dataset Generate(const std::string& path, std::int64_t rows, std::uint64_t seed) {
  GenerateOptions o;
  o.system = "crazyflie";
  o.num_samples = rows;
  o.seed = seed;
  WriteDataset(GenerateDataset(o), path);
  return ReadDataset(path, Crazyflie().description());
}

void WriteCrazyflieBundle(const std::string& dir, const Dataset& train, double lambda) {
  // Least squares for xdot = A x + B u + c.
  const Eigen::Index n = train.size();
  Eigen::MatrixXd z(n, 6 + 3 + 1);
  z << train.x, train.u, Eigen::VectorXd::Ones(n);
  const Eigen::MatrixXd theta = z.colPivHouseholderQr().solve(train.xdot);  // 10 x 6
  const Eigen::MatrixXd a = theta.topRows(6).transpose(), b = theta.middleRows(6, 3).transpose();
  const Eigen::VectorXd c = theta.bottomRows(1).transpose();
  // Structure of the truth: positions integrate velocities exactly, inputs enter velocities.
  Eigen::MatrixXd a_s = a, b_s = b;
  a_s.topRows(3).setZero();
  a_s.block(0, 3, 3, 3).setIdentity();
  b_s.topRows(3).setZero();
  Eigen::VectorXd c_s = c;
  c_s.head(3).setZero();
  // w: the largest residual per component on the training data, plus 10 %.
  const Eigen::MatrixXd residual = (train.xdot - (z * theta)).cwiseAbs();
  const Eigen::VectorXd w = 1.1 * residual.colwise().maxCoeff().transpose();
  const Crazyflie cf;
  const Box xs = cf.data_domain(), us = cf.input_set();
  auto vec = [](const Eigen::VectorXd& v) {
    return std::vector<double>(v.data(), v.data() + v.size());
  };
  const nlohmann::json domain = {
      {"x", {{"kind", "box"}, {"lower", vec(xs.lower)}, {"upper", vec(xs.upper)}}},
      {"u", {{"kind", "box"}, {"lower", vec(us.lower)}, {"upper", vec(us.upper)}}}};
  testing::WriteModelBundle(dir, "crazyflie", LinearDynamics(a_s, b_s, c_s),
                            ConstantDisturbanceBound(w, 3),
                            ConstantMetric(testing::DoubleIntegratorDualMetric(3)), lambda,
                            {{"trained_by", "test_certify_cli"}}, DType::kF64, domain);
}

TEST(CertifyCli, CertifiesVerifiesAndRefuses) {
  const std::string root = Dir("root");
  const Dataset train = Generate(root + "/train.csv", 20000, 1);
  Generate(root + "/val.csv", 5000, 2);
  const std::string model = root + "/model";
  std::filesystem::create_directories(model);
  WriteCrazyflieBundle(model, train, 0.5);

  ASSERT_EQ(testing::RunSafed("key generate --out " + root + "/k").exit_code, 0);
  const std::string certify = "certify --model " + model + " --validation " + root +
                              "/val.csv --key " + root +
                              "/k.key --seed 5 --plan delta_u=1000x500 --issued-at "
                              "2026-12-13T00:00:00Z --valid-days 3650 --out ";
  testing::CliResult r =
      testing::RunSafed(certify + root + "/cert.json --report " + root + "/report.html");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("certified (joint confidence"), std::string::npos) << r.out;
  const std::string report = ReadFileBytes(root + "/report.html");
  EXPECT_NE(report.find("Verdict: <b class=\"good\">certified"), std::string::npos);
  EXPECT_NE(report.find("<svg"), std::string::npos);  // the fit diagnostics
  EXPECT_NE(report.find("quantile plot"), std::string::npos);
  r = testing::RunSafed("cert verify " + root + "/cert.json --trust " + root + "/k.pub --model " +
                        model);
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  // delta_u's pairs' radius (default 0.05) is in the certificate and its sampler text.
  r = testing::RunSafed("cert verify " + root + "/cert.json --trust " + root + "/k.pub --json");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["deltaURadius"], 0.05);
  EXPECT_NE(report.find("x within delta_u_radius = 0.05"), std::string::npos);
  EXPECT_NE(report.find("id=\"delta-u-radius\""), std::string::npos);
  // Another radius reaches the sampler (the verdict there is not the point: with the same draws
  // the KS gate of delta_u is marginal, p 0.01 at 0.25 on this data).
  r = testing::RunSafed(certify + root + "/cert_r.json --delta-u-radius 0.25 --report " + root +
                        "/report_r.html");
  EXPECT_NE(r.out.find("delta_u holds for |x - x*|_inf <= 0.25"), std::string::npos) << r.out;
  EXPECT_NE(ReadFileBytes(root + "/report_r.html").find("x within delta_u_radius = 0.25"),
            std::string::npos);
  testing::ExpectCliError(certify + root + "/cert_bad.json --delta-u-radius 0", 2,
                          "delta_u_radius must be finite and > 0, got 0");
  // Same inputs, same seed, same issue time: the same bytes.
  ASSERT_EQ(testing::RunSafed(certify + root + "/cert2.json").exit_code, 0);
  EXPECT_EQ(ReadFileBytes(root + "/cert.json"), ReadFileBytes(root + "/cert2.json"));

  // An attempt ledger: every attempt is appended (refusals too, below), the certificate states
  // its attempt number and family-wise confidence, and the gate can require them.
  const std::string ledger = root + "/attempts.jsonl";
  r = testing::RunSafed(certify + root + "/cert_l1.json --ledger " + ledger);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("line 1, attempt 1 on this model"), std::string::npos) << r.out;
  r = testing::RunSafed(certify + root + "/cert_l2.json --ledger " + ledger);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("line 2, attempt 2 on this model, family-wise confidence"),
            std::string::npos)
      << r.out;
  r = testing::RunSafed("cert show " + root + "/cert_l2.json");
  EXPECT_NE(r.out.find("attempts attempt 2 on model"), std::string::npos) << r.out;
  const std::string verify = "cert verify --trust " + root + "/k.pub --ledger " + ledger + " ";
  r = testing::RunSafed(verify + root + "/cert_l1.json");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  // Attempt 1's certificate once a second attempt exists: the model has had two tries.
  testing::ExpectCliError(verify + root + "/cert_l1.json --require-first-attempt", 3,
                          "attempt 1 of 2 on this model");
  testing::ExpectCliError(verify + root + "/cert_l2.json --require-first-attempt", 3,
                          "attempt_not_first");
  testing::ExpectCliError(verify + root + "/cert_l2.json --min-familywise-confidence 0.99", 3,
                          "familywise_below_policy");
  testing::ExpectCliError(verify + root + "/cert.json", 3, "ledger_missing");
  const std::string kept = ReadFileBytes(ledger);
  WriteFileAtomic(root + "/cut.jsonl", kept.substr(0, kept.find('\n') + 1));
  testing::ExpectCliError("cert verify --trust " + root + "/k.pub --ledger " + root +
                              "/cut.jsonl " + root + "/cert_l2.json",
                          3, "ledger_head_not_found");
  testing::ExpectCliError(
      "cert verify --trust " + root + "/k.pub --require-first-attempt " + root + "/cert_l1.json", 2,
      "need --ledger");

  // lambda = 2: C1 = (4 - 3) I > 0, refused with the reason, no certificate.
  const std::string bad = root + "/bad";
  std::filesystem::create_directories(bad);
  WriteCrazyflieBundle(bad, train, 2.0);
  r = testing::RunSafed("certify --model " + bad + " --validation " + root + "/val.csv --key " +
                        root + "/k.key --out " + root + "/bad.json --ledger " + ledger);
  EXPECT_EQ(r.exit_code, 3) << r.out << r.err;
  EXPECT_NE(r.err.find("C1bar"), std::string::npos) << r.err;
  struct stat st;
  EXPECT_NE(::stat((root + "/bad.json").c_str(), &st), 0);
  const std::string after = ReadFileBytes(ledger);  // the refusal is line 3, attempt 1 on its model
  EXPECT_NE(after.find("\"attempt\":1,\"familywiseConfidence\"", kept.size()), std::string::npos);
  EXPECT_NE(after.find("\"index\":3"), std::string::npos) << after;
  EXPECT_NE(after.find("\"verdict\":\"refused\""), std::string::npos) << after;

  // Outputs inside the bundle, or a file in the folder that the bundle does not list, would make
  // the certificate vouch for other bytes: refused before any work (exit 2).
  testing::ExpectCliError("certify --model " + model + " --validation " + root + "/val.csv --key " +
                              root + "/k.key --out " + model + "/cert.json",
                          2, "may not be written inside the bundle");
  WriteFileAtomic(model + "/notes.txt", "stray");
  testing::ExpectCliError("certify --model " + model + " --validation " + root + "/val.csv --key " +
                              root + "/k.key --out " + root + "/x.json",
                          2, "'notes.txt' is not part of the loaded bundle");
  std::filesystem::remove(model + "/notes.txt");

  // Bad input: validation data of another system (exit 2).
  GenerateOptions o;
  o.system = "jackal";
  o.num_samples = 100;
  WriteDataset(GenerateDataset(o), root + "/jackal.csv");
  testing::ExpectCliError("certify --model " + model + " --validation " + root +
                              "/jackal.csv --key " + root + "/k.key --out " + root + "/x.json",
                          2, "manifest names system 'jackal'");
}

}  // namespace
}  // namespace safed
