#include "execute/execute.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "controller/tube_monitor.h"
#include "datasets/rollout.h"
#include "planner/propagate.h"

namespace safed::execute {
namespace {

constexpr double kGridTolerance = 1e-9;  // relative, for "an integer multiple of"

// n such that `whole` = n * `part` (to kGridTolerance), or 0.
int Multiple(double whole, double part) {
  const double n = std::round(whole / part);
  if (n < 1 || std::abs(n * part - whole) > kGridTolerance * whole) return 0;
  return static_cast<int>(n);
}

// Median and 99th percentile (nearest rank below) of `values` (sorted in place).
TimeStats Percentiles(std::vector<double>* values) {
  TimeStats t;
  if (values->empty()) return t;
  std::sort(values->begin(), values->end());
  t.median_s = (*values)[values->size() / 2];
  t.p99_s = (*values)[static_cast<std::size_t>(0.99 * static_cast<double>(values->size() - 1))];
  return t;
}

// The nominal trajectory and the tube bound on the control grid.
struct NominalGrid {
  std::vector<double> t_s;
  Eigen::MatrixXd x, u;  // rows: control steps 0..C (C: the plan's final time)
  std::vector<double> eta;
  double max_deviation = 0.0;
};

// The bounded-gain tube's projections hold for the error e = x - x* and feedback u_fb.
bool InsideProjections(const TubeProjections& p, const std::vector<int>& position,
                       const Eigen::VectorXd& e, const Eigen::VectorXd& u_fb, double eta) {
  constexpr double kRoundOff = 1e-9;
  auto within = [&](double v, double bound) { return v <= bound * (1 + kRoundOff) + 1e-12; };
  for (Eigen::Index k = 0; k < e.size(); ++k) {
    if (!within(std::abs(e[k]), eta * p.state[k])) return false;
  }
  double pos2 = 0.0;
  for (int k : position) pos2 += e[k] * e[k];
  if (!within(std::sqrt(pos2), eta * p.position)) return false;
  for (Eigen::Index i = 0; i < u_fb.size(); ++i) {
    if (!within(std::abs(u_fb[i]), eta * p.input[i])) return false;
  }
  return true;
}

NominalGrid BuildNominal(const ExecuteProblem& p, const ExecuteOptions& o) {
  const planner::Plan& plan = *p.plan;
  const Dynamics& dyn = *p.model->dynamics;
  NominalGrid g;
  std::vector<Eigen::VectorXd> xs, us;
  double eta = p.eta0;
  for (int i = 0; i + 1 < plan.num_points(); ++i) {
    const double h = plan.t_s[i + 1] - plan.t_s[i];
    const int steps = Multiple(h, o.control_period_s);
    if (steps == 0) {
      throw InputError("the control period " + FormatDouble(o.control_period_s) +
                           " s does not divide the plan's grid interval " + FormatDouble(h) +
                           " s (at t = " + FormatDouble(plan.t_s[i]) + " s)",
                       "control period");
    }
    const Eigen::VectorXd x0 = plan.x_star.row(i).transpose(), u = plan.u_star.row(i).transpose();
    const planner::EdgeTrajectory edge = planner::IntegrateLearnedDyn(dyn, x0, u, h, steps);
    const std::vector<double> etas = planner::TrkErrBnd(*p.model->metric, *p.model->disturbance,
                                                        p.tube, edge.x, u, h, eta, &edge.xdot);
    for (int j = 0; j < steps; ++j) {
      g.t_s.push_back(plan.t_s[i] + h * j / steps);
      xs.push_back(edge.x.row(j).transpose());
      us.push_back(u);
      g.eta.push_back(etas[j]);
    }
    eta = etas.back();
    const Eigen::VectorXd next = plan.x_star.row(i + 1).transpose();
    g.max_deviation =
        std::max(g.max_deviation, (edge.x.row(steps).transpose() - next).cwiseAbs().maxCoeff() /
                                      (1.0 + next.cwiseAbs().maxCoeff()));
  }
  const int last = plan.num_points() - 1;
  g.t_s.push_back(plan.t_s[last]);
  xs.push_back(plan.x_star.row(last).transpose());
  us.push_back(plan.u_star.row(last).transpose());
  g.eta.push_back(eta);
  g.x.resize(static_cast<Eigen::Index>(xs.size()), plan.state_dim());
  g.u.resize(static_cast<Eigen::Index>(us.size()), plan.input_dim());
  for (std::size_t k = 0; k < xs.size(); ++k) {
    g.x.row(static_cast<Eigen::Index>(k)) = xs[k].transpose();
    g.u.row(static_cast<Eigen::Index>(k)) = us[k].transpose();
  }
  return g;
}

void CheckProblem(const ExecuteProblem& p) {
  SAFED_CHECK(p.plan && p.model && p.system && p.domain,
              "ExecuteProblem needs plan, model, system, domain");
  const planner::Plan& plan = *p.plan;
  if (plan.system != p.model->system) {
    throw CheckRefused(
        "plan is for system '" + plan.system + "', the model for '" + p.model->system + "'",
        "plan: field 'system'");
  }
  if (plan.state_dim() != p.model->nx || plan.input_dim() != p.model->nu ||
      p.system->state_dim() != p.model->nx || p.system->input_dim() != p.model->nu) {
    throw CheckRefused("plan (" + std::to_string(plan.state_dim()) + " states, " +
                           std::to_string(plan.input_dim()) + " inputs), model (" +
                           std::to_string(p.model->nx) + ", " + std::to_string(p.model->nu) +
                           ") and true system (" + std::to_string(p.system->state_dim()) + ", " +
                           std::to_string(p.system->input_dim()) + ") differ in dimension",
                       "plan");
  }
  std::string error;
  if (!p.tube.IsValid(&error)) throw InputError(error, "tube constants");
  if (!(p.eta0 >= 0) || !std::isfinite(p.eta0)) {
    throw InputError("eta0 must be finite and >= 0, got " + FormatDouble(p.eta0), "eta0");
  }
}

// Refuses a control period longer than the one the flat controller's tube is certified for.
void CheckFlatGainPeriod(const ModelBundle& model, const ExecuteOptions& o) {
  // (A flat gain certified for continuous control, period 0, admits no hold at all.)
  if (model.flat_gain &&
      o.control_period_s > model.flat_gain->sampling().control_period_s * (1 + 1e-12)) {
    throw InputError("the control period " + FormatDouble(o.control_period_s) +
                         " s is longer than the " +
                         FormatDouble(model.flat_gain->sampling().control_period_s) +
                         " s the flat controller's tube is certified for",
                     "control period");
  }
}

// Refuses a plan whose x* is not the model's dynamics re-integrated (to the tolerance).
void CheckNominalDeviation(const NominalGrid& nominal, const ExecuteOptions& o) {
  if (nominal.max_deviation > o.nominal_tolerance) {
    throw CheckRefused(
        "the plan's x* is not a solution of the model's dynamics (largest relative "
        "deviation " +
            FormatDouble(nominal.max_deviation) + " > " + FormatDouble(o.nominal_tolerance) + ")",
        "plan: field 'x_star'");
  }
}

// Clears *inside_domain when a nominal x* or u* leaves D, and refuses that unless allowed.
void CheckNominalInDomain(const NominalGrid& nominal, const TrustedDomain& domain,
                          const ExecuteOptions& o, bool* inside_domain) {
  for (Eigen::Index k = 0; k < nominal.x.rows(); ++k) {
    const Eigen::VectorXd xs = nominal.x.row(k).transpose(), us = nominal.u.row(k).transpose();
    if (domain.x.Contains(xs) && domain.u.Contains(us)) continue;
    *inside_domain = false;
    if (!o.allow_outside_domain) {
      throw CheckRefused(std::string("the plan leaves the certified domain: nominal ") +
                             (domain.x.Contains(xs) ? "input u*" : "state x*") +
                             " outside D at t = " + FormatDouble(nominal.t_s[k]) + " s",
                         "plan");
    }
    break;
  }
}

// Counts a simulated state outside D_x and, with a workspace, a state in collision.
void CheckState(const ExecuteProblem& p, const Eigen::VectorXd& state, EventCounts* events) {
  if (!p.domain->x.Contains(state)) ++events->domain_x_exits;
  if (p.workspace && !p.workspace->BallFree(p.workspace->Position(state), 0.0)) {
    ++events->collisions;
  }
}

// Records one control step's tracking error, distance ratio and events; returns its distance.
double MeasureControlStep(const ExecuteProblem& p, const Eigen::VectorXd& x,
                          const Eigen::VectorXd& xs, const ControlStep& step, double eta,
                          std::vector<double>* errors, RunResult* run) {
  const double err = (x - xs).norm();
  const double d = p.tube.stationary ? BoxDistance(*p.tube.projections, x - xs) : step.distance();
  errors->push_back(err);
  const double ratio = eta > 0 ? d / eta : (d > 0 ? std::numeric_limits<double>::infinity() : 0.0);
  run->worst_distance_ratio = std::max(run->worst_distance_ratio, ratio);
  // NaN-aware: a diverged state, distance or tube counts as a violation.
  if (!(d <= eta)) ++run->events.tube_violations;
  if (!(err <= StateRadius(eta, p.tube))) ++run->events.euclidean_violations;
  if (!(std::isfinite(eta) && x.allFinite() && step.u.allFinite())) ++run->events.non_finite;
  if (step.feedback.feasible &&
      step.feedback.u_fb.norm() > p.tube.delta_u * err * (1 + 1e-9) + 1e-12) {
    ++run->events.delta_u_exceeded;  // the certified ||u_fb|| <= delta_u ||x - x*|| failed
  }
  if (p.tube.projections && !InsideProjections(*p.tube.projections, p.model->position_indices,
                                               x - xs, step.feedback.u_fb, eta)) {
    ++run->events.projection_violations;
  }
  if (step.geodesic_status == GeodesicStatus::kFallback) ++run->events.geodesic_fallbacks;
  if (!step.feedback.feasible) ++run->events.infeasible_feedback;
  return d;
}

// The run's goal error at the final state x, and whether it is within mu + the tube radius.
void SetGoalResult(const planner::PlanGoal& goal, const Eigen::VectorXd& x, double eta,
                   const TubeConstants& tube, RunResult* run) {
  const Eigen::VectorXd center = goal.center;
  Eigen::VectorXd at(goal.indices.size());
  for (std::size_t i = 0; i < goal.indices.size(); ++i) at[i] = x[goal.indices[i]];
  run->goal_error = (at - center).norm();
  run->goal_reached = run->goal_error <= goal.mu + StateRadius(eta, tube);
}

// Copies the kept states, nominal states and controls into the rows of the trajectory.
void FillTrajectoryRows(const ModelBundle& model, const std::vector<Eigen::VectorXd>& kept_x,
                        const std::vector<Eigen::VectorXd>& kept_xs,
                        const std::vector<Eigen::VectorXd>& kept_u, RunTrajectory* tr) {
  tr->x.resize(static_cast<Eigen::Index>(kept_x.size()), model.nx);
  tr->x_star.resize(tr->x.rows(), model.nx);
  tr->u.resize(tr->x.rows(), model.nu);
  for (std::size_t k = 0; k < kept_x.size(); ++k) {
    tr->x.row(static_cast<Eigen::Index>(k)) = kept_x[k].transpose();
    tr->x_star.row(static_cast<Eigen::Index>(k)) = kept_xs[k].transpose();
    tr->u.row(static_cast<Eigen::Index>(k)) = kept_u[k].transpose();
  }
}

// Simulates run r, appending its tracking errors and controller times to the pooled ones.
RunResult SimulateRun(const ExecuteProblem& p, const ExecuteOptions& o, const NominalGrid& nominal,
                      int steps, int sim_per_control, int r, std::vector<double>* all_errors,
                      std::vector<double>* all_times) {
  const ModelBundle& model = *p.model;
  const TrueSystem& system = *p.system;
  const TrustedDomain& domain = *p.domain;
  const planner::PlanGoal& goal = p.plan->goal;
  RunResult run;
  run.run = r;
  run.seed = StreamSeed(o.seed, kExecuteStream, static_cast<std::uint64_t>(r));
  Rng rng(run.seed);
  const std::unique_ptr<CcmController> controller_ptr = MakeController(model, p.tube, o.controller);
  CcmController& controller = *controller_ptr;
  std::vector<double> errors, times;
  std::vector<Eigen::VectorXd> kept_x, kept_xs, kept_u;
  Eigen::VectorXd x = nominal.x.row(0).transpose();
  for (int c = 0; c <= steps; ++c) {
    const Eigen::VectorXd xs = nominal.x.row(c).transpose(), us = nominal.u.row(c).transpose();
    CheckState(p, x, &run.events);
    const auto t0 = std::chrono::steady_clock::now();
    const ControlStep step = controller.Compute(xs, us, x);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    const double eta = nominal.eta[c];
    const double d = MeasureControlStep(p, x, xs, step, eta, &errors, &run);
    const Eigen::VectorXd u = c < steps ? step.u : us;
    if (c % o.keep_every == 0 || c == steps) {
      run.trajectory.t_s.push_back(nominal.t_s[c]);
      kept_x.push_back(x);
      kept_xs.push_back(xs);
      kept_u.push_back(u);
      run.trajectory.distance.push_back(d);
      run.trajectory.eta.push_back(eta);
    }
    if (c == steps) {
      SetGoalResult(goal, x, eta, p.tube, &run);
      break;
    }
    if (!domain.u.Contains(u)) ++run.events.domain_u_exits;
    for (int k = 0; k < sim_per_control; ++k) {
      if (k > 0) CheckState(p, x, &run.events);
      const Eigen::VectorXd noise = o.noise_scale * system.SampleNoise(x, rng);
      x = StepHeldNoise(system, x, u, noise, o.sim_dt_s);
    }
  }
  run.tracking_error = Summarize(errors);
  all_errors->insert(all_errors->end(), errors.begin(), errors.end());
  all_times->insert(all_times->end(), times.begin(), times.end());
  run.controller_time = Percentiles(&times);
  FillTrajectoryRows(model, kept_x, kept_xs, kept_u, &run.trajectory);
  return run;
}

// Adds a finished run's goal, worst ratio and events to the summary, then appends the run.
void AddRun(RunResult run, ExecutionSummary* s) {
  s->goals_reached += run.goal_reached;
  s->worst_distance_ratio = std::max(s->worst_distance_ratio, run.worst_distance_ratio);
  s->events += run.events;
  s->runs_with_tube_violation += run.events.tube_violations > 0 ||
                                 run.events.euclidean_violations > 0 || run.events.non_finite > 0;
  s->runs_with_collision += run.events.collisions > 0;
  s->runs_leaving_domain_x += run.events.domain_x_exits > 0;
  s->runs_leaving_domain_u += run.events.domain_u_exits > 0;
  s->runs.push_back(std::move(run));
}

// The pooled tracking error, the goal error over runs and the pooled controller times.
void SummarizeRuns(const std::vector<double>& all_errors, std::vector<double>* all_times,
                   ExecutionSummary* s) {
  s->tracking_error = Summarize(all_errors);
  std::vector<double> goal_errors;
  for (const RunResult& r : s->runs) goal_errors.push_back(r.goal_error);
  s->goal_error = Summarize(goal_errors);
  s->controller_time = Percentiles(all_times);
}

// The status, and the reason naming how many runs left the tube, collided or left D.
void SetStatusAndReason(const ExecuteOptions& o, ExecutionSummary* s) {
  std::vector<std::string> why;
  auto count = [&](int runs_with, int events, const char* what, const char* unit) {
    if (runs_with == 0) return;
    why.push_back(std::to_string(runs_with) + " of " + std::to_string(o.runs) + " runs " + what +
                  " (" + std::to_string(events) + " " + unit + ")");
  };
  const EventCounts& e = s->events;
  count(s->runs_with_tube_violation,
        e.tube_violations + e.euclidean_violations + e.non_finite + e.projection_violations,
        "left the tube (Riemannian or Euclidean check, or a non-finite state)",
        "control-step events");
  count(s->runs_with_collision, e.collisions, "collided", "simulation steps");
  count(s->runs_leaving_domain_x, e.domain_x_exits, "left D_x", "simulation steps");
  count(s->runs_leaving_domain_u, e.domain_u_exits, "left D_u", "control steps");
  s->status = why.empty() ? ExecuteStatus::kInsideTube : ExecuteStatus::kViolated;
  for (std::size_t i = 0; i < why.size(); ++i) s->reason += (i ? "; " : "") + why[i];
  if (why.empty()) {
    s->reason =
        "every run stayed inside its tube and D" +
        std::string(s->collisions_checked ? ", collision-free" : " (collisions not checked)");
  }
}

}  // namespace

const char* ExecuteStatusName(ExecuteStatus status) {
  switch (status) {
    case ExecuteStatus::kInsideTube:
      return "inside_tube";
    case ExecuteStatus::kViolated:
      return "violated";
  }
  return "?";
}

bool ExecuteOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (runs < 1) return fail("runs must be >= 1, got " + std::to_string(runs));
  if (!(sim_dt_s > 0) || !std::isfinite(sim_dt_s)) {
    return fail("the simulation step must be positive, got " + FormatDouble(sim_dt_s));
  }
  if (!(control_period_s > 0) || !std::isfinite(control_period_s)) {
    return fail("the control period must be positive, got " + FormatDouble(control_period_s));
  }
  if (Multiple(control_period_s, sim_dt_s) == 0) {
    return fail("the control period " + FormatDouble(control_period_s) +
                " s must be an integer multiple of the simulation step " + FormatDouble(sim_dt_s) +
                " s");
  }
  if (!(noise_scale >= 0) || !std::isfinite(noise_scale)) {
    return fail("the noise scale must be finite and >= 0, got " + FormatDouble(noise_scale));
  }
  if (keep_every < 1) return fail("keep_every must be >= 1, got " + std::to_string(keep_every));
  if (!(nominal_tolerance > 0)) return fail("the nominal tolerance must be positive");
  return controller.IsValid(error);
}

SeriesStats Summarize(const std::vector<double>& values) {
  SeriesStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  double sum = 0.0;
  for (double v : values) {
    sum += v;
    s.worst = std::max(s.worst, v);
  }
  s.mean = sum / static_cast<double>(values.size());
  double sq = 0.0;
  for (double v : values) sq += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(sq / static_cast<double>(values.size()));
  return s;
}

ExecutionSummary ExecutePlan(const ExecuteProblem& p, const ExecuteOptions& o,
                             const std::function<void(int)>& on_run_done) {
  std::string error;
  if (!o.IsValid(&error)) throw InputError(error, "execute options");
  CheckProblem(p);
  CheckFlatGainPeriod(*p.model, o);
  ExecutionSummary s;
  const NominalGrid nominal = BuildNominal(p, o);
  s.max_nominal_deviation = nominal.max_deviation;
  CheckNominalDeviation(nominal, o);
  CheckNominalInDomain(nominal, *p.domain, o, &s.nominal_inside_domain);
  for (double e : nominal.eta) s.max_eta = std::max(s.max_eta, e);
  s.tube_within_delta_u_radius = StateRadius(s.max_eta, p.tube) <= p.tube.delta_u_radius;
  const int steps = static_cast<int>(nominal.x.rows()) - 1;
  const int sim_per_control = Multiple(o.control_period_s, o.sim_dt_s);
  s.control_steps = steps;
  s.sim_steps_per_control = sim_per_control;
  s.collisions_checked = p.workspace != nullptr;

  std::vector<double> all_errors, all_times;
  for (int r = 0; r < o.runs; ++r) {
    AddRun(SimulateRun(p, o, nominal, steps, sim_per_control, r, &all_errors, &all_times), &s);
    if (on_run_done) on_run_done(r + 1);
  }
  SummarizeRuns(all_errors, &all_times, &s);
  SetStatusAndReason(o, &s);
  return s;
}

EventCounts& EventCounts::operator+=(const EventCounts& o) {
  tube_violations += o.tube_violations;
  euclidean_violations += o.euclidean_violations;
  collisions += o.collisions;
  domain_x_exits += o.domain_x_exits;
  domain_u_exits += o.domain_u_exits;
  geodesic_fallbacks += o.geodesic_fallbacks;
  infeasible_feedback += o.infeasible_feedback;
  non_finite += o.non_finite;
  delta_u_exceeded += o.delta_u_exceeded;
  projection_violations += o.projection_violations;
  return *this;
}

std::string ExecutionSummary::BriefReport() const {
  auto us = [](double s) { return FormatDouble(std::round(s * 1e7) / 10.0) + " us"; };
  const EventCounts& e = events;
  std::string r;
  r += std::string("execution: ") + ExecuteStatusName(status) + ": " + reason + "\n";
  r += "  runs " + std::to_string(runs.size()) + ", " + std::to_string(control_steps) +
       " control steps each (simulation steps per control step: " +
       std::to_string(sim_steps_per_control) + ")\n";
  r += "  tracking error ||x - x*||: mean " + FormatDouble(tracking_error.mean) + ", std " +
       FormatDouble(tracking_error.std) + ", worst " + FormatDouble(tracking_error.worst) + "\n";
  r += "  goal error: mean " + FormatDouble(goal_error.mean) + ", worst " +
       FormatDouble(goal_error.worst) + "; reached (within mu + tube radius) in " +
       std::to_string(goals_reached) + " of " + std::to_string(runs.size()) + " runs\n";
  r += "  d(x, x*) / eta: worst " + FormatDouble(worst_distance_ratio) + " (max eta " +
       FormatDouble(max_eta) + "); tube violations " + std::to_string(e.tube_violations) +
       " control steps in " + std::to_string(runs_with_tube_violation) + " runs; Euclidean " +
       std::to_string(e.euclidean_violations) + "\n";
  if (!tube_within_delta_u_radius) {
    r += "  the tube's Euclidean radius max eta / sqrt(lambda_min_M) exceeds the certificate's "
         "delta_u_radius: delta_u and the feedback ball are not certified there\n";
  }
  r += "  collisions " +
       (collisions_checked ? std::to_string(e.collisions) : std::string("not checked")) +
       ", D_x exits " + std::to_string(e.domain_x_exits) + ", D_u exits " +
       std::to_string(e.domain_u_exits) + ", geodesic fallbacks " +
       std::to_string(e.geodesic_fallbacks) + ", infeasible feedback " +
       std::to_string(e.infeasible_feedback) + ", non-finite " + std::to_string(e.non_finite) +
       ", ||u_fb|| > delta_u ||x - x*|| " + std::to_string(e.delta_u_exceeded) + "\n";
  r += "  controller time per step: median " + us(controller_time.median_s) + ", p99 " +
       us(controller_time.p99_s) + "\n";
  return r;
}

namespace {

nlohmann::json Number(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json Stats(const SeriesStats& s) {
  return {{"mean", Number(s.mean)}, {"std", Number(s.std)}, {"worst", Number(s.worst)}};
}

nlohmann::json Rows(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(Number(m(i, j)));
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::json Times(const TimeStats& t) {
  return {{"median", Number(t.median_s)}, {"p99", Number(t.p99_s)}};
}

// The event counters, merged into `j`.
void AddEvents(const EventCounts& e, nlohmann::json* j) {
  (*j)["tube_violations"] = e.tube_violations;
  (*j)["euclidean_violations"] = e.euclidean_violations;
  (*j)["collisions"] = e.collisions;
  (*j)["domain_x_exits"] = e.domain_x_exits;
  (*j)["domain_u_exits"] = e.domain_u_exits;
  (*j)["geodesic_fallbacks"] = e.geodesic_fallbacks;
  (*j)["infeasible_feedback"] = e.infeasible_feedback;
  (*j)["non_finite"] = e.non_finite;
  (*j)["delta_u_exceeded"] = e.delta_u_exceeded;
  (*j)["projection_violations"] = e.projection_violations;
}

nlohmann::json Values(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(Number(x));
  return a;
}

}  // namespace

nlohmann::json RolloutsJson(const ExecutionSummary& s, const ExecuteProblem& p,
                            const ExecuteOptions& o, const nlohmann::json& provenance) {
  using nlohmann::json;
  const GeodesicOptions& g = o.controller.geodesic;
  json j;
  j["format"] = kRolloutsFormat;
  j["system"] = p.plan->system;
  j["provenance"] = provenance;
  j["options"] = {{"runs", o.runs},
                  {"seed", std::to_string(o.seed)},
                  {"sim_dt_s", o.sim_dt_s},
                  {"control_period_s", o.control_period_s},
                  {"noise_scale", o.noise_scale},
                  {"keep_every", o.keep_every},
                  {"warm_start", o.controller.warm_start},
                  {"geodesic",
                   {{"method", GeodesicMethodName(g.method)},
                    {"degree", g.degree},
                    {"num_nodes", g.num_nodes},
                    {"max_iterations", g.max_iterations},
                    {"tolerance", g.tolerance}}}};
  j["tube"] = planner::TubeToJson(p.tube, p.eta0);
  j["summary"] = {{"status", ExecuteStatusName(s.status)},
                  {"reason", s.reason},
                  {"control_steps", s.control_steps},
                  {"sim_steps_per_control", s.sim_steps_per_control},
                  {"collisions_checked", s.collisions_checked},
                  {"max_nominal_deviation", Number(s.max_nominal_deviation)},
                  {"nominal_inside_domain", s.nominal_inside_domain},
                  {"max_eta", Number(s.max_eta)},
                  {"tube_within_delta_u_radius", s.tube_within_delta_u_radius},
                  {"tracking_error", Stats(s.tracking_error)},
                  {"goal_error", Stats(s.goal_error)},
                  {"goals_reached", s.goals_reached},
                  {"worst_distance_ratio", Number(s.worst_distance_ratio)},
                  {"runs_with_tube_violation", s.runs_with_tube_violation},
                  {"runs_with_collision", s.runs_with_collision},
                  {"runs_leaving_domain_x", s.runs_leaving_domain_x},
                  {"runs_leaving_domain_u", s.runs_leaving_domain_u},
                  {"controller_time_s", Times(s.controller_time)}};
  AddEvents(s.events, &j["summary"]);
  json runs = json::array();
  for (const RunResult& r : s.runs) {
    json run = {{"run", r.run},
                {"seed", std::to_string(r.seed)},
                {"tracking_error", Stats(r.tracking_error)},
                {"goal_error", Number(r.goal_error)},
                {"goal_reached", r.goal_reached},
                {"worst_distance_ratio", Number(r.worst_distance_ratio)},
                {"controller_time_s", Times(r.controller_time)},
                {"trajectory",
                 {{"t_s", Values(r.trajectory.t_s)},
                  {"x", Rows(r.trajectory.x)},
                  {"x_star", Rows(r.trajectory.x_star)},
                  {"u", Rows(r.trajectory.u)},
                  {"distance", Values(r.trajectory.distance)},
                  {"eta", Values(r.trajectory.eta)}}}};
    AddEvents(r.events, &run);
    runs.push_back(std::move(run));
  }
  j["runs"] = std::move(runs);
  return j;
}

}  // namespace safed::execute
