// The certification report rendered by a real browser: headless Chromium (Debian's `chromium`,
// installed by scripts/setup) loads the report from a local file with name resolution disabled,
// takes a 1200 x 3000 screenshot, and the PNG (decoded here with zlib) is checked for content:
// ink on the page, dark title/verdict text at the top, and the plot colours of reports/svg.h
// (#1f77b4 dots and bars, #ff7f0e GEV density, #d62728 dashed bound) laid out as one row of
// three plots per EVT fit. Two controls show that the same checks fail: an empty page, and the
// same report with every fit's diagnostics removed (the same text, no plots).
#include <gtest/gtest.h>
#include <stdlib.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "reports/certification_report.h"
#include "tests/reports/render_test_util.h"

namespace safed::reports {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 1200, kHeight = 3000;
constexpr int kTopRows = 150;  // the title, the verdict and the reasons; no plot above this

// ---- synthetic certification summary: the JSON of verify/certify.cc, CertifySummaryToJson --

struct Gev {
  double mu, sigma, xi;
  double T(double y) const { return std::pow(1 + xi * (y - mu) / sigma, -1 / xi); }
  bool Inside(double y) const { return 1 + xi * (y - mu) / sigma > 0; }
  double Cdf(double y) const { return Inside(y) ? std::exp(-T(y)) : (xi < 0 ? 1.0 : 0.0); }
  double Pdf(double y) const {
    return Inside(y) ? std::pow(T(y), xi + 1) * std::exp(-T(y)) / sigma : 0.0;
  }
  double Quantile(double p) const { return mu + sigma / xi * (std::pow(-std::log(p), -xi) - 1); }
};

// A fitted constant with diagnostics laid out as certify.cc's Diagnostics(): sorted maxima,
// plotting positions i/(m+1), model CDF and quantiles, the density on 101 padded grid points.
// The maxima are deterministic quantiles at jittered plotting positions.
nlohmann::json Fit(const Gev& g, nlohmann::json value, bool upper, const std::string& reason) {
  const int m = 100;
  std::vector<double> y, pp, cdf, q, grid, density;
  for (int i = 1; i <= m; ++i) {
    pp.push_back(i / (m + 1.0));
    y.push_back(g.Quantile(pp.back() + 0.3 / (m + 1.0) * std::sin(7.0 * i)));
    cdf.push_back(g.Cdf(y.back()));
    q.push_back(g.Quantile(pp.back()));
  }
  const double lo = y.front(), hi = y.back(), pad = 0.05 * (hi - lo);
  for (int k = 0; k <= 100; ++k) {
    grid.push_back(lo - pad + (hi - lo + 2 * pad) * k / 100.0);
    density.push_back(g.Pdf(grid.back()));
  }
  const bool certified = reason.empty();
  return {{"value", value},
          {"sense", upper ? "upper" : "lower"},
          {"certified", certified},
          {"reason", reason},
          {"confidence", 0.99},
          {"method", "evt_endpoint"},
          {"sampler", "uniform on D"},
          {"sample_extreme", upper ? hi : -hi},
          {"seed", "17"},
          {"plan", {{"num_samples", 100000}, {"num_batches", m}, {"batch_size", 1000}}},
          {"gev", {{"mu", g.mu}, {"sigma", g.sigma}, {"xi", g.xi}}},
          {"ks_pvalue", 0.41},
          {"gof_pvalue", certified ? 0.33 : 0.02},
          {"diagnostics",
           {{"maxima_sorted", y},
            {"plotting_positions", pp},
            {"model_cdf", cdf},
            {"model_quantiles", q},
            {"density_grid", grid},
            {"density", density}}}};
}

// Four EVT fits (phi, delta_u, L_Thetaw, lambda_min_M; delta_u without a finite bound) and one
// exact constant: a rejected verdict, as for the shipped bundles.
nlohmann::json Results() {
  const nlohmann::json exact = {{"value", -0.1017},
                                {"sense", "upper"},
                                {"certified", true},
                                {"reason", ""},
                                {"confidence", 1.0},
                                {"method", "exact"},
                                {"sampler", "one matrix inequality"},
                                {"sample_extreme", -0.1017}};
  const std::string no_bound = "xi = 0.14 >= 0: no finite end point";
  return {{"status", "rejected"},
          {"reasons", {"delta_u: " + no_bound}},
          {"joint_confidence", 0.9606},
          {"orthogonality_residual", 1.2e-16},
          {"validation_rows", 20000},
          {"validation_rows_in_domain", 19870},
          {"lipschitz_baseline",
           {{"xi", 0.61}, {"finite", false}, {"bound", nullptr}, {"reason", "xi >= 0"}}},
          {"constants",
           {{"phi", Fit({0.0040, 0.0006, -0.25}, 0.0066, true, "")},
            {"C1bar", exact},
            {"delta_u", Fit({1.2, 0.2, 0.14}, nullptr, true, no_bound)},
            {"L_Thetaw", Fit({3.1, 0.35, -0.15}, 5.6, true, "")},
            {"lambda_min_M", Fit({-0.062, 0.004, -0.3}, 0.048, false, "")}}}};
}

nlohmann::json Provenance() {
  return {{"system", "crazyflie"},
          {"model_dir", "models/crazyflie"},
          {"model_sha256", std::string(64, 'a')},
          {"files", {{"model.json", std::string(64, 'b')}}},
          {"validation", {{"path", "val.csv"}, {"sha256", std::string(64, 'c')}}},
          {"seed", "17"},
          {"confidence", 0.99},
          {"tool_version", "safed 0.1.0"}};
}

using namespace safed::testing::render;  // NOLINT: Image, DecodePng, colours, Bands

struct Findings {
  double ink_fraction = 0;    // non-background pixels over the whole screenshot
  long dark_top = 0;          // dark (text) pixels in the top rows
  long verdict_top = 0;       // #b00 pixels in the top rows ("rejected" and its reason)
  long blue = 0, orange = 0;  // plot-colour pixels below the top rows
  int fit_rows = 0;           // horizontal bands of blue (one per EVT fit)
  int plots_per_row = 0;      // the fewest blue column bands within a fit band
  int rows_with_density = 0;  // fit bands with the orange GEV density
  int rows_with_bound = 0;    // fit bands with the red dashed bound line
};

Findings Inspect(const Image& img) {
  Findings f;
  std::vector<int> blue_per_row(img.height, 0);
  f.ink_fraction = ScanScreenshot(
      img, kTopRows,
      [&](const std::uint8_t* p) {
        f.dark_top += Dark(p);
        f.verdict_top += VerdictRed(p);
      },
      [&](int y, const std::uint8_t* p) {
        blue_per_row[y] += Blue(p);
        f.blue += Blue(p);
        f.orange += Orange(p);
      });
  // A plot's frame is ~176 rows tall; dots and bars fill it with gaps of a few rows at most.
  const auto rows = Bands(blue_per_row, 1, 30, 60);
  f.fit_rows = static_cast<int>(rows.size());
  f.plots_per_row = rows.empty() ? 0 : 1 << 20;
  for (const auto& [y0, y1] : rows) {
    std::vector<int> blue_per_col(img.width, 0);
    long orange = 0, red = 0;
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < img.width; ++x) {
        const std::uint8_t* p = img.At(x, y);
        blue_per_col[x] += Blue(p);
        orange += Orange(p);
        red += Red(p);
      }
    }
    f.plots_per_row = std::min<int>(f.plots_per_row, Bands(blue_per_col, 1, 30, 60).size());
    f.rows_with_density += orange >= 100;
    f.rows_with_bound += red >= 50;
  }
  return f;
}

std::ostream& operator<<(std::ostream& os, const Findings& f) {
  return os << "ink fraction " << f.ink_fraction << ", dark pixels at the top " << f.dark_top
            << ", verdict red at the top " << f.verdict_top << ", blue " << f.blue << ", orange "
            << f.orange << ", fit rows " << f.fit_rows << ", plots per row " << f.plots_per_row
            << ", rows with density " << f.rows_with_density << ", rows with bound "
            << f.rows_with_bound;
}

// The report of Results(): 4 EVT fits, 3 plots each; delta_u has no finite bound to draw.
constexpr int kFits = 4, kBounds = 3;
bool EnoughInk(const Findings& f) { return f.ink_fraction > 0.01; }
bool TitleAndVerdict(const Findings& f) { return f.dark_top > 1000 && f.verdict_top > 200; }
bool PlotColours(const Findings& f) { return f.blue > 5000 && f.orange > 400; }
bool PlotLayout(const Findings& f) {
  return f.fit_rows == kFits && f.plots_per_row == 3 && f.rows_with_density == kFits &&
         f.rows_with_bound == kBounds;
}

// ---- rendering -------------------------------------------------------------------------------

class Render : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string dir_template = (fs::temp_directory_path() / "safed_report_render_XXXXXX").string();
    ASSERT_NE(mkdtemp(dir_template.data()), nullptr) << "cannot create a temporary directory";
    dir_ = dir_template;
  }
  // The page, screenshot and Chromium's log stay for a look when the test fails.
  void TearDown() override {
    if (dir_.empty()) return;
    std::error_code ec;
    if (!fs::is_empty(dir_, ec) && (HasFailure() || std::getenv("SAFED_RENDER_KEEP"))) {
      std::cout << "screenshots kept in " << dir_.string() << "\n";
      return;
    }
    fs::remove_all(dir_, ec);
  }

  // Writes `html`, screenshots it, decodes the PNG into *img (fatal failures on any error).
  void Screenshot(const std::string& name, const std::string& html, Image* img) {
    const std::string error =
        ScreenshotPage(FindChromium(), dir_, name, html, kWidth, kHeight, img);
    ASSERT_EQ(error, "");
  }

  fs::path dir_;
};

// Which of the four checks pass on a screenshot, as expected for its page.
void ExpectChecks(const Findings& f, bool ink, bool text, bool colours, bool layout) {
  std::cout << f << "\n";
  EXPECT_EQ(EnoughInk(f), ink) << f;
  EXPECT_EQ(TitleAndVerdict(f), text) << f;
  EXPECT_EQ(PlotColours(f), colours) << f;
  EXPECT_EQ(PlotLayout(f), layout) << f;
}

TEST_F(Render, ReportShowsVerdictTableAndPlots) {
  Image img;
  ASSERT_NO_FATAL_FAILURE(
      Screenshot("report", RenderCertificationReport(Results(), Provenance()), &img));
  ExpectChecks(Inspect(img), true, true, true, true);
  // The page fits the window: the last row is background (nothing cut off at the bottom).
  long last_row_ink = 0;
  for (int x = 0; x < img.width; ++x) last_row_ink += Ink(img.At(x, img.height - 1));
  EXPECT_EQ(last_row_ink, 0) << "the report is taller than the screenshot";
}

// Controls: the checks above fail on a page without the report's content.
TEST_F(Render, ChecksFailOnAnEmptyPage) {
  Image img;
  ASSERT_NO_FATAL_FAILURE(Screenshot("empty", "<!DOCTYPE html><html><body></body></html>\n", &img));
  ExpectChecks(Inspect(img), false, false, false, false);
}

// The same text (title, verdict, table, provenance), no plots.
TEST_F(Render, ChecksFailOnTheReportWithoutPlots) {
  nlohmann::json results = Results();
  for (auto& c : results["constants"]) c.erase("diagnostics");
  Image img;
  ASSERT_NO_FATAL_FAILURE(
      Screenshot("no_plots", RenderCertificationReport(results, Provenance()), &img));
  ExpectChecks(Inspect(img), true, true, false, false);
}

}  // namespace
}  // namespace safed::reports
