#!/usr/bin/env python3
"""Design estimate: does a look-ahead (hand) point controller fit the jackal's D?

The unicycle px' = k v cos(theta) + w_x, py' = k v sin(theta) + w_y, theta' = k_w omega + w_th,
v' = a + w_v, omega' = alpha + w_om. The point h = p + L c(theta) a distance L ahead of the
axle, c = (cos, sin), n = (-sin, cos), D = diag(k, L k_w), R = R(theta), J the quarter turn:

    h' = q + d1,       q = R D (v, omega),        d1 = w_p + L w_th n
    q' = nu + d2,      nu = R D u + k_w omega J q,  d2 = w_th J q + R D (w_v, w_om)

so h obeys two decoupled double integrators with static feedback (no dynamic extension, no 1/v)

    u = D^-1 R^T nu + (L k_w^2 omega^2 / k, -k v omega / L),   nu = nu* - k1 (h - h*) - k2 (q - q*).

Per axis, the error (h - h*, q - q*) is the exact linear system with poles at -w (k1 = w^2,
k2 = 2 w) driven by d1, d2, so the L1 norm of its impulse response bounds each axis. theta is
the internal state: theta' = (|q| / L) sin(psi - theta) + w_th with q = |q| c(psi), which
contracts at the rate k v / L (the derivative in theta is -c(theta).q / L = -k v / L), so

    |theta - theta*| <= (|q - q*| + L b_th) / (k v_min).

Everything else follows from first-order worst-case chains (a design estimate, not a certified
bound): k dv <= |e2| + |dth| (L k_w |omega*| + |q*| |dth|), L k_w domega <= |e2| + |q*| |dth|, and
the feedback from the two terms of u. The nominal's input and turn-rate ranges are what the
tube leaves inside D_x and U. Unlike the flat outputs of relative degree 3, the nominal's jumps
in u* at edge switches enter only nu*, not the error.

The second part executes the controller on the true stand-in (smooth floor, uniform noise at
its bound plus the model-error margin on v and omega) along random nominals in the design's
ranges and prints the worst errors beside the estimate.

    /usr/bin/python3 bench/jackal_handpoint_design.py      # numpy and scipy (python3-scipy)
"""
import numpy as np
from scipy.linalg import expm

K_V, K_W = 0.97, 0.93                          # the smooth floor's scale factors
B_P, B_TH, B_V, B_OM = 0.012, 0.022, 0.002, 0.002  # noise bound + 0.002 (the ideal w)
V_LO_D, V_HI_D, OM_D, A_U, AL_U = 0.3, 1.2, 1.25, 0.6, 0.8
V_HI = 1.0                                     # the nominal's top speed


def l1_norms(w, horizon_s=40.0, dt=2e-3):
    """L1 norms of the impulse responses of (e1, e2, feedback) to (d1, d2), one axis."""
    a = np.array([[0, 1], [-w * w, -2 * w]])
    outputs = np.vstack([np.eye(2), -np.array([w * w, 2 * w])])
    step, m, acc = expm(a * dt), np.eye(2), np.zeros((3, 2))
    for _ in range(int(horizon_s / dt)):
        acc += np.abs(outputs @ m) * dt
        m = step @ m
    return acc


def extents(lookahead, norms, v_lo, om, a_n, al_n, scale=1.0):
    q_max = np.hypot(K_V * V_HI, lookahead * K_W * om)
    d = scale * np.array([B_P + lookahead * B_TH,
                          q_max * B_TH + K_V * B_V + lookahead * K_W * B_OM])
    e1, e2, dnu = np.sqrt(2) * (norms @ d)
    dth, dv = 0.0, 0.0
    for _ in range(100):                       # fixed point of the theta and v bounds
        dv = (e2 + dth * (lookahead * K_W * om + q_max * dth)) / K_V
        if v_lo - dv <= 0:
            return None
        dth = (e2 + lookahead * scale * B_TH) / (K_V * (v_lo - dv))
    dom = (e2 + q_max * dth) / (lookahead * K_W)
    nu_max = q_max * K_W * om + np.hypot(K_V * a_n, lookahead * K_W * al_n)
    dnu_rot = dnu + nu_max * dth
    da = dnu_rot / K_V + lookahead * K_W**2 * (2 * om * dom + dom**2) / K_V
    dal = dnu_rot / (lookahead * K_W) + K_V * (dv * om + V_HI * dom + dv * dom) / lookahead
    slack = min(v_lo - dv - V_LO_D, V_HI_D - V_HI - dv, OM_D - om - dom,
                A_U - a_n - da, AL_U - al_n - dal)
    return dict(pos=e1 + lookahead * dth, v=dv, theta=dth, omega=dom, a=da, alpha=dal, slack=slack)


def best_design(norms_by_pole, v_lo, om, a_n, al_n, scale=1.0):
    rows = []
    for lookahead in (0.2, 0.3, 0.5, 0.8, 1.2, 1.6):
        for w, norms in norms_by_pole.items():
            r = extents(lookahead, norms, v_lo, om, a_n, al_n, scale)
            if r:
                rows.append(dict(r, L=lookahead, w=w))
    return max(rows, key=lambda r: r["slack"])


def monte_carlo(design, v_lo, om, a_n, al_n, runs=40, seconds=30.0, dt=0.01, seed=1):
    """Worst errors of the hand-point controller on the true unicycle, nominal in the ranges."""
    rng, lk, w = np.random.default_rng(seed), design["L"], design["w"]
    worst = dict(pos=0.0, v=0.0, theta=0.0, omega=0.0, a=0.0, alpha=0.0)
    for _ in range(runs):
        xs = np.array([0, 0, 0, rng.uniform(v_lo, V_HI), rng.uniform(-om, om)])
        x = xs.copy()
        for step in range(int(seconds / dt)):
            if step % 75 == 0:                 # a new nominal input every 0.75 s
                us = rng.uniform([-a_n, -al_n], [a_n, al_n])
            us_eff = us.copy()                 # keep the nominal inside its speed and turn box
            if (xs[3] >= V_HI and us[0] > 0) or (xs[3] <= v_lo and us[0] < 0):
                us_eff[0] = 0.0
            if abs(xs[4]) >= om and us[1] * xs[4] > 0:
                us_eff[1] = 0.0
            u = hand_point_control(x, xs, us_eff, lk, w)
            noise = rng.choice([-1, 1], 5) * np.array([B_P, B_P, B_TH, B_V, B_OM])
            x = x + dt * (unicycle(x, u) + noise)
            xs = xs + dt * unicycle(xs, us_eff)
            worst["pos"] = max(worst["pos"], np.hypot(*(x[:2] - xs[:2])))
            for key, i in (("theta", 2), ("v", 3), ("omega", 4)):
                worst[key] = max(worst[key], abs(x[i] - xs[i]))
            worst["a"] = max(worst["a"], abs(u[0] - us_eff[0]))
            worst["alpha"] = max(worst["alpha"], abs(u[1] - us_eff[1]))
    return worst


def unicycle(x, u):
    return np.array([K_V * x[3] * np.cos(x[2]), K_V * x[3] * np.sin(x[2]), K_W * x[4], u[0], u[1]])


def hand_state(x, lk):
    c = np.array([np.cos(x[2]), np.sin(x[2])])
    rot = np.array([[c[0], -c[1]], [c[1], c[0]]])
    return x[:2] + lk * c, rot @ np.array([K_V * x[3], lk * K_W * x[4]]), rot


def hand_point_control(x, xs, us, lk, w):
    hs, qs, rots = hand_state(xs, lk)
    h, q, rot = hand_state(x, lk)
    quarter = np.array([[0, -1], [1, 0]])
    gain_d = np.diag([K_V, lk * K_W])
    nu_s = rots @ gain_d @ us + K_W * xs[4] * quarter @ qs
    nu = nu_s - w * w * (h - hs) - 2 * w * (q - qs)
    return (np.linalg.solve(gain_d, rot.T @ nu)
            + np.array([lk * K_W**2 * x[4]**2 / K_V, -K_V * x[3] * x[4] / lk]))


def main():
    norms = {w: l1_norms(w) for w in (0.5, 0.75, 1, 1.5, 2, 3, 4, 6)}
    cases = [(v_lo, om, r, r) for v_lo in (0.5, 0.8) for om in (0.3, 0.6) for r in (0.1, 0.2, 0.3)]
    print("nominal: v* >= | |omega*| <= | |a*|,|alpha*| <=  ->  L    poles  pos_m  v      theta  "
          "omega  a      alpha  slack   (slack < 0: does not fit)")
    for v_lo, om, a_n, al_n in cases:
        r = best_design(norms, v_lo, om, a_n, al_n)
        print(f"{v_lo:<10} {om:<13} {a_n:<16} {r['L']:<4} {r['w']:<6} {r['pos']:.3f}  {r['v']:.3f}  "
              f"{r['theta']:.3f}  {r['omega']:.3f}  {r['a']:.3f}  {r['alpha']:.3f}  {r['slack']:+.3f}")
    print("\nthe fitting case with the disturbance scaled (the trained w is about twice the ideal):")
    for scale in (1.0, 1.25, 1.5, 2.0):
        r = best_design(norms, 0.8, 0.3, 0.2, 0.2, scale)
        print(f"  w x {scale:<4}: L {r['L']}, poles {r['w']}, pos {r['pos']:.3f} m, slack {r['slack']:+.3f}")
    v_lo, om, a_n, al_n = 0.8, 0.3, 0.2, 0.2
    design = best_design(norms, v_lo, om, a_n, al_n)
    worst = monte_carlo(design, v_lo, om, a_n, al_n)
    print(f"\nMonte Carlo (40 runs of 30 s, sign-switching noise at the bound), design L {design['L']}, "
          f"poles {design['w']}:")
    for key in ("pos", "v", "theta", "omega", "a", "alpha"):
        print(f"  {key:<6} worst {worst[key]:.4f}  estimate {design[key]:.4f}  ratio {design[key] / worst[key]:.1f}")


if __name__ == "__main__":
    main()
