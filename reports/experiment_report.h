// The experiment report: a self-contained HTML page (no network: no fonts,
// scripts or external images) with inline SVG, rendered from an experiment's results.json and
// figures.json (src/experiment/experiment.h). Sections:
//   - status, certification verdict and its reasons, the certificate's id and digest;
//   - the results table (per planner: plans found, executions, tube violations, collisions,
//     domain exits, tracking and goal error mean +- std (worst), plan time, plan checks) beside
//     the paper's table (docs/systems.md), and the invariants of the SAFED guarantee;
//   - per planner the obstacle map in the position plane (x-y; x-z too for 3-D workspaces)
//     with the plans, their tubes (Euclidean radius eta / sqrt(lambda_min_M)), the executions,
//     the draw regions (the jackal's rough patch) and one tree per planner where figures.json
//     has one;
//   - per planner the tracking error ||x - x*|| over time and sqrt(E) >= d(x, x*) against the
//     tube bound eta(t) (when a certified tube exists);
//   - the certification: constants, Lipschitz baseline, and a link to the certification report
//     (a relative link to the file beside it; nothing is fetched).
// The figures are drawn as figures.json subsampled them (experiment options figure_points...),
// which keeps the page small.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace safed::reports {

std::string RenderExperimentReport(const nlohmann::json& results, const nlohmann::json& figures);

}  // namespace safed::reports
