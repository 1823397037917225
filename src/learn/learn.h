// The learning pipeline (paper Sections IV-B to IV-D; docs/method.md, item 2):
//   - mean dynamics: linear least squares for A, B, c (crazyflie; exact, Eigen), a network f
//     with constant g = [0; I] by MSE (jackal), or the known nominal model (quad10d);
//   - the disturbance bound w(x, u) >= 0 by a hinge loss so that |xdot - hhat| <= w;
//   - the CCM: a constant W for linear dynamics by bisection on lambda over a semidefinite
//     feasibility problem (Ipopt on a Cholesky parameterisation), or W(x) = L L^T + w_lb I
//     from networks with the losses L1 (sign corrected: penalise lambda_max(C1) > tau),
//     L2 (condition number) and L3 (contraction rate).
//   - a constant (body-frame) W with a linear feedback K, synthesised together by an SDP
//     (SDPA) to make the tracking tube small relative to targets (gain_sdp.cc, gain_ccm.cc).
// This header includes neither libtorch, Ipopt nor SDPA: torch lives in torch_train.cc, Ipopt
// in ccm_sdp.cc, SDPA in gain_sdp.cc.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/true_system.h"
#include "models/components.h"
#include "models/flat_outputs.h"
#include "models/gain.h"
#include "models/planar_metric.h"

namespace safed::learn {

// ---------------------------------------------------------------- linear least squares
struct LinearFit {
  Eigen::MatrixXd a, b;       // k x n, k x m (k: the targets' columns, n for xdot)
  Eigen::VectorXd c;          // k
  double rms_residual = 0.0;  // over the fitted data, all components
};

// Minimises sum_i ||A x_i + B u_i + c - xdot_i||^2 exactly (column-pivoted QR of the design
// matrix [x u 1]). x: N x n, u: N x m (m may be 0), xdot: N x k (any targets). Throws InputError
// (`where`) when the design matrix is rank deficient (fewer rows than n + m + 1, or degenerate
// data).
LinearFit FitLinearLeastSquares(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                                const Eigen::MatrixXd& xdot, const std::string& where);

// ---------------------------------------------------------------- constant CCM (SDP)
struct ConstantCcmOptions {
  double cond_max = 50.0;      // W in [I, cond_max I]
  double margin = 0.01;        // required: lambda_max(g_perp^T (...) g_perp) <= -margin
  double lambda_upper = 20.0;  // bisection bracket [0, lambda_upper]
  double lambda_tol = 1e-3;    // bisection stops when the bracket is this narrow
  int max_iterations = 500;    // Ipopt iterations per feasibility problem
  // The rate used: this fraction of the largest feasible lambda, with W re-solved there
  // (maximising the margin). Below 1 it leaves slack in C1 (project choice; the paper used
  // lambda = 2.0 on its CrazyFlie).
  double lambda_fraction = 1.0;
};

struct ConstantCcmResult {
  bool feasible = false;             // a W was found and checked for some lambda > 0
  Eigen::MatrixXd w;                 // the dual metric (n x n)
  double lambda = 0.0;               // the rate used: lambda_fraction * lambda_max_feasible
  double lambda_max_feasible = 0.0;  // the largest lambda the bisection found feasible
  double lambda_infeasible = 0.0;    // the smallest lambda tried that failed (bracket's top)
  // Evidence, recomputed in Eigen from the returned W (not taken from the solver):
  double max_eig_c1 = 0.0;  // lambda_max(g_perp^T (A W + W A^T + 2 lambda W) g_perp)
  double w_eig_min = 0.0, w_eig_max = 0.0;  // eigenvalues of W (M's are their inverses)
  int solves = 0;                           // Ipopt solves in the bisection
  std::vector<std::string> log;             // one line per bisection step
};

// g_perp = AnnihilatorOfG(B) (verify/ccm.h). A lambda is accepted only when the W that Ipopt
// returns passes the Eigen check: max eig <= -margin / 2 and cond(W) <= 1.01 cond_max.
ConstantCcmResult SolveConstantCcm(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                   const ConstantCcmOptions& options);

// The robust form: one constant W (of a metric written in some frame) such that
//   g_perp^T (A_i W + W A_i^T + 2 lambda W) g_perp <= -margin I   for every A_i in a_set.
// With A_i the body-frame Jacobians A'(x_i) of a PlanarRotationMetric (models/planar_metric.h)
// at sampled states, W is the metric's P and the LMI at A_i is the contraction condition at
// x_i. max_eig_c1 is the largest over the set.
ConstantCcmResult SolveRobustConstantCcm(const std::vector<Eigen::MatrixXd>& a_set,
                                         const Eigen::MatrixXd& b,
                                         const ConstantCcmOptions& options);

// ---------------------------------------------------------------- planar CCM (jackal)
// W(x) = T(theta) P T(theta)^T (models/planar_metric.h; positions 0, 1, heading 2) for
// dynamics with a constant g = [0; I]: P from SolveRobustConstantCcm over the body-frame
// Jacobians A'(x_i) of f at sampled states, refined by cutting planes: after each solve C1 is
// evaluated with the real metric at `check_points` fresh states, and up to `add_per_round` of
// the worst above -margin / 2 join the set, for at most `rounds` solves. Half of all sampled
// states have their actuated coordinates at random vertices of their box (for the true jackal
// C1 is affine in v and omega, so its largest eigenvalue over their box sits at a vertex).
struct PlanarCcmOptions {
  ConstantCcmOptions sdp;
  int initial_points = 32;
  int check_points = 20000;
  int add_per_round = 16;
  int rounds = 5;
  std::uint64_t seed = 1;
};

struct PlanarCcmResult {
  std::unique_ptr<PlanarRotationMetric> metric;  // null when the SDP was infeasible
  double lambda = 0.0;
  int states = 0;                // states in the last SDP
  nlohmann::json info;           // rounds, eigenvalues of P, the rate and its fraction
  std::vector<std::string> log;  // the bisection steps of every round
};

PlanarCcmResult TrainPlanarCcm(const Dynamics& dynamics, const Box& state_box,
                               const PlanarCcmOptions& options);

// A constant metric W for nonlinear dynamics with a constant g (quad10d's known nominal model):
// the same robust SDP and cutting planes with A_i = df/dx(x_i) (for a constant W the
// contraction condition at x is exactly the LMI at df/dx(x)). The options are the planar
// ones; half of the sampled states have their actuated coordinates at vertices of the box.
struct ConstantCcmTrainResult {
  std::unique_ptr<ConstantMetric> metric;  // null when the SDP was infeasible
  double lambda = 0.0;
  int states = 0;
  nlohmann::json info;
  std::vector<std::string> log;
};

ConstantCcmTrainResult TrainRobustConstantCcm(const Dynamics& dynamics, const Box& state_box,
                                              const PlanarCcmOptions& options);

// ---------------------------------------------------------------- SDPA (gain_sdp.cc)
// A semidefinite program in SDPA's convention (SDPA 7.3, the only translation unit that includes
// it is gain_sdp.cc):
//   minimise  sum_k c_k x_k   subject to   X_l = sum_k F_{l,k} x_k - F_{l,0} >= 0
// for every block l. f[0] is F_{l,0}, f[k] (k = 1 .. c.size()) multiplies x_k; each f[k] is
// size x size and symmetric (its upper triangle is read). A `diagonal` block is a linear
// programming block: only the diagonals are read, and X_l >= 0 means each diagonal >= 0.
struct SdpBlock {
  int size = 0;
  bool diagonal = false;
  std::vector<Eigen::MatrixXd> f;  // c.size() + 1 matrices
};

struct SdpProblem {
  Eigen::VectorXd c;
  std::vector<SdpBlock> blocks;
};

struct SdpaSettings {
  int max_iterations = 100;  // SDPA's maxIteration
  // SDPA's epsilonStar and epsilonDash (relative gap, feasibility). SDPA's own default, 1e-7,
  // sits at its precision floor on these problems: most solves then end at pdFEAS after
  // printing "Strange behavior : primal < dual" to std::cout; 1e-6 ends them at pdOPT.
  double epsilon = 1e-6;
  double lambda_star = 100.0;    // SDPA's lambdaStar: the initial point's scale (X = Y = it I)
  bool stable_but_slow = false;  // SDPA's PARAMETER_STABLE_BUT_SLOW preset (else DEFAULT)
};

struct SdpSolution {
  Eigen::VectorXd x;             // getResultXVec
  std::string phase;             // SDPA's phase string: "pdOPT", "pINF_dFEAS", "noINFO", ...
  bool optimal = false;          // phase pdOPT
  bool primal_feasible = false;  // phase pdOPT, pFEAS or pdFEAS
  int iterations = 0;
  double primal_objective = 0.0, dual_objective = 0.0;
  double seconds = 0.0;  // wall time of the solve (input, solve, output)
};

// Solves with SDPA: no display, one SDPA thread, OpenBLAS held at one thread for the solve;
// solves are serialised by a process-wide mutex (SDPA and its sequential MUMPS are not known
// to be reentrant). SDPA still prints a few diagnostics ("pdINF criteria :: line ...") to
// std::cout from a macro no setting silences. Throws InputError for a malformed problem
// (sizes, non-finite entries): SDPA itself calls exit() on bad input.
SdpSolution SolveSdpWithSdpa(const SdpProblem& problem, const SdpaSettings& settings);

// ---------------------------------------------------------------- bounded-gain CCM (SDPA)
// A constant (body-frame) dual metric W and a linear differential feedback K designed together
// to make the steady tracking tube small relative to target sizes (docs/tracking.md,
// "Synthesis"). In the dual ("W") form with Y = K W, for a fixed rate lambda > 0:
//   (C) -(A_i W + W A_i^T + B Y + Y^T B^T + 2 lambda W) - margin I >= 0   for every A_i;
//   (D) [[1, d_j^T], [d_j, W]] >= 0 for every disturbance vertex d_j, i.e. d_j^T W^-1 d_j <= 1,
//       so the steady Riemannian tube radius eta_ss = max_j |d_j|_M / lambda <= 1 / lambda;
//   (P) tau (lambda c_g)^2 I - C_g W C_g^T >= 0 for every output group g (rows C_g select its
//       state indices; target c_g): the group's steady extent eta_ss sqrt(lambda_max(C_g W
//       C_g^T)) <= sqrt(tau) c_g;
//   (U) [[tau (lambda c_i)^2, e_i^T Y], [Y^T e_i, W]] >= 0 for every input i (target c_i): the
//       feedback's steady extent eta_ss sqrt((K W K^T)_ii) <= sqrt(tau) c_i;
//   (B) W - w_min s I >= 0 and w_max s I - W >= 0 (s below: the bounds are relative);
// minimise tau >= 0. sqrt(tau) is then the largest ratio steady extent / target. The rate is
// chosen outside: a log grid over [lambda_lo, lambda_hi], then golden-section search (in log
// lambda) between the best grid point's neighbours; infeasible rates count as tau = infinity.
// Internally the variables are scaled by s = max_j |d_j|^2 (W = s W~, Y = s Y~), an exact
// congruence of every block, so that the solver sees W~ of order one.
struct OutputGroup {
  std::string name;          // for logs and the provenance ("position", "theta", ...)
  std::vector<int> indices;  // distinct state indices (one index: a scalar inequality)
  double target = 0.0;       // c_g > 0, in the units of those states
};

struct GainSdpProblem {
  std::vector<Eigen::MatrixXd> a_set;                 // A_i, n x n (body-frame Jacobians)
  Eigen::MatrixXd b;                                  // B, n x m, constant
  std::vector<Eigen::VectorXd> disturbance_vertices;  // d_j, n each (DisturbanceVertices)
  std::vector<OutputGroup> groups;
  Eigen::VectorXd input_targets;  // c_i > 0, m
};

struct GainSdpOptions {
  // eps in (C), absolute, in W's units: W's scale is set by (D), W >~ d_j d_j^T, about s.
  double margin = 1e-6;
  // (B) relative to s = max_j |d_j|^2: the SDP has w_min s I <= W <= w_max s I.
  double w_min = 1e-6, w_max = 1e3;
  double lambda_lo = 0.02, lambda_hi = 2.0;  // the rate's bracket, 0 < lo <= hi
  int lambda_grid = 12;                      // log-spaced grid points (>= 1; 1: lambda_lo only)
  int refine_iterations = 10;                // golden-section evaluations after the grid (>= 0)
  SdpaSettings sdpa;
  // False (and *why set, when given) for a bad value, naming the option.
  bool IsValid(std::string* why) const;
};

// What a (W, K, lambda) achieves, recomputed in Eigen (never taken from a solver).
struct GainDesignEvaluation {
  double eta_ss = 0.0;                // max_j sqrt(d_j^T W^-1 d_j) / lambda
  double disturbance_norm = 0.0;      // max_j sqrt(d_j^T W^-1 d_j) ((D) holds when <= 1)
  std::vector<double> group_extents;  // eta_ss sqrt(lambda_max(C_g W C_g^T)), per group
  std::vector<double> input_extents;  // eta_ss sqrt((K W K^T)_ii), per input
  double max_ratio = 0.0;             // largest extent / target over groups and inputs
  // lambda_max(A_i W + W A_i^T + B K W + W K^T B^T + 2 lambda W), largest over a_set.
  double max_eig_closed_loop = 0.0;
  double w_eig_min = 0.0, w_eig_max = 0.0;
};

// lambda_max(A W + W A^T + B K W + W K^T B^T + 2 lambda W): the closed-loop contraction
// condition at one A (<= -margin / 2 is required).
double ClosedLoopMaxEigenvalue(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                               const Eigen::MatrixXd& w, const Eigen::MatrixXd& k, double lambda);

// Throws InputError unless W is symmetric positive definite and the shapes match `problem`.
GainDesignEvaluation EvaluateGainDesign(const GainSdpProblem& problem, const Eigen::MatrixXd& w,
                                        const Eigen::MatrixXd& k, double lambda);

enum class GainSdpStatus {
  kFeasible,       // some rate passed the Eigen checks; the best one is returned
  kInfeasible,     // SDPA found the rates infeasible (pINF_dFEAS, dUNBD, pdINF), or the
                   // Eigen check refused its W, K
  kSolverFailure,  // SDPA reached no conclusion (noINFO, ...) at any rate tried
};
std::string ToString(GainSdpStatus status);

// Ceres-style summary of one synthesis (a rate search, or a single rate).
struct GainSdpSummary {
  GainSdpStatus status = GainSdpStatus::kSolverFailure;
  std::string message;           // why this status
  std::string sdpa_phase;        // SDPA's phase at the returned rate (or at the last solve)
  int iterations = 0;            // SDPA's iterations at the returned rate (its last run)
  int rates = 0;                 // rates tried
  int solves = 0;                // SDPA runs (retries included)
  int retries = 0;               // runs repeated with fallback settings (see below)
  int total_iterations = 0;      // over every run
  double solve_seconds = 0.0;    // wall time of every SDPA run, summed
  std::vector<std::string> log;  // one line per rate tried
  std::string BriefReport() const;
};

struct GainSdpResult {
  bool feasible = false;
  Eigen::MatrixXd w;  // n x n (the metric's P in the body frame)
  Eigen::MatrixXd k;  // m x n, K = Y W^-1
  double lambda = 0.0;
  double tau = 0.0;                 // SDPA's objective at that rate
  GainDesignEvaluation evaluation;  // of (w, k, lambda); sqrt(tau) ~ evaluation.max_ratio
  GainSdpSummary summary;
};

// A rate is accepted only when SDPA reports a primal-feasible point and the Eigen check of its
// (W, K) gives max_eig_closed_loop <= -margin / 2 and W positive definite. A run that ends
// inconclusively (SDPA phase noINFO and the like: neither primal feasible nor infeasible) is
// repeated with SDPA's stable preset, then with it and lambda_star * 10 (SDPA's default preset
// stalls on some of these problems, e.g. the unicycle's four vertex Jacobians at lambda_star
// 100). Throws InputError for a malformed problem or invalid options.
GainSdpResult SolveBoundedGainSdpAtRate(const GainSdpProblem& problem, double lambda,
                                        const GainSdpOptions& options);
GainSdpResult SolveBoundedGainSdp(const GainSdpProblem& problem, const GainSdpOptions& options);

// The disturbance polytope's vertices for a componentwise bound w >= 0 (n): every sign
// combination of the nonzero components. With a position pair (px, py >= 0, distinct), that
// pair is instead covered by the disc of radius |(w_px, w_py)| (rotation invariant: the bound
// holds in every body frame), circumscribed by a regular `sides`-gon of vertex radius
// |(w_px, w_py)| / cos(pi / sides), vertices at angles 2 pi k / sides; the other nonzero
// components take both signs. 12 sides and 3 other nonzero components give 96 vertices.
// Throws InputError for negative or non-finite w, bad indices or sides < 3.
std::vector<Eigen::VectorXd> DisturbanceVertices(const Eigen::VectorXd& w, int px = -1, int py = -1,
                                                 int sides = 12);

// The cutting-plane trainer: samples states in the box (seeded Rng; half of them with the
// actuated coordinates, the rows where g is nonzero, at random faces of the box), forms A_i =
// the body-frame Jacobian A'(x_i) of PlanarRotationMetric (positions 0, 1, heading 2) when
// `planar`, df/dx(x_i) otherwise, solves SolveBoundedGainSdp, evaluates the closed-loop
// condition (the largest eigenvalue above, with the SDP's W, K, lambda) at `check_points`
// fresh samples, adds up to `add_per_round` of the worst above -margin / 2, and repeats (the
// whole rate search each round), at most `rounds` rounds. g must be constant and, when
// planar, zero in the position and heading rows (so that T(theta)^T g = g and theta_dot does
// not depend on u). The body-frame closed loop is then A'(x) + g K_b, and with the metric
// T P T^T and the gain K_b T^T its contraction condition at x is the LMI (C) at A'(x).
struct BoundedGainOptions {
  GainSdpOptions sdp;
  Eigen::VectorXd disturbance;  // w (n): the componentwise disturbance bound
  int polygon_sides = 12;       // for the position pair when planar (DisturbanceVertices)
  std::vector<OutputGroup> groups;
  Eigen::VectorXd input_targets;  // m
  bool planar = true;
  int initial_points = 32;
  int check_points = 2000;
  int add_per_round = 16;
  int rounds = 5;
  std::uint64_t seed = 1;
  bool IsValid(std::string* why) const;  // the values alone (sizes are checked with dynamics)
};

struct BoundedGainResult {
  std::unique_ptr<Metric> metric;            // PlanarRotationMetric (P = W) or ConstantMetric
  std::unique_ptr<LinearFeedbackGain> gain;  // K_b = K; null (like metric) when infeasible
  double lambda = 0.0;
  GainSdpResult sdp;             // the last round's synthesis
  int states = 0;                // states (A_i) in the last SDP
  double max_eig_check = 0.0;    // the closed-loop condition's largest value on the last check
  int check_violations = 0;      // last check's samples above -margin / 2 (> 0: the rounds
                                 // ran out before the check passed; the design is returned)
  nlohmann::json info;           // provenance: options, rounds, extents, P, K, solver summary
  std::vector<std::string> log;  // every round's rate search
};

// Throws InputError naming the option for invalid options or sizes that do not match `dyn`.
BoundedGainResult TrainBoundedGainCcm(const Dynamics& dyn, const Box& state_box,
                                      const BoundedGainOptions& options);

// ---------------------------------------------------------------- flat-gain controller
// The flat-gain controller (models/flat_outputs.h) for dynamics with flat outputs: each
// integrator chain of length r gets the gain that places its r poles at -omega
// (nu = -sum_k C(r, k) omega^(r - k) z_ck, (s + omega)^r), omega chosen per chain from
// `rates_per_s` by coordinate descent (`sweeps` passes over the chains) to minimise the
// largest ratio of the box tube (controller/flat_tube.h, with w over the box and
// `design_phi`) to its targets: the state half-widths against `state_targets` (n) and the
// feedback half-widths at the box's centre with |u*| = nominal_input_abs against
// `input_targets` (m); a 0 target is no target. P solves the
// Lyapunov equation A_cl^T P + P A_cl = -I; lambda = lambda_fraction times the rate it
// certifies, 1 / (2 lambda_max(P)).
struct FlatGainOptions {
  std::vector<double> rates_per_s;    // candidate omegas, each > 0
  Eigen::VectorXd state_targets;      // n
  Eigen::VectorXd input_targets;      // m
  Eigen::VectorXd nominal_input_abs;  // m: the |u*| the input targets are judged at, and the
                                      // nominal bound the controller is certified for
  double control_period_s = 0.01;     // the controller's hold (FlatSampling)
  double design_phi = 0.0;
  double lambda_fraction = 0.9;
  int sweeps = 3;
  bool IsValid(std::string* why) const;
};

struct FlatGainDesign {
  Eigen::MatrixXd k, p;
  double lambda = 0.0;
  double max_ratio = 0.0;            // the objective at the design (<= 1: every target met)
  std::vector<double> omegas_per_s;  // per chain
  double control_period_s = 0.0;     // the options' sampling, for the gain
  Eigen::VectorXd nominal_input_abs;
  nlohmann::json info;
};

// Throws InputError for invalid options, sizes that do not match the outputs, or when no
// candidate gives a finite tube.
FlatGainDesign DesignFlatGain(const FlatOutputs& outputs, const DisturbanceBound& w,
                              const CoordinateBox& x_box, const CoordinateBox& u_box,
                              const std::vector<int>& position_indices, const FlatGainOptions& o);

// ---------------------------------------------------------------- networks (libtorch)
struct MlpSpec {
  std::vector<int> hidden;          // widths, each >= 1
  std::string activation = "relu";  // hidden activation: relu | tanh | softplus
};

struct FitOptions {
  int epochs = 100;
  double lr = 1e-3;
  int batch_size = 512;
  std::uint64_t seed = 1;
  bool quiet = false;
  std::string label = "train";
  // When set: the largest |runtime Mlp - trained torch network| over the training inputs,
  // measured after export (the runtime must reproduce the trained network).
  double* reproduction_error = nullptr;
};

// Called once per epoch with (epoch, total epochs, loss terms by name).
using EpochCallback =
    std::function<void(int, int, const std::vector<std::pair<std::string, double>>&)>;

// MSE fit of f(x) (network on the full state) with xdot - g u as the target. Returns the
// network as the runtime stores it (input normalisation folded into the first layer, exactly).
Mlp TrainMeanNetwork(const Eigen::MatrixXd& x, const Eigen::MatrixXd& target, const MlpSpec& spec,
                     const FitOptions& options, const EpochCallback& cb);

// Hinge fit of w(x, u) >= 0 (softplus output):
//   loss = mean_{i,k} (relu(|r_ik| - w_ik) + size_penalty * w_ik) / s_k,
// r = xdot - hhat, s_k a per-component scale (mean |r_k|, floored). Pointwise the minimiser
// is the (1 - size_penalty) quantile of |r_k|, so size_penalty sets the coverage.
Mlp TrainDisturbanceNetwork(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                            const Eigen::MatrixXd& abs_residual, const MlpSpec& spec,
                            double size_penalty, const FitOptions& options,
                            const EpochCallback& cb);

struct NeuralCcmOptions {
  MlpSpec diag, offdiag;
  MlpSpec lambda_net;
  double w_lb = 0.1;
  double tau = -0.01;
  double alpha1 = 1.0, alpha2 = 0.01, alpha3 = 0.1;
  double lambda_cap = 2.0;  // lambda(x) = lambda_cap * sigmoid(net)
  // > 0: a constant rate, not learned (L3 is then constant and dropped); the bundle's
  // lambda. 0: the paper's lambda(x) network, the bundle's lambda its minimum.
  double lambda_fixed = 0.0;
  int epochs = 200;
  int points_per_epoch = 4096;  // fresh uniform points of D_x each epoch
  int batch_size = 256;
  double lr = 1e-3;
  std::uint64_t seed = 1;
};

struct NeuralCcmResult {
  Mlp diag, offdiag;
  double lambda = 0.0;  // the certified-to-be rate: min of lambda(x) over the final check set
};

// Trains W(x) on the states `input_indices` (unactuated: orthogonality by construction) for
// the dynamics' f(x) (a learned network: the jackal; the known nominal model: quad10d) and
// its constant g (n x m, [0; G2]). f and df/dx are evaluated by the runtime (`F`, `DfDx`) at
// each batch of points, which are drawn uniformly in the box [x_lower, x_upper]; f is frozen,
// so only W's networks carry gradients.
NeuralCcmResult TrainNeuralCcm(const Dynamics& f, const Eigen::MatrixXd& g,
                               const std::vector<int>& input_indices,
                               const Eigen::VectorXd& x_lower, const Eigen::VectorXd& x_upper,
                               const NeuralCcmOptions& options, const EpochCallback& cb);

// Evaluates a runtime Mlp with libtorch's forward pass after copying its weights into an
// nn.Sequential (tests: the exported network reproduces torch's).
Eigen::MatrixXd TorchForward(const Mlp& mlp, const Eigen::MatrixXd& x);  // x: N x d -> N x out

}  // namespace safed::learn
