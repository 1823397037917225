// The learning pipeline (issue 5; paper Sections IV-B to IV-D; shared/notes/method.md, item 2):
//   - mean dynamics: linear least squares for A, B, c (crazyflie; exact, Eigen), a network f
//     with constant g = [0; I] by MSE (jackal), or the known nominal model (quad10d);
//   - the disturbance bound w(x, u) >= 0 by a hinge loss so that |xdot - hhat| <= w;
//   - the CCM: a constant W for linear dynamics by bisection on lambda over a semidefinite
//     feasibility problem (Ipopt on a Cholesky parameterisation), or W(x) = L L^T + w_lb I
//     from networks with the losses L1 (sign corrected: penalise lambda_max(C1) > tau),
//     L2 (condition number) and L3 (contraction rate).
// This header includes neither libtorch nor Ipopt: torch lives in torch_train.cc, Ipopt in
// ccm_sdp.cc.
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
#include "models/planar_metric.h"

namespace safed::learn {

// ---------------------------------------------------------------- linear least squares
struct LinearFit {
  Eigen::MatrixXd a, b;  // n x n, n x m
  Eigen::VectorXd c;     // n
  double rms_residual = 0.0;  // over the fitted data, all components
};

// Minimises sum_i ||A x_i + B u_i + c - xdot_i||^2 exactly (column-pivoted QR of the design
// matrix [x u 1]). x: N x n, u: N x m, xdot: N x n. Throws InputError (`where`) when the
// design matrix is rank deficient (fewer rows than n + m + 1, or degenerate data).
LinearFit FitLinearLeastSquares(const Eigen::MatrixXd& x, const Eigen::MatrixXd& u,
                                const Eigen::MatrixXd& xdot, const std::string& where);

// ---------------------------------------------------------------- constant CCM (SDP)
struct ConstantCcmOptions {
  double cond_max = 50.0;       // W in [I, cond_max I]
  double margin = 0.01;         // required: lambda_max(g_perp^T (...) g_perp) <= -margin
  double lambda_upper = 20.0;   // bisection bracket [0, lambda_upper]
  double lambda_tol = 1e-3;     // bisection stops when the bracket is this narrow
  int max_iterations = 500;     // Ipopt iterations per feasibility problem
  // The rate used: this fraction of the largest feasible lambda, with W re-solved there
  // (maximising the margin). Below 1 it leaves slack in C1 (project choice; the paper used
  // lambda = 2.0 on its CrazyFlie).
  double lambda_fraction = 1.0;
};

struct ConstantCcmResult {
  bool feasible = false;        // a W was found and checked for some lambda > 0
  Eigen::MatrixXd w;            // the dual metric (n x n)
  double lambda = 0.0;          // the rate used: lambda_fraction * lambda_max_feasible
  double lambda_max_feasible = 0.0;  // the largest lambda the bisection found feasible
  double lambda_infeasible = 0.0;  // the smallest lambda tried that failed (bracket's top)
  // Evidence, recomputed in Eigen from the returned W (not taken from the solver):
  double max_eig_c1 = 0.0;      // lambda_max(g_perp^T (A W + W A^T + 2 lambda W) g_perp)
  double w_eig_min = 0.0, w_eig_max = 0.0;  // eigenvalues of W (M's are their inverses)
  int solves = 0;               // Ipopt solves in the bisection
  std::vector<std::string> log; // one line per bisection step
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
  int states = 0;                 // states in the last SDP
  nlohmann::json info;            // rounds, eigenvalues of P, the rate and its fraction
  std::vector<std::string> log;   // the bisection steps of every round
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
Mlp TrainMeanNetwork(const Eigen::MatrixXd& x, const Eigen::MatrixXd& target,
                     const MlpSpec& spec, const FitOptions& options, const EpochCallback& cb);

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
  double lambda_cap = 2.0;         // lambda(x) = lambda_cap * sigmoid(net)
  // > 0: a constant rate, not learned (L3 is then constant and dropped); the bundle's
  // lambda. 0: the paper's lambda(x) network, the bundle's lambda its minimum.
  double lambda_fixed = 0.0;
  int epochs = 200;
  int points_per_epoch = 4096;     // fresh uniform points of D_x each epoch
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
