// Rollout simulator for a true system: x(t + dt) from x(t) under a control held over the step
// and a noise draw held over the step, integrated by classical RK4 on
//   xdot = h(x, u) + eps,   eps ~ U[-b(x_k), b(x_k)] drawn once at the step's start x_k.
// The recorded xdot of step k is h(x_k, u_k) + eps_k, so |xdot_k - h(x_k,u_k)| <= b(x_k).
#pragma once

#include <Eigen/Core>

#include "common/rng.h"
#include "datasets/true_system.h"

namespace safed {

// One RK4 step of xdot = Nominal(x, u) + noise (noise, u constant over the step).
Eigen::VectorXd StepHeldNoise(const TrueSystem& system, const Eigen::VectorXd& x,
                              const Eigen::VectorXd& u, const Eigen::VectorXd& noise, double dt_s);

struct Rollout {
  Eigen::MatrixXd states;    // (T + 1) x n: x_0 .. x_T
  Eigen::MatrixXd controls;  // T x m
  Eigen::MatrixXd xdots;     // T x n: Nominal(x_k, u_k) + eps_k
};

// Simulates T = controls.rows() steps from x0. Throws InputError on dimension mismatch or a
// non-positive dt_s.
Rollout SimulateRollout(const TrueSystem& system, const Eigen::VectorXd& x0,
                        const Eigen::MatrixXd& controls, double dt_s, Rng& rng);

}  // namespace safed
