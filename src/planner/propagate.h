// IntegrateLearnedDyn and TrkErrBnd of paper Algorithm 1 (lines 6 and 7), shared by the
// planner and the independent plan checker (which calls them on a finer grid).
//
// IntegrateLearnedDyn: classical RK4 on the learned mean dynamics xdot = hhat(x, u) =
// f(x) + g(x) u with u held constant, `substeps` equal steps over [0, dt_s].
// TrkErrBnd: the tube bound eta along that trajectory, paper eqs. (plantrackerr),
// (track_dist_bound), (trk_bnd) with the square-root departure, by the controller library's one
// implementation (controller/tube.h: TubeDisturbanceTerm at every grid point, IntegrateTube).
// Thread safety: free functions; the models' const methods are reentrant.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "controller/tube.h"
#include "models/components.h"

namespace safed::planner {

struct EdgeTrajectory {
  Eigen::MatrixXd x;     // (substeps + 1) x nx, x.row(0) = x0
  Eigen::MatrixXd xdot;  // (substeps + 1) x nx, hhat(x_k, u) at the grid points
};

EdgeTrajectory IntegrateLearnedDyn(const Dynamics& dynamics, const Eigen::VectorXd& x0,
                                   const Eigen::VectorXd& u, double dt_s, int substeps);

// One classical RK4 step of length h_s from x (the step IntegrateLearnedDyn repeats; a
// propagator for other planners, bench/bench_planner.cc's OMPL one, takes the same). `k1`, when
// given, is hhat(x, u), already evaluated.
Eigen::VectorXd Rk4Step(const Dynamics& dynamics, const Eigen::VectorXd& x,
                        const Eigen::VectorXd& u, double h_s, const Eigen::VectorXd* k1 = nullptr);

// eta at the rows of `x` (grid spacing dt_s / (rows - 1)), starting from eta0, for the
// constant input u; eta[0] = eta0. On each step the disturbance term is held at the larger of
// its values at the step's two ends, so eta is not understated wherever the term is monotone
// between grid points (linear interpolation, as IntegrateTube does across a whole grid,
// understates it by up to 3 % where a ReLU network's w turns a corner between grid points).
std::vector<double> TrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                              const TubeConstants& constants, const Eigen::MatrixXd& x,
                              const Eigen::VectorXd& u, double dt_s, double eta0);

}  // namespace safed::planner
