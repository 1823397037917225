// safed model inspect: a good bundle is described, a tampered one refused with exit 2.
#include <gtest/gtest.h>

#include "common/file_io.h"
#include "tests/cli_test_util.h"
#include "tests/models/model_test_util.h"

namespace safed {
namespace {

TEST(ModelCli, InspectDescribesAndRefuses) {
  Rng rng(11);
  const std::string dir = testing::FreshDir("model_cli");
  testing::WriteJackalLike(dir, rng);
  const testing::CliResult r = testing::RunSafed("model inspect " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("model bundle of jackal (nx = 5, nu = 2)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("cholesky_network of states [0, 1, 2]"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("orthogonality condition by construction: yes"), std::string::npos);

  std::string bytes = ReadFileBytes(dir + "/f.safetensors");
  bytes.back() ^= 0x40;
  WriteFileAtomic(dir + "/f.safetensors", bytes);
  testing::ExpectCliError("model inspect " + dir, 2, "sha256 mismatch");
  testing::ExpectCliError("model inspect /nonexistent/bundle", 2, "cannot read file");
}

}  // namespace
}  // namespace safed
