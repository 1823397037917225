// The certification report's HTML structure, without a browser: self-contained (no external
// resource), one section per part, three plots per EVT fit, escaped text.
#include <gtest/gtest.h>

#include <regex>

#include "reports/certification_report.h"
#include "reports/svg.h"

namespace safed::reports {
namespace {

nlohmann::json Results() {
  nlohmann::json diag = {
      {"maxima_sorted", {0.1, 0.2, 0.3, 0.4}}, {"plotting_positions", {0.2, 0.4, 0.6, 0.8}},
      {"model_cdf", {0.21, 0.39, 0.62, 0.79}}, {"model_quantiles", {0.11, 0.19, 0.31, 0.41}},
      {"density_grid", {0.0, 0.25, 0.5}},      {"density", {0.5, 2.0, 0.1}}};
  nlohmann::json evt = {{"value", 0.45},
                        {"sense", "upper"},
                        {"certified", true},
                        {"reason", ""},
                        {"confidence", 0.99},
                        {"method", "order_statistic"},
                        {"sampler", "uniform"},
                        {"sample_extreme", 0.4},
                        {"plan", {{"num_samples", 400}, {"num_batches", 4}, {"batch_size", 100}}},
                        {"gev", {{"mu", 0.2}, {"sigma", 0.1}, {"xi", -0.3}}},
                        {"ks_pvalue", 0.5},
                        {"gof_pvalue", 0.4},
                        {"diagnostics", diag}};
  nlohmann::json lower = evt;
  lower["sense"] = "lower";
  lower["value"] = -0.45;
  nlohmann::json exact = {{"value", -1.0},        {"sense", "upper"},      {"certified", true},
                          {"reason", ""},         {"confidence", 1.0},     {"method", "exact"},
                          {"sampler", "one LMI"}, {"sample_extreme", -1.0}};
  nlohmann::json bad = exact;
  bad["certified"] = false;
  bad["value"] = nullptr;
  bad["reason"] = "no finite bound <script>";
  return {{"status", "rejected"},
          {"reasons", {"delta_u: no finite bound"}},
          {"joint_confidence", 0.97},
          {"orthogonality_residual", 0.0},
          {"validation_rows", 10},
          {"validation_rows_in_domain", 9},
          {"lipschitz_baseline",
           {{"xi", 0.6}, {"finite", false}, {"bound", nullptr}, {"reason", "xi >= 0"}}},
          {"constants",
           {{"phi", evt},
            {"C1bar", exact},
            {"delta_u", bad},
            {"L_Thetaw", evt},
            {"lambda_min_M", lower}}}};
}

int Count(const std::string& html, const std::string& what) {
  int n = 0;
  for (std::size_t pos = html.find(what); pos != std::string::npos; pos = html.find(what, pos + 1))
    ++n;
  return n;
}

TEST(Report, StructureAndSelfContainment) {
  const std::string html =
      RenderCertificationReport(Results(), {{"system", "jackal"}, {"seed", "7"}});
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("id=\"verdict\""), std::string::npos);
  EXPECT_NE(html.find("class=\"bad\">rejected"), std::string::npos);
  EXPECT_NE(html.find("id=\"constants\""), std::string::npos);
  EXPECT_NE(html.find("Lipschitz baseline"), std::string::npos);
  EXPECT_NE(html.find("Provenance"), std::string::npos);
  // Three plots for each of the three EVT fits (phi, L_Thetaw, lambda_min_M).
  EXPECT_EQ(Count(html, "<svg "), 9);
  EXPECT_NE(html.find("(fitted to -x)"), std::string::npos);
  // Nothing is fetched: no src=, no href=, no http(s) URL except the SVG namespace.
  EXPECT_EQ(html.find("src="), std::string::npos);
  EXPECT_EQ(html.find("href="), std::string::npos);
  const std::string without_ns =
      std::regex_replace(html, std::regex("xmlns=\"http://www.w3.org/2000/svg\""), "");
  EXPECT_EQ(without_ns.find("http"), std::string::npos);
  // Text from the results is escaped.
  EXPECT_EQ(html.find("<script>"), std::string::npos);
  EXPECT_NE(html.find("&lt;script&gt;"), std::string::npos);
}

// Each EVT fit: a probability plot, a quantile plot, and a histogram with the GEV density
// (#ff7f0e polyline) and the bound (#d62728 dashed line); provenance lists every entry.
TEST(Report, FitPlotsAndProvenance) {
  const nlohmann::json provenance = {{"system", "jackal"},
                                     {"model_sha256", "d1g357"},
                                     {"validation", {{"sha256", "v4l1d"}}},
                                     {"seed", "7"},
                                     {"tool_version", "safed 0.1.0"}};
  const std::string html = RenderCertificationReport(Results(), provenance);
  EXPECT_EQ(Count(html, ">probability plot<"), 3);
  EXPECT_EQ(Count(html, ">quantile plot<"), 3);
  EXPECT_EQ(Count(html, ">maxima and fitted density<"), 3);
  EXPECT_EQ(Count(html, "stroke=\"#ff7f0e\""), 3);
  EXPECT_EQ(Count(html, "stroke=\"#d62728\" stroke-dasharray"), 3);
  for (const char* item : {"model_sha256: d1g357", "validation sha256: v4l1d", "seed: 7",
                           "tool_version: safed 0.1.0", "validation rows: 10 (9 inside D)"}) {
    EXPECT_NE(html.find(item), std::string::npos) << item;
  }
}

TEST(Report, PlotHandlesDegenerateRanges) {
  PlotSpec spec{"t", "x", "y", 200, 150, {{{1, 1}, {2, 2}, "#000", false, false, ""}}, {}};
  const std::string svg = RenderPlot(spec);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
}

}  // namespace
}  // namespace safed::reports
