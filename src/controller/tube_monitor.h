// The runtime tube monitor: what a robot's safety layer calls at each control step to learn
// whether the measured state is inside the certified tube of the plan it executes, with what
// margin, and which control to apply (docs/audit.md, step 6).
//
// At time t the monitor computes the nominal x*(t) as the executor does (RK4 on the model from
// the plan's grid point before t, with that interval's u*), runs the bundle's controller, and
// compares the tube's distance with the certified bound at t:
//   - Riemannian tubes (min-norm, bounded gain): d = sqrt(E) of the controller's curve (an
//     upper bound of the geodesic distance d(x*, x)) against eta(t) = max(eta_i, eta_i+1) on
//     the grid interval, the bound the planner certified over the interval;
//   - the stationary box tube (flat gain): d = max_k |x_k - x*_k| / h_k against 1.
// margin = 1 - d / eta: 1 on the nominal, 0 on the tube's boundary, negative outside.
//
// Grid times. A time within kGridSnap_s (1 ns) below a grid point t_i counts as t_i: a robot's
// clock of steps x period lands a rounding error off the plan's grid (120 x 0.01 s against a
// t_i of 1.2000000000000002), and the control it holds from there must be the next interval's
// u*. Holding the previous edge's u* for a whole period past a switch is outside the tube's
// zero-order-hold bound, which assumes control steps at the grid points (the crazyflie's box
// tube leaves by 31 % after a 10 ms hold of a 0.46 rad roll jump).
//
// Contract: Check is called with non-decreasing times along one trajectory (the controller's
// warm start carries over); one monitor per trajectory, not thread-safe; the model must
// outlive it.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "controller/ccm_controller.h"
#include "controller/tube.h"
#include "models/bundle.h"

namespace safed {

inline constexpr double kGridSnap_s = 1e-9;  // see "Grid times" above

// The nominal and its certified tube as a plan file holds them (planner/plan.h: t_s, x_star,
// u_star, eta, tube).
struct MonitoredPlan {
  std::vector<double> t_s;  // N, increasing from 0
  Eigen::MatrixXd x_star;   // N x nx
  Eigen::MatrixXd u_star;   // N x nu, u_star row i applies on [t_i, t_i+1)
  std::vector<double> eta;  // N
  TubeConstants tube;
};

struct TubeReading {
  bool inside = false;  // d <= eta (false for a non-finite state or distance, and past the end)
  double margin = 0.0;  // 1 - d / eta (-inf when eta is 0 and x is not x*, or d is not finite)
  double distance = 0.0, eta = 0.0;
  // t after the plan's last time: no tube is certified there, so inside is false; distance
  // and margin are against the final state and tube.
  bool past_end = false;
  Eigen::VectorXd x_star, u_star, u;  // the nominal at t and the control to apply
};

// The stationary tube's scale at error e = x - x*: the largest |e_k| / state[k] (1 on the box's
// boundary), the quantity its eta = 1 bounds.
double BoxDistance(const TubeProjections& projections, const Eigen::VectorXd& e);

// The bundle's controller (min-norm, bounded gain or flat gain) at the tube's rate.
std::unique_ptr<CcmController> MakeController(const ModelBundle& model, const TubeConstants& tube,
                                              const CcmControllerOptions& options);

class TubeMonitor {
 public:
  // Throws InputError naming the member when the plan's sizes (or its tube's projections) do
  // not match the model, its grid is not increasing from 0, an eta is negative or not finite,
  // or the tube is invalid (a stationary tube needs projections).
  TubeMonitor(const ModelBundle& model, MonitoredPlan plan,
              const CcmControllerOptions& options = {});
  // Throws InputError for a negative or non-finite t or an x of the wrong size.
  TubeReading Check(double t_s, const Eigen::VectorXd& x);
  const MonitoredPlan& plan() const { return plan_; }

 private:
  const ModelBundle& model_;
  MonitoredPlan plan_;
  std::unique_ptr<CcmController> controller_;
};

}  // namespace safed
