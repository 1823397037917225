#!/usr/bin/env python3
"""Design estimate: would flat outputs with a dynamic extension fit the jackal's D?

The unicycle px' = k v cos(theta), py' = k v sin(theta), theta' = k_w omega, v' = a,
omega' = alpha, with the forward acceleration a made a controller state (a' = j) so that the
position p is a flat output of relative degree 3: z = (p, p', p''), p''' = nu with

    nu = R(theta) [k j - k k_w^2 v omega^2;  2 k k_w a omega + k k_w v alpha],

invertible for v > 0. The flat-gain controller puts each axis's three poles at -w; the error
obeys e' = A_cl e + Dz d exactly (docs/tracking.md, "Flat coordinates"), so the per-axis box of
the impulse response's L1 norm bounds p, p' and p'' ("The per-axis tube"). This script maps
that box back to (v, theta, omega, a) and to the feedback alpha with first-order worst-case
chains (a design estimate, not a certified bound; it leaves out the nominal's jumps in a and
the zero-order hold), for the disturbance at the stand-in's smooth-floor noise bound plus
0.002 (the ideal w), and prints the smallest alpha extent over the pole rates. The nominal's
alpha range is what U leaves: 0.8 minus the extent (iterated to a fixed point).

    /usr/bin/python3 bench/jackal_flat_design.py      # numpy and scipy (python3-scipy)
"""
import numpy as np
from scipy.linalg import expm

K_V, K_W = 0.97, 0.93          # the smooth floor's scale factors (datasets/systems.h)
V_MAX, A_ROOM, ALPHA_ROOM = 1.2, 0.6, 0.8
W_PX, W_THETA, W_V, W_OMEGA = 0.012, 0.022, 0.002, 0.002


def l1_norms(w, horizon_s=40.0, dt=1e-3):
    """L1 norms of the impulse responses of (e1, e2, e3, nu) to each channel, one axis."""
    a = np.array([[0, 1, 0], [0, 0, 1], [-w**3, -3 * w**2, -3 * w]])
    gain = np.array([w**3, 3 * w**2, 3 * w])
    outputs = np.vstack([np.eye(3), -gain])
    step, m, acc = expm(a * dt), np.eye(3), np.zeros((4, 3))
    for _ in range(int(horizon_s / dt)):
        acc += np.abs(outputs @ m) * dt
        m = step @ m
    return acc


def extents(w, omega_max, v_lo, a_max, alpha_nom):
    d = np.array([W_PX, K_V * (V_MAX * W_THETA + W_V),
                  K_V * (a_max + K_W * V_MAX * omega_max) * W_THETA + K_V * K_W * (omega_max * W_V + V_MAX * W_OMEGA)])
    h = l1_norms(w) @ d
    r2, r3, r_nu = np.sqrt(2) * h[1], np.sqrt(2) * h[2], np.sqrt(2) * h[3]
    if r2 >= K_V * v_lo:
        return None
    dv = r2 / K_V
    dth = np.arcsin(r2 / (K_V * v_lo))
    p2 = K_V * np.hypot(a_max, K_W * V_MAX * omega_max)           # |p''*|
    dq = r3 + dth * p2                                              # body-frame p'' error
    da = dq / K_V
    v_min = v_lo - dv
    dom = (dq + omega_max * K_V * K_W * dv) / (K_V * K_W * v_min)
    nu_star = K_V * K_W**2 * V_MAX * omega_max**2 + 2 * K_V * K_W * a_max * omega_max + K_V * K_W * V_MAX * alpha_nom
    dn = r_nu + dth * nu_star + 2 * K_V * K_W * (da * (omega_max + dom) + a_max * dom)
    dal = dn / (K_V * K_W * v_min) + alpha_nom * dv / v_min
    return dict(w=w, pos=h[0], v=dv, theta=dth, a=da, omega=dom, alpha=dal)


def best(omega_max, v_lo, a_max):
    alpha_nom, found = ALPHA_ROOM, None
    for _ in range(30):
        rows = [r for r in (extents(w, omega_max, v_lo, a_max, alpha_nom) for w in (1, 1.5, 2, 3, 4, 6)) if r]
        found = min(rows, key=lambda r: r["alpha"])
        new_nom = max(0.0, ALPHA_ROOM - found["alpha"])
        if abs(new_nom - alpha_nom) < 1e-4:
            break
        alpha_nom = new_nom
    return found, alpha_nom


if __name__ == "__main__":
    print("|omega*|  v* >=  |a*|   poles  pos_m  v     theta  a     omega  alpha  room left for alpha*")
    for omega_max in (0.3, 0.6):
        for v_lo in (0.5, 0.8):
            for a_max in (0.2, 0.6):
                r, nom = best(omega_max, v_lo, a_max)
                print(f"{omega_max:<8} {v_lo:<6} {a_max:<6} {r['w']:<6} {r['pos']:.3f}  {r['v']:.3f} {r['theta']:.3f}  "
                      f"{r['a']:.3f} {r['omega']:.3f}  {r['alpha']:.2f}   {nom:.2f}")
