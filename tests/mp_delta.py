"""mp_delta.py - an independent high-precision (mpmath) model of the Delta's loops, for the 3D singularity map's tests.

Written from codegen/mechanisms/delta.toml's header and numbers, not from codegen: motors at
A_i = R_b (cos phi_i, sin phi_i, 0), phi_i = (i-1) 120 deg, each arm turning about t_i = (-sin phi_i, cos phi_i, 0)
with theta_i > 0 lowering it, so the elbow is B_i = A_i + L_a (cos theta_i u_i - sin theta_i e_z),
u_i = (cos phi_i, sin phi_i, 0); a forearm of length L_f from B_i to C_i = P + r_p u_i on a universal joint whose
first axis is the arm's own axis t_i (the file's [0, 1, 0] in the arm frame) and whose cross axis is normal to it
and to the forearm. R_b = 0.20, L_a = 0.25, L_f = 0.55, r_p = 0.05 m.

The platform P solves the three spheres |P - e_i| = L_f, e_i = B_i - r_p u_i. Here it is found by the classical
route, not codegen's formula: the two radical planes of spheres (1, 2) and (1, 3) meet in a line normal to the
centres' plane; m, that line's point in the centres' plane, solves a 3 x 3 linear system (mpmath's lu_solve), and
disc = L_f^2 - |m - e_1|^2 is the squared half-chord the line cuts from sphere 1: P = m +/- sqrt(disc) n/|n| exists
iff disc >= 0, and the fold (disc = 0) is where the two roots meet.
"""
from __future__ import annotations

import math

import mpmath as mp
import numpy as np

mp.mp.dps = 34
RB, LA, LF, RP = mp.mpf("0.20"), mp.mpf("0.25"), mp.mpf("0.55"), mp.mpf("0.05")
PHI = [mp.mpf(k) * 2 * mp.pi / 3 for k in range(3)]


def _u(i):
    return mp.matrix([mp.cos(PHI[i]), mp.sin(PHI[i]), 0])


def _t(i):
    return mp.matrix([-mp.sin(PHI[i]), mp.cos(PHI[i]), 0])


def _cross(a, b):
    return mp.matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def elbow(i: int, theta):
    """B_i (m) at motor angle theta (rad)."""
    ez = mp.matrix([0, 0, 1])
    return RB * _u(i) + LA * (mp.cos(theta) * _u(i) - mp.sin(theta) * ez)


def elbow_rate(i: int, theta):
    """dB_i/dtheta_i."""
    ez = mp.matrix([0, 0, 1])
    return LA * (-mp.sin(theta) * _u(i) - mp.cos(theta) * ez)


def spheres(theta_deg):
    """(disc m^2, m, n, the centres e_i) at motor angles theta_deg (degrees), as the module doc says:
    n = (e2 - e1) x (e3 - e1), and P = m +/- sqrt(disc) n/|n| where disc >= 0."""
    th = [mp.radians(mp.mpf(x)) for x in theta_deg]
    e = [elbow(i, th[i]) - RP * _u(i) for i in range(3)]
    n = _cross(e[1] - e[0], e[2] - e[0])
    # radical plane of spheres 1 and j (equal radii): (e_j - e_1) . X = (|e_j|^2 - |e_1|^2) / 2
    M = mp.matrix([[(e[1] - e[0])[k] for k in range(3)], [(e[2] - e[0])[k] for k in range(3)], [n[k] for k in range(3)]])
    rhs = mp.matrix([(_dot(e[1], e[1]) - _dot(e[0], e[0])) / 2, (_dot(e[2], e[2]) - _dot(e[0], e[0])) / 2,
                     _dot(n, e[0])])
    m = mp.lu_solve(M, rhs)
    disc = LF ** 2 - _dot(m - e[0], m - e[0])
    return disc, m, n, e


def roots(theta_deg, clamp: bool = False):
    """The platform positions (a list of 0 to 2 mp vectors); `clamp`: disc < 0 by rounding counts as the fold."""
    disc, m, n, _ = spheres(theta_deg)
    if disc < 0 and not clamp:
        return []
    s = mp.sqrt(max(disc, mp.mpf(0))) / mp.sqrt(_dot(n, n))
    return [m + s * n, m - s * n]


def phi_p(theta_deg, P):
    """The 9 x 9 Jacobian of the three loops C_i - tip_i in (P, alpha_i, beta_i): [I | -a1 x (L_f f_i) | -a2 x ...]."""
    th = [mp.radians(mp.mpf(x)) for x in theta_deg]
    J = mp.zeros(9, 9)
    for i in range(3):
        fore = P + RP * _u(i) - elbow(i, th[i])          # C_i - B_i = L_f f_i
        a1 = _t(i)
        a2 = _cross(a1, fore)
        if mp.norm(a2) < mp.mpf(10) ** (-25):            # gimbal lock: any axis normal to a1 (its column is 0 anyway)
            a2 = mp.matrix([0, 0, 1])
        a2 = a2 / mp.norm(a2)
        for k in range(3):
            J[3 * i + k, k] = 1
        c1, c2 = -_cross(a1, fore), -_cross(a2, fore)
        for k in range(3):
            J[3 * i + k, 3 + 2 * i] = c1[k]
            J[3 * i + k, 4 + 2 * i] = c2[k]
    return J


def sigma_ratio(theta_deg, P) -> float:
    """sigma_min / sigma_max of phi_p at (theta, P)."""
    s = mp.svd_r(phi_p(theta_deg, P), compute_uv=False)
    vals = sorted(float(abs(x)) for x in s)
    return vals[0] / vals[-1]


def type1_cos(theta_deg, P, i: int) -> float:
    """cos of the angle between forearm i (C_i - B_i) and its elbow's velocity dB_i/dtheta_i."""
    th = mp.radians(mp.mpf(theta_deg[i]))
    fore = P + RP * _u(i) - elbow(i, th)
    rate = elbow_rate(i, th)
    return float(_dot(fore, rate) / (mp.norm(fore) * mp.norm(rate)))


def gimbal_sin(theta_deg, P, i: int) -> float:
    """|f_i x t_i|: the sine of the angle between forearm i and its universal's first axis."""
    th = mp.radians(mp.mpf(theta_deg[i]))
    fore = P + RP * _u(i) - elbow(i, th)
    return float(mp.norm(_cross(fore / mp.norm(fore), _t(i))))


def disc_float(theta_deg: np.ndarray) -> np.ndarray:
    """disc (m^2) at rows of angles (degrees) in float64 by the same construction (to find brackets quickly)."""
    th = np.radians(np.asarray(theta_deg, dtype=float))
    phi = np.arange(3) * 2 * math.pi / 3
    u = np.stack([np.cos(phi), np.sin(phi), np.zeros(3)], axis=1)
    ez = np.array([0.0, 0.0, 1.0])
    e = [0.2 * u[i] + 0.25 * (np.cos(th[:, i, None]) * u[i] - np.sin(th[:, i, None]) * ez) - 0.05 * u[i]
         for i in range(3)]
    n = np.cross(e[1] - e[0], e[2] - e[0])
    M = np.stack([e[1] - e[0], e[2] - e[0], n], axis=1)
    rhs = np.stack([(np.sum(e[1] ** 2, 1) - np.sum(e[0] ** 2, 1)) / 2, (np.sum(e[2] ** 2, 1) - np.sum(e[0] ** 2, 1)) / 2,
                    np.sum(n * e[0], 1)], axis=1)
    m = np.linalg.solve(M, rhs[..., None])[..., 0]
    return 0.55 ** 2 - np.sum((m - e[0]) ** 2, axis=1)


def fold_on_lines(lo_deg, hi_deg, n_lines: int, seed: int, samples: int = 400, tol_deg: float = 1e-10):
    """Fold points (degrees) by bisection along random lines through the box [lo, hi]: each line through a random
    point of the box in a random direction, clipped to the box; disc's sign changes between float samples are
    bisected in mpmath to tol_deg. Returns an (M, 3) array."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo_deg, float), np.asarray(hi_deg, float)
    out = []
    for _ in range(n_lines):
        p = lo + rng.random(3) * (hi - lo)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        with np.errstate(divide="ignore"):
            ta, tb = (lo - p) / d, (hi - p) / d
        t0, t1 = np.max(np.minimum(ta, tb)), np.min(np.maximum(ta, tb))
        ts = np.linspace(t0, t1, samples)
        vals = disc_float(p[None] + ts[:, None] * d[None])
        for k in np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:])):
            a, b = mp.mpf(ts[k]), mp.mpf(ts[k + 1])
            fa = spheres([p[j] + a * d[j] for j in range(3)])[0]
            while b - a > tol_deg:
                c = (a + b) / 2
                fc = spheres([p[j] + c * d[j] for j in range(3)])[0]
                if (fc > 0) == (fa > 0):
                    a, fa = c, fc
                else:
                    b = c
            out.append([float(p[j] + (a + b) / 2 * d[j]) for j in range(3)])
    return np.array(out).reshape(-1, 3)


def near_fold(theta_deg, eps_deg: float) -> bool:
    """Whether disc changes sign (or vanishes) within eps_deg of the point along some axis: the point lies within
    eps of the fold."""
    for k in range(3):
        a = [mp.mpf(x) for x in theta_deg]
        b = list(a)
        a[k] -= mp.mpf(eps_deg)
        b[k] += mp.mpf(eps_deg)
        da, db = spheres(a)[0], spheres(b)[0]
        if da == 0 or db == 0 or (da > 0) != (db > 0):
            return True
    return False
