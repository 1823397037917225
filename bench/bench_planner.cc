// Planning time: SAFED RRT, the unsafe and the naive planner on the shipped scenarios
// (datasets/scenarios/*.json) with the shipped bundles models/quad10d and models/crazyflie and
// the certificates reports/generated/*/certificate.json (scripts/reports), and for the jackal,
// whose shipped bundle is refused, the synthetic certified model of the planner tests
// (tests/planner/synthetic_models.h: the shipped learned f with a w that grows on the rough
// patch), over seeds 1..N, and OMPL's ompl::control::RRT (Debian libompl-dev) on the same naive
// problem:
//   - the same propagator: planner/propagate.h Rk4Integrator (one object kept by the OMPL
//     propagator, so its work vectors persist as the planner's do), one OMPL propagation step =
//     one RK4 substep (dt_s / substeps_per_edge), every control held for exactly
//     substeps_per_edge steps, so an OMPL edge is the naive planner's edge;
//   - the same state validity: the nominal position collision-free (robot radius included),
//     checked by OMPL at every substep state (without temporaries);
//   - the same sampling box (D_x; U for the controls), goal bias (goal coordinates set to the
//     goal centre), best-of-k controls (SimpleDirectedControlSampler with k candidates), the
//     same weighted nearest-neighbour distance (OMPL's default GNAT over it), the goal ball
//     tested at edge ends, and the same iteration and wall-time budgets.
// Our planners run without Algorithm 1's progress test (the default), as OMPL's RRT does, so
// OMPL / naive compares implementations of nearly one algorithm: OMPL keeps the candidate
// nearest to the sample if it is valid over its whole duration (with the duration fixed it
// never keeps part of an edge), ours the nearest valid one. The "-prog" rows add the progress
// test. Every run counts, solved or not (an unsolved run
// counts the time it took to use up its budget). Prints per scenario and planner: solved runs,
// median and 90th-percentile planning time, median iterations, the median time of the solved
// runs, the mean time per iteration, and the ratios OMPL / naive and SAFED / naive of the
// median times. One thread. --stats 1 adds the mean refusal counts of our planners (by the
// first failed check); --check 1 runs the independent checker (planner/check.h, not timed) on
// every safed and unsafe plan and counts the plans that fail it (an unsafe plan: any check
// but collision_tube).
//
// Run from the repository root:
//   build/bench/bench_planner [--seeds N] [--scenarios quad10d,crazyflie,jackal]
//                              [--max-iterations M] [--planners safed,naive,...] [--stats 1]
//                              [--check 1] [--kernel reference|avx2_fma] [--kernels 1]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/control/SimpleDirectedControlSampler.h>
#include <ompl/control/SpaceInformation.h>
#include <ompl/control/planners/rrt/RRT.h>
#include <ompl/control/spaces/RealVectorControlSpace.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include "models/bundle.h"
#include "models/components.h"
#include "models/mlp.h"
#include "models/network_kernel.h"
#include "models/safetensors.h"
#include "planner/propagate.h"
#include "planner/rrt.h"
#include "planner/scenario.h"
#include "tests/planner/synthetic_models.h"

namespace {

namespace ob = ompl::base;
namespace oc = ompl::control;
namespace fs = std::filesystem;
using safed::planner::PlannerKind;

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The weighted Euclidean distance on a subset of coordinates (planner/nearest.h's).
class WeightedSubsetSpace : public ob::RealVectorStateSpace {
 public:
  WeightedSubsetSpace(int n, std::vector<int> idx, std::vector<double> w)
      : ob::RealVectorStateSpace(n), idx_(std::move(idx)), w_(std::move(w)) {
    if (w_.empty()) w_.assign(idx_.size(), 1.0);
  }
  double distance(const ob::State* a, const ob::State* b) const override {
    const double* x = a->as<StateType>()->values;
    const double* y = b->as<StateType>()->values;
    double s = 0.0;
    for (std::size_t k = 0; k < idx_.size(); ++k) {
      const double d = w_[k] * x[idx_[k]] - w_[k] * y[idx_[k]];
      s += d * d;
    }
    return std::sqrt(s);
  }

 private:
  std::vector<int> idx_;
  std::vector<double> w_;
};

// One RK4 step per call, by the planner's own integrator object (planner/propagate.h
// Rk4Integrator: the same arithmetic, the same network kernel and the same work vectors kept
// between calls; OMPL propagates one control at a time, so its stages are not batched).
class Rk4Propagator : public oc::StatePropagator {
 public:
  Rk4Propagator(const oc::SpaceInformationPtr& si, const safed::Dynamics& d,
                safed::NetworkKernel kernel)
      : oc::StatePropagator(si),
        d_(d),
        rk4_(d, kernel),
        x_(d.state_dim()),
        u_(d.input_dim()),
        k1_(d.state_dim()),
        out_(d.state_dim()) {}
  void propagate(const ob::State* state, const oc::Control* control, double duration,
                 ob::State* result) const override {
    const int nx = d_.state_dim(), nu = d_.input_dim();
    const double* c = control->as<oc::RealVectorControlSpace::ControlType>()->values;
    const double* in = state->as<ob::RealVectorStateSpace::StateType>()->values;
    for (int i = 0; i < nx; ++i) x_[i] = in[i];
    for (int i = 0; i < nu; ++i) u_[i] = c[i];
    rk4_.SetInput(u_);
    rk4_.Evaluate(x_, &k1_);
    rk4_.Step(x_, k1_, duration, &out_);
    double* out = result->as<ob::RealVectorStateSpace::StateType>()->values;
    for (int i = 0; i < nx; ++i) out[i] = out_[i];
  }

 private:
  const safed::Dynamics& d_;
  mutable safed::planner::Rk4Integrator rk4_;  // OMPL plans on one thread here
  mutable Eigen::VectorXd x_, u_, k1_, out_;
};

// The goal ball in the goal coordinates; goal samples are D_x samples with the goal
// coordinates set to the centre (the naive planner's goal bias).
class GoalBall : public ob::GoalSampleableRegion {
 public:
  GoalBall(const ob::SpaceInformationPtr& si, const safed::planner::PlanGoal& g)
      : ob::GoalSampleableRegion(si), g_(g), sampler_(si->allocStateSampler()) {
    setThreshold(g.mu);
  }
  double distanceGoal(const ob::State* s) const override {
    const double* x = s->as<ob::RealVectorStateSpace::StateType>()->values;
    double d2 = 0.0;
    for (std::size_t i = 0; i < g_.indices.size(); ++i) {
      const double d = x[g_.indices[i]] - g_.center[static_cast<Eigen::Index>(i)];
      d2 += d * d;
    }
    return std::sqrt(d2);
  }
  void sampleGoal(ob::State* s) const override {
    sampler_->sampleUniform(s);
    double* x = s->as<ob::RealVectorStateSpace::StateType>()->values;
    for (std::size_t i = 0; i < g_.indices.size(); ++i) {
      x[g_.indices[i]] = g_.center[static_cast<Eigen::Index>(i)];
    }
  }
  unsigned int maxSampleCount() const override { return 1000000000u; }

 private:
  safed::planner::PlanGoal g_;
  ob::StateSamplerPtr sampler_;
};

struct Run {
  bool solved = false;
  double seconds = 0.0;
  double iterations = 0.0;
  // Ours only: candidate edges refused, by the first failed check (PlanSummary).
  double no_progress = 0, collision = 0, domain = 0, feedback = 0;
};

// --kernel: how every planner, OMPL's included, evaluates a network f.
safed::NetworkKernel g_kernel = safed::FastestNetworkKernel();

Run RunOmpl(const safed::testing::CertifiedProblem& p, std::uint64_t seed,
            std::int64_t max_iterations) {
  safed::planner::PlannerOptions o = p.Options(PlannerKind::kNaive);
  o.network_kernel = g_kernel;
  if (max_iterations > 0) o.max_iterations = max_iterations;
  const safed::planner::PlanProblem prob = p.Problem(PlannerKind::kNaive, seed);
  const int nx = p.model.nx, nu = p.model.nu;
  const std::vector<int> nn =
      o.nearest_indices.empty() ? p.scenario.workspace.position_indices : o.nearest_indices;
  auto space = std::make_shared<WeightedSubsetSpace>(nx, nn, o.nearest_weights);
  ob::RealVectorBounds sb(nx);
  const safed::Region& dx = p.admitted->domain.x;
  for (int i = 0; i < nx; ++i) {
    sb.setLow(i, dx.lower()[i]);
    sb.setHigh(i, dx.upper()[i]);
  }
  space->setBounds(sb);
  auto cspace = std::make_shared<oc::RealVectorControlSpace>(space, nu);
  ob::RealVectorBounds cb(nu);
  for (int i = 0; i < nu; ++i) {
    cb.setLow(i, p.u_lower[i]);
    cb.setHigh(i, p.u_upper[i]);
  }
  cspace->setBounds(cb);
  auto si = std::make_shared<oc::SpaceInformation>(space, cspace);
  si->setStatePropagator(std::make_shared<Rk4Propagator>(si, *p.model.dynamics, o.network_kernel));
  si->setPropagationStepSize(o.dt_s / o.substeps_per_edge);
  si->setMinMaxControlDuration(o.substeps_per_edge, o.substeps_per_edge);
  const safed::planner::Workspace& w = p.scenario.workspace;
  // Without temporaries (the position in a buffer kept by the checker), as ours.
  auto position = std::make_shared<Eigen::VectorXd>(w.dim());
  si->setStateValidityChecker([&w, position](const ob::State* s) {
    const double* x = s->as<ob::RealVectorStateSpace::StateType>()->values;
    for (int j = 0; j < w.dim(); ++j) (*position)[j] = x[w.position_indices[j]];
    return w.BallFree(*position, 0.0);
  });
  const unsigned k = static_cast<unsigned>(o.num_candidate_controls);
  si->setDirectedControlSamplerAllocator([k](const oc::SpaceInformation* s) {
    return std::make_shared<oc::SimpleDirectedControlSampler>(s, k);
  });
  si->setup();
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<> start(space);
  for (int i = 0; i < nx; ++i) start[i] = prob.start[i];
  pdef->addStartState(start);
  pdef->setGoal(std::make_shared<GoalBall>(si, prob.goal));
  oc::RRT rrt(si);
  rrt.setGoalBias(o.goal_bias);
  rrt.setProblemDefinition(pdef);
  rrt.setup();
  ob::IterationTerminationCondition iterations(static_cast<unsigned>(o.max_iterations));
  const auto t0 = std::chrono::steady_clock::now();
  const ob::PlannerStatus status = rrt.solve(ob::plannerOrTerminationCondition(
      ob::timedPlannerTerminationCondition(o.max_wall_time_s > 0 ? o.max_wall_time_s : 1e9),
      iterations));
  Run r;
  r.seconds = Seconds(t0);
  // Only an exact solution counts (an approximate one converts to true: a known trap).
  r.solved = status == ob::PlannerStatus::EXACT_SOLUTION;
  r.iterations = iterations.getTimesCalled();
  return r;
}

bool g_check = false;  // --check 1: the independent checker on every safed and unsafe plan
int g_checked = 0, g_check_failures = 0;

Run RunSafed(const safed::testing::CertifiedProblem& p, PlannerKind kind, std::uint64_t seed,
             std::int64_t max_iterations, bool require_progress = false) {
  safed::planner::PlannerOptions o = p.Options(kind);
  if (max_iterations > 0) o.max_iterations = max_iterations;
  o.require_progress = require_progress;
  o.network_kernel = g_kernel;
  safed::Rng rng(seed);
  const auto t0 = std::chrono::steady_clock::now();
  const safed::planner::PlanResult r = safed::planner::PlanRrt(p.Problem(kind, seed), o, rng);
  Run run;
  run.seconds = Seconds(t0);
  if (g_check && r.plan && kind != PlannerKind::kNaive) {  // not timed
    const safed::planner::CheckReport c = p.Check(*r.plan);
    // An unsafe plan checks collisions on the nominal path only: its tube may collide.
    bool failed = false;
    for (const auto& finding : c.failures) {
      failed = failed || kind == PlannerKind::kSafed || finding.check != "collision_tube";
    }
    if (failed) {
      ++g_check_failures;
      std::fprintf(stderr, "\n%s seed %d: %s", safed::planner::PlannerKindName(kind),
                   static_cast<int>(seed), c.BriefReport().c_str());
    }
    ++g_checked;
  }
  run.solved = r.summary.status == safed::planner::PlanStatus::kSolved;
  run.iterations = static_cast<double>(r.summary.iterations);
  run.no_progress = static_cast<double>(r.summary.rejected_no_progress);
  run.collision = static_cast<double>(r.summary.rejected_collision);
  run.domain = static_cast<double>(r.summary.rejected_domain);
  run.feedback = static_cast<double>(r.summary.rejected_feedback);
  return run;
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

struct Row {
  std::string name;
  std::function<Run(const safed::testing::CertifiedProblem&, std::uint64_t)> run;
  std::vector<Run> runs;
  std::vector<double> Seconds() const {
    std::vector<double> s;
    for (const Run& r : runs) s.push_back(r.seconds);
    return s;
  }
  double Median() const { return Quantile(Seconds(), 0.5); }
};

// The planners, in the order printed. The "-prog" rows add Algorithm 1's progress test
// (PlannerOptions::require_progress, off by default).
std::vector<Row> Planners(std::int64_t max_iterations) {
  auto ours = [max_iterations](PlannerKind kind, bool progress) {
    return [=](const safed::testing::CertifiedProblem& p, std::uint64_t seed) {
      return RunSafed(p, kind, seed, max_iterations, progress);
    };
  };
  return {{"safed", ours(PlannerKind::kSafed, false), {}},
          {"unsafe", ours(PlannerKind::kUnsafe, false), {}},
          {"naive", ours(PlannerKind::kNaive, false), {}},
          {"ompl-rrt",
           [max_iterations](const safed::testing::CertifiedProblem& p, std::uint64_t seed) {
             return RunOmpl(p, seed, max_iterations);
           },
           {}},
          {"safed-prog", ours(PlannerKind::kSafed, true), {}},
          {"naive-prog", ours(PlannerKind::kNaive, true), {}}};
}

const Row* Find(const std::vector<Row>& rows, const std::string& name) {
  for (const Row& r : rows) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

bool g_stats = false;  // --stats 1: also the refusal counts of our planners

void Print(const std::string& scenario, const std::vector<Row>& rows) {
  std::printf("\n%s\n", scenario.c_str());
  std::printf("  %-12s %8s %12s %12s %12s %16s %10s\n", "planner", "solved", "median s", "p90 s",
              "median iter", "median solved s", "us/iter");
  for (const Row& row : rows) {
    std::vector<double> it, solved_s;
    int solved = 0;
    double total_s = 0.0, total_it = 0.0;
    for (const Run& r : row.runs) {
      it.push_back(r.iterations);
      total_s += r.seconds;
      total_it += r.iterations;
      if (r.solved) {
        ++solved;
        solved_s.push_back(r.seconds);
      }
    }
    char solved_median[32] = "-";
    if (!solved_s.empty())
      std::snprintf(solved_median, sizeof solved_median, "%.4f", Quantile(solved_s, 0.5));
    std::printf("  %-12s %4d/%-3zu %12.4f %12.4f %12.0f %16s %10.1f\n", row.name.c_str(), solved,
                row.runs.size(), row.Median(), Quantile(row.Seconds(), 0.9), Quantile(it, 0.5),
                solved_median, 1e6 * total_s / std::max(total_it, 1.0));
  }
  if (g_stats) {
    std::printf(
        "  mean per run, candidate edges refused by: no progress / collision / D_x / "
        "feedback (ours only)\n");
    for (const Row& row : rows) {
      double n = 0, c = 0, d = 0, f = 0, it = 0;
      for (const Run& r : row.runs) {
        n += r.no_progress;
        c += r.collision;
        d += r.domain;
        f += r.feedback;
        it += r.iterations;
      }
      const double m = static_cast<double>(std::max<std::size_t>(row.runs.size(), 1));
      std::printf("  %-12s iterations %.0f: %.0f / %.0f / %.0f / %.0f\n", row.name.c_str(), it / m,
                  n / m, c / m, d / m, f / m);
    }
  }
  auto ratio = [&rows](const char* a, const char* b, const char* label) {
    const Row *ra = Find(rows, a), *rb = Find(rows, b);
    if (ra && rb)
      std::printf("  median time %s / %s = %.2f%s\n", a, b, ra->Median() / rb->Median(), label);
  };
  ratio("ompl-rrt", "naive", " (target >= 1; the same algorithm, the implementations compared)");
  ratio("safed", "naive", " (target <= 2)");
  ratio("unsafe", "naive", "");
  ratio("naive-prog", "naive", " (Algorithm 1's progress test against none)");
  ratio("safed-prog", "safed", "");
}

// The jackal's f (the planner's network: 5 -> 128 -> 256 -> 128 -> 5, softplus) at the
// planner's shapes, one state and the 6 candidates of an iteration, by each kernel, against
// the AVX2/FMA kernel's peak on this machine: its batched product on a cache-resident
// 256 x 256 layer with 6 columns (no activation). GFLOP/s count 2 flops a multiply-add.
void PrintNetworkKernels() {
  const std::string f_path = "models/jackal/f.safetensors";
  const safed::Mlp f = safed::Mlp::FromSafetensors(safed::ReadSafetensors(f_path), f_path);
  double macs = 0.0;
  for (const safed::DenseLayer& l : f.layers()) macs += static_cast<double>(l.weight.size());
  auto time_per_call = [](const std::function<void(int)>& call) {
    int n = 1;
    double s = 0.0;
    while (s < 0.2) {
      n *= 2;
      const auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < n; ++i) call(i);
      s = Seconds(t0);
    }
    return s / n;
  };
  std::printf("network kernels (the jackal's f, %.0f multiply-adds a point)\n", macs);
  Eigen::MatrixXd xs = Eigen::MatrixXd::Constant(5, 6, 0.3), ys;
  Eigen::VectorXd x = xs.col(0), y;
  for (safed::NetworkKernel k :
       {safed::NetworkKernel::kReference, safed::NetworkKernel::kAvx2Fma}) {
    if (!safed::NetworkKernelSupported(k)) continue;
    const double one = time_per_call([&](int i) {
      x[0] = 1e-6 * i;
      f.ForwardInto(x, &y, k);
    });
    const double six = time_per_call([&](int i) {
      xs(0, 0) = 1e-6 * i;
      f.ForwardColumnsInto(xs, &ys, k);
    });
    std::printf("  %-9s one state %6.2f us (%5.1f GFLOP/s), 6 states %6.2f us (%5.1f GFLOP/s)\n",
                safed::NetworkKernelName(k), 1e6 * one, 2 * macs / one * 1e-9, 1e6 * six,
                12 * macs / six * 1e-9);
  }
  if (safed::NetworkKernelSupported(safed::NetworkKernel::kAvx2Fma)) {
    const Eigen::MatrixXd w = Eigen::MatrixXd::Constant(256, 256, 1e-3);
    const Eigen::VectorXd b = Eigen::VectorXd::Zero(256);
    Eigen::MatrixXd a = Eigen::MatrixXd::Constant(256, 6, 0.5), z(256, 6);
    const double peak = time_per_call([&](int i) {
      a(0, 0) = 1e-6 * i;
      safed::kernels::DenseBatchAvx2Fma(w.data(), b.data(), a.data(), 256, 256, 6, z.data());
    });
    std::printf("  peak of the avx2_fma product (256 x 256, 6 columns): %.1f GFLOP/s\n",
                12 * 256 * 256 / peak * 1e-9);
  }
}

// Reads the command-line options into the outputs and the globals; false after an unknown one.
bool ParseOptions(int argc, char** argv, int* seeds, std::int64_t* max_iterations,
                  std::string* scenarios, std::string* only, bool* kernels) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--seeds") {
      *seeds = std::atoi(argv[i + 1]);
    } else if (a == "--scenarios") {
      *scenarios = argv[i + 1];
    } else if (a == "--planners") {
      *only = argv[i + 1];
    } else if (a == "--check") {
      g_check = std::atoi(argv[i + 1]) != 0;
    } else if (a == "--stats") {
      g_stats = std::atoi(argv[i + 1]) != 0;
    } else if (a == "--kernels") {
      *kernels = std::atoi(argv[i + 1]) != 0;
    } else if (a == "--kernel") {
      g_kernel = safed::ParseNetworkKernel(argv[i + 1], "--kernel");
    } else if (a == "--max-iterations") {
      *max_iterations = std::atoll(argv[i + 1]);
    } else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return false;
    }
  }
  return true;
}

// The certified problem of scenario `name` (files written under `dir`); null if unknown.
std::unique_ptr<safed::testing::CertifiedProblem> LoadProblem(const std::string& name,
                                                              const std::string& dir) {
  std::unique_ptr<safed::testing::CertifiedProblem> shipped;
  if (name == "quad10d" || name == "crazyflie") {
    const std::string reports = "reports/generated/" + name;
    shipped = std::make_unique<safed::testing::CertifiedProblem>(
        safed::testing::CertifiedProblem::Shipped{"models/" + name, reports + "/certificate.json",
                                                  reports + "/auditor.pub",
                                                  "datasets/scenarios/" + name + ".json"});
  } else if (name == "jackal") {
    safed::testing::WriteJackalBundle(dir + "/bundle", "models/jackal");
    shipped = std::make_unique<safed::testing::CertifiedProblem>(
        dir, safed::testing::JackalConstants(), "", "datasets/scenarios/jackal.json");
  } else {
    std::fprintf(stderr, "unknown scenario %s\n", name.c_str());
    return nullptr;
  }
  return shipped;
}

}  // namespace

int main(int argc, char** argv) {
  int seeds = 20;
  std::int64_t max_iterations = 0;
  std::string scenarios = "quad10d,crazyflie,jackal", only;
  bool kernels = false;  // --kernels 1: the network kernels' speed first
  if (!ParseOptions(argc, argv, &seeds, &max_iterations, &scenarios, &only, &kernels)) return 2;
  if (seeds < 1) return 2;
  if (kernels) PrintNetworkKernels();
  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  ompl::RNG::setSeed(20261213);  // OMPL seeds every RNG from this one sequence
  const std::string tmp =
      (fs::temp_directory_path() / ("safed_bench_planner_" + std::to_string(::getpid()))).string();
  std::stringstream list(scenarios);
  std::string name;
  while (std::getline(list, name, ',')) {
    const std::string dir = tmp + "/" + name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    // The shipped bundles with the certificates scripts/reports issued for them; the jackal
    // ships no certificate (refused), so its tree plans on the synthetic certified model
    // (the shipped f, a w that grows on the rough patch).
    std::unique_ptr<safed::testing::CertifiedProblem> shipped = LoadProblem(name, dir);
    if (!shipped) return 2;
    const safed::testing::CertifiedProblem& p = *shipped;
    std::vector<Row> rows;
    for (Row& r : Planners(max_iterations)) {
      if (only.empty() || ("," + only + ",").find("," + r.name + ",") != std::string::npos) {
        rows.push_back(std::move(r));
      }
    }
    for (int seed = 1; seed <= seeds; ++seed) {
      for (Row& r : rows) r.runs.push_back(r.run(p, static_cast<std::uint64_t>(seed)));
      std::fprintf(stderr, "\r%s: seed %d of %d", name.c_str(), seed, seeds);
    }
    std::fprintf(stderr, "\n");
    Print(p.scenario.name + " (" + name + ", " + std::to_string(seeds) + " seeds)", rows);
  }
  fs::remove_all(tmp);
  if (g_check) {
    std::printf(
        "\nindependent checker: %d of %d safed/unsafe plans failed (unsafe: a check other "
        "than collision_tube)\n",
        g_check_failures, g_checked);
  }
  return 0;
}
