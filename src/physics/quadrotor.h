// The physics of the known models, shared by the simulated stand-ins (datasets/systems.h) and
// the known-model dynamics of a bundle (models/components.h), so that neither depends on the
// other.
//
// The thrust-attitude quadrotor (paper Sec. V-A, Singh et al. ICRA 2017), NED frame (z down):
// x = [px, py, pz, vx, vy, vz, tau, roll, pitch, yaw], u = [tau_dot, roll_rate, pitch_rate,
// yaw_rate]; p' = v, v' = g e3 - tau [sin(pitch), -cos(pitch) sin(roll), cos(pitch) cos(roll)],
// (tau, roll, pitch, yaw)' = u.
#pragma once

#include <Eigen/Core>

namespace safed {

constexpr double kGravity_mps2 = 9.81;

// h(x, 0) into *out (size 10), allocating nothing.
void QuadrotorNominalDrift(const Eigen::VectorXd& x, Eigen::VectorXd* out);
// dh/dx (h does not depend on x through u: dh/du = [0; I_4]).
Eigen::MatrixXd QuadrotorNominalStateJacobian(const Eigen::VectorXd& x);

// A multirotor commanded by attitude and collective thrust (the crazyflie; z up),
// u = (roll, pitch, a_T): the acceleration the thrust gives against gravity,
// T(u) = (g + a_T) (cos roll sin pitch, -sin roll, cos roll cos pitch) - g e3.
Eigen::Vector3d ThrustAcceleration(const Eigen::VectorXd& u, double gravity_mps2);

}  // namespace safed
