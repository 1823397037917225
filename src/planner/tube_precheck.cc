#include "planner/tube_precheck.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"
#include "common/file_io.h"
#include "controller/tube.h"
#include "controller/tube_shape.h"

namespace safed::planner {

namespace {

// A ball of radius r fits in [lo, hi] only if 2 r <= hi - lo: the first coordinate where it
// does not into *k.
bool TooWide(double r, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, Eigen::Index* k) {
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    if (2.0 * r > hi[i] - lo[i]) {
      *k = i;
      return true;
    }
  }
  return false;
}

std::string Diameter(double r, double width) {
  return "diameter " + FormatDouble(2.0 * r) + " > width " + FormatDouble(width);
}

// Why the feedback ball of eta (inflated) fits in no D_u and U, or empty.
std::string FeedbackBallTooWide(const PlannerContext& ctx, double eta) {
  const PlanProblem& p = ctx.problem;
  const double r_fb = ctx.inflate * FeedbackBallRadius(eta, *p.tube);
  const std::string fb =
      "whose feedback ball (radius (1 + tube_margin_fraction) delta_u eta / "
      "sqrt(lambda_min_M) = " +
      FormatDouble(r_fb) + ") does not fit in ";
  const Region& du = p.domain->u;
  Eigen::VectorXd ulo = p.input_lower, uhi = p.input_upper;
  if (du.is_box()) {
    ulo = ulo.cwiseMax(du.lower());
    uhi = uhi.cwiseMin(du.upper());
  }
  Eigen::Index k = 0;
  if (TooWide(r_fb, ulo, uhi, &k)) {
    return fb + (du.is_box() ? "D_u and U" : "U") + ": input " + std::to_string(k) + ", " +
           Diameter(r_fb, uhi[k] - ulo[k]);
  }
  if (!du.is_box() && r_fb > du.radius()) {
    return fb + "a ball of D_u (radius " + FormatDouble(du.radius()) + ")";
  }
  return "";
}

// Why the tube ball of eta (inflated) fits in no D_x or (safed) workspace bounds, or empty.
std::string TubeBallTooWide(const PlannerContext& ctx, double eta) {
  const PlanProblem& p = ctx.problem;
  const Workspace& w = p.scenario->workspace;
  const double r = ctx.inflate * StateRadius(eta, *p.tube);
  const std::string ball =
      "whose tube ball (radius (1 + tube_margin_fraction) eta / "
      "sqrt(lambda_min_M) = " +
      FormatDouble(r) + ") does not fit in ";
  const Region& dx = p.domain->x;
  Eigen::Index k = 0;
  if (dx.is_box() && TooWide(r, dx.lower(), dx.upper(), &k)) {
    return ball + "D_x: state " + std::to_string(k) + ", " +
           Diameter(r, dx.upper()[k] - dx.lower()[k]);
  }
  if (!dx.is_box() && r > dx.radius()) {
    return ball + "a ball of D_x (radius " + FormatDouble(dx.radius()) + ")";
  }
  if (ctx.tube_collisions && TooWide(r + w.robot_radius_m, w.lower, w.upper, &k)) {
    return ball + "the workspace bounds with the robot radius " + FormatDouble(w.robot_radius_m) +
           ": position " + std::to_string(k) + ", " +
           Diameter(r + w.robot_radius_m, w.upper[k] - w.lower[k]);
  }
  return "";
}

std::string BallTubeCannotFit(const PlannerContext& ctx, double eta0) {
  const PlanProblem& p = ctx.problem;
  const PlannerOptions& o = ctx.options;
  const ModelBundle& model = *p.model;
  if (!DisturbanceTermIsConstant(*model.metric, *model.disturbance)) return "";
  const TubeConstants& c = *p.tube;
  const double b = TubeDisturbanceTerm(*model.metric, *model.disturbance, p.start,
                                       Eigen::VectorXd::Zero(model.nu), c.phi);
  if (!std::isfinite(b)) return "";
  const double a = TubeGrowthRate(c);
  // Round-off slack: the planner's own tube takes substeps_per_edge closed-form steps.
  const double eta1 = TubeClosedForm(eta0, b, o.dt_s, c) * (1.0 - 1e-9);
  const std::string head = "no edge can be kept: after one edge (dt_s = " + FormatDouble(o.dt_s) +
                           " s) the tube is at least eta = " + FormatDouble(eta1) + " (eta0 " +
                           FormatDouble(eta0) + ", disturbance term " + FormatDouble(b) +
                           ", growth rate " + FormatDouble(a) + " 1/s), ";
  if (std::string why = FeedbackBallTooWide(ctx, eta1); !why.empty()) return head + why;
  if (std::string why = TubeBallTooWide(ctx, eta1); !why.empty()) return head + why;
  // Every edge from the start holds eta0 at its first point too (the edge checks take the
  // largest eta on the edge).
  const double r01 = ctx.inflate * StateRadius(std::max(eta0, eta1), c);
  if (!(r01 <= c.delta_u_radius)) {
    return head +
           "whose tube ball (radius (1 + tube_margin_fraction) max(eta0, eta) / "
           "sqrt(lambda_min_M) = " +
           FormatDouble(r01) +
           ") is wider than delta_u_radius = " + FormatDouble(c.delta_u_radius) +
           ", the distance from x* within which delta_u is certified";
  }
  return "";
}

// A lower bound of the term anywhere: w >= 0, so every disturbance box holds |d| <= phi
// (|d| <= w + phi for a constant w). Every edge then ends with eta at least eta_1 (from eta0;
// every node descends from the start), whose projections, inflated as the edge validator inflates
// them, must fit: each state in D_x's box, each input in D_u and U, the position (with the
// robot) in the workspace bounds.
std::string ShapedTubeCannotFit(const PlannerContext& ctx, double eta0) {
  const PlanProblem& p = ctx.problem;
  const PlannerOptions& o = ctx.options;
  const Workspace& w = p.scenario->workspace;
  const ModelBundle& model = *p.model;
  const TubeConstants& c = *p.tube;
  const TubeProjections& pr = *c.projections;
  const bool constant_w = DisturbanceTermIsConstant(*model.metric, *model.disturbance);
  const double b =
      c.stationary ? 0.0  // the box tube does not grow
      : constant_w
          ? TubeDisturbanceTerm(*model.metric, *model.disturbance, p.start,
                                Eigen::VectorXd::Zero(model.nu), c.phi)
          : DisturbanceTermOverBox(
                *model.metric, ConstantDisturbanceBound(Eigen::VectorXd::Zero(model.nx), model.nu),
                p.start, p.start, Eigen::VectorXd::Zero(model.nu), Eigen::VectorXd::Zero(model.nu),
                c.phi);
  if (!std::isfinite(b)) return "";
  const double eta1 = TubeClosedForm(eta0, b, o.dt_s, c) * (1.0 - 1e-9);
  const double e = (1.0 + o.tube_margin_fraction) * eta1;
  const std::string head = "no edge can be kept: after one edge (dt_s = " + FormatDouble(o.dt_s) +
                           " s) the tube is at least eta = " + FormatDouble(eta1) +
                           " (disturbance term " + FormatDouble(b) + "), whose ";
  auto wider = [](double half, double width) { return !(2.0 * half <= width); };
  const Region& dx = p.domain->x;
  for (Eigen::Index k = 0; dx.is_box() && k < pr.state.size(); ++k) {
    if (wider(e * pr.state[k], dx.upper()[k] - dx.lower()[k])) {
      return head + "projection on state " + std::to_string(k) + " (half-width " +
             FormatDouble(e * pr.state[k]) + ") does not fit in D_x (width " +
             FormatDouble(dx.upper()[k] - dx.lower()[k]) + ")";
    }
  }
  const Region& du = p.domain->u;
  // (A stationary tube's feedback depends on the nominal: no constant lower bound to test.)
  for (Eigen::Index i = 0; !c.stationary && i < pr.input.size(); ++i) {
    double lo = p.input_lower[i], hi = p.input_upper[i];
    if (du.is_box()) lo = std::max(lo, du.lower()[i]), hi = std::min(hi, du.upper()[i]);
    if (wider(e * pr.input[i], hi - lo)) {
      return head + "feedback projection on input " + std::to_string(i) + " (half-width " +
             FormatDouble(e * pr.input[i]) + ") does not fit in D_u and U (width " +
             FormatDouble(hi - lo) + ")";
    }
  }
  for (Eigen::Index k = 0; ctx.tube_collisions && k < w.lower.size(); ++k) {
    if (wider(e * pr.position + w.robot_radius_m, w.upper[k] - w.lower[k])) {
      return head + "position projection (radius " + FormatDouble(e * pr.position) +
             ", with the robot radius) does not fit in the workspace bounds";
    }
  }
  return "";
}

}  // namespace

std::string TubeCannotFit(const PlannerContext& ctx, double eta0) {
  if (!ctx.options.tube_precheck || !ctx.tube) return "";
  return ctx.problem.tube->projections ? ShapedTubeCannotFit(ctx, eta0)
                                       : BallTubeCannotFit(ctx, eta0);
}

}  // namespace safed::planner
