#include "reports/certification_report.h"

#include <algorithm>
#include <cmath>

#include "reports/svg.h"

namespace safed::reports {
namespace {

std::string Text(const nlohmann::json& j) {
  if (j.is_string()) return HtmlEscape(j.get<std::string>());
  if (j.is_null()) return "&infin;";
  return HtmlEscape(j.dump());
}

std::vector<double> Vec(const nlohmann::json& j) {
  std::vector<double> v;
  for (const auto& e : j) v.push_back(e.is_number() ? e.get<double>() : std::nan(""));
  return v;
}

std::string FitPlots(const std::string& name, const nlohmann::json& c) {
  const nlohmann::json& d = c["diagnostics"];
  const std::vector<double> y = Vec(d["maxima_sorted"]), pp = Vec(d["plotting_positions"]),
                            cdf = Vec(d["model_cdf"]), q = Vec(d["model_quantiles"]);
  const bool lower = c["sense"] == "lower";
  std::string h =
      "<div class=\"fit\"><h3>" + HtmlEscape(name) + (lower ? " (fitted to -x)" : "") + "</h3>";
  PlotSpec prob{"probability plot", "empirical i/(m+1)", "model G(y_i)", 300, 240, {}, {}};
  prob.series.push_back({pp, cdf, "#1f77b4", false, false, "maxima"});
  prob.series.push_back({{0, 1}, {0, 1}, "#888", true, false, "y = x"});
  h += RenderPlot(prob);
  PlotSpec qq{"quantile plot", "model quantile", "empirical maximum", 300, 240, {}, {}};
  qq.series.push_back({q, y, "#1f77b4", false, false, "maxima"});
  const double lo = std::min(y.front(), q.front()), hi = std::max(y.back(), q.back());
  qq.series.push_back({{lo, hi}, {lo, hi}, "#888", true, false, "y = x"});
  h += RenderPlot(qq);
  // Histogram (density-normalised) with the fitted density and the bound.
  const int bins = std::max(5, static_cast<int>(std::sqrt(static_cast<double>(y.size()))));
  const double width = (y.back() - y.front()) / bins + 1e-300;
  std::vector<double> edges, heights(bins, 0.0);
  for (int b = 0; b <= bins; ++b) edges.push_back(y.front() + b * width);
  for (double v : y) heights[std::min(bins - 1, static_cast<int>((v - y.front()) / width))] += 1.0;
  for (double& v : heights) v /= y.size() * width;
  PlotSpec hist{"maxima and fitted density", "batch maximum", "density", 300, 240, {}, {}};
  hist.series.push_back({edges, heights, "#1f77b4", false, true, "histogram"});
  hist.series.push_back({Vec(d["density_grid"]), Vec(d["density"]), "#ff7f0e", true, false, "GEV"});
  if (c["value"].is_number()) {
    const double bound = c["value"].get<double>();
    hist.vertical_lines.push_back(lower ? -bound : bound);
  }
  h += RenderPlot(hist);
  return h + "</div>";
}

// The constants table: bound, confidence, method, sample plan, GEV fit, p-values and status.
std::string ConstantsTable(const nlohmann::json& r) {
  std::string h =
      "<h2>Constants</h2><table "
      "id=\"constants\"><tr><th>constant</th><th>bound</th><th>confidence</th>"
      "<th>method</th><th>plan (batches x size)</th><th>GEV mu, sigma, xi</th><th>KS p (plain)</th>"
      "<th>gating p</th><th>largest sample</th><th>status</th></tr>";
  for (const char* name : {"phi", "C1bar", "delta_u", "L_Thetaw", "lambda_min_M"}) {
    if (!r["constants"].contains(name)) continue;
    const nlohmann::json& c = r["constants"][name];
    const bool lower = c["sense"] == "lower";
    h += "<tr><td>" + std::string(name) + "</td><td>" + (lower ? "&ge; " : "&le; ") +
         Text(c["value"]) + "</td><td>" + Text(c["confidence"]) + "</td><td>" + Text(c["method"]) +
         "</td><td>";
    if (c.contains("plan")) {
      h += Text(c["plan"]["num_batches"]) + " x " + Text(c["plan"]["batch_size"]) + " (" +
           Text(c["sampler"]) + ")";
    } else {
      h += Text(c["sampler"]);
    }
    h += "</td><td>";
    if (c.contains("gev"))
      h += Text(c["gev"]["mu"]) + ", " + Text(c["gev"]["sigma"]) + ", " + Text(c["gev"]["xi"]);
    h += "</td><td>" + (c.contains("ks_pvalue") ? Text(c["ks_pvalue"]) : "") + "</td><td>" +
         (c.contains("gof_pvalue") ? Text(c["gof_pvalue"]) : "") +
         (c.value("gof_gated", true) ? "" : " (not gated)") + "</td><td>" +
         Text(c["sample_extreme"]) + "</td><td>" +
         (c["certified"].get<bool>() ? "certified"
                                     : "<span class=\"bad\">" + Text(c["reason"]) + "</span>") +
         "</td></tr>";
  }
  h += "</table>";
  return h;
}

// One list item per provenance entry (one per field of an object entry).
std::string ProvenanceItems(const nlohmann::json& p) {
  std::string h;
  for (auto it = p.begin(); it != p.end(); ++it) {
    if (it.value().is_object()) {
      for (auto f = it.value().begin(); f != it.value().end(); ++f) {
        h += "<li>" + HtmlEscape(it.key()) + " " + HtmlEscape(f.key()) + ": " + Text(f.value()) +
             "</li>";
      }
    } else {
      h += "<li>" + HtmlEscape(it.key()) + ": " + Text(it.value()) + "</li>";
    }
  }
  return h;
}

}  // namespace

std::string RenderCertificationReport(const nlohmann::json& r, const nlohmann::json& p) {
  const bool ok = r.value("status", "") == "certified";
  std::string h =
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>safed certification report</title>"
      "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}td,th{border:1px solid #999;"
      "padding:3px "
      "6px;font-size:13px}table{border-collapse:collapse}.bad{color:#b00}.good{color:#070}"
      ".fit svg{margin-right:8px}</style></head><body>";
  h += "<h1>Certification report: " + Text(p.value("system", "")) + "</h1>";
  h += std::string("<p id=\"verdict\">Verdict: <b class=\"") + (ok ? "good" : "bad") + "\">" +
       Text(r["status"]) + "</b>, joint confidence " + Text(r["joint_confidence"]) +
       " (product over independent sample sets; exact constants count 1)</p>";
  if (!r["reasons"].empty()) {
    h += "<ul>";
    for (const auto& reason : r["reasons"]) h += "<li class=\"bad\">" + Text(reason) + "</li>";
    h += "</ul>";
  }
  h += ConstantsTable(r);
  if (r.contains("delta_u_radius")) {
    h += "<p id=\"delta-u-radius\">delta_u bounds ||u_fb|| / ||x - x*|| on the pairs it was "
         "sampled on, "
         "|x - x*|_inf &le; " +
         Text(r["delta_u_radius"]) +
         " (state units), and only there: a planner "
         "keeps the tube's Euclidean radius eta / sqrt(lambda_min_M) within it.</p>";
  }
  h += "<h2>EVT fit diagnostics</h2>";
  for (auto it = r["constants"].begin(); it != r["constants"].end(); ++it) {
    if (it.value().contains("diagnostics")) h += FitPlots(it.key(), it.value());
  }
  const nlohmann::json& l = r["lipschitz_baseline"];
  h +=
      "<h2>Lipschitz baseline</h2><p>EVT on pairwise slopes of the model error over the validation "
      "data (the paper's comparison): fitted shape xi = " +
      Text(l["xi"]) + ", " +
      (l["finite"].get<bool>() ? "finite constant " + Text(l["bound"])
                               : "no finite constant (" + Text(l["reason"]) + ")") +
      ".</p>";
  h += "<h2>Provenance</h2><ul>";
  h += ProvenanceItems(p);
  h += "<li>orthogonality residual: " + Text(r["orthogonality_residual"]) +
       "</li><li>validation rows: " + Text(r["validation_rows"]) + " (" +
       Text(r["validation_rows_in_domain"]) + " inside D)</li></ul>";
  return h + "</body></html>\n";
}

}  // namespace safed::reports
