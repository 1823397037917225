// The shipped quad10d bundle certifies on fresh validation draws, not on one lucky seed: five
// draws of the paper's 100,000 i.i.d. rows (seeds 101-105, none of them a training or
// documented seed), each with its own certify seed, through the library path `safed certify`
// takes. Its flat-gain controller leaves phi as the only EVT constant (the rest are exact).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "common/file_io.h"
#include "datasets/dataset.h"
#include "datasets/generate.h"
#include "datasets/systems.h"
#include "models/bundle.h"
#include "verify/certify.h"
#include "verify/samples.h"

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

// The shipped jackal's C1bar is an EVT bound (learned f, rotation-invariant metric). With the
// certify seed of the README's walk-through (25) the GEV of its batch maxima passes the
// goodness-of-fit gate and bounds C1 at about -0.333, below C1 at a vertex of D_x (-0.182; the
// maximum sits on the box's boundary): the vertex check refuses that bound. C1bar's samples
// depend on the certify seed and the model only, so a small validation set serves.
TEST(ShippedCertify, JackalC1BoundBelowAVertexIsRefused) {
  const ModelBundle model = LoadModelBundle(std::string(SAFED_SOURCE_DIR) + "/models/jackal");
  const TrustedDomain domain = DomainOfBundle(model);
  const std::vector<double> vertices = C1AtVertices(model, domain);
  ASSERT_EQ(vertices.size(), 32u);
  const double largest = *std::max_element(vertices.begin(), vertices.end());
  const auto truth = MakeTrueSystem("jackal");
  const std::string dir =
      (std::filesystem::temp_directory_path() / "safed_shipped_certify").string();
  std::filesystem::create_directories(dir);
  GenerateOptions g;
  g.system = "jackal";
  g.num_samples = 20000;
  g.seed = 24;
  const std::string path = dir + "/jackal_val.csv";
  WriteDataset(GenerateDataset(g), path);
  CertifyOptions o;
  o.seed = 25;
  const CertifySummary s = Certify(model, domain, ReadDataset(path, truth->description()), o);
  const auto c1 = std::find_if(s.constants.begin(), s.constants.end(),
                               [](const ConstantEstimate& c) { return c.name == "C1bar"; });
  ASSERT_NE(c1, s.constants.end());
  EXPECT_FALSE(c1->certified);
  EXPECT_LT(c1->value, largest);  // the EVT bound, kept for the report
  EXPECT_NE(c1->reason.find("C1 at a vertex of D_x is"), std::string::npos) << c1->reason;
  EXPECT_NE(s.status, CertifyStatus::kCertified);
}

}  // namespace
}  // namespace safed
