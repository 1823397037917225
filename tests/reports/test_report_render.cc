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
  return {{"value", value}, {"sense", upper ? "upper" : "lower"}, {"certified", certified},
          {"reason", reason}, {"confidence", 0.99}, {"method", "evt_endpoint"},
          {"sampler", "uniform on D"}, {"sample_extreme", upper ? hi : -hi}, {"seed", "17"},
          {"plan", {{"num_samples", 100000}, {"num_batches", m}, {"batch_size", 1000}}},
          {"gev", {{"mu", g.mu}, {"sigma", g.sigma}, {"xi", g.xi}}}, {"ks_pvalue", 0.41},
          {"gof_pvalue", certified ? 0.33 : 0.02},
          {"diagnostics", {{"maxima_sorted", y}, {"plotting_positions", pp}, {"model_cdf", cdf},
                           {"model_quantiles", q}, {"density_grid", grid}, {"density", density}}}};
}

// Four EVT fits (phi, delta_u, L_Thetaw, lambda_min_M; delta_u without a finite bound) and one
// exact constant: a rejected verdict, as for the shipped bundles.
nlohmann::json Results() {
  const nlohmann::json exact = {{"value", -0.1017}, {"sense", "upper"}, {"certified", true},
                                {"reason", ""}, {"confidence", 1.0}, {"method", "exact"},
                                {"sampler", "one matrix inequality"}, {"sample_extreme", -0.1017}};
  const std::string no_bound = "xi = 0.14 >= 0: no finite end point";
  return {{"status", "rejected"}, {"reasons", {"delta_u: " + no_bound}},
          {"joint_confidence", 0.9606}, {"orthogonality_residual", 1.2e-16},
          {"validation_rows", 20000}, {"validation_rows_in_domain", 19870},
          {"lipschitz_baseline", {{"xi", 0.61}, {"finite", false}, {"bound", nullptr}, {"reason", "xi >= 0"}}},
          {"constants", {{"phi", Fit({0.0040, 0.0006, -0.25}, 0.0066, true, "")},
                         {"C1bar", exact},
                         {"delta_u", Fit({1.2, 0.2, 0.14}, nullptr, true, no_bound)},
                         {"L_Thetaw", Fit({3.1, 0.35, -0.15}, 5.6, true, "")},
                         {"lambda_min_M", Fit({-0.062, 0.004, -0.3}, 0.048, false, "")}}}};
}

nlohmann::json Provenance() {
  return {{"system", "crazyflie"}, {"model_dir", "models/crazyflie"},
          {"model_sha256", std::string(64, 'a')}, {"files", {{"model.json", std::string(64, 'b')}}},
          {"validation", {{"path", "val.csv"}, {"sha256", std::string(64, 'c')}}},
          {"seed", "17"}, {"confidence", 0.99}, {"tool_version", "safed 0.1.0"}};
}

// ---- PNG decoding (8-bit RGB or RGBA, not interlaced; what Chromium writes) ---------------

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3
  const std::uint8_t* At(int x, int y) const { return &rgb[3 * (static_cast<std::size_t>(y) * width + x)]; }
};

std::uint32_t Be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}

int Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

// Returns an empty string on success, otherwise what is wrong with the file.
std::string DecodePng(const std::string& path, Image* img) {
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> f((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  static const std::uint8_t kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (f.size() < 8 || !std::equal(kSig, kSig + 8, f.begin())) return "not a PNG file: " + path;
  int depth = 0, type = -1, interlace = -1;
  std::vector<std::uint8_t> idat;
  bool ended = false;
  for (std::size_t pos = 8; !ended;) {
    if (pos + 12 > f.size()) return "truncated PNG (no IEND)";
    const std::uint32_t len = Be32(&f[pos]);
    if (len > f.size() - pos - 12) return "truncated PNG chunk";
    const std::uint8_t* chunk = &f[pos + 4];  // type, then data
    if (crc32(0, chunk, len + 4) != Be32(chunk + 4 + len)) return "PNG chunk CRC mismatch";
    const std::string name(reinterpret_cast<const char*>(chunk), 4);
    const std::uint8_t* data = chunk + 4;
    if (name == "IHDR" && len == 13) {
      img->width = static_cast<int>(Be32(data));
      img->height = static_cast<int>(Be32(data + 4));
      depth = data[8], type = data[9], interlace = data[12];
    } else if (name == "IDAT") {
      idat.insert(idat.end(), data, data + len);
    } else if (name == "IEND") {
      ended = true;
    }
    pos += 12 + len;
  }
  if (depth != 8 || (type != 2 && type != 6) || interlace != 0) return "unsupported PNG format";
  const int channels = type == 6 ? 4 : 3;
  const std::size_t stride = static_cast<std::size_t>(img->width) * channels;
  std::vector<std::uint8_t> raw((stride + 1) * img->height);
  uLongf raw_len = raw.size();
  if (uncompress(raw.data(), &raw_len, idat.data(), idat.size()) != Z_OK || raw_len != raw.size()) {
    return "PNG image data does not inflate to " + std::to_string(raw.size()) + " bytes";
  }
  std::vector<std::uint8_t> prev(stride, 0), cur(stride);
  img->rgb.resize(static_cast<std::size_t>(img->width) * img->height * 3);
  for (int y = 0; y < img->height; ++y) {
    const std::uint8_t* row = &raw[y * (stride + 1)];
    const int filter = row[0];
    if (filter > 4) return "bad PNG filter type " + std::to_string(filter);
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= static_cast<std::size_t>(channels) ? cur[i - channels] : 0, b = prev[i],
                c = i >= static_cast<std::size_t>(channels) ? prev[i - channels] : 0;
      const int pred = filter == 0 ? 0 : filter == 1 ? a : filter == 2 ? b : filter == 3 ? (a + b) / 2 : Paeth(a, b, c);
      cur[i] = static_cast<std::uint8_t>(row[1 + i] + pred);
    }
    for (int x = 0; x < img->width; ++x) {
      for (int k = 0; k < 3; ++k) img->rgb[3 * (static_cast<std::size_t>(y) * img->width + x) + k] = cur[x * channels + k];
    }
    std::swap(prev, cur);
  }
  return "";
}

// ---- what the screenshot shows ---------------------------------------------------------------

// Colour families, tolerant of anti-aliasing (blends with the white page) and of the 50 %
// opacity histogram bars. Text is black, grey or the verdict's #b00 / #070, whose blends with
// white keep g == b or r == b, so none of them is blue or orange.
bool Blue(const std::uint8_t* p) { return p[2] > p[0] + 40 && p[2] > p[1] + 15; }           // #1f77b4
bool Orange(const std::uint8_t* p) { return p[0] > 200 && p[1] > p[2] + 60 && p[0] > p[1] + 40; }  // #ff7f0e
bool Red(const std::uint8_t* p) { return p[0] > 180 && p[0] > p[1] + 60 && std::abs(p[1] - p[2]) < 25; }  // #d62728
bool VerdictRed(const std::uint8_t* p) { return p[0] > 150 && p[1] < 60 && p[2] < 60; }  // #b00
bool Dark(const std::uint8_t* p) { return p[0] < 80 && p[1] < 80 && p[2] < 80; }
bool Ink(const std::uint8_t* p) { return p[0] < 245 || p[1] < 245 || p[2] < 245; }

// Runs of indices whose count is at least `min_count`, merged across gaps up to `gap`; returns
// [begin, end) pairs of runs at least `min_len` long.
std::vector<std::pair<int, int>> Bands(const std::vector<int>& count, int min_count, int gap, int min_len) {
  std::vector<std::pair<int, int>> bands;
  int begin = -1, last = -1;
  for (int i = 0; i <= static_cast<int>(count.size()); ++i) {
    const bool on = i < static_cast<int>(count.size()) && count[i] >= min_count;
    if (on && begin >= 0 && i - last > gap) {
      if (last + 1 - begin >= min_len) bands.push_back({begin, last + 1});
      begin = -1;
    }
    if (on) {
      if (begin < 0) begin = i;
      last = i;
    }
  }
  if (begin >= 0 && last + 1 - begin >= min_len) bands.push_back({begin, last + 1});
  return bands;
}

struct Findings {
  double ink_fraction = 0;     // non-background pixels over the whole screenshot
  long dark_top = 0;           // dark (text) pixels in the top rows
  long verdict_top = 0;        // #b00 pixels in the top rows ("rejected" and its reason)
  long blue = 0, orange = 0;   // plot-colour pixels below the top rows
  int fit_rows = 0;            // horizontal bands of blue (one per EVT fit)
  int plots_per_row = 0;       // the fewest blue column bands within a fit band
  int rows_with_density = 0;   // fit bands with the orange GEV density
  int rows_with_bound = 0;     // fit bands with the red dashed bound line
};

Findings Inspect(const Image& img) {
  Findings f;
  long ink = 0;
  std::vector<int> blue_per_row(img.height, 0);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = img.At(x, y);
      ink += Ink(p);
      if (y < kTopRows) {
        f.dark_top += Dark(p);
        f.verdict_top += VerdictRed(p);
      } else {
        blue_per_row[y] += Blue(p);
        f.blue += Blue(p);
        f.orange += Orange(p);
      }
    }
  }
  f.ink_fraction = static_cast<double>(ink) / (static_cast<double>(img.width) * img.height);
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
            << ", verdict red at the top " << f.verdict_top
            << ", blue " << f.blue << ", orange " << f.orange << ", fit rows " << f.fit_rows
            << ", plots per row " << f.plots_per_row << ", rows with density " << f.rows_with_density
            << ", rows with bound " << f.rows_with_bound;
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

  // Debian's chromium from PATH, or SAFED_CHROMIUM; empty when there is none.
  static std::string Chromium() {
    if (const char* env = std::getenv("SAFED_CHROMIUM")) return fs::exists(env) ? env : "";
    std::stringstream path(std::getenv("PATH") ? std::getenv("PATH") : "");
    for (std::string d; std::getline(path, d, ':');) {
      if (!d.empty() && fs::exists(fs::path(d) / "chromium")) return (fs::path(d) / "chromium").string();
    }
    return "";
  }

  // Writes `html`, screenshots it, decodes the PNG into *img (fatal failures on any error).
  void Screenshot(const std::string& name, const std::string& html, Image* img) {
    const std::string chromium = Chromium();
    ASSERT_FALSE(chromium.empty())
        << "chromium not found (PATH, or SAFED_CHROMIUM): this test renders the certification "
           "report in headless Chromium; install Debian's chromium with scripts/setup";
    const fs::path page = dir_ / (name + ".html"), png = dir_ / (name + ".png"), log = dir_ / (name + ".log");
    std::ofstream(page) << html;
    // Its own profile per run (tests run in parallel); every host name resolves to nothing, so
    // the page can only show what the file holds.
    const std::string cmd =
        "timeout 120 '" + chromium + "' --headless --no-sandbox --disable-gpu --hide-scrollbars "
        "--no-first-run --disable-background-networking --disable-dev-shm-usage "
        "--force-device-scale-factor=1 --host-resolver-rules='MAP * ~NOTFOUND' "
        "--user-data-dir='" + (dir_ / (name + ".profile")).string() + "' --window-size=" +
        std::to_string(kWidth) + "," + std::to_string(kHeight) + " --screenshot='" + png.string() +
        "' 'file://" + page.string() + "' >'" + log.string() + "' 2>&1";
    const int rc = std::system(cmd.c_str());
    std::ifstream log_in(log);
    const std::string output((std::istreambuf_iterator<char>(log_in)), std::istreambuf_iterator<char>());
    ASSERT_EQ(rc, 0) << "chromium failed: " << cmd << "\n" << output.substr(output.size() > 4000 ? output.size() - 4000 : 0);
    ASSERT_TRUE(fs::exists(png)) << "chromium wrote no screenshot: " << cmd << "\n" << output;
    const std::string error = DecodePng(png.string(), img);
    ASSERT_EQ(error, "");
    ASSERT_EQ(img->width, kWidth);
    ASSERT_EQ(img->height, kHeight);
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
  ASSERT_NO_FATAL_FAILURE(Screenshot("report", RenderCertificationReport(Results(), Provenance()), &img));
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
  ASSERT_NO_FATAL_FAILURE(Screenshot("no_plots", RenderCertificationReport(results, Provenance()), &img));
  ExpectChecks(Inspect(img), true, true, false, false);
}

}  // namespace
}  // namespace safed::reports
