#include "planner/check.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

#include "common/error.h"
#include "common/file_io.h"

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
       ", max eta understatement " + FormatDouble(max_eta_understatement) + ", min clearance " +
       FormatDouble(min_clearance_m) + " m\n";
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

// ---- The checker's own numerics. Nothing below calls the planner's integrator, tube,
// geometry or domain tests (planner/propagate.h, Workspace::Clearance, Region::ContainsBall):
// only the data types and the models' evaluations are shared.

// Classical RK4 on hhat(x, u) = f(x) + g(x) u (Dynamics::Evaluate, no constant-g shortcut),
// `steps` equal steps over [0, dt_s]; rows of *x and *xdot are the grid points.
void IntegrateRk4(const Dynamics& d, const Eigen::VectorXd& x0, const Eigen::VectorXd& u,
                  double dt_s, int steps, Eigen::MatrixXd* x, Eigen::MatrixXd* xdot) {
  const double h = dt_s / steps;
  x->resize(steps + 1, x0.size());
  xdot->resize(steps + 1, x0.size());
  Eigen::VectorXd y = x0;
  for (int k = 0; k < steps; ++k) {
    const Eigen::VectorXd k1 = d.Evaluate(y, u);
    const Eigen::VectorXd k2 = d.Evaluate(y + (h / 2) * k1, u);
    const Eigen::VectorXd k3 = d.Evaluate(y + (h / 2) * k2, u);
    const Eigen::VectorXd k4 = d.Evaluate(y + h * k3, u);
    x->row(k) = y.transpose();
    xdot->row(k) = k1.transpose();
    y += (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  x->row(steps) = y.transpose();
  xdot->row(steps) = d.Evaluate(y, u).transpose();
}

// The tube ODE of docs/method.md item 7,
//   eta' = a eta + b(t),  a = -lambda + L_Thetaw (1 + delta_u / sqrt(lambda_min_M)),
//   b(t) = sup over |d| <= w(x*(t), u*) + phi 1 of ||Theta(x*(t)) d||,
// solved exactly on each fine step with b held at the larger of its two end values:
//   eta(t + h) = eta(t) e^{a h} + b (e^{a h} - 1) / a   (eta(t) + b h when a = 0).
// b by brute force over every vertex s.(w + phi) of the box, for a rotation-invariant metric
// W = T P T^T over the enclosure (the planar pair's half-widths both set to their norm) under
// P^-1 (the planner uses the controller library's Gray-code enumeration; this is the
// checker's own).
double DisturbanceTermOfWidths(const ModelBundle& m, const Eigen::VectorXd& x, Eigen::VectorXd wb) {
  Eigen::MatrixXd theta;
  if (const std::optional<PlanarFrame> planar = m.metric->planar_frame()) {
    theta = Eigen::LLT<Eigen::MatrixXd>(Eigen::MatrixXd(planar->p.inverse())).matrixU();
    const double rho = std::sqrt(wb[planar->px] * wb[planar->px] + wb[planar->py] * wb[planar->py]);
    wb[planar->px] = wb[planar->py] = rho;
  } else {
    theta = m.metric->Theta(x);
  }
  const Eigen::Index n = wb.size();
  SAFED_CHECK(n < 31, "checker: too many disturbed components for the vertex enumeration");
  double best = 0.0;
  Eigen::VectorXd d(n);
  for (std::uint32_t bits = 0; bits < (std::uint32_t{1} << n); ++bits) {
    for (Eigen::Index i = 0; i < n; ++i) d[i] = ((bits >> i) & 1u) ? -wb[i] : wb[i];
    best = std::max(best, (theta * d).norm());
  }
  return best;
}
double DisturbanceTermAt(const ModelBundle& m, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                         double phi) {
  return DisturbanceTermOfWidths(m, x, m.disturbance->Evaluate(x, u).array() + phi);
}
// sqrt of the largest eigenvalue of M(x) (what converts a Euclidean distance into a bound
// of the Riemannian one, d(x, y) <= sqrt(lambda_max) |x - y| for a constant metric).
double RootLambdaMaxOf(const ModelBundle& m, const Eigen::VectorXd& x) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(m.metric->M(x), Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(es.eigenvalues().maxCoeff(), 0.0));
}
double ExactTubeStep(double eta, double b, double h, double a) {
  if (a == 0.0) return eta + b * h;
  const double e = std::exp(a * h);
  return eta * e + b * (std::expm1(a * h) / a);
}
double GrowthRate(const TubeConstants& c) {
  if (c.projections) return -c.lambda;
  return -c.lambda + c.l_theta_w * (1.0 + c.delta_u / std::sqrt(c.lambda_min_m));
}

// The bounded-gain tube's fine step (docs/tracking.md, "The disturbance term over the tube"),
// the checker's own: b(r) = the vertex supremum (DisturbanceTermAt's enumeration) of w's
// upper bound over the box x* +- r state (the two points and their bow), u* +- r input, plus
// phi; r accepted when the exact solution from eta stays <= r. Infinity when none is.
double CheckerStepOverBox(const ModelBundle& m, const TubeConstants& c, const Eigen::VectorXd& xa,
                          const Eigen::VectorXd& xb, const Eigen::VectorXd& bow,
                          const Eigen::VectorXd& u, double eta, double h) {
  const TubeProjections& pr = *c.projections;
  const Eigen::VectorXd lo = xa.cwiseMin(xb) - bow, hi = xa.cwiseMax(xb) + bow;
  double r = eta;
  for (int it = 0; it < 40; ++it) {
    Eigen::VectorXd ub;
    try {  // a box w's interval bound overflows on (a hostile plan): an infinite tube
      ub = m.disturbance->UpperBoundOverBox(lo - r * pr.state, hi + r * pr.state, u - r * pr.input,
                                            u + r * pr.input);
    } catch (const InputError&) {
      break;
    }
    if (!ub.allFinite()) break;
    const double b = DisturbanceTermOfWidths(m, xa, ub.cwiseMax(0.0).array() + c.phi);
    const double end = ExactTubeStep(eta, b, h, -c.lambda);
    if (std::max(eta, end) <= r) return end;
    r = eta + 2.0 * (std::max(eta, end) - eta) + 1e-12;
  }
  return std::numeric_limits<double>::infinity();
}

// Euclidean distance from p (position coordinates) to an obstacle (0 inside), and the
// clearance: the distance to the nearest obstacle or to the outside of the bounds box.
double DistanceTo(const Obstacle& o, const Eigen::VectorXd& p) {
  switch (o.kind) {
    case Obstacle::Kind::kBox: {
      double s = 0.0;
      for (Eigen::Index i = 0; i < p.size(); ++i) {
        const double below = o.lower[i] - p[i], above = p[i] - o.upper[i];
        const double e = below > 0 ? below : (above > 0 ? above : 0.0);
        s += e * e;
      }
      return std::sqrt(s);
    }
    case Obstacle::Kind::kSphere: {
      double s = 0.0;
      for (Eigen::Index i = 0; i < p.size(); ++i) s += (p[i] - o.center[i]) * (p[i] - o.center[i]);
      return std::max(std::sqrt(s) - o.radius_m, 0.0);
    }
    case Obstacle::Kind::kCylinder: {
      const double dx = p[0] - o.center[0], dy = p[1] - o.center[1];
      const double radial = std::max(std::sqrt(dx * dx + dy * dy) - o.radius_m, 0.0);
      if (p.size() < 3) return radial;
      double axial = 0.0;
      if (p[2] < o.axis_lower) axial = o.axis_lower - p[2];
      if (p[2] > o.axis_upper) axial = p[2] - o.axis_upper;
      return std::sqrt(radial * radial + axial * axial);
    }
  }
  return 0.0;
}
double ClearanceOf(const Workspace& w, const Eigen::VectorXd& p) {
  double c = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    c = std::min({c, p[i] - w.lower[i], w.upper[i] - p[i]});
  }
  c = std::max(c, 0.0);
  for (const Obstacle& o : w.obstacles) c = std::min(c, DistanceTo(o, p));
  return c;
}

// B(c, r) inside a region: per coordinate for a box; for a union of balls, inside one of them
// (by brute force over the centres; sound, conservative where only several balls cover it).
bool BallInside(const Region& region, const Eigen::VectorXd& c, double r) {
  if (!(r >= 0) || !c.allFinite()) return false;
  if (region.is_box()) {
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      if (!(c[i] - r >= region.lower()[i] && c[i] + r <= region.upper()[i])) return false;
    }
    return true;
  }
  const Eigen::MatrixXd& centers = region.centers();
  for (Eigen::Index j = 0; j < centers.rows(); ++j) {
    if ((centers.row(j).transpose() - c).norm() + r <= region.radius()) return true;
  }
  return false;
}

std::vector<int> AllIndices(int n) {
  std::vector<int> all(n);
  for (int i = 0; i < n; ++i) all[i] = i;
  return all;
}

// Between two fine grid points t_k, t_k+1 = t_k + h the path is taken to be within
//   bow = h^2/8 max|x''|
// of the chord (the error bound of linear interpolation), with max|x''| over the interval
// bounded by twice the largest divided difference |xdot_j+1 - xdot_j| / h of the interval and
// its neighbours on the same edge (coordinate `i`, or the norm over `coords` when i < 0):
// bow = h/4 max_j |xdot_j+1 - xdot_j|. At the default refine of 8 this allowance is 1/64 of the
// planner's (its bow is quadratic in the step).
double Bow(const Eigen::MatrixXd& xdot, Eigen::Index k, double h, const std::vector<int>& coords) {
  double m = 0.0;
  for (Eigen::Index j = std::max<Eigen::Index>(k - 1, 0);
       j <= std::min<Eigen::Index>(k + 1, xdot.rows() - 2); ++j) {
    double s = 0.0;
    for (int i : coords) s += (xdot(j + 1, i) - xdot(j, i)) * (xdot(j + 1, i) - xdot(j, i));
    m = std::max(m, std::sqrt(s));
  }
  return 0.25 * h * m;
}

// The ball B(p(t), radius) is free for every t of the interval [a, b] (positions, bow as
// above): by one covering ball at the midpoint, or by the endpoints' clearances
// (c_a + c_b - L)/2 - bow > radius (clearance is 1-Lipschitz).
bool IntervalFree(const Workspace& w, const Eigen::VectorXd& pa, const Eigen::VectorXd& pb,
                  double ca, double cb, double bow, double radius) {
  const double half = 0.5 * (pb - pa).norm();
  if (0.5 * (ca + cb) - half - bow > radius) return true;
  return ClearanceOf(w, 0.5 * (pa + pb)) - half - bow > radius;
}

// The tube ball of radius r over the interval [k, k+1] lies in D_x: per coordinate (box: the
// chord's range widened by r and that coordinate's bow) or by one covering ball.
bool IntervalInside(const Region& dx, const Eigen::MatrixXd& x, const Eigen::MatrixXd& xdot,
                    Eigen::Index k, double h, double r, const std::vector<int>& all) {
  if (dx.is_box()) {
    for (Eigen::Index i = 0; i < x.cols(); ++i) {
      const double bow = Bow(xdot, k, h, {static_cast<int>(i)});
      const double lo = std::min(x(k, i), x(k + 1, i)) - r - bow;
      const double hi = std::max(x(k, i), x(k + 1, i)) + r + bow;
      if (!(lo >= dx.lower()[i] && hi <= dx.upper()[i])) return false;
    }
    return true;
  }
  const Eigen::VectorXd a = x.row(k).transpose(), b = x.row(k + 1).transpose();
  return BallInside(dx, 0.5 * (a + b), r + 0.5 * (b - a).norm() + Bow(xdot, k, h, all));
}

// The bounded-gain tube over one fine interval (eta_max its largest eta): the position
// projection against obstacles and bounds, each state's projection against a box D_x (the
// ball StateRadius otherwise), each input's projection against U and a box D_u (the
// feedback_norm ball otherwise).
void CheckShapedInterval(const ModelBundle& model, const TubeConstants& c, const CheckInputs& in,
                         const Workspace& w, const Eigen::MatrixXd& fx,
                         const Eigen::MatrixXd& fxdot, const std::vector<Eigen::VectorXd>& p,
                         const std::vector<double>& clearance, Eigen::Index k, double h, double bow,
                         double eta_max, const Eigen::VectorXd& u, int i0, double t, Findings* f) {
  const TubeProjections& pr = *c.projections;
  const double r_pos = eta_max * pr.position;
  if (!IntervalFree(w, p[k], p[k + 1], clearance[k], clearance[k + 1], bow,
                    r_pos + w.robot_radius_m)) {
    f->Fail("collision_tube", i0, t,
            "the tube's position projection of radius " + FormatDouble(r_pos) + " between " +
                Vec(p[k]) + " and " + Vec(p[k + 1]) + " touches an obstacle or the bounds");
  }
  const Region& dx = in.domain->x;
  if (!dx.is_box() &&
      !IntervalInside(dx, fx, fxdot, k, h, StateRadius(eta_max, c), AllIndices(model.nx))) {
    f->Fail("domain_tube", i0, t,
            "the tube ball of radius " + FormatDouble(StateRadius(eta_max, c)) +
                " around x* = " + Vec(fx.row(k).transpose()) + " leaves D_x");
  }
  for (Eigen::Index i = 0; dx.is_box() && i < fx.cols(); ++i) {
    const double bi = Bow(fxdot, k, h, {static_cast<int>(i)});
    const double r = eta_max * pr.state[i];
    const bool inside = std::min(fx(k, i), fx(k + 1, i)) - r - bi >= dx.lower()[i] &&
                        std::max(fx(k, i), fx(k + 1, i)) + r + bi <= dx.upper()[i];
    if (!inside) {
      f->Fail("domain_tube", i0, t,
              "the tube's projection on state " + std::to_string(i) + " (half-width " +
                  FormatDouble(r) + ") around x* = " + Vec(fx.row(k).transpose()) + " leaves D_x");
      break;
    }
  }
  const Region& du = in.domain->u;
  // The stationary flat tube's feedback for this interval's nominal and u* (FlatOutputs), else
  // the constant projections. (The quadrotor's bound reads (tau, roll, pitch) only, linear in
  // time along an edge: the two points' hull holds the interval's nominal.)
  Eigen::VectorXd widths = eta_max * pr.input;
  if (c.stationary) {
    widths = eta_max * model.dynamics->flat_outputs()->InputHalfWidths(
                           pr.flat_input, pr.state, fx.row(k).cwiseMin(fx.row(k + 1)).transpose(),
                           fx.row(k).cwiseMax(fx.row(k + 1)).transpose(), u.cwiseAbs(),
                           {dx.bounding_lower(), dx.bounding_upper()});
  }
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    const double r = widths[i];
    const bool in_u = u[i] - r >= in.input_lower[i] && u[i] + r <= in.input_upper[i];
    const bool in_du = !du.is_box() || (u[i] - r >= du.lower()[i] && u[i] + r <= du.upper()[i]);
    if (!in_u || !in_du) {
      f->Fail("feedback_ball", i0, t,
              "the feedback's projection on input " + std::to_string(i) + " (half-width " +
                  (std::isfinite(r) ? FormatDouble(r) : std::string("unbounded: x* outside D_x")) +
                  ") around u* = " + Vec(u) + (in_u ? " leaves D_u" : " leaves U"));
      return;
    }
  }
  if (!du.is_box() && !BallInside(du, u, eta_max * pr.feedback_norm)) {
    f->Fail("feedback_ball", i0, t,
            "the feedback ball of radius " + FormatDouble(eta_max * pr.feedback_norm) +
                " around u* = " + Vec(u) + " leaves D_u");
  }
}

}  // namespace

void RefuseIfFailed(const CheckReport& report, const std::string& where) {
  if (report.passed()) return;
  const CheckFinding& f = report.failures.front();
  throw CheckRefused("plan check failed (" + f.check + "): " + f.message, where);
}

namespace {

// Throws InputError when the options, the plan or the inputs cannot be checked at all.
void RefuseUncheckable(const Plan& plan, const CheckInputs& in, const CheckOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "plan check options");
  if (!IsValidPlan(plan, &error)) throw InputError(error, "plan");
  SAFED_CHECK(in.model && in.scenario, "CheckPlan needs a model and a scenario");
  const ModelBundle& model = *in.model;
  if (plan.planner != PlannerKind::kNaive && (!in.tube || !in.domain || !in.certificate)) {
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
}

// What every edge's checks read: the inputs and what follows from them.
struct FineGrid {
  FineGrid(const Plan& p, const CheckInputs& i, const CheckOptions& opt)
      : plan(p), in(i), o(opt), model(*i.model), w(i.scenario->workspace) {}
  const Plan& plan;
  const CheckInputs& in;
  const CheckOptions& o;
  const ModelBundle& model;
  const Workspace& w;
  bool naive = false, tube = false, stationary = false, constant_term = false;
  int s = 0, fine_per_edge = 0;
  double h_fine = 0.0, a = 0.0, root_lambda = 1.0;
  std::vector<int> pos, all;
};

FineGrid MakeFineGrid(const Plan& plan, const CheckInputs& in, const CheckOptions& o) {
  FineGrid g(plan, in, o);
  g.naive = plan.planner == PlannerKind::kNaive;
  g.tube = in.tube.has_value() && in.domain != nullptr;
  // A stationary tube (the flat-gain controller's box) holds from a start on the nominal
  // (scenario eta0 = 0) with eta = 1 throughout.
  g.stationary = g.tube && in.tube->stationary;
  g.s = plan.substeps_per_edge;
  g.fine_per_edge = g.s * o.refine;
  g.h_fine = plan.dt_s / g.fine_per_edge;
  g.a = g.tube ? GrowthRate(*in.tube) : 0.0;
  g.root_lambda = g.tube ? std::sqrt(in.tube->lambda_min_m) : 1.0;
  g.pos = g.w.position_indices;
  g.all.resize(g.model.nx);
  for (int i = 0; i < g.model.nx; ++i) g.all[i] = i;
  g.constant_term = g.model.metric->is_constant() && g.model.disturbance->is_constant();
  return g;
}

// The plan names the model, scenario, certificate and tube it is checked against.
void CheckProvenance(const FineGrid& g, Findings* f) {
  const Plan& plan = g.plan;
  const CheckInputs& in = g.in;
  const ModelBundle& model = g.model;
  const Scenario& scenario = *in.scenario;
  if (plan.system != model.system || plan.system != scenario.system) {
    f->Fail("provenance", -1, 0,
            "the plan is for system '" + plan.system + "', the model is '" + model.system +
                "', the scenario '" + scenario.system + "'");
  }
  if (plan.model_sha256 != model.manifest_sha256) {
    f->Fail("provenance", -1, 0, "the plan's model.json digest differs from the loaded bundle's");
  }
  if (plan.scenario.sha256 != scenario.sha256 || plan.scenario.name != scenario.name) {
    f->Fail("provenance", -1, 0,
            "the plan was made for another scenario file ('" + plan.scenario.name + "')");
  }
  if (in.certificate && plan.certificate &&
      (plan.certificate->sha256 != in.certificate->sha256 ||
       plan.certificate->certificate_id != in.certificate->certificate_id)) {
    f->Fail("provenance", -1, 0,
            "the plan names another certificate (" + plan.certificate->certificate_id + ")");
  }
  if (plan.tube && in.tube && !(*plan.tube == *in.tube)) {
    f->Fail("provenance", -1, 0, "the plan's tube constants are not the certificate's");
  }
  if (in.tube && in.tube->projections && !SamePositions(model, g.w)) {
    f->Fail("provenance", -1, 0,
            "the tube's position projection is for the states " +
                IndexList(model.position_indices) + ", the workspace's positions are " +
                IndexList(g.w.position_indices));
  }
  if (g.stationary && scenario.eta0 != 0) {
    f->Fail("provenance", -1, 0,
            "the flat controller's tube needs the scenario's eta0 = 0, not " +
                FormatDouble(scenario.eta0));
  }
  if (!g.naive && plan.eta0 != (g.stationary ? 1.0 : scenario.eta0)) {
    f->Fail("provenance", -1, 0,
            "the plan's eta0 " + FormatDouble(plan.eta0) + " is not " +
                (g.stationary ? std::string("1 (the stationary tube's)")
                              : "the scenario's " + FormatDouble(scenario.eta0)));
  }
}

// x*(0) is the scenario's start for the plan's seed, and x*(T) is in its goal ball.
void CheckStartAndGoal(const FineGrid& g, Findings* f) {
  const Plan& plan = g.plan;
  const StartGoal sg = ResolveStartGoal(*g.in.scenario, plan.seed);
  if (plan.x_star.row(0).transpose() != sg.start) {
    f->Fail("start", 0, 0,
            "x*(0) = " + Vec(plan.x_star.row(0).transpose()) + " is not the scenario's start " +
                Vec(sg.start));
  }
  if (plan.goal.indices != sg.goal.indices || plan.goal.center != sg.goal.center ||
      plan.goal.mu != sg.goal.mu) {
    f->Fail("goal", -1, 0, "the plan's goal ball is not the scenario's");
  }
  const Eigen::VectorXd x_end = plan.x_star.row(plan.num_points() - 1).transpose();
  double d2 = 0.0;
  for (std::size_t i = 0; i < sg.goal.indices.size(); ++i) {
    const double d = x_end[sg.goal.indices[i]] - sg.goal.center[static_cast<Eigen::Index>(i)];
    d2 += d * d;
  }
  if (std::sqrt(d2) > sg.goal.mu) {
    f->Fail("goal", plan.num_points() - 1, plan.t_s.back(),
            "x*(T) is " + FormatDouble(std::sqrt(d2)) +
                " from the goal centre, mu = " + FormatDouble(sg.goal.mu));
  }
}

// The edge's u* in U (and within the flat controller's nominal input bound).
void CheckEdgeControl(const FineGrid& g, int i0, const Eigen::VectorXd& u, Findings* f) {
  const CheckInputs& in = g.in;
  const double t = g.plan.t_s[i0];
  if ((u.array() < in.input_lower.array()).any() || (u.array() > in.input_upper.array()).any()) {
    f->Fail("control_set", i0, t, "u* = " + Vec(u) + " is outside U");
  }
  const FlatFeedbackGain* flat = g.model.flat_gain.get();
  if (g.stationary && flat && flat->sampling().nominal_input_abs.size() &&
      (u.cwiseAbs().array() > flat->sampling().nominal_input_abs.array()).any()) {
    f->Fail("control_set", i0, t,
            "|u*| = " + Vec(u.cwiseAbs()) + " exceeds the flat controller's nominal input bound " +
                Vec(flat->sampling().nominal_input_abs));
  }
}

// The checker's own tube on the fine grid of one edge, from eta_start (all zero without a tube).
std::vector<double> FineTube(const FineGrid& g, const Eigen::MatrixXd& fx,
                             const Eigen::MatrixXd& fxdot, const Eigen::VectorXd& u,
                             double eta_start) {
  const ModelBundle& model = g.model;
  const TubeConstants* c = g.tube ? &*g.in.tube : nullptr;
  std::vector<double> eta(fx.rows(), 0.0);
  if (!c) return eta;
  eta[0] = eta_start;
  if (c->projections) {
    for (Eigen::Index k = 0; k + 1 < fx.rows(); ++k) {
      if (g.stationary) {
        eta[k + 1] = eta[k];
        continue;
      }
      Eigen::VectorXd bow(model.nx);
      for (int i = 0; i < model.nx; ++i) bow[i] = Bow(fxdot, k, g.h_fine, {i});
      eta[k + 1] = CheckerStepOverBox(model, *c, fx.row(k).transpose(), fx.row(k + 1).transpose(),
                                      bow, u, eta[k], g.h_fine);
    }
    return eta;
  }
  std::vector<double> b(fx.rows()), root_lmax(fx.rows(), 0.0);
  for (Eigen::Index k = 0; k < fx.rows(); ++k) {
    b[k] = DisturbanceTermAt(model, fx.row(k).transpose(), u, c->phi);
    if (!g.constant_term) root_lmax[k] = RootLambdaMaxOf(model, fx.row(k).transpose());
  }
  for (Eigen::Index k = 0; k + 1 < fx.rows(); ++k) {
    // The term's excursion between the fine points: L_Thetaw sqrt(lambda_max(M)) times
    // the distance to the nearer point, at most half the chord plus the bow (as above);
    // none when the term is constant (a constant metric and a constant w).
    double margin = 0.0;
    if (!g.constant_term) {
      const double reach =
          0.5 * (fx.row(k + 1) - fx.row(k)).norm() + Bow(fxdot, k, g.h_fine, g.all);
      margin = c->l_theta_w * std::max(root_lmax[k], root_lmax[k + 1]) * reach;
    }
    const double bk = std::isfinite(b[k]) && std::isfinite(b[k + 1])
                          ? std::max(b[k], b[k + 1]) + margin
                          : std::numeric_limits<double>::quiet_NaN();
    eta[k + 1] = ExactTubeStep(eta[k], bk, g.h_fine, g.a);
  }
  return eta;
}

// The plan's points of edge e against the re-integration: x* and (safed, unsafe) eta.
void CheckPlanPoints(const FineGrid& g, int e, const Eigen::MatrixXd& fx,
                     const std::vector<double>& eta, CheckReport* report, Findings* f) {
  const Plan& plan = g.plan;
  const int i0 = e * g.s;
  for (int k = 1; k <= g.s; ++k) {
    const int i = i0 + k;
    const Eigen::VectorXd xf = fx.row(k * g.o.refine).transpose();
    const Eigen::VectorXd xp = plan.x_star.row(i).transpose();
    const double dev = (xf - xp).lpNorm<Eigen::Infinity>() / (1.0 + xp.lpNorm<Eigen::Infinity>());
    report->max_state_deviation = std::max(report->max_state_deviation, dev);
    if (!(dev <= g.o.state_tolerance)) {
      f->Fail("dynamics", i, plan.t_s[i],
              "x* deviates from the re-integrated dynamics by " + FormatDouble(dev) +
                  " (relative), more than " + FormatDouble(g.o.state_tolerance));
    }
    if (g.tube && !g.naive) {  // a naive plan claims no tube
      const double ef = eta[k * g.o.refine];
      const double under = (ef - plan.eta[i]) / std::max(ef, 1e-300);
      report->max_eta_understatement = std::max(report->max_eta_understatement, under);
      if (under > g.o.eta_tolerance) {
        f->Fail("tube_understated", i, plan.t_s[i],
                "the plan's eta " + FormatDouble(plan.eta[i]) + " is below the re-integrated " +
                    FormatDouble(ef));
      }
    }
  }
}

// The ball tube over the fine interval [k, k+1]: collision-free, in D_x, its feedback ball in
// D_u and U, within delta_u_radius.
void CheckBallInterval(const FineGrid& g, const Eigen::MatrixXd& fx, const Eigen::MatrixXd& fxdot,
                       const std::vector<Eigen::VectorXd>& p, const std::vector<double>& clearance,
                       int k, double bow, double eta_max, const Eigen::VectorXd& u, int i0,
                       double t, Findings* f) {
  const CheckInputs& in = g.in;
  const Workspace& w = g.w;
  const double r = eta_max / g.root_lambda;  // Euclidean radius eta / sqrt(lambda_min_M)
  if (!IntervalFree(w, p[k], p[k + 1], clearance[k], clearance[k + 1], bow, r + w.robot_radius_m)) {
    f->Fail("collision_tube", i0, t,
            "the tube ball of radius " + FormatDouble(r) + " between " + Vec(p[k]) + " and " +
                Vec(p[k + 1]) + " touches an obstacle or the bounds");
  }
  if (!IntervalInside(in.domain->x, fx, fxdot, k, g.h_fine, r, g.all)) {
    f->Fail("domain_tube", i0, t,
            "the tube ball of radius " + FormatDouble(r) +
                " around x* = " + Vec(fx.row(k).transpose()) + " leaves D_x");
  }
  const double r_fb = in.tube->delta_u * r;  // delta_u eta / sqrt(lambda_min_M)
  if (!(r <= in.tube->delta_u_radius)) {
    f->Fail("feedback_ball", i0, t,
            "the tube ball of radius " + FormatDouble(r) + " is wider than delta_u_radius = " +
                FormatDouble(in.tube->delta_u_radius) + ": delta_u is not certified there");
  } else if (!BallInside(in.domain->u, u, r_fb)) {
    f->Fail("feedback_ball", i0, t,
            "the feedback ball of radius " + FormatDouble(r_fb) + " around u* = " + Vec(u) +
                " leaves D_u");
  } else if (((u.array() - r_fb) < in.input_lower.array()).any() ||
             ((u.array() + r_fb) > in.input_upper.array()).any()) {
    f->Fail("feedback_ball", i0, t,
            "the feedback ball of radius " + FormatDouble(r_fb) + " around u* = " + Vec(u) +
                " leaves U");
  }
}

// Every fine point and every fine interval of edge e (its first point is the previous edge's
// last: checked there, except for the first edge): the nominal collision-free, and the tube.
void CheckFineIntervals(const FineGrid& g, int e, const Eigen::MatrixXd& fx,
                        const Eigen::MatrixXd& fxdot, const std::vector<double>& eta,
                        const Eigen::VectorXd& u, CheckReport* report, Findings* f) {
  const Workspace& w = g.w;
  const int i0 = e * g.s;
  std::vector<double> clearance(fx.rows());
  std::vector<Eigen::VectorXd> p(fx.rows());
  for (Eigen::Index k = 0; k < fx.rows(); ++k) {
    p[k].resize(static_cast<Eigen::Index>(g.pos.size()));
    for (std::size_t j = 0; j < g.pos.size(); ++j) p[k][j] = fx(k, g.pos[j]);
    clearance[k] = ClearanceOf(w, p[k]);
  }
  for (int k = (e == 0 ? 0 : 1); k <= g.fine_per_edge; ++k) {
    const double t = g.plan.t_s[i0] + k * g.h_fine;
    const double free_m = clearance[k] - w.robot_radius_m;
    if (!(free_m > 0)) {
      f->Fail("collision_nominal", i0, t,
              "the nominal path at " + Vec(p[k]) + " is in collision or outside the bounds");
    }
    const double r = g.tube ? PositionRadius(eta[k], *g.in.tube) : 0.0;
    report->max_eta = std::max(report->max_eta, eta[k]);
    report->min_clearance_m = std::min(report->min_clearance_m, free_m - r);
  }
  for (int k = 0; k < g.fine_per_edge; ++k) {
    const double t = g.plan.t_s[i0] + k * g.h_fine;
    const double bow = Bow(fxdot, k, g.h_fine, g.pos);
    if (!IntervalFree(w, p[k], p[k + 1], clearance[k], clearance[k + 1], bow, w.robot_radius_m)) {
      f->Fail("collision_nominal", i0, t,
              "the nominal path between " + Vec(p[k]) + " and " + Vec(p[k + 1]) +
                  " may touch an obstacle or the bounds");
    }
    if (!g.tube) continue;
    const double eta_max = std::max(eta[k], eta[k + 1]);
    if (g.in.tube->projections) {
      CheckShapedInterval(g.model, *g.in.tube, g.in, w, fx, fxdot, p, clearance, k, g.h_fine, bow,
                          eta_max, u, i0, t, f);
    } else {
      CheckBallInterval(g, fx, fxdot, p, clearance, k, bow, eta_max, u, i0, t, f);
    }
  }
}

// Edge e re-integrated on the fine grid and checked; *eta_start carries the tube to the next
// edge. False when the re-integration is not finite (the remaining edges are not checked).
bool CheckEdgeOnFineGrid(const FineGrid& g, int e, double* eta_start, Eigen::MatrixXd* fx,
                         Eigen::MatrixXd* fxdot, CheckReport* report, Findings* f) {
  const Plan& plan = g.plan;
  const int i0 = e * g.s;
  const Eigen::VectorXd x0 = plan.x_star.row(i0).transpose();
  const Eigen::VectorXd u = plan.u_star.row(i0).transpose();
  CheckEdgeControl(g, i0, u, f);
  IntegrateRk4(*g.model.dynamics, x0, u, plan.dt_s, g.fine_per_edge, fx, fxdot);
  if (!fx->allFinite() || !fxdot->allFinite()) {  // a hostile or diverging plan: refuse
    f->Fail("dynamics", i0, plan.t_s[i0], "the re-integrated dynamics are not finite on this edge");
    return false;
  }
  const std::vector<double> eta = FineTube(g, *fx, *fxdot, u, *eta_start);
  if (g.tube) {
    if (!std::all_of(eta.begin(), eta.end(), [](double v) { return std::isfinite(v) && v >= 0; })) {
      f->Fail("tube_understated", i0, plan.t_s[i0], "the re-integrated tube is not finite");
      return false;
    }
    *eta_start = eta.back();
  }
  CheckPlanPoints(g, e, *fx, eta, report, f);
  CheckFineIntervals(g, e, *fx, *fxdot, eta, u, report, f);
  report->fine_points += g.fine_per_edge;
  return true;
}

// The failures in the order the header lists the checks.
void SortByCheckOrder(std::vector<CheckFinding>* failures) {
  static const char* kOrder[] = {"provenance",        "start",          "goal",
                                 "control_set",       "dynamics",       "tube_understated",
                                 "collision_nominal", "collision_tube", "domain_tube",
                                 "feedback_ball"};
  auto rank = [](const std::string& name) {
    for (int i = 0; i < 10; ++i) {
      if (name == kOrder[i]) return i;
    }
    return 10;
  };
  std::stable_sort(
      failures->begin(), failures->end(),
      [&](const CheckFinding& a, const CheckFinding& b) { return rank(a.check) < rank(b.check); });
}

}  // namespace

CheckReport CheckPlan(const Plan& plan, const CheckInputs& in, const CheckOptions& o) {
  RefuseUncheckable(plan, in, o);
  const FineGrid g = MakeFineGrid(plan, in, o);
  Findings f;
  CheckReport report;
  report.tube_checked = g.tube;
  CheckProvenance(g, &f);
  CheckStartAndGoal(g, &f);
  double eta_edge_start = g.stationary ? 1.0 : (g.tube ? in.scenario->eta0 : 0.0);
  report.min_clearance_m = std::numeric_limits<double>::infinity();
  report.fine_points = 1;
  Eigen::MatrixXd fx, fxdot;
  for (int e = 0; e < plan.num_edges(); ++e) {
    if (!CheckEdgeOnFineGrid(g, e, &eta_edge_start, &fx, &fxdot, &report, &f)) break;
  }
  report.failures = f.Take();
  SortByCheckOrder(&report.failures);
  return report;
}

}  // namespace safed::planner
