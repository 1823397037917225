#include "planner/check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "common/error.h"
#include "common/file_io.h"
#include "planner/propagate.h"

namespace safed::planner {

bool CheckOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (refine < 1 || refine > 1000) return fail("refine must be in [1, 1000]");
  if (!(state_tolerance >= 0) || !std::isfinite(state_tolerance)) {
    return fail("state_tolerance must be >= 0");
  }
  if (!(eta_tolerance >= 0 && eta_tolerance < 1)) return fail("eta_tolerance must be in [0, 1)");
  return true;
}

std::string CheckReport::BriefReport() const {
  std::string s = passed() ? "plan check: passed\n" : "plan check: FAILED\n";
  for (const CheckFinding& f : failures) {
    s += "  " + f.check + ": " + f.message;
    if (f.index >= 0) s += " (at t = " + FormatDouble(f.t_s) + " s)";
    s += "\n";
  }
  s += std::string("  tube ") + (tube_checked ? "checked" : "NOT checked (no certificate)") +
       " on " + std::to_string(fine_points) + " points";
  if (tube_checked) s += ", max eta " + FormatDouble(max_eta);
  s += "\n  max state deviation " + FormatDouble(max_state_deviation) +
       ", max eta understatement " + FormatDouble(max_eta_understatement) +
       ", min clearance " + FormatDouble(min_clearance_m) + " m\n";
  return s;
}

namespace {

// Collects the first failure of each check, keeping the order of first registration.
class Findings {
 public:
  void Fail(const std::string& check, int index, double t_s, const std::string& message) {
    if (seen_.count(check)) return;
    seen_[check] = true;
    list_.push_back({check, index, t_s, message});
  }
  std::vector<CheckFinding> Take() { return std::move(list_); }

 private:
  std::map<std::string, bool> seen_;
  std::vector<CheckFinding> list_;
};

std::string Vec(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + FormatDouble(v[i]);
  return s + "]";
}

bool SameConstants(const TubeConstants& a, const TubeConstants& b) {
  return a.lambda == b.lambda && a.phi == b.phi && a.l_theta_w == b.l_theta_w &&
         a.delta_u == b.delta_u && a.lambda_min_m == b.lambda_min_m;
}

}  // namespace

void RefuseIfFailed(const CheckReport& report, const std::string& where) {
  if (report.passed()) return;
  const CheckFinding& f = report.failures.front();
  throw CheckRefused("plan check failed (" + f.check + "): " + f.message, where);
}

CheckReport CheckPlan(const Plan& plan, const CheckInputs& in, const CheckOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "plan check options");
  if (!IsValidPlan(plan, &error)) throw InputError(error, "plan");
  SAFED_CHECK(in.model && in.scenario, "CheckPlan needs a model and a scenario");
  const ModelBundle& model = *in.model;
  const Scenario& scenario = *in.scenario;
  const Workspace& w = scenario.workspace;
  const bool naive = plan.planner == PlannerKind::kNaive;
  if (!naive && (!in.tube || !in.domain || !in.certificate)) {
    throw InputError(std::string("a ") + PlannerKindName(plan.planner) +
                         " plan is checked against its certificate: give the certificate and "
                         "its trusted key",
                     "plan check");
  }
  if (plan.state_dim() != model.nx || plan.input_dim() != model.nu) {
    throw InputError("the plan's dimensions (" + std::to_string(plan.state_dim()) + ", " +
                         std::to_string(plan.input_dim()) + ") differ from the model's",
                     "plan check");
  }
  if (in.input_lower.size() != model.nu || in.input_upper.size() != model.nu) {
    throw InputError("the input set U needs nu bounds", "plan check");
  }
  const bool tube = in.tube.has_value() && in.domain != nullptr;
  Findings f;
  CheckReport report;
  report.tube_checked = tube;

  // ---- provenance
  if (plan.system != model.system || plan.system != scenario.system) {
    f.Fail("provenance", -1, 0, "the plan is for system '" + plan.system + "', the model is '" +
                                    model.system + "', the scenario '" + scenario.system + "'");
  }
  if (plan.model_sha256 != model.manifest_sha256) {
    f.Fail("provenance", -1, 0, "the plan's model.json digest differs from the loaded bundle's");
  }
  if (plan.scenario.sha256 != scenario.sha256 || plan.scenario.name != scenario.name) {
    f.Fail("provenance", -1, 0, "the plan was made for another scenario file ('" +
                                    plan.scenario.name + "')");
  }
  if (in.certificate && plan.certificate &&
      (plan.certificate->sha256 != in.certificate->sha256 ||
       plan.certificate->certificate_id != in.certificate->certificate_id)) {
    f.Fail("provenance", -1, 0, "the plan names another certificate (" +
                                    plan.certificate->certificate_id + ")");
  }
  if (plan.tube && in.tube && !SameConstants(*plan.tube, *in.tube)) {
    f.Fail("provenance", -1, 0, "the plan's tube constants are not the certificate's");
  }
  const double eta0 = tube ? scenario.eta0 : 0.0;
  if (!naive && plan.eta0 != scenario.eta0) {
    f.Fail("provenance", -1, 0, "the plan's eta0 " + FormatDouble(plan.eta0) +
                                    " is not the scenario's " + FormatDouble(scenario.eta0));
  }

  // ---- start and goal
  const StartGoal sg = ResolveStartGoal(scenario, plan.seed);
  if (plan.x_star.row(0).transpose() != sg.start) {
    f.Fail("start", 0, 0, "x*(0) = " + Vec(plan.x_star.row(0).transpose()) +
                              " is not the scenario's start " + Vec(sg.start));
  }
  if (plan.goal.indices != sg.goal.indices || plan.goal.center != sg.goal.center ||
      plan.goal.mu != sg.goal.mu) {
    f.Fail("goal", -1, 0, "the plan's goal ball is not the scenario's");
  }
  {
    const Eigen::VectorXd x_end = plan.x_star.row(plan.num_points() - 1).transpose();
    double d2 = 0.0;
    for (std::size_t i = 0; i < sg.goal.indices.size(); ++i) {
      const double d = x_end[sg.goal.indices[i]] - sg.goal.center[static_cast<Eigen::Index>(i)];
      d2 += d * d;
    }
    if (std::sqrt(d2) > sg.goal.mu) {
      f.Fail("goal", plan.num_points() - 1, plan.t_s.back(),
             "x*(T) is " + FormatDouble(std::sqrt(d2)) + " from the goal centre, mu = " +
                 FormatDouble(sg.goal.mu));
    }
  }

  // ---- every edge on the fine grid
  const int s = plan.substeps_per_edge, fine_per_edge = s * o.refine;
  const double h_fine = plan.dt_s / fine_per_edge;
  double eta_edge_start = eta0;
  report.min_clearance_m = std::numeric_limits<double>::infinity();
  report.fine_points = 1;
  for (int e = 0; e < plan.num_edges(); ++e) {
    const int i0 = e * s;
    const Eigen::VectorXd x0 = plan.x_star.row(i0).transpose();
    const Eigen::VectorXd u = plan.u_star.row(i0).transpose();
    if ((u.array() < in.input_lower.array()).any() || (u.array() > in.input_upper.array()).any()) {
      f.Fail("control_set", i0, plan.t_s[i0], "u* = " + Vec(u) + " is outside U");
    }
    const EdgeTrajectory fine = IntegrateLearnedDyn(*model.dynamics, x0, u, plan.dt_s, fine_per_edge);
    if (!fine.x.allFinite()) {  // a hostile or diverging plan: refuse, never abort
      f.Fail("dynamics", i0, plan.t_s[i0], "the re-integrated dynamics are not finite on this edge");
      break;
    }
    std::vector<double> eta(fine.x.rows(), 0.0);
    if (tube) {
      eta = TrkErrBnd(*model.metric, *model.disturbance, *in.tube, fine.x, u, plan.dt_s,
                      eta_edge_start);
      if (!std::all_of(eta.begin(), eta.end(), [](double v) { return std::isfinite(v); })) {
        f.Fail("tube_understated", i0, plan.t_s[i0], "the re-integrated tube is not finite");
        break;
      }
      eta_edge_start = eta.back();
    }
    // The plan's points against the re-integration.
    for (int k = 1; k <= s; ++k) {
      const int i = i0 + k;
      const Eigen::VectorXd xf = fine.x.row(k * o.refine).transpose();
      const Eigen::VectorXd xp = plan.x_star.row(i).transpose();
      const double dev = (xf - xp).lpNorm<Eigen::Infinity>() / (1.0 + xp.lpNorm<Eigen::Infinity>());
      report.max_state_deviation = std::max(report.max_state_deviation, dev);
      if (!(dev <= o.state_tolerance)) {
        f.Fail("dynamics", i, plan.t_s[i],
               "x* deviates from the re-integrated dynamics by " + FormatDouble(dev) +
                   " (relative), more than " + FormatDouble(o.state_tolerance));
      }
      if (tube && !naive) {  // a naive plan claims no tube
        const double ef = eta[k * o.refine];
        const double under = (ef - plan.eta[i]) / std::max(ef, 1e-300);
        report.max_eta_understatement = std::max(report.max_eta_understatement, under);
        if (under > o.eta_tolerance) {
          f.Fail("tube_understated", i, plan.t_s[i],
                 "the plan's eta " + FormatDouble(plan.eta[i]) + " is below the re-integrated " +
                     FormatDouble(ef));
        }
      }
    }
    // Every fine point (the edge's first point is the previous edge's last: checked there,
    // except for the first edge).
    for (int k = (e == 0 ? 0 : 1); k <= fine_per_edge; ++k) {
      const double t = plan.t_s[i0] + k * h_fine;
      const Eigen::VectorXd x = fine.x.row(k).transpose();
      const Eigen::VectorXd p = w.Position(x);
      const double clearance = w.Clearance(p) - w.robot_radius_m;
      if (!(clearance > 0)) {
        f.Fail("collision_nominal", i0, t, "the nominal path at " + Vec(p) +
                                               " is in collision or outside the bounds");
      }
      if (!tube) {
        report.min_clearance_m = std::min(report.min_clearance_m, clearance);
        continue;
      }
      const double r = EuclideanRadius(eta[k], in.tube->lambda_min_m);
      report.max_eta = std::max(report.max_eta, eta[k]);
      report.min_clearance_m = std::min(report.min_clearance_m, clearance - r);
      if (!(clearance > r)) {
        f.Fail("collision_tube", i0, t, "the tube ball of radius " + FormatDouble(r) + " at " +
                                            Vec(p) + " touches an obstacle or the bounds");
      }
      if (!in.domain->x.ContainsBall(x, r)) {
        f.Fail("domain_tube", i0, t, "the tube ball of radius " + FormatDouble(r) +
                                         " around x* = " + Vec(x) + " leaves D_x");
      }
      const double r_fb = FeedbackBallRadius(eta[k], *in.tube);
      if (!in.domain->u.ContainsBall(u, r_fb)) {
        f.Fail("feedback_ball", i0, t, "the feedback ball of radius " + FormatDouble(r_fb) +
                                           " around u* = " + Vec(u) + " leaves D_u");
      } else if (((u.array() - r_fb) < in.input_lower.array()).any() ||
                 ((u.array() + r_fb) > in.input_upper.array()).any()) {
        f.Fail("feedback_ball", i0, t, "the feedback ball of radius " + FormatDouble(r_fb) +
                                           " around u* = " + Vec(u) + " leaves U");
      }
    }
    report.fine_points += fine_per_edge;
  }
  report.failures = f.Take();
  // Report the failures in the order the header lists the checks.
  static const char* kOrder[] = {"provenance",       "start",           "goal",
                                 "control_set",      "dynamics",        "tube_understated",
                                 "collision_nominal", "collision_tube", "domain_tube",
                                 "feedback_ball"};
  auto rank = [](const std::string& name) {
    for (int i = 0; i < 10; ++i) {
      if (name == kOrder[i]) return i;
    }
    return 10;
  };
  std::stable_sort(report.failures.begin(), report.failures.end(),
                   [&](const CheckFinding& a, const CheckFinding& b) {
                     return rank(a.check) < rank(b.check);
                   });
  return report;
}

}  // namespace safed::planner
