// The flat-gain controller's tube (docs/tracking.md, "The per-axis tube"): under the
// controller (F1) of models/flat_outputs.h the flat error obeys, exactly,
//
//   e' = A_cl e + Dz(x) d,   A_cl = A + B K,   e(0) = 0 (the run starts on its nominal),
//
// so each output y = c^T e of the error and of the feedback K e satisfies, while x stays in
// the box X where |d| <= w + phi holds,
//
//   |y(t)| <= sum_j ||c^T e^{A_cl s} e_j||_L1 D_j,   D = sup_X |Dz| (w_sup + phi)      (T1)
//
// (the convolution with the worst input of each sign attains each term). This is a box in the
// flat coordinates, constant in time: it is mapped back to the state's coordinates, to the
// position and to the input by the flat outputs' exact bounds (FlatOutputs::StateHalfWidths,
// InputHalfWidths). The tube is then TubeConstants::stationary with these projections.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "controller/tube.h"
#include "models/flat_outputs.h"

namespace safed {

// Upper bounds L(o, j) >= int_0^inf |c_o^T e^{A s} e_j| ds (outputs o: rows of c; inputs j: the
// n state coordinates), for A with a Lyapunov certificate A^T P + P A + 2 lambda P <= 0
// (lambda > 0). The integral is summed on a grid of step h, each step's integrand bounded by
// its Taylor line plus the remainder ||c|| ||e^{A s_k} e_j|| (e^{||A|| t} - 1 - ||A|| t), and
// the tail beyond the grid by the Lyapunov envelope ||c^T P^-1/2|| ||P^1/2 e^{A s} e_j|| <=
// ... e^{-lambda (s - T)}: sound up to the rounding of the matrix exponential and its powers.
// Throws InputError when the certificate fails (naming its largest eigenvalue) or lambda is
// not positive.
// With block_s = T > 0, *block_sum also receives T (2 M_0 + sum_k max(M_k, M_k+1)), M_k the
// sup of |c_o^T e^{A s} e_j| over [k T, (k + 1) T]: a bound of the response to an input that
// rises by at most r per unit time within each period of length T (any phase), divided by
// r T / 2 (the zero-order hold's mismatch, docs/tracking.md).
Eigen::MatrixXd ImpulseResponseL1(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c,
                                  const Eigen::MatrixXd& p, double lambda, double block_s = 0.0,
                                  Eigen::MatrixXd* block_sum = nullptr);

// lambda_max(P^-1/2 (A_cl^T P + P A_cl) P^-1/2) + 2 lambda: <= 0 exactly when the flat metric
// contracts the closed loop at rate lambda (the primal contraction condition in the flat
// coordinates, one constant matrix).
double FlatContractionC1(const FlatFeedbackGain& gain, const Eigen::MatrixXd& p, double lambda);

struct FlatTube {
  Eigen::VectorXd disturbance;     // n: D of (T1)
  Eigen::VectorXd z_half_widths;   // n: the flat error's box
  Eigen::VectorXd nu_half_widths;  // m: |K e|
  TubeProjections projections;     // the tube in the state's coordinates (eta = 1)
  double lambda_min_m = 0.0;       // lambda_min(P) sigma_min(Dz)^2 <= lambda_min(M(x)) on X
  double delta_u = 0.0;            // ||u - u*|| <= delta_u ||x - x*|| on X, |u*| within U
  Eigen::VectorXd hold_mismatch;   // m: the zero-order hold's flat-input mismatch bound
  Eigen::VectorXd feedback_rate;   // m: |K A_cl e|, the box's bound (for the mismatch)
};

// The tube of (T1) for the bundle's flat gain and metric, with w bounded over X x U by its
// interval bound and phi certified; x_box: the trusted domain's bounding box, u_box: D_u's.
// With the gain's control period T > 0 the hold's mismatch (docs/tracking.md, "The
// zero-order hold") is added to the flat inputs' channels, a fixed point of the box and the
// mismatch; nominal inputs are those of the gain's sampling (all of D_u when it names none).
// Throws InputError when the flat map is not regular on X, the tube's attitude is unbounded or
// the period is too long for a bound.
FlatTube FlatTubeBounds(const FlatFeedbackGain& gain, const FlatMetric& metric, double lambda,
                        const DisturbanceBound& w, double phi, const CoordinateBox& x_box,
                        const CoordinateBox& u_box, const std::vector<int>& position_indices);

}  // namespace safed
