#include "planner/plan.h"

#include <cmath>

#include "common/error.h"
#include "common/file_io.h"
#include "common/sha256.h"
#include "common/strict_json.h"

namespace safed::planner {

using nlohmann::json;
using strict::StrictObject;

const char* PlannerKindName(PlannerKind kind) {
  switch (kind) {
    case PlannerKind::kSafed:
      return "safed";
    case PlannerKind::kUnsafe:
      return "unsafe";
    case PlannerKind::kNaive:
      return "naive";
  }
  return "?";
}

PlannerKind ParsePlannerKind(const std::string& text, const std::string& where) {
  for (PlannerKind k : {PlannerKind::kSafed, PlannerKind::kUnsafe, PlannerKind::kNaive}) {
    if (text == PlannerKindName(k)) return k;
  }
  throw InputError("unknown planner '" + text + "' (safed, unsafe, naive)", where);
}

const char* PlanStatusName(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSolved:
      return "solved";
    case PlanStatus::kNoPlanWithinBudget:
      return "no_plan_within_budget";
    case PlanStatus::kStartInvalid:
      return "start_invalid";
    case PlanStatus::kGoalInvalid:
      return "goal_invalid";
    case PlanStatus::kTubeCannotFit:
      return "tube_cannot_fit";
  }
  return "?";
}

namespace {

json Row(const Eigen::MatrixXd& m, Eigen::Index i) {
  json r = json::array();
  for (Eigen::Index j = 0; j < m.cols(); ++j) r.push_back(m(i, j));
  return r;
}

json Rows(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) rows.push_back(Row(m, i));
  return rows;
}

// Stores `m` in `*error` (when given) and returns false.
bool Fail(std::string* error, const std::string& m) {
  if (error) *error = m;
  return false;
}

// The header: system, digests, certificate and tube presence, iterations, dt_s and substeps.
bool IsValidHeader(const Plan& p, std::string* error) {
  const bool naive = p.planner == PlannerKind::kNaive;
  if (p.system.empty()) return Fail(error, "system: empty");
  if (!IsSha256Hex(p.model_sha256))
    return Fail(error, "model.sha256: not a lowercase sha256 hex digest");
  if (!IsSha256Hex(p.scenario.sha256))
    return Fail(error, "scenario.sha256: not a sha256 hex digest");
  if (p.certificate.has_value() == naive) {
    return Fail(error, naive ? "certificate: a naive plan has no certificate"
                             : "certificate: required for a safed or unsafe plan");
  }
  if (p.certificate && !IsSha256Hex(p.certificate->sha256)) {
    return Fail(error, "certificate.sha256: not a sha256 hex digest");
  }
  if (p.tube.has_value() == naive) {
    return Fail(error, naive ? "tube: a naive plan has no tube"
                             : "tube: required for a safed or unsafe plan");
  }
  std::string why;
  if (p.tube && !p.tube->IsValid(&why)) return Fail(error, "tube: " + why);
  if (p.iterations < 0) return Fail(error, "iterations: negative");
  if (!(p.dt_s > 0) || !std::isfinite(p.dt_s)) return Fail(error, "dt_s: must be positive");
  if (p.substeps_per_edge < 1) return Fail(error, "substeps_per_edge: must be at least 1");
  return true;
}

// The time grid, x_star, u_star and eta: sizes, finiteness, the grid and u* constant per edge.
bool IsValidTrajectory(const Plan& p, std::string* error) {
  const bool naive = p.planner == PlannerKind::kNaive;
  const int n = p.num_points();
  if (n < 2 || (n - 1) % p.substeps_per_edge != 0) {
    return Fail(error,
                "t_s: the number of points minus one must be a positive multiple of "
                "substeps_per_edge");
  }
  if (p.x_star.rows() != n || p.u_star.rows() != n || static_cast<int>(p.eta.size()) != n) {
    return Fail(error, "x_star, u_star, eta: need as many rows as t_s");
  }
  if (p.x_star.cols() < 1 || p.u_star.cols() < 1) return Fail(error, "x_star, u_star: no columns");
  if (!p.x_star.allFinite() || !p.u_star.allFinite())
    return Fail(error, "x_star, u_star: not finite");
  if (p.t_s[0] != 0.0) return Fail(error, "t_s[0]: must be 0");
  const double h = p.dt_s / p.substeps_per_edge;
  for (int i = 1; i < n; ++i) {
    if (!(p.t_s[i] > p.t_s[i - 1]) || !std::isfinite(p.t_s[i])) {
      return Fail(error, "t_s[" + std::to_string(i) + "]: the grid must increase");
    }
    if (std::abs(p.t_s[i] - i * h) > 1e-9 * (1.0 + i * h)) {
      return Fail(error, "t_s[" + std::to_string(i) + "]: not i * dt_s / substeps_per_edge");
    }
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(p.eta[i]) || p.eta[i] < 0) {
      return Fail(error, "eta[" + std::to_string(i) + "]: must be finite and >= 0");
    }
    if (naive && p.eta[i] != 0)
      return Fail(error, "eta[" + std::to_string(i) + "]: 0 for a naive plan");
  }
  for (int i = 0; i + 1 < n; ++i) {
    const int edge_start = (i / p.substeps_per_edge) * p.substeps_per_edge;
    if (p.u_star.row(i) != p.u_star.row(edge_start)) {
      return Fail(error, "u_star[" + std::to_string(i) + "]: u* must be constant over each edge");
    }
  }
  if (p.u_star.row(n - 1) != p.u_star.row(n - 2)) {
    return Fail(error,
                "u_star[" + std::to_string(n - 1) + "]: the last row must repeat the one before");
  }
  return true;
}

// The goal ball, and eta0 against eta[0].
bool IsValidGoal(const Plan& p, std::string* error) {
  if (p.goal.indices.empty() || static_cast<int>(p.goal.indices.size()) != p.goal.center.size()) {
    return Fail(error, "goal: indices and center must have the same, positive, size");
  }
  for (int k : p.goal.indices) {
    if (k < 0 || k >= p.state_dim())
      return Fail(error, "goal.indices: out of range " + std::to_string(k));
  }
  if (!p.goal.center.allFinite() || !(p.goal.mu > 0) || !std::isfinite(p.goal.mu)) {
    return Fail(error, "goal: center must be finite and mu positive");
  }
  if (!std::isfinite(p.eta0) || p.eta0 < 0 || p.eta0 != p.eta[0]) {
    return Fail(error, "tube.eta0: must be finite, >= 0 and equal eta[0]");
  }
  return true;
}

// The optional tree: consistent sizes, finite states, parents preceding their nodes, eta >= 0.
bool IsValidTree(const Plan& p, std::string* error) {
  if (p.tree) {
    const int m = static_cast<int>(p.tree->parent.size());
    if (m < 1 || p.tree->states.rows() != m || static_cast<int>(p.tree->eta.size()) != m ||
        p.tree->states.cols() != p.state_dim()) {
      return Fail(error,
                  "tree: parent, states and eta need the same number of nodes, states nx wide");
    }
    if (!p.tree->states.allFinite()) return Fail(error, "tree.states: not finite");
    for (int i = 0; i < m; ++i) {
      const int par = p.tree->parent[i];
      if ((i == 0 && par != -1) || (i > 0 && (par < 0 || par >= i))) {
        return Fail(error, "tree.parent[" + std::to_string(i) +
                               "]: the root is node 0 (parent -1); " +
                               "every other parent precedes its node");
      }
      if (!std::isfinite(p.tree->eta[i]) || p.tree->eta[i] < 0) {
        return Fail(error, "tree.eta[" + std::to_string(i) + "]: must be finite and >= 0");
      }
    }
  }
  return true;
}

}  // namespace

bool IsValidPlan(const Plan& p, std::string* error) {
  return IsValidHeader(p, error) && IsValidTrajectory(p, error) && IsValidGoal(p, error) &&
         IsValidTree(p, error);
}

namespace {

nlohmann::json ProjectionsToJson(const std::optional<TubeProjections>& p) {
  if (!p) return nullptr;
  auto vec = [](const Eigen::VectorXd& v) {
    return std::vector<double>(v.data(), v.data() + v.size());
  };
  return {{"state", vec(p->state)},
          {"position", p->position},
          {"input", vec(p->input)},
          {"feedback_norm", p->feedback_norm},
          {"flat_input",
           p->flat_input.size() ? nlohmann::json(vec(p->flat_input)) : nlohmann::json(nullptr)}};
}

std::optional<TubeProjections> ProjectionsFromJson(StrictObject& t, int nx, int nu) {
  if (t.Take("projections").is_null()) return std::nullopt;
  StrictObject p = t.Object("projections");
  TubeProjections out;
  out.state = p.Vector("state", nx);
  out.position = p.Number("position");
  out.input = p.Vector("input", nu);
  out.feedback_norm = p.Number("feedback_norm");
  if (!p.Take("flat_input").is_null()) out.flat_input = p.Vector("flat_input", nu);
  p.Finish();
  return out;
}

}  // namespace

nlohmann::json TubeToJson(const TubeConstants& c, double eta0) {
  return {{"lambda", c.lambda},
          {"phi", c.phi},
          {"L_Thetaw", c.l_theta_w},
          {"delta_u", c.delta_u},
          {"lambda_min_M", c.lambda_min_m},
          {"delta_u_radius", std::isfinite(c.delta_u_radius) ? nlohmann::json(c.delta_u_radius)
                                                             : nlohmann::json(nullptr)},
          {"projections", ProjectionsToJson(c.projections)},
          {"stationary", c.stationary},
          {"eta0", eta0}};
}

std::string PlanToJsonText(const Plan& p) {
  std::string error;
  SAFED_CHECK(IsValidPlan(p, &error), "writing an invalid plan: " + error);
  json j = {{"format", kPlanFormat},
            {"system", p.system},
            {"planner", PlannerKindName(p.planner)},
            {"seed", std::to_string(p.seed)},
            {"status", PlanStatusName(p.status)},
            {"iterations", p.iterations},
            {"model", {{"sha256", p.model_sha256}}},
            {"scenario", {{"name", p.scenario.name}, {"sha256", p.scenario.sha256}}},
            {"dt_s", p.dt_s},
            {"substeps_per_edge", p.substeps_per_edge},
            {"t_s", p.t_s},
            {"x_star", Rows(p.x_star)},
            {"u_star", Rows(p.u_star)},
            {"eta", p.eta}};
  if (p.certificate) {
    j["certificate"] = {{"sha256", p.certificate->sha256}, {"id", p.certificate->certificate_id}};
  }
  if (p.tube) j["tube"] = TubeToJson(*p.tube, p.eta0);
  j["goal"] = {{"indices", p.goal.indices},
               {"center", std::vector<double>(p.goal.center.data(),
                                              p.goal.center.data() + p.goal.center.size())},
               {"mu", p.goal.mu}};
  if (p.tree) {
    j["tree"] = {
        {"parent", p.tree->parent}, {"states", Rows(p.tree->states)}, {"eta", p.tree->eta}};
  }
  return strict::JsonText(j);
}

namespace {

// Refuses any format but the current one, naming what older formats lack.
void CheckPlanFormat(StrictObject* o) {
  if (const std::string format = o->String("format"); format != kPlanFormat) {
    o->Fail("format", "'" + format + "' is not '" + kPlanFormat + "'" +
                          (format == "safed-plan/1" || format == "safed-plan/2"
                               ? " (" + format + " has no " +
                                     (format == "safed-plan/1" ? "tube projections"
                                                               : "stationary tube flag") +
                                     "; plan again with `safed plan`)"
                               : std::string()));
  }
}

// The "status" member: one of the PlanStatus names.
void ReadPlanStatus(StrictObject* o, Plan* p) {
  const std::string status = o->String("status");
  bool known = false;
  for (PlanStatus s :
       {PlanStatus::kSolved, PlanStatus::kNoPlanWithinBudget, PlanStatus::kStartInvalid,
        PlanStatus::kGoalInvalid, PlanStatus::kTubeCannotFit}) {
    if (status == PlanStatusName(s)) {
      p->status = s;
      known = true;
    }
  }
  if (!known) o->Fail("status", "unknown status '" + status + "'");
}

// The "model", "scenario" and optional "certificate" references.
void ReadPlanRefs(StrictObject* o, Plan* p) {
  {
    StrictObject m = o->Object("model");
    p->model_sha256 = m.String("sha256");
    m.Finish();
  }
  {
    StrictObject s = o->Object("scenario");
    p->scenario.name = s.String("name");
    p->scenario.sha256 = s.String("sha256");
    s.Finish();
  }
  if (o->Has("certificate")) {
    StrictObject c = o->Object("certificate");
    p->certificate = PlanCertificateRef{c.String("sha256"), c.String("id")};
    c.Finish();
  }
}

// The optional "tube" member: the certified constants and eta0.
void ReadPlanTube(StrictObject* o, Plan* p) {
  if (o->Has("tube")) {
    StrictObject t = o->Object("tube");
    TubeConstants c;
    c.lambda = t.Number("lambda");
    c.phi = t.Number("phi");
    c.l_theta_w = t.Number("L_Thetaw");
    c.delta_u = t.Number("delta_u");
    c.lambda_min_m = t.Number("lambda_min_M");
    if (const nlohmann::json& r = t.Take("delta_u_radius"); !r.is_null()) {
      if (!r.is_number() || !(r.get<double>() > 0)) {
        t.Fail("delta_u_radius", "must be a number > 0, or null (no limit)");
      }
      c.delta_u_radius = r.get<double>();
    }
    c.projections = ProjectionsFromJson(t, static_cast<int>(p->x_star.cols()),
                                        static_cast<int>(p->u_star.cols()));
    c.stationary = t.Bool("stationary");
    p->eta0 = t.Number("eta0");
    t.Finish();
    p->tube = c;
  }
}

// The "goal" ball and the optional "tree".
void ReadPlanGoalAndTree(StrictObject* o, Plan* p) {
  {
    StrictObject g = o->Object("goal");
    p->goal.indices = g.Integers("indices");
    p->goal.center = g.Vector("center", static_cast<int>(p->goal.indices.size()));
    p->goal.mu = g.Number("mu");
    g.Finish();
  }
  if (o->Has("tree")) {
    StrictObject t = o->Object("tree");
    PlanTree tree;
    tree.parent = t.Integers("parent");
    const int m = static_cast<int>(tree.parent.size());
    tree.states = t.Rows("states", m, static_cast<int>(p->x_star.cols()));
    tree.eta = t.Numbers("eta", m);
    t.Finish();
    p->tree = std::move(tree);
  }
}

}  // namespace

Plan PlanFromJsonText(const std::string& text, const std::string& where) {
  const json j = strict::ParseJsonText(text, where);
  StrictObject o(j, where, "");
  CheckPlanFormat(&o);
  Plan p;
  p.system = o.String("system");
  p.planner = ParsePlannerKind(o.String("planner"), o.Where("planner"));
  p.seed = o.Uint64String("seed");
  ReadPlanStatus(&o, &p);
  p.iterations = o.Integer("iterations");
  ReadPlanRefs(&o, &p);
  p.dt_s = o.Number("dt_s");
  const std::int64_t substeps = o.Integer("substeps_per_edge");
  if (substeps < 1 || substeps > 1000000) o.Fail("substeps_per_edge", "must be in [1, 10^6]");
  p.substeps_per_edge = static_cast<int>(substeps);
  p.t_s = o.Numbers("t_s");
  const int n = static_cast<int>(p.t_s.size());
  p.x_star = o.Rows("x_star", n);
  p.u_star = o.Rows("u_star", n);
  p.eta = o.Numbers("eta", n);
  ReadPlanTube(&o, &p);
  ReadPlanGoalAndTree(&o, &p);
  o.Finish();
  std::string error;
  if (!IsValidPlan(p, &error)) {
    const auto colon = error.find(':');
    throw InputError(error.substr(colon == std::string::npos ? 0 : colon + 2),
                     where + ": field '" + error.substr(0, colon) + "'");
  }
  return p;
}

Plan ReadPlan(const std::string& path) { return PlanFromJsonText(ReadFileBytes(path), path); }

void WritePlan(const std::string& path, const Plan& plan) {
  WriteFileAtomic(path, PlanToJsonText(plan));
}

MonitoredPlan MonitoredPlanOf(const Plan& plan) {
  if (!plan.tube) throw InputError("a naive plan has no certified tube to monitor", "plan");
  return {plan.t_s, plan.x_star, plan.u_star, plan.eta, *plan.tube};
}

}  // namespace safed::planner
