// The bounded-gain CCM synthesis (learn.h, "bounded-gain CCM"; docs/tracking.md, "Synthesis"):
// a constant body-frame W and a linear feedback K = Y W^-1 from one semidefinite program per
// rate, solved by SDPA, and the search over the rate.
//
// This is the only translation unit that includes SDPA. Its headers say `using namespace std`
// and its error macro calls exit(): every problem is validated here before SDPA sees it, and
// everything below names std:: explicitly. Solves are serialised by a process-wide mutex.
#include <dlfcn.h>
#include <sdpa_call.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <mutex>

#include "common/error.h"
#include "learn/learn.h"

namespace safed::learn {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// OpenBLAS (Debian's default BLAS, and what libblas.so.3 usually resolves to) spins worker
// threads on the small matrices SDPA passes it: on two cores most of a solve's time went to
// sched_yield. While alive this sets OpenBLAS to one thread, then restores its count. The
// functions are looked up at run time, so another BLAS (no such symbols) is left alone.
class SingleThreadedOpenBlas {
 public:
  SingleThreadedOpenBlas() {
    set_ = reinterpret_cast<void (*)(int)>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
    const auto get = reinterpret_cast<int (*)()>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
    if (set_ == nullptr || get == nullptr) {
      set_ = nullptr;
      return;
    }
    saved_ = get();
    set_(1);
  }
  ~SingleThreadedOpenBlas() {
    if (set_ != nullptr) set_(saved_);
  }
  SingleThreadedOpenBlas(const SingleThreadedOpenBlas&) = delete;
  SingleThreadedOpenBlas& operator=(const SingleThreadedOpenBlas&) = delete;

 private:
  void (*set_)(int) = nullptr;
  int saved_ = 1;
};

void ValidateSdp(const SdpProblem& p) {
  const std::string where = "SDP for SDPA";
  const int nvar = static_cast<int>(p.c.size());
  if (nvar < 1 || !p.c.allFinite()) throw InputError("c must be finite with >= 1 entry", where);
  if (p.blocks.empty()) throw InputError("no blocks", where);
  for (std::size_t l = 0; l < p.blocks.size(); ++l) {
    const SdpBlock& b = p.blocks[l];
    const std::string at = where + ", block " + std::to_string(l);
    if (b.size < 1) throw InputError("block size " + std::to_string(b.size) + " < 1", at);
    if (static_cast<int>(b.f.size()) != nvar + 1) {
      throw InputError("block has " + std::to_string(b.f.size()) + " matrices, needs " +
                           std::to_string(nvar + 1) + " (F_0 and one per variable)",
                       at);
    }
    for (const Eigen::MatrixXd& f : b.f) {
      if (f.rows() != b.size || f.cols() != b.size || !f.allFinite()) {
        throw InputError(
            "a matrix is not finite and " + std::to_string(b.size) + " x " + std::to_string(b.size),
            at);
      }
    }
  }
}

}  // namespace

SdpSolution SolveSdpWithSdpa(const SdpProblem& p, const SdpaSettings& settings) {
  ValidateSdp(p);
  if (settings.max_iterations < 1 || !(settings.epsilon > 0.0 && settings.epsilon < 1.0) ||
      !(settings.lambda_star > 0.0) || !std::isfinite(settings.lambda_star)) {
    throw InputError(
        "SDPA settings: max_iterations >= 1, epsilon in (0, 1), lambda_star > 0 required", "sdpa");
  }
  static std::mutex sdpa_mutex;
  std::lock_guard<std::mutex> lock(sdpa_mutex);
  const SingleThreadedOpenBlas blas_threads;
  const auto start = std::chrono::steady_clock::now();
  const int nvar = static_cast<int>(p.c.size());
  const int nblock = static_cast<int>(p.blocks.size());
  SDPA sdpa;
  sdpa.setDisplay(nullptr);
  sdpa.setResultFile(nullptr);
  sdpa.setParameterType(settings.stable_but_slow ? SDPA::PARAMETER_STABLE_BUT_SLOW
                                                 : SDPA::PARAMETER_DEFAULT);
  // setParameterType resets every parameter: the others are set after it.
  sdpa.setParameterMaxIteration(settings.max_iterations);
  sdpa.setParameterEpsilonStar(settings.epsilon);
  sdpa.setParameterEpsilonDash(settings.epsilon);
  sdpa.setParameterLambdaStar(settings.lambda_star);
  sdpa.setNumThreads(1);
  sdpa.inputConstraintNumber(nvar);
  sdpa.inputBlockNumber(nblock);
  for (int l = 0; l < nblock; ++l) {
    const SdpBlock& b = p.blocks[static_cast<std::size_t>(l)];
    sdpa.inputBlockSize(l + 1, b.size);
    sdpa.inputBlockType(l + 1, b.diagonal ? SDPA::LP : SDPA::SDP);
  }
  sdpa.initializeUpperTriangleSpace();
  for (int k = 0; k < nvar; ++k) sdpa.inputCVec(k + 1, p.c[k]);
  for (int l = 0; l < nblock; ++l) {
    const SdpBlock& b = p.blocks[static_cast<std::size_t>(l)];
    for (int k = 0; k <= nvar; ++k) {
      const Eigen::MatrixXd& f = b.f[static_cast<std::size_t>(k)];
      for (int i = 0; i < b.size; ++i) {
        for (int j = i; j < (b.diagonal ? i + 1 : b.size); ++j) {
          const double v = 0.5 * (f(i, j) + f(j, i));
          if (v != 0.0) sdpa.inputElement(k, l + 1, i + 1, j + 1, v);
        }
      }
    }
  }
  sdpa.initializeUpperTriangle();
  sdpa.initializeSolve();
  sdpa.solve();
  SdpSolution out;
  out.x = Eigen::Map<const Eigen::VectorXd>(sdpa.getResultXVec(), nvar);
  char phase[64] = {0};
  sdpa.getPhaseString(phase);
  out.phase = phase;
  out.phase.erase(out.phase.find_last_not_of(' ') + 1);
  const SDPA::PhaseType value = sdpa.getPhaseValue();
  out.optimal = value == SDPA::pdOPT;
  out.primal_feasible = out.optimal || value == SDPA::pFEAS || value == SDPA::pdFEAS;
  out.iterations = sdpa.getIteration();
  out.primal_objective = sdpa.getPrimalObj();
  out.dual_objective = sdpa.getDualObj();
  sdpa.terminate();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

// ---------------------------------------------------------------- options, summary
bool GainSdpOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why != nullptr) *why = m;
    return false;
  };
  if (!(margin > 0.0) || !std::isfinite(margin)) return fail("margin must be > 0");
  if (!(w_min > 0.0 && w_max > w_min) || !std::isfinite(w_max)) {
    return fail("w_min, w_max: 0 < w_min < w_max < inf required");
  }
  if (!(lambda_lo > 0.0 && lambda_hi >= lambda_lo) || !std::isfinite(lambda_hi)) {
    return fail("lambda_lo, lambda_hi: 0 < lambda_lo <= lambda_hi < inf required");
  }
  if (lambda_grid < 1) return fail("lambda_grid must be >= 1");
  if (refine_iterations < 0) return fail("refine_iterations must be >= 0");
  if (sdpa.max_iterations < 1) return fail("sdpa.max_iterations must be >= 1");
  if (!(sdpa.epsilon > 0.0 && sdpa.epsilon < 1.0)) return fail("sdpa.epsilon must be in (0, 1)");
  if (!(sdpa.lambda_star > 0.0) || !std::isfinite(sdpa.lambda_star)) {
    return fail("sdpa.lambda_star must be > 0");
  }
  return true;
}

std::string ToString(GainSdpStatus status) {
  switch (status) {
    case GainSdpStatus::kFeasible:
      return "FEASIBLE";
    case GainSdpStatus::kInfeasible:
      return "INFEASIBLE";
    case GainSdpStatus::kSolverFailure:
      return "SOLVER_FAILURE";
  }
  return "UNKNOWN";
}

std::string GainSdpSummary::BriefReport() const {
  return "bounded-gain SDP: " + ToString(status) + " (" + message + "); SDPA phase " + sdpa_phase +
         ", " + std::to_string(iterations) + " iterations; " + std::to_string(rates) + " rates, " +
         std::to_string(solves) + " solves (" + std::to_string(retries) + " retries), " +
         std::to_string(total_iterations) + " iterations, " + Fmt("%.3g", solve_seconds) + " s";
}

// ---------------------------------------------------------------- evaluation
namespace {

void ValidateProblem(const GainSdpProblem& p) {
  const std::string where = "bounded-gain SDP problem";
  const Eigen::Index n = p.b.rows(), m = p.b.cols();
  if (n < 1 || m < 1 || !p.b.allFinite()) throw InputError("B must be finite n x m", where);
  if (p.a_set.empty()) throw InputError("a_set is empty", where);
  for (const Eigen::MatrixXd& a : p.a_set) {
    if (a.rows() != n || a.cols() != n || !a.allFinite()) {
      throw InputError(
          "a_set: every A_i must be finite " + std::to_string(n) + " x " + std::to_string(n),
          where);
    }
  }
  bool nonzero = false;
  for (const Eigen::VectorXd& d : p.disturbance_vertices) {
    if (d.size() != n || !d.allFinite()) {
      throw InputError("disturbance_vertices: each must be finite of size " + std::to_string(n),
                       where);
    }
    nonzero = nonzero || d.squaredNorm() > 0.0;
  }
  if (!nonzero) throw InputError("disturbance_vertices: none, or all zero", where);
  for (const OutputGroup& g : p.groups) {
    std::vector<int> idx = g.indices;
    std::sort(idx.begin(), idx.end());
    const bool distinct = std::adjacent_find(idx.begin(), idx.end()) == idx.end();
    if (idx.empty() || idx.front() < 0 || idx.back() >= n || !distinct) {
      throw InputError(
          "groups: '" + g.name + "' needs distinct state indices in [0, " + std::to_string(n) + ")",
          where);
    }
    if (!(g.target > 0.0) || !std::isfinite(g.target)) {
      throw InputError("groups: '" + g.name + "' target must be > 0", where);
    }
  }
  if (p.input_targets.size() != m || !p.input_targets.allFinite() ||
      !(p.input_targets.array() > 0.0).all()) {
    throw InputError("input_targets: " + std::to_string(m) + " values > 0 required", where);
  }
}

Eigen::MatrixXd Rows(const Eigen::MatrixXd& w, const std::vector<int>& idx) {
  Eigen::MatrixXd out(idx.size(), idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i)
    for (std::size_t j = 0; j < idx.size(); ++j) out(i, j) = w(idx[i], idx[j]);
  return out;
}

double MaxEig(const Eigen::MatrixXd& s) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()),
                                                        Eigen::EigenvaluesOnly)
      .eigenvalues()
      .maxCoeff();
}

}  // namespace

double ClosedLoopMaxEigenvalue(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                               const Eigen::MatrixXd& w, const Eigen::MatrixXd& k, double lambda) {
  const Eigen::MatrixXd acl_w = (a + b * k) * w;
  return MaxEig(acl_w + acl_w.transpose() + 2.0 * lambda * w);
}

GainDesignEvaluation EvaluateGainDesign(const GainSdpProblem& p, const Eigen::MatrixXd& w,
                                        const Eigen::MatrixXd& k, double lambda) {
  ValidateProblem(p);
  const Eigen::Index n = p.b.rows(), m = p.b.cols();
  const std::string where = "bounded-gain design";
  if (w.rows() != n || w.cols() != n || k.rows() != m || k.cols() != n || !w.allFinite() ||
      !k.allFinite() || !(lambda > 0.0)) {
    throw InputError("W (n x n), K (m x n) finite and lambda > 0 required", where);
  }
  const Eigen::MatrixXd ws = 0.5 * (w + w.transpose());
  const Eigen::VectorXd eig =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(ws, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(eig(0) > 0.0)) throw InputError("W is not positive definite", where);
  GainDesignEvaluation e;
  e.w_eig_min = eig(0);
  e.w_eig_max = eig(n - 1);
  const Eigen::LLT<Eigen::MatrixXd> llt(ws);
  for (const Eigen::VectorXd& d : p.disturbance_vertices) {
    e.disturbance_norm = std::max(e.disturbance_norm, std::sqrt(d.dot(llt.solve(d))));
  }
  e.eta_ss = e.disturbance_norm / lambda;
  for (const OutputGroup& g : p.groups) {
    e.group_extents.push_back(e.eta_ss * std::sqrt(std::max(0.0, MaxEig(Rows(ws, g.indices)))));
    e.max_ratio = std::max(e.max_ratio, e.group_extents.back() / g.target);
  }
  const Eigen::MatrixXd kwk = k * ws * k.transpose();
  for (Eigen::Index i = 0; i < m; ++i) {
    e.input_extents.push_back(e.eta_ss * std::sqrt(std::max(0.0, kwk(i, i))));
    e.max_ratio = std::max(e.max_ratio, e.input_extents.back() / p.input_targets[i]);
  }
  e.max_eig_closed_loop = -kInf;
  for (const Eigen::MatrixXd& a : p.a_set) {
    e.max_eig_closed_loop =
        std::max(e.max_eig_closed_loop, ClosedLoopMaxEigenvalue(a, p.b, ws, k, lambda));
  }
  return e;
}

// ---------------------------------------------------------------- the SDP at one rate
namespace {

// The variables x (SDPA's, 0-based here): the upper triangle of W~ row by row, then Y~ row by
// row (m x n), then tau. `one` multiplies every constant term, so that an expression evaluated
// at (x = 0, one = 1) is its constant part G_0 and at (x = e_k, one = 0) its coefficient G_k.
struct Vars {
  Eigen::MatrixXd w, y;
  double tau = 0.0, one = 0.0;
};
using Expr = std::function<Eigen::MatrixXd(const Vars&)>;

struct Layout {
  int n, m;
  int NumW() const { return n * (n + 1) / 2; }
  int Tau() const { return NumW() + n * m; }
  int Count() const { return Tau() + 1; }
  Vars Unit(int k, double one) const {
    Vars v{Eigen::MatrixXd::Zero(n, n), Eigen::MatrixXd::Zero(m, n), 0.0, one};
    if (k < 0) return v;
    if (k == Tau()) {
      v.tau = 1.0;
    } else if (k >= NumW()) {
      v.y((k - NumW()) / n, (k - NumW()) % n) = 1.0;
    } else {
      int idx = 0;
      for (int i = 0; i < n; ++i)
        for (int j = i; j < n; ++j, ++idx)
          if (idx == k) v.w(i, j) = v.w(j, i) = 1.0;
    }
    return v;
  }
  Vars FromX(const Eigen::VectorXd& x) const {
    Vars v = Unit(-1, 1.0);
    int idx = 0;
    for (int i = 0; i < n; ++i)
      for (int j = i; j < n; ++j) v.w(i, j) = v.w(j, i) = x[idx++];
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < n; ++c) v.y(r, c) = x[idx++];
    v.tau = x[Tau()];
    return v;
  }
};

// An SDPA block from matrix expressions (diagonal: each expression is 1 x 1, one LP entry).
SdpBlock Assemble(const Layout& lay, const std::vector<Expr>& exprs, bool diagonal) {
  SdpBlock b;
  b.diagonal = diagonal;
  b.size = diagonal ? static_cast<int>(exprs.size())
                    : static_cast<int>(exprs.front()(lay.Unit(-1, 1.0)).rows());
  for (int k = -1; k < lay.Count(); ++k) {
    const Vars v = lay.Unit(k, k < 0 ? 1.0 : 0.0);
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(b.size, b.size);
    if (diagonal) {
      for (int i = 0; i < b.size; ++i) g(i, i) = exprs[static_cast<std::size_t>(i)](v)(0, 0);
    } else {
      g = exprs.front()(v);
    }
    b.f.push_back(k < 0 ? Eigen::MatrixXd(-g) : g);  // X = sum F_k x_k - F_0: F_0 = -G_0
  }
  return b;
}

// d and -d give the same (D): keep one of each pair (and of exact repeats).
std::vector<Eigen::VectorXd> DistinctUpToSign(const std::vector<Eigen::VectorXd>& ds) {
  std::vector<Eigen::VectorXd> out;
  for (const Eigen::VectorXd& d : ds) {
    if (d.squaredNorm() == 0.0) continue;  // [[1, 0], [0, W]] >= 0 holds for every W > 0
    const double tol = 1e-12 * d.norm();
    const bool seen = std::any_of(out.begin(), out.end(), [&](const Eigen::VectorXd& e) {
      return (e - d).norm() <= tol || (e + d).norm() <= tol;
    });
    if (!seen) out.push_back(d);
  }
  return out;
}

double MaxSquaredNorm(const std::vector<Eigen::VectorXd>& ds) {
  double s = 0.0;
  for (const Eigen::VectorXd& d : ds) s = std::max(s, d.squaredNorm());
  return s;
}

// The blocks (C), (D), (P), (U), (B) and the LP block [tau, scalar (P)] in the scaled
// variables W~ = W / s, Y~ = Y / s (learn.h): every block below is the original one divided by
// s, or congruent to it by diag(1, s^-1/2 I) for (D) and diag(s^-1/2, s^-1/2 I) for (U).
SdpProblem BuildSdp(const GainSdpProblem& p, double lambda, const GainSdpOptions& o, double s) {
  const Layout lay{static_cast<int>(p.b.rows()), static_cast<int>(p.b.cols())};
  const int n = lay.n;
  const Eigen::MatrixXd b = p.b, id = Eigen::MatrixXd::Identity(n, n);
  SdpProblem sdp;
  sdp.c = Eigen::VectorXd::Zero(lay.Count());
  sdp.c[lay.Tau()] = 1.0;
  auto add = [&](Expr e) { sdp.blocks.push_back(Assemble(lay, {std::move(e)}, false)); };
  for (const Eigen::MatrixXd& a : p.a_set) {  // (C)
    add([=](const Vars& v) -> Eigen::MatrixXd {
      const Eigen::MatrixXd h = a * v.w + b * v.y;
      return -(h + h.transpose() + 2.0 * lambda * v.w) - (o.margin / s) * v.one * id;
    });
  }
  for (const Eigen::VectorXd& d : DistinctUpToSign(p.disturbance_vertices)) {  // (D)
    const Eigen::VectorXd ds = d / std::sqrt(s);
    add([=](const Vars& v) -> Eigen::MatrixXd {
      Eigen::MatrixXd x(n + 1, n + 1);
      x << v.one, v.one * ds.transpose(), v.one * ds, v.w;
      return x;
    });
  }
  std::vector<Expr> lp{[](const Vars& v) { return Eigen::MatrixXd::Constant(1, 1, v.tau); }};
  for (const OutputGroup& g : p.groups) {  // (P)
    const double coef = std::pow(lambda * g.target, 2) / s;
    const std::vector<int> idx = g.indices;
    Expr e = [=](const Vars& v) -> Eigen::MatrixXd {
      const int k = static_cast<int>(idx.size());
      return v.tau * coef * Eigen::MatrixXd::Identity(k, k) - Rows(v.w, idx);
    };
    if (idx.size() == 1)
      lp.push_back(e);
    else
      add(e);
  }
  for (int i = 0; i < lay.m; ++i) {  // (U)
    const double coef = std::pow(lambda * p.input_targets[i], 2) / s;
    add([=](const Vars& v) -> Eigen::MatrixXd {
      Eigen::MatrixXd x(n + 1, n + 1);
      x << v.tau * coef, v.y.row(i), v.y.row(i).transpose(), v.w;
      return x;
    });
  }
  add([=](const Vars& v) -> Eigen::MatrixXd { return v.w - o.w_min * v.one * id; });
  add([=](const Vars& v) -> Eigen::MatrixXd { return o.w_max * v.one * id - v.w; });
  sdp.blocks.push_back(Assemble(lay, lp, true));
  return sdp;
}

bool PrimalInfeasible(const std::string& phase) {
  return phase == "pINF_dFEAS" || phase == "dUNBD" || phase == "pdINF";
}

// SDPA with fallbacks: a solve that ends inconclusively (neither primal feasible nor primal
// infeasible; "noINFO" after a step length became too small, mostly) is repeated with SDPA's
// stable preset, then with that preset and a 10 times larger initial point. Every run counts
// in the summary; `chain` lists their phases.
SdpSolution SolveWithFallbacks(const SdpProblem& sdp, const SdpaSettings& base, GainSdpSummary* sum,
                               std::string* chain) {
  std::vector<SdpaSettings> ladder{base, base, base};
  ladder[1].stable_but_slow = ladder[2].stable_but_slow = true;
  ladder[2].lambda_star *= 10.0;
  SdpSolution sol;
  for (std::size_t i = 0; i < ladder.size(); ++i) {
    sol = SolveSdpWithSdpa(sdp, ladder[i]);
    sum->solves += 1;
    sum->retries += i > 0 ? 1 : 0;
    sum->total_iterations += sol.iterations;
    sum->solve_seconds += sol.seconds;
    *chain += (i > 0 ? " -> " : "") + sol.phase;
    if (sol.primal_feasible || PrimalInfeasible(sol.phase)) break;
  }
  sum->sdpa_phase = sol.phase;
  sum->iterations = sol.iterations;
  return sol;
}

// One rate: the SDP, SDPA, and the Eigen check.
GainSdpResult SolveAtRate(const GainSdpProblem& p, double lambda, const GainSdpOptions& o) {
  const double s = MaxSquaredNorm(p.disturbance_vertices);
  const Layout lay{static_cast<int>(p.b.rows()), static_cast<int>(p.b.cols())};
  GainSdpResult r;
  GainSdpSummary& sum = r.summary;
  sum.rates = 1;
  std::string chain;
  const SdpSolution sol = SolveWithFallbacks(BuildSdp(p, lambda, o, s), o.sdpa, &sum, &chain);
  r.lambda = lambda;
  r.tau = sol.x[lay.Tau()];
  const Vars v = lay.FromX(sol.x);
  const Eigen::MatrixXd wt = 0.5 * (v.w + v.w.transpose());
  const Eigen::LLT<Eigen::MatrixXd> llt(wt);
  if (!sol.primal_feasible) {
    sum.status =
        PrimalInfeasible(sol.phase) ? GainSdpStatus::kInfeasible : GainSdpStatus::kSolverFailure;
    sum.message = "SDPA phase " + sol.phase;
  } else if (llt.info() != Eigen::Success || !wt.allFinite() || !v.y.allFinite()) {
    sum.status = GainSdpStatus::kSolverFailure;
    sum.message = "SDPA returned a W that is not positive definite";
  } else {
    r.w = s * wt;
    r.k = llt.solve(v.y.transpose()).transpose();  // K = Y~ W~^-1 = Y W^-1
    try {
      r.evaluation = EvaluateGainDesign(p, r.w, r.k, lambda);
      r.feasible = r.evaluation.max_eig_closed_loop <= -0.5 * o.margin;
    } catch (const InputError&) {  // W indefinite after all (to eigenvalue accuracy)
      r.evaluation.max_eig_closed_loop = kInf;
    }
    sum.status = r.feasible ? GainSdpStatus::kFeasible : GainSdpStatus::kInfeasible;
    sum.message = r.feasible
                      ? "closed-loop check passed"
                      : "closed-loop max eigenvalue " +
                            Fmt("%.4g", r.evaluation.max_eig_closed_loop) + " above -margin / 2";
  }
  char line[320];
  std::snprintf(line, sizeof line,
                "lambda %.6g: %s (SDPA %s, %d iterations, %.3g s; tau %.6g, ratio %.4g, "
                "closed-loop max eig %.4g, |d|_M max %.6g)",
                lambda, ToString(sum.status).c_str(), chain.c_str(), sum.total_iterations,
                sum.solve_seconds, r.tau, r.evaluation.max_ratio, r.evaluation.max_eig_closed_loop,
                r.evaluation.disturbance_norm);
  sum.log.push_back(line);
  return r;
}

void Validate(const GainSdpProblem& p, const GainSdpOptions& o) {
  ValidateProblem(p);
  std::string why;
  if (!o.IsValid(&why)) throw InputError(why, "bounded-gain SDP options");
}

}  // namespace

GainSdpResult SolveBoundedGainSdpAtRate(const GainSdpProblem& p, double lambda,
                                        const GainSdpOptions& o) {
  Validate(p, o);
  if (!(lambda > 0.0) || !std::isfinite(lambda)) {
    throw InputError("lambda must be > 0, is " + Fmt("%g", lambda), "bounded-gain SDP");
  }
  return SolveAtRate(p, lambda, o);
}

GainSdpResult SolveBoundedGainSdp(const GainSdpProblem& p, const GainSdpOptions& o) {
  Validate(p, o);
  GainSdpResult best;
  GainSdpSummary total;
  bool any_infeasible = false;
  auto tau_at = [&](double log_lambda) {
    GainSdpResult r = SolveAtRate(p, std::exp(log_lambda), o);
    total.rates += 1;
    total.solves += r.summary.solves;
    total.retries += r.summary.retries;
    total.total_iterations += r.summary.total_iterations;
    total.solve_seconds += r.summary.solve_seconds;
    total.log.push_back(r.summary.log.front());
    total.sdpa_phase = r.summary.sdpa_phase;
    total.iterations = r.summary.iterations;
    any_infeasible = any_infeasible || r.summary.status == GainSdpStatus::kInfeasible;
    if (!r.feasible) return kInf;
    const double tau = r.tau;
    if (!best.feasible || tau < best.tau) best = std::move(r);
    return tau;
  };
  const int grid = o.lambda_grid;
  const double lo = std::log(o.lambda_lo), hi = std::log(o.lambda_hi);
  std::vector<double> xs, taus;
  for (int i = 0; i < grid; ++i) {
    xs.push_back(grid == 1 ? lo : lo + (hi - lo) * i / (grid - 1));
    taus.push_back(tau_at(xs.back()));
  }
  const int ib = static_cast<int>(std::min_element(taus.begin(), taus.end()) - taus.begin());
  if (std::isfinite(taus[static_cast<std::size_t>(ib)]) && grid > 1) {
    // Golden-section search on [x_{ib-1}, x_{ib+1}] (clamped to the grid's ends).
    double a = xs[static_cast<std::size_t>(std::max(ib - 1, 0))];
    double b = xs[static_cast<std::size_t>(std::min(ib + 1, grid - 1))];
    const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
    double c = b - phi * (b - a), d = a + phi * (b - a);
    double fc = o.refine_iterations > 0 ? tau_at(c) : kInf;
    double fd = o.refine_iterations > 1 ? tau_at(d) : kInf;
    for (int it = 2; it < o.refine_iterations; ++it) {
      if (fc < fd) {
        b = d, d = c, fd = fc, c = b - phi * (b - a), fc = tau_at(c);
      } else {
        a = c, c = d, fc = fd, d = a + phi * (b - a), fd = tau_at(d);
      }
    }
  }
  GainSdpResult out = best.feasible ? std::move(best) : GainSdpResult{};
  const GainSdpSummary chosen = out.summary;
  out.summary = total;
  if (out.feasible) {
    out.summary.status = GainSdpStatus::kFeasible;
    out.summary.sdpa_phase = chosen.sdpa_phase;
    out.summary.iterations = chosen.iterations;
    out.summary.message = "best rate " + Fmt("%.6g", out.lambda) + ", tau " + Fmt("%.6g", out.tau);
  } else {
    out.summary.status =
        any_infeasible ? GainSdpStatus::kInfeasible : GainSdpStatus::kSolverFailure;
    out.summary.message = any_infeasible ? "no rate in [lambda_lo, lambda_hi] is feasible"
                                         : "SDPA reached no conclusion at any rate";
  }
  return out;
}

}  // namespace safed::learn
