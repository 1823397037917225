// The shipped quad10d bundle certifies on fresh validation draws, not on one lucky seed: five
// draws of the paper's 100,000 i.i.d. rows (seeds 101-105, none of them a training or
// documented seed), each with its own certify seed, through the library path `safed certify`
// takes. Its flat-gain controller leaves phi as the only EVT constant (the rest are exact).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/file_io.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/systems.h"
#include "models/bundle.h"
#include "verify/certify.h"

namespace safed {
namespace {

TEST(ShippedCertify, Quad10dCertifiesOnAtLeastFourOfFiveFreshDraws) {
  const ModelBundle model = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/quad10d");
  const TrustedDomain domain = DomainOfBundle(model);
  const auto truth = MakeTrueSystem("quad10d");
  const std::string dir =
      (std::filesystem::temp_directory_path() / "safed_shipped_certify").string();
  std::filesystem::create_directories(dir);
  int certified = 0;
  for (std::uint64_t seed = 101; seed <= 105; ++seed) {
    GenerateOptions g;
    g.system = "quad10d";
    g.num_samples = 100000;
    g.seed = seed;
    const std::string path = dir + "/val" + std::to_string(seed) + ".csv";
    WriteDataset(GenerateDataset(g), path);
    CertifyOptions o;
    o.seed = seed;
    const CertifySummary s = Certify(model, domain, ReadDataset(path, truth->description()), o);
    std::printf("validation seed %llu: %s\n", static_cast<unsigned long long>(seed),
                s.BriefReport().c_str());
    EXPECT_TRUE(s.projections.has_value() || s.status != CertifyStatus::kCertified);
    certified += s.status == CertifyStatus::kCertified;
  }
  EXPECT_GE(certified, 4);
}

}  // namespace
}  // namespace safed
