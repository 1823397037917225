// `safed evt fit` as a user runs it: the JSON contract, block maxima, CSV columns, stdin, and
// exit 2 with a located one-line error for bad input (never a bound).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "common/file_io.h"
#include "common/rng.h"
#include "tests/cli_test_util.h"

namespace {

using Result = safed::testing::CliResult;
using safed::testing::RunSafed;

std::string Tmp(const std::string& name) { return safed::testing::TestTmpPath(name); }

// Bad input: exit 2, one located line, and never a bound on stdout.
void ExpectInputError(const std::string& args, const std::string& fragment) {
  const Result r = RunSafed(args);
  safed::testing::ExpectErrorLine(r, 2, fragment);
  EXPECT_TRUE(r.out.empty()) << "no output (never a bound) on bad input: " << r.out;
}

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = Tmp(name);
  std::ofstream(path) << text;
  return path;
}

std::string UniformMaxima(int m, int block, std::uint64_t seed) {
  safed::Rng rng(seed);
  std::string s = "# maxima of uniform samples\n";
  for (int i = 0; i < m; ++i) {
    double v = 0;
    for (int k = 0; k < block; ++k) v = std::max(v, rng.Uniform01());
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g\n", v);
    s += buf;
    if (i % 17 == 0) s += "\n";
  }
  return s;
}

TEST(EvtCli, JsonContract) {
  const std::string f = WriteFile("u.txt", UniformMaxima(200, 50, 1));
  const Result r = RunSafed("evt fit " + f + " --json --gof-bootstrap 39");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  for (const char* key : {"n_maxima", "mu", "sigma", "xi", "loglik", "se", "upper_endpoint",
                          "upper_bound", "confidence", "bound_method", "ks_statistic", "ks_pvalue",
                          "gating_pvalue", "status", "fit_seconds"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  for (const char* key : {"mu", "sigma", "xi"}) EXPECT_TRUE(j["se"].contains(key)) << key;
  EXPECT_EQ(j["n_maxima"], 200);
  EXPECT_EQ(j["confidence"], 0.99);
  EXPECT_EQ(j["status"], "bounded");
  EXPECT_LT(j["xi"].get<double>(), 0.0);
  EXPECT_GE(j["upper_bound"].get<double>(), j["sample_maximum"].get<double>());
  EXPECT_GE(j["upper_bound"].get<double>(), 1.0) << "should cover the true maximum 1 here";
  EXPECT_EQ(j["bound_method"], "order_statistic_endpoint_profile_xi");
  EXPECT_GT(j["fit_seconds"].get<double>(), 0.0);
}

TEST(EvtCli, BlockSizeColumnAndStdin) {
  safed::Rng rng(2);
  std::string csv = "a,b\n";
  for (int i = 0; i < 2005; ++i) {
    csv += std::to_string(rng.Uniform01()) + "," + std::to_string(i) + "\n";
  }
  const std::string f = WriteFile("d.csv", csv);
  Result r = RunSafed("evt fit " + f +
                      " --column a --block-size 20 --confidence 0.95 --json "
                      "--gof-bootstrap 39");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["n_maxima"], 100);
  EXPECT_EQ(j["n_dropped"], 5);
  EXPECT_EQ(j["confidence"], 0.95);
  const std::string g = WriteFile("u.txt", UniformMaxima(60, 20, 3));
  r = RunSafed("evt fit - --gof-bootstrap 39 < " + g);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("60 maxima"), std::string::npos) << r.out;
  r = RunSafed("evt fit --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--block-size"), std::string::npos);
}

TEST(EvtCli, HeavyTailIsUnbounded) {
  safed::Rng rng(4);
  std::string s;
  for (int i = 0; i < 300; ++i) s += std::to_string(1.0 / (1e-9 + rng.Uniform01())) + "\n";
  const Result r = RunSafed("evt fit " + WriteFile("p.txt", s) + " --json --gof-bootstrap 39");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["upper_bound"].is_null());
  EXPECT_NE(j["status"], "bounded");
}

TEST(EvtCli, BadInputIsExit2NamingFileAndLine) {
  const std::string good = UniformMaxima(30, 10, 5);
  ExpectInputError("evt fit " + WriteFile("e.txt", ""), "no values");
  ExpectInputError("evt fit " + WriteFile("c.txt", "# only a comment\n\n"), "no values");
  ExpectInputError("evt fit " + WriteFile("n.txt", good + "0.5\nabc\n"), "n.txt:");
  ExpectInputError("evt fit " + WriteFile("nan.txt", "0.1\nnan\n"), "nan.txt:2");
  ExpectInputError("evt fit " + WriteFile("inf.txt", "0.1\n0.2\ninf\n"), "inf.txt:3");
  ExpectInputError("evt fit " + WriteFile("few.txt", "1\n2\n3\n4\n5\n6\n7\n8\n9\n"),
                   "at least 10 maxima");
  ExpectInputError("evt fit " + WriteFile("eq.txt", "2\n2\n2\n2\n2\n2\n2\n2\n2\n2\n2\n2\n"),
                   "equal");
  ExpectInputError("evt fit " + Tmp("missing.txt"), "missing.txt");
  const std::string f = WriteFile("ok.txt", good);
  ExpectInputError("evt fit " + f + " --confidence 1.5", "--confidence");
  ExpectInputError("evt fit " + f + " --block-size 100", "fewer values");
  ExpectInputError("evt fit " + f + " --block-size 0", "--block-size");
  ExpectInputError("evt fit " + f + " --block-size -3", "--block-size");
  ExpectInputError("evt fit " + WriteFile("d.csv", "a,b\n1,2\n") + " --column zz", "zz");
}

}  // namespace
