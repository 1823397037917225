// Can any constant metric give quad10d a certified tube that fits its trusted box? (issue 9;
// README "Experiments"). The shipped bundle's tube is refused by the planner at once
// (tube_cannot_fit: its feedback ball is 171 wide after one edge); this program asks whether
// that is the SDP metric's fault or the system's.
//
// Designs: LQR at hover, P from the Riccati equation of (A0 + alpha I, B) with
// Q = diag(q_p I3, q_v I3, q_tau, q_att I2, 1), R = r I4, over a grid of q_p, q_v, q_tau, q_att,
// r and alpha (1,296 designs). For each: K = R^-1 B^T P, and the rate lambda the closed loop
// A(x) - B K keeps in the metric P over D's Jacobians (df/dx at 1,000 uniform states and the 8
// vertices of (tau, roll, pitch)): the largest lambda with (A - BK)^T P + P (A - BK) <= -2 lambda P
// at all of them. Then u = -K dx meets the min-norm feedback's constraint, so
// ||u_fb|| <= ||K dx||: delta_u <= ||K|| (Euclidean) and ||u_fb|| <= ||K P^-1/2|| d (Riemannian).
// With the shipped bundle's constant w (phi <= 0 as certified), the steady tube
// eta = b / lambda, b = MaxMNormOverBox(P, w) (controller/tube.h), gives per design:
//   - the certificate's geometry (what the planner checks): the ball radius eta/sqrt(lambda_min(P))
//     in every state coordinate and the feedback ball delta_u eta / sqrt(lambda_min(P));
//   - the tightest geometry of a constant metric: the ellipsoid's extents eta sqrt(W_kk) and the
//     Riemannian feedback ball eta ||K P^-1/2||.
// Each is divided by the room it needs: a state's half-width in D_x, the smallest input
// half-width of U (1.5). A ratio above 1 means that not even a nominal resting at the centre
// of D fits. Printed: the best design (smallest worst ratio) per geometry and per domain.
// A grid of designs is not an optimisation over all metrics: the figures bound what these
// designs reach, they do not prove that no metric fits.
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
Eigen::MatrixXd Riccati(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                        double r) {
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

struct Design {
  double qp, qv, qt, qa, r, alpha;
  double lambda = 0, ratio_ball = 1e300, ratio_ellipsoid = 1e300;
  double ball = 0, fb_ball = 0, delta_u = 0;  // certificate geometry
  double worst_extent = 0, fb_riemann = 0;    // ellipsoid geometry
  int worst_coordinate = 0;
};

void Report(const char* name, const Design& d, bool ellipsoid) {
  std::printf("  %s: q_p %g q_v %g q_tau %g q_att %g r %g alpha %g -> lambda %.3f\n", name, d.qp, d.qv,
              d.qt, d.qa, d.r, d.alpha, d.lambda);
  if (!ellipsoid) {
    std::printf("    ball radius %.3f, delta_u <= %.2f, feedback ball %.2f; worst ratio %.1f\n", d.ball,
                d.delta_u, d.fb_ball, d.ratio_ball);
  } else {
    std::printf("    worst extent/half-width %.2f (state %d), Riemannian feedback ball %.2f; worst ratio %.1f\n",
                d.worst_extent, d.worst_coordinate, d.fb_riemann, d.ratio_ellipsoid);
  }
}

void Study(const char* label, double tilt_rad, double thrust_lo_g, double thrust_hi_g,
           const Eigen::VectorXd& w) {
  const safed::Quad10d quad;
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(10, 4);
  b.bottomRows(4).setIdentity();
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(10);
  x0[6] = kG;
  const Eigen::MatrixXd a0 = quad.NominalStateJacobian(x0);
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
  Eigen::VectorXd half(10);
  half << 5, 5, 5, 1.5, 1.5, 1.5, 0.5 * (thrust_hi_g - thrust_lo_g) * kG, tilt_rad, tilt_rad, M_PI;
  const double input_half = 1.5;  // the smallest half-width of U
  Design best_ball{}, best_ellipsoid{};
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
              double lambda = 1e300;
              for (const Eigen::MatrixXd& a : jacobians) {
                const Eigen::MatrixXd acl = a - b * k;
                const Eigen::MatrixXd s = l_inv * (acl.transpose() * p + p * acl) * l_inv.transpose();
                lambda = std::min(
                    lambda, -0.5 * Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()))
                                       .eigenvalues()
                                       .maxCoeff());
              }
              if (!(lambda > 0)) continue;
              ++contracting;
              Design d{qp, qv, qt, qa, r, alpha};
              d.lambda = lambda;
              const double eta = safed::MaxMNormOverBox(p, w) / lambda;
              const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(p).eigenvalues()[0];
              d.ball = eta / std::sqrt(lmin);
              d.delta_u = Eigen::JacobiSVD<Eigen::MatrixXd>(k).singularValues()[0];
              d.fb_ball = d.delta_u * d.ball;
              d.ratio_ball = std::max((d.ball * half.cwiseInverse()).maxCoeff(), d.fb_ball / input_half);
              const Eigen::MatrixXd w_dual = p.inverse();
              for (int c = 0; c < 10; ++c) {
                const double e = eta * std::sqrt(w_dual(c, c)) / half[c];
                if (e > d.worst_extent) {
                  d.worst_extent = e;
                  d.worst_coordinate = c;
                }
              }
              d.fb_riemann = eta * Eigen::JacobiSVD<Eigen::MatrixXd>(k * l_inv.transpose()).singularValues()[0];
              d.ratio_ellipsoid = std::max(d.worst_extent, d.fb_riemann / input_half);
              if (d.ratio_ball < best_ball.ratio_ball) best_ball = d;
              if (d.ratio_ellipsoid < best_ellipsoid.ratio_ellipsoid) best_ellipsoid = d;
            }
  std::printf("%s: tilt +-%.3f rad, thrust [%.2f g, %.2f g]; %d designs, %d contract over D\n", label,
              tilt_rad, thrust_lo_g, thrust_hi_g, designs, contracting);
  Report("best in the certificate's geometry", best_ball, false);
  Report("best in the ellipsoid geometry", best_ellipsoid, true);
}

}  // namespace

int main() {
  const safed::ModelBundle model = safed::LoadModelBundle("models/quad10d");
  const Eigen::VectorXd w = model.disturbance->Evaluate(Eigen::VectorXd::Zero(10), Eigen::VectorXd::Zero(4));
  std::printf("w (models/quad10d, constant): ");
  for (int i = 0; i < 10; ++i) std::printf("%.4f ", w[i]);
  std::printf("\nratio = what the tube needs / the room D gives (> 1: no nominal fits, not even at rest)\n");
  Study("shipped D_x", M_PI / 6, 0.8, 1.25, w);
  Study("narrower D_x", 0.2, 0.9, 1.1, w);
  return 0;
}
