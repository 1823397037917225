// IntegrateLearnedDyn and TrkErrBnd of paper Algorithm 1 (lines 6 and 7), used by the planner
// and the executor (the independent plan checker has its own implementations, check.cc).
//
// IntegrateLearnedDyn: classical RK4 on the learned mean dynamics xdot = hhat(x, u) =
// f(x) + g(x) u with u held constant, `substeps` equal steps over [0, dt_s].
// TrkErrBnd: the tube bound eta along that trajectory, the paper's tracking-error
// bound (docs/method.md item 7) with the square-root departure, by the controller library's one
// implementation (controller/tube.h: TubeDisturbanceTerm at every grid point, IntegrateTube).
// Thread safety: the free functions have no shared state (the models' const methods are
// reentrant); an Rk4Integrator is not shared between threads.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "controller/tube.h"
#include "models/components.h"

namespace safed::planner {

struct EdgeTrajectory {
  Eigen::MatrixXd x;     // (substeps + 1) x nx, x.row(0) = x0
  Eigen::MatrixXd xdot;  // (substeps + 1) x nx, hhat(x_k, u) at the grid points
};

// The RK4 integrator behind IntegrateLearnedDyn and Rk4Step, with its work vectors kept
// between calls, so that repeated integrations allocate nothing of their own (the model's F
// may still allocate its result). hhat(x, u) = f(x) + g u with g u formed once per input when
// g is constant, and f(x) = A x + c evaluated in place for LinearDynamics. The arithmetic is
// the classical RK4 step, operation for operation, whatever the path (results are the same
// bits as a plain implementation's). Not thread-safe: one object per thread.
class Rk4Integrator {
 public:
  // `kernel` evaluates a network f (Dynamics::FIntoKernel); kReference: the reference bits.
  explicit Rk4Integrator(const Dynamics& dynamics,
                         NetworkKernel kernel = NetworkKernel::kReference);
  const Dynamics& dynamics() const { return d_; }
  // Sets u (held constant) for the following calls.
  void SetInput(const Eigen::VectorXd& u);
  // hhat(x, u) into *out.
  void Evaluate(const Eigen::VectorXd& x, Eigen::VectorXd* out);
  // One RK4 step of length h_s from x with k1 = hhat(x, u) given; the result into *out
  // (which must not alias x or k1).
  void Step(const Eigen::VectorXd& x, const Eigen::VectorXd& k1, double h_s, Eigen::VectorXd* out);
  // `substeps` equal steps over [0, dt_s] from x0 into *e (resized only when its shape differs).
  // `f0`, when given, is f(x0) (FreeDrift), shared by every input tried from x0: the first
  // stage is then f0 + g u, with the same bits as evaluating it (g constant only).
  // With end_derivative false the last row of e->xdot is left unset (EndDerivative fills it
  // when it is needed: the planner needs it only for the candidates it checks).
  // With `stop`, the integration ends at the first grid point whose state satisfies it (then
  // true is returned and *e is valid only up to that point; end_derivative is not applied).
  bool Integrate(const Eigen::VectorXd& x0, const Eigen::VectorXd& u, double dt_s, int substeps,
                 EdgeTrajectory* e, const Eigen::VectorXd* f0 = nullptr, bool end_derivative = true,
                 const std::function<bool(const Eigen::VectorXd&)>* stop = nullptr);
  // Integrate (end_derivative false) for several inputs from one x0; in lockstep for a model
  // that evaluates columns together (Dynamics::evaluates_columns_together, a network f with a
  // constant g): every RK4 stage evaluates the drift of all the states in one
  // Dynamics::FColumnsIntoKernel call, so that a network's weights are read once per stage for
  // all of them. *edges[i] gets the bits Integrate(x0, *us[i], dt_s, substeps, edges[i], f0,
  // false) gives. f0 (f(x0), FreeDrift) must be given exactly when g is constant.
  // With `stop`, an input whose state at a grid point satisfies it leaves the lockstep there:
  // (*stopped)[i] is then true and *edges[i] is valid only up to that point.
  void IntegrateColumns(const Eigen::VectorXd& x0, const std::vector<const Eigen::VectorXd*>& us,
                        double dt_s, int substeps, const std::vector<EdgeTrajectory*>& edges,
                        const Eigen::VectorXd* f0,
                        const std::function<bool(const Eigen::VectorXd&)>* stop = nullptr,
                        std::vector<char>* stopped = nullptr);
  // Sets the last row of e->xdot to hhat(x_end, u).
  void EndDerivative(const Eigen::VectorXd& u, EdgeTrajectory* e);
  // f(x) into *out (the drift, u = 0 in f + g u); requires dynamics().g_is_constant().
  void FreeDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out) const;

 private:
  const Dynamics& d_;
  NetworkKernel kernel_;
  const LinearDynamics* linear_ = nullptr;
  bool constant_g_ = false;
  Eigen::MatrixXd g_;
  Eigen::VectorXd u_, gu_, cgu_, k2_, k3_, k4_, tmp_, x_, k_;
  Eigen::MatrixXd gus_, xs_, ks_, k2s_, k3s_, k4s_, tmps_;  // IntegrateColumns' columns
  std::vector<Eigen::Index> live_;                          // the input of each of those columns
  // The drift of each column of x plus its column of gus_, into *out.
  void EvaluateColumns(const Eigen::MatrixXd& x, Eigen::MatrixXd* out);
};

EdgeTrajectory IntegrateLearnedDyn(const Dynamics& dynamics, const Eigen::VectorXd& x0,
                                   const Eigen::VectorXd& u, double dt_s, int substeps);

// One classical RK4 step of length h_s from x (the step IntegrateLearnedDyn repeats). `k1`, when
// given, is hhat(x, u), already evaluated. A convenience: it builds an Rk4Integrator per call
// (a propagator called in a loop, bench/bench_planner.cc's OMPL one, keeps one instead).
Eigen::VectorXd Rk4Step(const Dynamics& dynamics, const Eigen::VectorXd& x,
                        const Eigen::VectorXd& u, double h_s, const Eigen::VectorXd* k1 = nullptr);

// eta at the rows of `x` (grid spacing dt_s / (rows - 1)), starting from eta0, for the
// constant input u; eta[0] = eta0. On each step the disturbance term is held at the larger of
// its values at the step's two ends, so eta is not understated wherever the term is monotone
// between grid points (linear interpolation, as IntegrateTube does across a whole grid,
// understates it by up to 3 % where a ReLU network's w turns a corner between grid points).
// With the bounded-gain tube's projections (constants.projections), each step bounds the term
// over the tube's set instead (controller/tube_shape.h TubeStepOverSet), with the nominal's
// bow between grid points from `xdot` (its rows: hhat at the rows of x), then required.
std::vector<double> TrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                              const TubeConstants& constants, const Eigen::MatrixXd& x,
                              const Eigen::VectorXd& u, double dt_s, double eta0,
                              const Eigen::MatrixXd* xdot = nullptr);
// The shaped tube's steps (constants.projections required) into *eta (resized to x's rows).
void ShapedTrkErrBnd(const Metric& metric, const DisturbanceBound& w,
                     const TubeConstants& constants, const Eigen::MatrixXd& x,
                     const Eigen::MatrixXd& xdot, const Eigen::VectorXd& u, double dt_s,
                     double eta0, std::vector<double>* eta);

}  // namespace safed::planner
