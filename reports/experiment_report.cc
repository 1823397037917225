#include "reports/experiment_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "reports/svg.h"

namespace safed::reports {
namespace {

using nlohmann::json;

std::string G(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// A number, "&ndash;" for null or absent, the text for strings.
std::string T(const json& j) {
  if (j.is_number_integer()) return std::to_string(j.get<long long>());
  if (j.is_number()) return G(j.get<double>());
  if (j.is_string()) return HtmlEscape(j.get<std::string>());
  if (j.is_boolean()) return j.get<bool>() ? "yes" : "no";
  return "&ndash;";
}

const json& At(const json& j, const char* key) {
  static const json kNull = nullptr;
  return j.is_object() && j.contains(key) ? j[key] : kNull;
}

// "mean &plusmn; std (worst)".
std::string Stat(const json& s) {
  if (s.is_string()) return HtmlEscape(s.get<std::string>());
  if (!At(s, "mean").is_number()) {
    return At(s, "count").is_number() && At(s, "count").get<int>() > 0 ? "diverged (non-finite)"
                                                                       : "&ndash;";
  }
  return T(s["mean"]) + " &plusmn; " + T(s["std"]) + " (" + T(s["worst"]) + ")";
}

double D(const json& j, double fallback = std::nan("")) {
  return j.is_number() ? j.get<double>() : fallback;
}

// The obstacle map in position coordinates a (horizontal) and b (vertical).
class Map {
 public:
  Map(const json& ws, int a, int b, int max_px) : ws_(ws), a_(a), b_(b) {
    lo_a_ = D(ws["lower"][a]), hi_a_ = D(ws["upper"][a]), lo_b_ = D(ws["lower"][b]),
    hi_b_ = D(ws["upper"][b]);
    scale_ = max_px / std::max(hi_a_ - lo_a_, hi_b_ - lo_b_);
    width_ = (hi_a_ - lo_a_) * scale_ + kLeft + kPad;
    height_ = (hi_b_ - lo_b_) * scale_ + kTop + kBottom;
  }
  double X(double v) const { return kLeft + (v - lo_a_) * scale_; }
  double Y(double v) const { return kTop + (hi_b_ - v) * scale_; }
  double R(double r) const { return r * scale_; }

  // `id`: unique within the page (names the clip path that keeps paths inside the frame).
  std::string Render(const std::string& id, const std::string& title, const json& planner,
                     bool draw_tree) const {
    std::string s = "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"map\" width=\"" +
                    Px(width_) + "\" height=\"" + Px(height_) +
                    "\" font-family=\"sans-serif\" font-size=\"10\">";
    s += "<text x=\"" + Px(width_ / 2) + "\" y=\"14\" text-anchor=\"middle\" font-size=\"12\">" +
         HtmlEscape(title) + "</text>";
    s += "<rect x=\"" + Px(X(lo_a_)) + "\" y=\"" + Px(Y(hi_b_)) + "\" width=\"" +
         Px(R(hi_a_ - lo_a_)) + "\" height=\"" + Px(R(hi_b_ - lo_b_)) +
         "\" fill=\"#fff\" stroke=\"#444\"/>";
    const std::string names_a = T(ws_["position_names"][a_]),
                      names_b = T(ws_["position_names"][b_]);
    for (int t = 0; t <= 4; ++t) {
      const double va = lo_a_ + (hi_a_ - lo_a_) * t / 4, vb = lo_b_ + (hi_b_ - lo_b_) * t / 4;
      s += "<text x=\"" + Px(X(va)) + "\" y=\"" + Px(Y(lo_b_) + 12) + "\" text-anchor=\"middle\">" +
           G(va) + "</text>";
      s += "<text x=\"" + Px(X(lo_a_) - 4) + "\" y=\"" + Px(Y(vb) + 3) + "\" text-anchor=\"end\">" +
           G(vb) + "</text>";
    }
    s += "<text x=\"" + Px(X((lo_a_ + hi_a_) / 2)) + "\" y=\"" + Px(height_ - 4) +
         "\" text-anchor=\"middle\">" + names_a + "</text>";
    s += "<text x=\"10\" y=\"" + Px(Y((lo_b_ + hi_b_) / 2)) + "\" transform=\"rotate(-90 10 " +
         Px(Y((lo_b_ + hi_b_) / 2)) + ")\" text-anchor=\"middle\">" + names_b + "</text>";
    s += "<clipPath id=\"" + id + "\"><rect x=\"" + Px(X(lo_a_)) + "\" y=\"" + Px(Y(hi_b_)) +
         "\" width=\"" + Px(R(hi_a_ - lo_a_)) + "\" height=\"" + Px(R(hi_b_ - lo_b_)) +
         "\"/></clipPath><g clip-path=\"url(#" + id + ")\">";
    for (const json& r : ws_["regions"]) {  // drawn, not obstacles: the jackal's rough patch
      const double x0 = D(r["lower"][a_]), x1 = D(r["upper"][a_]), y0 = D(r["lower"][b_]),
                   y1 = D(r["upper"][b_]);
      s +=
          "<rect x=\"" + Px(X(x0)) + "\" y=\"" + Px(Y(y1)) + "\" width=\"" + Px(R(x1 - x0)) +
          "\" height=\"" + Px(R(y1 - y0)) +
          "\" fill=\"#d62728\" fill-opacity=\"0.12\" stroke=\"#d62728\" stroke-dasharray=\"4 3\"/>";
      s += "<text x=\"" + Px(X(x0) + 3) + "\" y=\"" + Px(Y(y1) + 11) + "\" fill=\"#d62728\">" +
           T(r["name"]) + "</text>";
    }
    for (const json& o : ws_["obstacles"]) s += Obstacle(o);
    if (draw_tree && planner["tree"].is_object()) {
      std::string d;
      const int dim = static_cast<int>(ws_["position_indices"].size());
      for (const json& seg : planner["tree"]["segments"]) {
        d += "M" + Px(X(D(seg[a_]))) + " " + Px(Y(D(seg[b_]))) + "L" + Px(X(D(seg[dim + a_]))) +
             " " + Px(Y(D(seg[dim + b_])));
      }
      s += "<path d=\"" + d + "\" fill=\"none\" stroke=\"#999\" stroke-width=\"0.5\"/>";
    }
    s += "<g fill=\"#1f77b4\" fill-opacity=\"0.12\">";
    for (const json& p : planner["plans"]) {  // tubes first, then the plans, then the executions
      if (!p["tube_radius"].is_array()) continue;
      for (std::size_t k = 0; k < p["positions"].size(); ++k) {
        const json& q = p["positions"][k];
        s += "<circle cx=\"" + Px(X(D(q[a_]))) + "\" cy=\"" + Px(Y(D(q[b_]))) + "\" r=\"" +
             Px(std::max(0.5, R(D(p["tube_radius"][k], 0.0)))) + "\"/>";
      }
    }
    s += "</g>";
    for (const json& p : planner["plans"]) s += Polyline(p["positions"], "#1f77b4", 1.5);
    for (const json& p : planner["plans"]) {  // on top: they hide the plan where they track it
      for (const json& e : p["executions"]) s += Polyline(e["positions"], "#ff7f0e", 0.8);
    }
    for (const json& p : planner["plans"]) {
      if (!p["positions"].empty()) {
        const json& q = p["positions"][0];
        s += "<circle cx=\"" + Px(X(D(q[a_]))) + "\" cy=\"" + Px(Y(D(q[b_]))) +
             "\" r=\"3\" fill=\"#000\"/>";
      }
      s += Goal(p["goal"]);
    }
    return s + "</g></svg>";
  }

 private:
  static constexpr double kLeft = 44, kPad = 10, kTop = 22, kBottom = 30;

  std::string Polyline(const json& pts, const char* color, double width) const {
    std::string s;
    for (const json& q : pts) {
      if (q[a_].is_number() && q[b_].is_number())
        s += Px(X(D(q[a_]))) + "," + Px(Y(D(q[b_]))) + " ";
    }
    char w[16];
    std::snprintf(w, sizeof w, "%.1f", width);
    return "<polyline points=\"" + s + "\" fill=\"none\" stroke=\"" + color + "\" stroke-width=\"" +
           w + "\"/>";
  }

  std::string Goal(const json& g) const {
    if (!g.is_object()) return "";
    int ja = -1, jb = -1;
    const json& pos = ws_["position_indices"];
    for (std::size_t j = 0; j < g["indices"].size(); ++j) {
      if (g["indices"][j] == pos[a_]) ja = static_cast<int>(j);
      if (g["indices"][j] == pos[b_]) jb = static_cast<int>(j);
    }
    if (ja < 0 || jb < 0) return "";
    return "<circle cx=\"" + Px(X(D(g["center"][ja]))) + "\" cy=\"" + Px(Y(D(g["center"][jb]))) +
           "\" r=\"" + Px(std::max(2.0, R(D(g["mu"], 0.0)))) +
           "\" fill=\"none\" stroke=\"#2ca02c\" stroke-width=\"1.5\"/>";
  }

  std::string Obstacle(const json& o) const {
    const std::string fill = "\" fill=\"#8c6d46\"/>";  // obstacles: brown
    const std::string kind = o["kind"];
    if (kind == "box") {
      const double x0 = D(o["lower"][a_]), x1 = D(o["upper"][a_]), y0 = D(o["lower"][b_]),
                   y1 = D(o["upper"][b_]);
      return "<rect x=\"" + Px(X(x0)) + "\" y=\"" + Px(Y(y1)) + "\" width=\"" + Px(R(x1 - x0)) +
             "\" height=\"" + Px(R(y1 - y0)) + fill;
    }
    if (kind == "sphere") {
      return "<circle cx=\"" + Px(X(D(o["center"][a_]))) + "\" cy=\"" + Px(Y(D(o["center"][b_]))) +
             "\" r=\"" + Px(R(D(o["radius_m"]))) + fill;
    }
    // A vertical cylinder: its axis is the third position coordinate.
    const double r = D(o["radius_m"]);
    if (a_ < 2 && b_ < 2) {
      return "<circle cx=\"" + Px(X(D(o["center"][a_]))) + "\" cy=\"" + Px(Y(D(o["center"][b_]))) +
             "\" r=\"" + Px(R(r)) + fill;
    }
    const int horizontal = a_ < 2 ? a_ : b_;
    const double c = D(o["center"][horizontal]);
    const double z0 = std::max(D(o["axis_range"][0], -INFINITY), b_ == 2 ? lo_b_ : lo_a_);
    const double z1 = std::min(D(o["axis_range"][1], INFINITY), b_ == 2 ? hi_b_ : hi_a_);
    if (b_ == 2) {
      return "<rect x=\"" + Px(X(c - r)) + "\" y=\"" + Px(Y(z1)) + "\" width=\"" + Px(R(2 * r)) +
             "\" height=\"" + Px(R(z1 - z0)) + fill;
    }
    return "<rect x=\"" + Px(X(z0)) + "\" y=\"" + Px(Y(c + r)) + "\" width=\"" + Px(R(z1 - z0)) +
           "\" height=\"" + Px(R(2 * r)) + fill;
  }

  const json& ws_;
  int a_, b_;
  double lo_a_, hi_a_, lo_b_, hi_b_, scale_, width_, height_;
};

std::vector<double> Numbers(const json& j) {
  std::vector<double> v;
  if (j.is_array()) {
    for (const json& e : j) v.push_back(D(e));
  }
  return v;
}

// Tracking error over time, and sqrt(E) >= d(x, x*) against eta (when a tube was certified),
// for the first `count` executions of the planner.
std::string TimePlots(const json& planner, int count) {
  PlotSpec tracking{"tracking error ||x - x*||", "t (s)", "||x - x*||", 420, 260, {}, {}};
  PlotSpec tube{"sqrt(E) >= d(x, x*) (blue) and eta(t) (red)",
                "t (s)",
                "Riemannian distance",
                420,
                260,
                {},
                {}};
  int shown = 0;
  for (const json& p : planner["plans"]) {
    for (const json& e : p["executions"]) {
      if (shown >= count) break;
      ++shown;
      const std::vector<double> t = Numbers(e["t_s"]);
      tracking.series.push_back({t, Numbers(e["tracking_error"]), "#1f77b4", true, false, "run"});
      if (e.contains("distance")) {
        tube.series.push_back({t, Numbers(e["distance"]), "#1f77b4", true, false, "sqrt(E)"});
        tube.series.push_back({t, Numbers(e["eta"]), "#d62728", true, false, "eta"});
      }
    }
  }
  if (shown == 0) return "<p>No executions.</p>";
  std::string s = "<div class=\"row\">" + RenderPlot(tracking);
  if (!tube.series.empty()) s += RenderPlot(tube);
  return s + "</div><p class=\"note\">" + std::to_string(shown) + " executions shown.</p>";
}

std::string ResultsTable(const json& r) {
  std::string h =
      "<table id=\"results\"><tr><th>planner</th><th>plans found / "
      "requested</th><th>executions</th>"
      "<th>tube violations</th><th>collisions</th><th>domain exits</th><th>goals reached: within "
      "mu + tube radius (within mu)</th>"
      "<th>tracking error</th><th>goal error</th><th>plan time (s), median</th><th>plan checks "
      "passed</th></tr>";
  for (const char* name : {"safed", "unsafe", "naive"}) {
    const json& p = At(r["planners"], name);
    if (!p.is_object()) continue;
    h += "<tr><td>" + std::string(name) + "</td><td>" + T(p["plans_found"]) + " / " +
         T(p["plans_requested"]) + "</td><td>" + T(p["executions"]) + "</td><td>" +
         T(p["tube_violations"]) + "</td><td>" + T(p["collisions"]) + "</td><td>" +
         T(p["domain_exits"]) + "</td><td>" + T(p["goals_reached"]) + " (" +
         T(p["goals_within_mu"]) + ")</td><td>" + Stat(p["tracking_error"]) + "</td><td>" +
         Stat(p["goal_error"]) + "</td><td>" + T(At(p["plan_time_s"], "median")) + "</td><td>" +
         T(At(p["plan_check"], "passed")) + " / " + T(At(p["plan_check"], "checked")) +
         "</td></tr>";
    if (At(p, "reason").is_string() && !p["reason"].get<std::string>().empty()) {
      h += "<tr><td></td><td colspan=\"10\" class=\"note\">" + T(p["reason"]) + "</td></tr>";
    }
  }
  return h + "</table>";
}

std::string PaperTable(const json& paper) {
  if (!paper.is_object()) return "<p>The paper has no table for this system.</p>";
  std::string h = "<table id=\"paper\"><tr><th>planner (paper, " + T(paper["plans"]) + " plans x " +
                  T(paper["runs"]) + ")</th><th>tracking error</th><th>goal error</th></tr>";
  for (const char* name : {"safed", "unsafe", "naive"}) {
    const json& p = At(paper, name);
    if (!p.is_object()) continue;
    if (p.contains("note")) {
      h += "<tr><td>" + std::string(name) + "</td><td colspan=\"2\">" + T(p["note"]) + "</td></tr>";
    } else {
      h += "<tr><td>" + std::string(name) + "</td><td>" + Stat(p["tracking_error"]) + "</td><td>" +
           Stat(p["goal_error"]) + "</td></tr>";
    }
  }
  return h + "</table><p class=\"note\">" + T(paper["source"]) + "</p>";
}

// The page head, the title and the status line with the certification verdict and its reasons.
std::string StatusSection(const json& r) {
  const bool certified = At(r, "certified").is_boolean() && r["certified"].get<bool>();
  const std::string status = At(r, "status").is_string() ? r["status"].get<std::string>() : "";
  std::string h =
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>safed experiment report</title>"
      "<style>body{font-family:sans-serif;margin:2em;max-width:1300px}td,th{border:1px solid #999;"
      "padding:3px "
      "6px;font-size:13px}table{border-collapse:collapse;margin-right:16px}.bad{color:#b00}"
      ".good{color:#070}.note{color:#555;font-size:12px}.row{display:flex;flex-wrap:wrap;align-"
      "items:flex-start;gap:8px}"
      "</style></head><body>";
  h += "<h1>Experiment report: " + T(r["system"]) + "</h1>";
  h += std::string("<p id=\"status\">Status: <b class=\"") +
       (status == "invariants_hold" ? "good" : "bad") + "\">" + HtmlEscape(status) + "</b>" +
       (At(r, "reason").is_string() && !r["reason"].get<std::string>().empty()
            ? " (" + T(r["reason"]) + ")"
            : "") +
       ". Certification: <b class=\"" + (certified ? "good\">certified" : "bad\">refused") + "</b>";
  const json& cert = At(r["certification"], "certificate");
  if (cert.is_object())
    h += ", certificate " + T(cert["id"]) + " (sha256 " + T(cert["sha256"]) + ")";
  h += ".</p>";
  const json& reasons = At(r["certification"], "reasons");
  if (reasons.is_array() && !reasons.empty()) {
    h += "<ul>";
    for (const json& reason : reasons) h += "<li class=\"bad\">" + T(reason) + "</li>";
    h += "</ul>";
  }
  return h;
}

// The results and paper tables with their note, and the list of invariants.
std::string ResultsSection(const json& r) {
  std::string h = "<h2>Results</h2><div class=\"row\">" + ResultsTable(r) +
                  PaperTable(At(r, "paper")) + "</div>";
  h += "<p class=\"note\">Tracking error: per execution the time average of ||x - "
       "x*||<sub>2</sub>, then mean &plusmn; "
       "std (worst) over executions; goal error ||x(T) - x<sub>goal</sub>||. Tube violations, "
       "collisions and domain "
       "exits count executions (&ndash;: no certified tube to check against).</p>";
  h += "<h2>Invariants of the SAFED guarantee</h2><ul id=\"invariants\">";
  const json& inv = At(r, "invariants");
  if (inv.is_object()) {
    const bool vacuous =
        At(inv, "safed_executions").is_number() && inv["safed_executions"].get<int>() == 0;
    for (auto it = inv.begin(); it != inv.end(); ++it) {
      if (!it.value().is_boolean() || it.key() == "vacuous") continue;
      const bool ok = it.value().get<bool>();
      h += std::string("<li class=\"") +
           (vacuous ? "note"
            : ok    ? "good"
                    : "bad") +
           "\">" + HtmlEscape(it.key()) + ": " +
           (!ok       ? "violated"
            : vacuous ? "holds vacuously (no SAFED execution)"
                      : "holds") +
           "</li>";
    }
    h += "<li class=\"note\">" + T(At(inv, "note")) + " (" + T(At(inv, "safed_executions")) +
         " SAFED executions)</li>";
  }
  h += "</ul>";
  return h;
}

// One section per planner in the figures: its maps, tree note and time plots.
std::string PlannerSections(const json& r, const json& f) {
  std::string h;
  const json& ws = At(f, "workspace");
  const int dim = ws.is_object() ? static_cast<int>(ws["position_indices"].size()) : 0;
  const int time_series =
      At(f, "figure_time_series").is_number() ? f["figure_time_series"].get<int>() : 6;
  for (const char* name : {"safed", "unsafe", "naive"}) {
    const json& p = At(At(f, "planners"), name);
    if (!p.is_object()) continue;
    h += "<h2>Planner: " + std::string(name) + "</h2>";
    if (p["plans"].empty()) {
      h += "<p>No plans" +
           (At(At(r["planners"], name), "reason").is_string()
                ? ": " + T(r["planners"][name]["reason"])
                : std::string()) +
           "</p>";
      continue;
    }
    if (dim >= 2) {
      h += "<div class=\"row\">" +
           Map(ws, 0, 1, 480)
               .Render(std::string("map-") + name + "-xy",
                       std::string(name) + ": plans (blue), tubes, executions (orange)", p, true);
      if (dim >= 3)
        h += Map(ws, 0, 2, 480)
                 .Render(std::string("map-") + name + "-xz", std::string(name) + ": x-z projection",
                         p, false);
      h += "</div>";
      if (p["tree"].is_object()) {
        h += "<p class=\"note\">Grey: the tree of plan " + T(p["tree"]["plan_index"]) + " (" +
             T(p["tree"]["nodes"]) + " nodes, at most the figure's edge budget drawn).</p>";
      }
    }
    h += TimePlots(p, time_series);
  }
  return h;
}

// The certification link, the constants table and the Lipschitz baseline.
std::string CertificationSection(const json& r) {
  std::string h = "<h2>Certification</h2><p>Full report with the EVT fit diagnostics: <a href=\"" +
                  T(At(r["certification"], "report")) + "\">" +
                  T(At(r["certification"], "report")) +
                  "</a> (beside this file). "
                  "Joint confidence " +
                  T(At(r["certification"], "joint_confidence")) + ".</p>";
  h += "<table "
       "id=\"constants\"><tr><th>constant</th><th>value</th><th>certified</th><th>method</"
       "th><th>confidence</th><th>reason</th></tr>";
  const json& constants = At(r, "constants");
  if (constants.is_object()) {
    for (auto it = constants.begin(); it != constants.end(); ++it) {
      const json& c = it.value();
      h += "<tr><td>" + HtmlEscape(it.key()) + "</td><td>" + T(At(c, "value")) + "</td><td>" +
           T(At(c, "certified")) + "</td><td>" + T(At(c, "method")) + "</td><td>" +
           T(At(c, "confidence")) + "</td><td>" + T(At(c, "reason")) + "</td></tr>";
    }
  }
  h += "</table>";
  const json& lb = At(r, "lipschitz_baseline");
  h +=
      "<p>Lipschitz baseline (EVT on pairwise slopes of the model error): xi = " + T(At(lb, "xi")) +
      ", " +
      (At(lb, "finite").is_boolean() && lb["finite"].get<bool>()
           ? "finite constant " + T(lb["bound"])
           : "no finite constant (" + T(At(lb, "reason")) + ")") +
      ".</p>";
  return h;
}

// The seeds and provenance list items (the caller closes the list).
std::string SeedsAndProvenance(const json& r) {
  std::string h;
  const json& seeds = At(r, "seeds");
  if (seeds.is_object()) {
    h += "<li>experiment seed " + T(seeds["experiment"]) + ", validation " +
         T(seeds["validation"]) + ", certify " + T(seeds["certify"]) + "</li><li class=\"note\">" +
         T(At(seeds, "derivation")) + "</li>";
  }
  const json& prov = At(r, "provenance");
  if (prov.is_object()) {
    h += "<li>model " + T(prov["model_dir"]) + " (model.json sha256 " + T(prov["model_sha256"]) +
         ")</li><li>scenario " + T(prov["scenario"]["name"]) + " (sha256 " +
         T(prov["scenario"]["sha256"]) + "), true system " + T(prov["true_system"]) + ", " +
         T(prov["tool_version"]) + "</li>";
  }
  return h;
}

}  // namespace

std::string RenderExperimentReport(const json& r, const json& f) {
  std::string h = StatusSection(r);

  h += ResultsSection(r);

  h += PlannerSections(r, f);

  h += CertificationSection(r);
  h += "<h2>Seeds and provenance</h2><ul>";
  h += SeedsAndProvenance(r);
  return h + "</ul></body></html>\n";
}

}  // namespace safed::reports
