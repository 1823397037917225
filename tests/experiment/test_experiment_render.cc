// The experiment report rendered by a real browser: a reduced experiment on the
// certifiable planar bundle writes report.html; headless Chromium screenshots it
// (tests/reports/render_test_util.h) and the PNG is checked for the title, the obstacle maps
// (brown obstacles, one map band per planner), the plans and tubes (#1f77b4) and the executions
// (#ff7f0e). Controls: the same checks fail on an empty page and on the report rendered with
// every planner's figures removed (the same tables, no pictures).
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <iostream>

#include "common/file_io.h"
#include "reports/experiment_report.h"
#include "tests/experiment/experiment_test_util.h"
#include "tests/planner/planner_test_util.h"
#include "tests/reports/render_test_util.h"

namespace safed {
namespace {

namespace fs = std::filesystem;
using namespace safed::testing::render;  // NOLINT
using nlohmann::json;

constexpr int kWidth = 1400, kHeight = 4200;
constexpr int kTopRows = 80;  // the title and the status line

bool Brown(const std::uint8_t* p) {  // #8c6d46 obstacles
  return std::abs(p[0] - 0x8c) < 12 && std::abs(p[1] - 0x6d) < 12 && std::abs(p[2] - 0x46) < 12;
}

struct Findings {
  double ink_fraction = 0;
  long dark_top = 0, grey = 0, blue = 0, orange = 0;
  int map_bands = 0;  // horizontal bands holding obstacle brown (one row of maps per planner)
};

Findings Inspect(const Image& img) {
  Findings f;
  std::vector<int> grey_rows(img.height, 0);
  f.ink_fraction = ScanScreenshot(
      img, kTopRows, [&](const std::uint8_t* p) { f.dark_top += Dark(p); },
      [&](int y, const std::uint8_t* p) {
        const bool g = Brown(p);
        grey_rows[y] += g;
        f.grey += g;
        f.blue += Blue(p);
        f.orange += Orange(p);
      });
  f.map_bands = static_cast<int>(Bands(grey_rows, 3, 60, 40).size());
  return f;
}

std::ostream& operator<<(std::ostream& os, const Findings& f) {
  return os << "ink " << f.ink_fraction << ", dark top " << f.dark_top << ", obstacle brown "
            << f.grey << ", blue " << f.blue << ", orange " << f.orange << ", map bands "
            << f.map_bands;
}

bool Title(const Findings& f) { return f.dark_top > 500; }
bool Maps(const Findings& f) { return f.grey > 3000 && f.map_bands >= 3; }
bool PlansAndExecutions(const Findings& f) { return f.blue > 2000 && f.orange > 300; }

class ExperimentRender : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string t = (fs::temp_directory_path() / "safed_experiment_render_XXXXXX").string();
    ASSERT_NE(mkdtemp(t.data()), nullptr);
    dir_ = t;
  }
  void TearDown() override {
    if (HasFailure() || std::getenv("SAFED_RENDER_KEEP")) {
      std::cout << "screenshots kept in " << dir_.string() << "\n";
      return;
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  void Shot(const std::string& name, const std::string& html, Image* img) {
    ASSERT_EQ(ScreenshotPage(FindChromium(), dir_, name, html, kWidth, kHeight, img), "");
  }
  fs::path dir_;
};

TEST_F(ExperimentRender, ReportShowsMapsPlansAndExecutions) {
  const std::string root = testing::PlannerTestDir();
  testing::PlanarTrueSystem truth;
  experiment::ExperimentInputs in;
  in.model_dir = testing::WriteCertifiablePlanarBundle(root + "/bundle");
  in.scenario_path = testing::WritePlanarExperimentScenario(root + "/scenario.json");
  in.system = &truth;
  in.out_dir = root + "/out";
  const experiment::ExperimentSummary s =
      experiment::RunExperiment(in, testing::ReducedExperimentOptions(2, 2, 2000));
  ASSERT_EQ(s.status, experiment::ExperimentStatus::kInvariantsHold) << s.reason;
  ASSERT_GE(s.results["planners"]["naive"]["plans_found"].get<int>(), 1);

  Image img;
  ASSERT_NO_FATAL_FAILURE(Shot("report", ReadFileBytes(s.report_path), &img));
  const Findings f = Inspect(img);
  std::cout << f << "\n";
  EXPECT_TRUE(Title(f)) << f;
  EXPECT_TRUE(Maps(f)) << f;
  EXPECT_TRUE(PlansAndExecutions(f)) << f;

  // Control: the same report without any planner's pictures.
  json figures = json::parse(ReadFileBytes(root + "/out/figures.json"));
  for (auto& p : figures["planners"]) p["plans"] = json::array();
  Image bare;
  ASSERT_NO_FATAL_FAILURE(
      Shot("no_figures", reports::RenderExperimentReport(s.results, figures), &bare));
  const Findings g = Inspect(bare);
  std::cout << g << "\n";
  EXPECT_TRUE(Title(g)) << g;
  EXPECT_FALSE(Maps(g)) << g;
  EXPECT_FALSE(PlansAndExecutions(g)) << g;
}

TEST_F(ExperimentRender, ChecksFailOnAnEmptyPage) {
  Image img;
  ASSERT_NO_FATAL_FAILURE(Shot("empty", "<!DOCTYPE html><html><body></body></html>\n", &img));
  const Findings f = Inspect(img);
  EXPECT_FALSE(Title(f)) << f;
  EXPECT_FALSE(Maps(f)) << f;
  EXPECT_FALSE(PlansAndExecutions(f)) << f;
}

}  // namespace
}  // namespace safed
