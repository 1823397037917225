// Dataset generation and reading: determinism, rollout spacing, manifest, strict reading.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>

#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/systems.h"

namespace safed {
namespace {

GenerateOptions Options(const std::string& system, std::int64_t n, std::uint64_t seed,
                        SampleMode mode) {
  GenerateOptions o;
  o.system = system;
  o.num_samples = n;
  o.seed = seed;
  o.mode = mode;
  return o;
}

TEST(Generate, SameSeedSameBytesDifferentSeedDifferentData) {
  for (const auto& name : TrueSystemNames()) {
    for (SampleMode mode : {SampleMode::kUniform, SampleMode::kRollout}) {
      const auto a = GenerateDataset(Options(name, 500, 11, mode));
      const auto b = GenerateDataset(Options(name, 500, 11, mode));
      const auto c = GenerateDataset(Options(name, 500, 12, mode));
      EXPECT_EQ(a.csv, b.csv) << name;
      EXPECT_EQ(a.manifest, b.manifest) << name;
      EXPECT_NE(a.csv, c.csv) << name;
      EXPECT_EQ(a.num_rows, 500);
    }
  }
}

// The CSV under the positional header of safed-dataset/1 (x0.., u0.., xdot0.., traj, t).
std::string WithPositionalHeader(const std::string& csv, int n, int m, bool rollout) {
  std::string head;
  for (int i = 0; i < n; ++i) head += "x" + std::to_string(i) + ",";
  for (int i = 0; i < m; ++i) head += "u" + std::to_string(i) + ",";
  for (int i = 0; i < n; ++i) head += "xdot" + std::to_string(i) + ",";
  if (rollout) head += "traj,t,";
  head.back() = '\n';
  return head + csv.substr(csv.find('\n') + 1);
}

TEST(Generate, GoldenDigestPinsTheFormatAcrossMachines) {
  // The generator is specified bit for bit (mt19937_64 words, shortest round-trip decimals).
  // These digests were recorded when safed-datagen/1 was written, over the rows under the
  // positional header of safed-dataset/1; the named header of safed-dataset/2 changed the
  // header line only. A change means either the generator changed (bump
  // kDatasetGeneratorVersion and re-record) or this machine computes different numbers (a
  // determinism bug).
  const auto toy = GenerateDataset(Options("toy1d", 200, 1, SampleMode::kUniform));
  EXPECT_EQ(toy.csv.substr(0, toy.csv.find('\n')), "x,u,xdot_x");
  EXPECT_EQ(Sha256Hex(WithPositionalHeader(toy.csv, 1, 1, false)),
            "6e62ba168aad8e16e2c4ad8a7018dbbf9c66f41b1cedf9205dcf23c12f7ad895");
  const auto quad = GenerateDataset(Options("quad10d", 200, 1, SampleMode::kRollout));
  EXPECT_EQ(Sha256Hex(WithPositionalHeader(quad.csv, 10, 4, true)),
            "70650bca8b828f696c3896c142b561dc1f4c18a26f94cd4ead974fe86f69242f");
  EXPECT_EQ(quad.manifest["sha256"], Sha256Hex(quad.csv));
}

TEST(Generate, ManifestDescribesTheData) {
  auto o = Options("jackal", 300, 5, SampleMode::kRollout);
  o.terrain = JackalTerrain::kRough;
  const auto d = GenerateDataset(o);
  const auto& j = d.manifest;
  EXPECT_EQ(j["system"], "jackal");
  EXPECT_EQ(j["state_dim"], 5);
  EXPECT_EQ(j["input_dim"], 2);
  EXPECT_EQ(j["mode"], "rollout");
  EXPECT_EQ(j["seed"], 5);
  EXPECT_EQ(j["count"], 300);
  EXPECT_EQ(j["terrain"], "rough");
  EXPECT_EQ(j["generator_version"], kDatasetGeneratorVersion);
  EXPECT_EQ(j["sha256"], Sha256Hex(d.csv));
  EXPECT_EQ(j["rollouts"], d.num_rollouts);
  EXPECT_DOUBLE_EQ(j["sample_spacing_s"].get<double>(), 0.2);
  EXPECT_FALSE(
      GenerateDataset(Options("toy1d", 3, 5, SampleMode::kUniform)).manifest.contains("terrain"));
}

TEST(Generate, RejectsInvalidOptions) {
  EXPECT_THROW(GenerateDataset(Options("toy1d", 0, 1, SampleMode::kUniform)), InputError);
  EXPECT_THROW(GenerateDataset(Options("toy1d", -3, 1, SampleMode::kUniform)), InputError);
  EXPECT_THROW(GenerateDataset(Options("segway", 10, 1, SampleMode::kUniform)), InputError);
  auto o = Options("toy1d", 10, 1, SampleMode::kRollout);
  o.subsample_every = 0;
  EXPECT_THROW(GenerateDataset(o), InputError);
  o = Options("toy1d", 10, 1, SampleMode::kRollout);
  o.dt_s = -0.1;
  EXPECT_THROW(GenerateDataset(o), InputError);
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("dt_s"), std::string::npos);
}

// Writes, reads back strictly, and checks the rollout structure: rows of one rollout are
// spaced exactly subsample_every * dt_s apart and start at t = 0, states stay in the data
// domain, and every recorded xdot is within the noise bound of its state.
TEST(Generate, RolloutSubsamplingKeepsTheDeclaredSpacing) {
  for (const auto& name : TrueSystemNames()) {
    auto o = Options(name, 2000, 21, SampleMode::kRollout);
    o.subsample_every = 7;
    o.dt_s = 0.01;
    const std::string path = ::testing::TempDir() + "/safed_rollout_" + name + ".csv";
    WriteDataset(GenerateDataset(o), path);
    const auto system = MakeTrueSystem(name);
    const Dataset d = ReadDataset(path, system->description());
    ASSERT_TRUE(d.has_rollout_columns);
    ASSERT_TRUE(d.manifest_checked);
    ASSERT_EQ(d.size(), 2000);
    const Box domain = system->data_domain();
    int within_rollout_pairs = 0;
    EXPECT_EQ(d.traj[0], 0);
    EXPECT_EQ(d.t_s[0], 0.0);
    for (Eigen::Index r = 0; r < d.size(); ++r) {
      const Eigen::VectorXd x = d.x.row(r).transpose(), u = d.u.row(r).transpose();
      ASSERT_TRUE(domain.Contains(x)) << name << " row " << r;
      const Eigen::VectorXd dev = (d.xdot.row(r).transpose() - system->Nominal(x, u)).cwiseAbs();
      ASSERT_TRUE((dev.array() <= system->NoiseBound(x).array() * (1 + 1e-12) + 1e-15).all());
      if (r == 0) continue;
      if (d.traj[r] == d.traj[r - 1]) {
        EXPECT_NEAR(d.t_s[r] - d.t_s[r - 1], 0.07, 1e-12) << name << " row " << r;
        ++within_rollout_pairs;
      } else {
        EXPECT_EQ(d.traj[r], d.traj[r - 1] + 1);
        EXPECT_EQ(d.t_s[r], 0.0);
      }
    }
    EXPECT_GT(within_rollout_pairs, 0) << name;
    std::remove(path.c_str());
    std::remove((path + ".json").c_str());
  }
}

class ReadDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One file per test: ctest runs the tests of this fixture in parallel processes.
    path_ = ::testing::TempDir() + "/safed_read_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".csv";
    WriteDataset(GenerateDataset(Options("toy1d", 50, 3, SampleMode::kUniform)), path_);
  }
  void TearDown() override {
    std::remove(path_.c_str());
    std::remove((path_ + ".json").c_str());
  }
  std::string path_;
};

TEST_F(ReadDatasetTest, RoundTripsExactly) {
  const Dataset d = ReadDataset(path_, Toy1d().description());
  EXPECT_EQ(d.size(), 50);
  EXPECT_TRUE(d.manifest_checked);
  EXPECT_FALSE(d.has_rollout_columns);
  // Regenerating gives the same numbers as were read (shortest round trip is exact).
  const auto again = GenerateDataset(Options("toy1d", 50, 3, SampleMode::kUniform));
  EXPECT_EQ(ReadFileBytes(path_), again.csv);
}

TEST_F(ReadDatasetTest, WrongSystemHeader) {
  try {
    ReadDataset(path_, Quad10d().description());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("manifest names system 'toy1d', expected 'quad10d'"),
              std::string::npos)
        << e.what();
  }
  std::remove((path_ + ".json").c_str());  // without a manifest the header decides
  try {
    ReadDataset(path_, Quad10d().description());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("column 'x' is not a column of system 'quad10d'"), std::string::npos)
        << e.what();
    EXPECT_EQ(e.location(), path_ + ":1: column 1");
  }
}

TEST_F(ReadDatasetTest, TamperedCsvFailsTheManifestDigest) {
  std::string bytes = ReadFileBytes(path_);
  bytes[bytes.size() - 2] = bytes[bytes.size() - 2] == '1' ? '2' : '1';
  WriteFileAtomic(path_, bytes);
  try {
    ReadDataset(path_, Toy1d().description());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("does not match its manifest"), std::string::npos) << e.what();
  }
}

TEST_F(ReadDatasetTest, ManifestForAnotherSystem) {
  // Same dimensions as toy1d would be needed for the header to pass; use the manifest check.
  std::string manifest = ReadFileBytes(path_ + ".json");
  const auto pos = manifest.find("\"toy1d\"");
  ASSERT_NE(pos, std::string::npos);
  manifest.replace(pos, 7, "\"other\"");
  WriteFileAtomic(path_ + ".json", manifest);
  EXPECT_THROW(ReadDataset(path_, Toy1d().description()), InputError);
  WriteFileAtomic(path_ + ".json", "{not json");
  EXPECT_THROW(ReadDataset(path_, Toy1d().description()), InputError);
}

TEST_F(ReadDatasetTest, ManifestWithADuplicateMemberIsRefused) {
  // A plain JSON parse keeps the last of two "system" members; the strict one refuses both.
  std::string manifest = ReadFileBytes(path_ + ".json");
  const auto pos = manifest.find('{');
  ASSERT_NE(pos, std::string::npos);
  manifest.insert(pos + 1, "\"system\": \"other\", ");
  WriteFileAtomic(path_ + ".json", manifest);
  try {
    ReadDataset(path_, Toy1d().description());
    FAIL() << "accepted a manifest naming 'system' twice";
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("duplicate member name 'system'"), std::string::npos) << e.what();
  }
}

TEST_F(ReadDatasetTest, WithoutManifestTheHeaderDecides) {
  std::remove((path_ + ".json").c_str());
  const Dataset d = ReadDataset(path_, Toy1d().description());
  EXPECT_FALSE(d.manifest_checked);
  EXPECT_EQ(d.size(), 50);
}

TEST(ReadDataset, NonIntegerTraj) {
  const std::string path = ::testing::TempDir() + "/safed_traj.csv";
  WriteFileAtomic(path, "x,u,xdot_x,traj,t\n1,2,3,0.5,0\n");
  try {
    ReadDataset(path, Toy1d().description());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("traj must be a non-negative integer"), std::string::npos);
    EXPECT_EQ(e.location(), path + ":2: column 4 (traj)");
  }
  std::remove(path.c_str());
}

// The columns are found by name: any order reads the same numbers; every header fault is named.
TEST(ReadDataset, ColumnsByNameInAnyOrder) {
  const std::string path = ::testing::TempDir() + "/safed_named.csv";
  const SystemDescription jackal = MakeTrueSystem("jackal")->description();
  WriteFileAtomic(
      path,
      "xdot_omega,alpha,px,t,py,theta,v,omega,a,xdot_px,xdot_py,xdot_theta,xdot_v,traj\n"
      "14,7,1,0.5,2,3,4,5,6,8,9,10,11,3\n");
  const Dataset d = ReadDataset(path, jackal);
  ASSERT_EQ(d.size(), 1);
  EXPECT_EQ(d.x.row(0), Eigen::RowVectorXd::LinSpaced(5, 1, 5));
  EXPECT_EQ(d.u.row(0), Eigen::RowVector2d(6, 7));
  EXPECT_EQ(d.xdot.row(0), (Eigen::RowVectorXd(5) << 8, 9, 10, 11, 14).finished());
  EXPECT_TRUE(d.has_rollout_columns);
  EXPECT_EQ(d.traj[0], 3);
  EXPECT_EQ(d.t_s[0], 0.5);
  std::remove(path.c_str());
}

TEST(ReadDataset, HeaderFaultsAreNamed) {
  const std::string path = ::testing::TempDir() + "/safed_faults.csv";
  const SystemDescription toy = Toy1d().description();
  const auto expect = [&](const std::string& csv, const std::string& problem,
                          const std::string& location) {
    WriteFileAtomic(path, csv);
    try {
      ReadDataset(path, toy);
      ADD_FAILURE() << "accepted " << csv;
    } catch (const InputError& e) {
      EXPECT_NE(e.problem().find(problem), std::string::npos) << e.what();
      EXPECT_EQ(e.location(), path + location) << e.what();
    }
  };
  expect("x,u\n1,2\n", "missing column 'xdot_x' of system 'toy1d'", ":1");
  expect("x,u,xdot_x,speed\n1,2,3,4\n", "column 'speed' is not a column of system 'toy1d'",
         ":1: column 4");
  expect("x,u,x,xdot_x\n1,2,3,4\n", "column 'x' appears twice", ":1: column 3");
  expect("x,u,xdot_x,traj\n1,2,3,0\n", "traj and t come together", ":1");
  expect("x0,u0,xdot0\n1,2,3\n", "positional names x0, u0, xdot0 are safed-dataset/1",
         ":1: column 1");
  std::remove(path.c_str());
}

TEST_F(ReadDatasetTest, OlderManifestIsRefusedWithTheRegeneratingCommand) {
  std::string manifest = ReadFileBytes(path_ + ".json");
  const auto pos = manifest.find("safed-dataset/2");
  ASSERT_NE(pos, std::string::npos);
  manifest.replace(pos, 15, "safed-dataset/1");
  WriteFileAtomic(path_ + ".json", manifest);
  try {
    ReadDataset(path_, Toy1d().description());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("regenerate with `safed data generate`"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace safed
