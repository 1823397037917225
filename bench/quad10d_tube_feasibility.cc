// Would another constant metric give quad10d a certified tube that fits its trusted box?
// (docs/experiments.md). The shipped bundle's SAFED runs are refused at once
// (tube_cannot_fit: after one edge its feedback ball has a radius of 173, U a width of 6);
// this program asks whether that is the SDP metric's fault or the system's.
//
// Designs: LQR at hover, P from the Riccati equation of (A0 + alpha I, B) with
// Q = diag(q_p I3, q_v I3, q_tau, q_att I2, 1), R = r I4, over a grid of q_p, q_v, q_tau, q_att,
// r and alpha (1,296 designs). For each: the gain K = R^-1 B^T P and the rate lambda it keeps in
// the metric P over 1,008 sampled Jacobians of D (df/dx at 1,000 uniform states and the 8
// vertices of (tau, roll, pitch)): the largest lambda with (A - BK)^T P + P (A - BK) <= -2 lambda P
// at all of them (a sample, not all of D, so this favours the design). u = -K dx then meets the
// min-norm feedback's constraint at that rate, so ||u_fb|| <= ||K dx||: delta_u <= ||K||
// (Euclidean) and ||u_fb|| <= ||K P^-1/2|| d (Riemannian), upper bounds of the feedback. The
// rate is the one K keeps, not the best a CCM could certify for P. With the shipped bundle's
// constant w (phi <= 0, as certified) the steady tube is eta = b / lambda, b = MaxMNormOverBox(P,
// w) (controller/tube.h), and each design is scored in two geometries:
//   - the certificate's (what the planner checks): the ball radius eta / sqrt(lambda_min(P)) in
//     every state coordinate, and the feedback ball delta_u times it;
//   - the tightest for a constant metric: the ellipsoid's extents eta sqrt(W_kk), W = P^-1, and
//     the Riemannian feedback ball eta ||K P^-1/2||;
// by two ratios, each what the steady tube needs over the room D gives: the states' (the extent
// over the state's half-width in D_x, the worst state) and the feedback's (its radius over U's
// smallest input half-width, 1.5). A state ratio above 1 means that once the tube nears its
// steady value (from eta0 = 0, within a few 1 / lambda) not even a nominal resting at the centre
// of D_x fits; a certificate carries lambda_min(M) only, so the planner uses the ball, and the
// ellipsoid is what a constant metric could give at best. A feedback ratio above 1 says so only
// for these upper bounds. Printed per domain and geometry: the design
// with the smallest state ratio and the design with the smallest worst of the two. A grid of
// designs is not an optimisation over all metrics: the figures say what these designs reach.
//
// Run from the repository root (it loads models/quad10d's w): build/bench/quad10d_tube_feasibility
#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <vector>

#include "common/rng.h"
#include "controller/tube.h"
#include "datasets/systems.h"
#include "models/bundle.h"

namespace {

constexpr double kG = 9.81;

// The stabilising solution of A^T P + P A - P B R^-1 B^T P + Q = 0 from the stable invariant
// subspace of the Hamiltonian; empty when it has no n stable eigenvalues.
Eigen::MatrixXd Riccati(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                        const Eigen::MatrixXd& q, double r) {
  const Eigen::Index n = a.rows();
  Eigen::MatrixXd h(2 * n, 2 * n);
  h << a, -b * b.transpose() / r, -q, -a.transpose();
  const Eigen::EigenSolver<Eigen::MatrixXd> es(h);
  Eigen::MatrixXcd v(2 * n, n);
  Eigen::Index c = 0;
  for (Eigen::Index i = 0; i < 2 * n; ++i) {
    if (es.eigenvalues()[i].real() < 0 && c < n) v.col(c++) = es.eigenvectors().col(i);
  }
  if (c != n) return {};
  const Eigen::MatrixXd p = (v.bottomRows(n) * v.topRows(n).inverse()).real();
  return 0.5 * (p + p.transpose());
}

// One design in one geometry: the state ratio (worst state), the feedback ratio.
struct Score {
  double state = 1e300, feedback = 1e300;
  int worst_state = 0;
  double worst() const { return std::max(state, feedback); }
};

struct Design {
  double qp = 0, qv = 0, qt = 0, qa = 0, r = 0, alpha = 0, lambda = 0;
  double delta_u = 0, ball = 0;  // ||K||; the ball radius eta / sqrt(lambda_min(P))
  Score geometry[2];             // 0: the certificate's, 1: the ellipsoid's
};

void Report(const char* which, const Design& d, int g) {
  const Score& s = d.geometry[g];
  std::printf(
      "    %s: q_p %g q_v %g q_tau %g q_att %g r %g alpha %g -> lambda %.3f, delta_u <= %.2f\n",
      which, d.qp, d.qv, d.qt, d.qa, d.r, d.alpha, d.lambda, d.delta_u);
  std::printf("      state ratio %.2f (state %d), feedback ratio %.2f%s\n", s.state, s.worst_state,
              s.feedback, g == 0 ? "" : " (Riemannian bound)");
}

// The 1,008 sampled df/dx of D: the 8 vertices of (tau, roll, pitch), then 1,000 uniform states.
std::vector<Eigen::MatrixXd> SampledJacobians(const safed::Quad10d& quad, const Eigen::VectorXd& x0,
                                              double tilt_rad, double thrust_lo_g,
                                              double thrust_hi_g) {
  std::vector<Eigen::MatrixXd> jacobians;
  safed::Rng rng(1);
  for (int i = 0; i < 1008; ++i) {
    Eigen::VectorXd x = x0;
    if (i < 8) {
      x[6] = ((i & 1) ? thrust_hi_g : thrust_lo_g) * kG;
      x[7] = (i & 2) ? tilt_rad : -tilt_rad;
      x[8] = (i & 4) ? tilt_rad : -tilt_rad;
    } else {
      x[6] = rng.Uniform(thrust_lo_g, thrust_hi_g) * kG;
      x[7] = rng.Uniform(-tilt_rad, tilt_rad);
      x[8] = rng.Uniform(-tilt_rad, tilt_rad);
    }
    jacobians.push_back(quad.NominalStateJacobian(x));
  }
  return jacobians;
}

// The rate K keeps in P: the largest lambda with (A-BK)^T P + P (A-BK) <= -2 lambda P at all.
double ContractionRate(const std::vector<Eigen::MatrixXd>& jacobians, const Eigen::MatrixXd& b,
                       const Eigen::MatrixXd& k, const Eigen::MatrixXd& p,
                       const Eigen::MatrixXd& l_inv) {
  double lambda = 1e300;
  for (const Eigen::MatrixXd& a : jacobians) {
    const Eigen::MatrixXd acl = a - b * k;
    const Eigen::MatrixXd s = l_inv * (acl.transpose() * p + p * acl) * l_inv.transpose();
    lambda = std::min(
        lambda, -0.5 * Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()))
                           .eigenvalues()
                           .maxCoeff());
  }
  return lambda;
}

// The steady tube of the design at rate lambda, its delta_u and its score in both geometries.
void ScoreGeometries(const Eigen::MatrixXd& p, const Eigen::MatrixXd& k,
                     const Eigen::MatrixXd& l_inv, const Eigen::VectorXd& w,
                     const Eigen::VectorXd& half, double input_half, double lambda, Design* d) {
  const double eta = safed::MaxMNormOverBox(p, w) / lambda;
  const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(p).eigenvalues()[0];
  d->ball = eta / std::sqrt(lmin);
  d->delta_u = Eigen::JacobiSVD<Eigen::MatrixXd>(k).singularValues()[0];
  const Eigen::MatrixXd w_dual = p.inverse();
  Score& ball = d->geometry[0];
  Score& ellipsoid = d->geometry[1];
  ball.state = ellipsoid.state = 0;
  for (int c = 0; c < 10; ++c) {
    if (d->ball / half[c] > ball.state) {
      ball.state = d->ball / half[c];
      ball.worst_state = c;
    }
    const double e = eta * std::sqrt(w_dual(c, c)) / half[c];
    if (e > ellipsoid.state) {
      ellipsoid.state = e;
      ellipsoid.worst_state = c;
    }
  }
  ball.feedback = d->delta_u * d->ball / input_half;
  ellipsoid.feedback =
      eta * Eigen::JacobiSVD<Eigen::MatrixXd>(k * l_inv.transpose()).singularValues()[0] /
      input_half;
}

void Study(const char* label, double tilt_rad, double thrust_lo_g, double thrust_hi_g,
           const Eigen::VectorXd& w) {
  const safed::Quad10d quad;
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(10, 4);
  b.bottomRows(4).setIdentity();
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(10);
  x0[6] = kG;
  const Eigen::MatrixXd a0 = quad.NominalStateJacobian(x0);
  const std::vector<Eigen::MatrixXd> jacobians =
      SampledJacobians(quad, x0, tilt_rad, thrust_lo_g, thrust_hi_g);
  Eigen::VectorXd half(10);
  half << 5, 5, 5, 1.5, 1.5, 1.5, 0.5 * (thrust_hi_g - thrust_lo_g) * kG, tilt_rad, tilt_rad, M_PI;
  const double input_half = 1.5;  // the smallest half-width of U
  Design best_state[2], best_worst[2];
  int designs = 0, contracting = 0;
  for (double qp : {0.1, 1.0, 10.0})
    for (double qv : {0.1, 1.0, 10.0})
      for (double qt : {0.1, 1.0, 10.0})
        for (double qa : {0.1, 1.0, 10.0, 100.0})
          for (double r : {0.01, 0.1, 1.0, 10.0})
            for (double alpha : {0.0, 0.3, 1.0}) {
              ++designs;
              Eigen::VectorXd qd(10);
              qd << qp, qp, qp, qv, qv, qv, qt, qa, qa, 1.0;
              const Eigen::MatrixXd p =
                  Riccati(a0 + alpha * Eigen::MatrixXd::Identity(10, 10), b, qd.asDiagonal(), r);
              if (p.size() == 0) continue;
              const Eigen::MatrixXd k = b.transpose() * p / r;
              const Eigen::LLT<Eigen::MatrixXd> llt(p);
              if (llt.info() != Eigen::Success) continue;
              const Eigen::MatrixXd l_inv = Eigen::MatrixXd(llt.matrixL()).inverse();
              const double lambda = ContractionRate(jacobians, b, k, p, l_inv);
              if (!(lambda > 0)) continue;
              ++contracting;
              Design d;
              d.qp = qp, d.qv = qv, d.qt = qt, d.qa = qa, d.r = r, d.alpha = alpha,
              d.lambda = lambda;
              ScoreGeometries(p, k, l_inv, w, half, input_half, lambda, &d);
              for (int g = 0; g < 2; ++g) {
                if (d.geometry[g].state < best_state[g].geometry[g].state) best_state[g] = d;
                if (d.geometry[g].worst() < best_worst[g].geometry[g].worst()) best_worst[g] = d;
              }
            }
  std::printf(
      "%s: tilt +-%.3f rad, thrust [%.2f g, %.2f g]; %d designs, %d contract over D's sample\n",
      label, tilt_rad, thrust_lo_g, thrust_hi_g, designs, contracting);
  const char* names[2] = {"the certificate's geometry (ball)", "the ellipsoid geometry"};
  for (int g = 0; g < 2; ++g) {
    std::printf("  %s\n", names[g]);
    Report("smallest state ratio", best_state[g], g);
    Report("smallest worst ratio", best_worst[g], g);
  }
}

}  // namespace

int main() {
  const safed::ModelBundle model = safed::LoadModelBundle("models/quad10d");
  const Eigen::VectorXd w =
      model.disturbance->Evaluate(Eigen::VectorXd::Zero(10), Eigen::VectorXd::Zero(4));
  std::printf("w (models/quad10d, constant): ");
  for (int i = 0; i < 10; ++i) std::printf("%.4f ", w[i]);
  std::printf(
      "\nratio = what the tube needs / the room D gives (state ratio > 1: no nominal fits in D_x, "
      "not even at rest)\n");
  Study("shipped D_x", M_PI / 6, 0.8, 1.25, w);
  Study("narrower D_x", 0.2, 0.9, 1.1, w);
  return 0;
}
