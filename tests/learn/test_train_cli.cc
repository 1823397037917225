// `safed train` bad input: each a located one-line error with exit 2, and no bundle left.
#include <gtest/gtest.h>

#include <filesystem>

#include "cli_test_util.h"
#include "common/file_io.h"
#include "datasets/generate.h"

namespace safed {
namespace {

namespace fs = std::filesystem;
using testing::ExpectCliError;
using testing::TestTmpPath;

class TrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    data_ = TestTmpPath("cf.csv");
    GenerateOptions g;
    g.system = "crazyflie";
    g.num_samples = 300;
    g.seed = 1;
    g.mode = SampleMode::kRollout;
    WriteDataset(GenerateDataset(g), data_);
    out_ = TestTmpPath("bundle");
    fs::remove_all(out_);
  }
  void TearDown() override { EXPECT_FALSE(fs::exists(out_)) << "a bundle was left behind"; }
  std::string Config(const std::string& text) {
    const std::string path = TestTmpPath("cfg.json");
    WriteFileAtomic(path, text);
    return path;
  }
  std::string Train(const std::string& extra) {
    return "train --quiet --system crazyflie --out " + out_ + " " + extra;
  }
  std::string data_, out_;
};

TEST_F(TrainCli, HeaderOfAnotherSystem) {
  GenerateOptions g;
  g.system = "jackal";
  g.num_samples = 100;
  g.seed = 1;
  const std::string jk = TestTmpPath("jk.csv");
  WriteDataset(GenerateDataset(g), jk);
  ExpectCliError(Train("--data " + jk), 2, jk);
}

TEST_F(TrainCli, TooFewRows) {
  GenerateOptions g;
  g.system = "crazyflie";
  g.num_samples = 10;
  g.seed = 1;
  const std::string small = TestTmpPath("small.csv");
  WriteDataset(GenerateDataset(g), small);
  ExpectCliError(Train("--data " + small), 2, "too few rows");
  ExpectCliError(Train("--data " + small), 2, small + " (--data)");
}

TEST_F(TrainCli, ConfigUnknownKey) {
  ExpectCliError(Train("--data " + data_ + " --config " + Config(R"({"w": {"widht": 3}})")), 2,
                 "cfg.json: field 'w.widht'");
}

TEST_F(TrainCli, ConfigNegativeEpochs) {
  ExpectCliError(Train("--data " + data_ + " --config " + Config(R"({"w": {"epochs": -5}})")), 2,
                 "field 'w.epochs'");
}

TEST_F(TrainCli, ConfigZeroWidth) {
  ExpectCliError(Train("--data " + data_ + " --config " + Config(R"({"w": {"hidden": [0]}})")), 2,
                 "field 'w.hidden'");
}

TEST_F(TrainCli, ConfigNotJson) {
  ExpectCliError(Train("--data " + data_ + " --config " + Config("{\"w\": ")), 2, "cfg.json");
}

TEST_F(TrainCli, UnsupportedSystem) {
  ExpectCliError("train --quiet --system toy1d --data " + data_ + " --out " + out_, 2, "--system");
}

TEST_F(TrainCli, MissingDataFile) {
  ExpectCliError(Train("--data " + TestTmpPath("none.csv")), 2, "none.csv");
}

}  // namespace
}  // namespace safed
