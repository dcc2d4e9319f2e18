"""numeric_rps3.py - an independent numpy model of tests/data/rps3.toml's 3-RPS platform: its loops and the careful continuation of σ.

Nothing here comes from codegen: the geometry is written out below as data (RPS3), the unknowns are
the platform's pose (centre p, rotation R) and the equations per leg i are the 3-RPS's own,

    (W_i − B_i) · t_i = 0        (the leg stays in the plane of its base revolute, axis t_i),
    |W_i − B_i|² = s_i²          (the leg's length),       W_i = p + R a_i,

six equations in the six pose unknowns. `continue_path` follows the solution from the reference
(home) along the straight path s(t) = s_ref + t (s − s_ref) by pseudo-arclength continuation
(Keller): the curve (pose, t) is followed by its unit tangent, so it goes through a fold of t (where
the path's branch turns back) instead of jumping; whether t reaches 1 or turns back before is then a
fact of the branch, not of a step size. Steps of at most 2e-3 (in m, rad and t together), each
corrected by Newton to 1e-14 m; rotations are updated on SO(3) (R ← exp(ŵ) R), so no chart is
involved and a fold found is the mechanism's, not a coordinate singularity's.
"""
from __future__ import annotations

import numpy as np

RPS3 = {"base_radius": 0.4, "platform_radius": 0.2, "home_height": 0.5, "angles_deg": [0.0, 120.0, 240.0]}
TOL = 1e-14          # m: the corrector's residual (rounding at this size is ~1e-16 m)
STEP = 2e-3          # the arclength step, in (m, rad, t) together: the curve is followed 500 steps per unit


def geometry(p=RPS3):
    """(B, a, t): base joints, platform points (platform frame), base revolute axes; rows per leg."""
    ang = np.radians(p["angles_deg"])
    u = np.stack([np.cos(ang), np.sin(ang), 0 * ang], axis=1)
    t = np.stack([-np.sin(ang), np.cos(ang), 0 * ang], axis=1)
    return p["base_radius"] * u, p["platform_radius"] * u, t


def home_legs(p=RPS3) -> np.ndarray:
    """The leg lengths at home (platform centre (0, 0, h), level), m."""
    B, a, _ = geometry(p)
    return np.linalg.norm(a + [0.0, 0.0, p["home_height"]] - B, axis=1)


def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _exp(w):
    th = float(np.linalg.norm(w))
    K = _hat(w)
    if th < 1e-12:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K


def residual(pos, R, s, p=RPS3) -> np.ndarray:
    """The six equations at the pose (pos, R) and leg lengths s: (plane_i, length_i² − s_i²), m and m²."""
    B, a, t = geometry(p)
    d = pos + a @ R.T - B
    return np.concatenate([np.einsum("ij,ij->i", d, t), np.einsum("ij,ij->i", d, d) - np.asarray(s) ** 2])


def _jacobian(pos, R, p=RPS3) -> np.ndarray:
    """∂residual/∂(δp, δw) at (pos, R) for the update p + δp, exp(δŵ) R (6 × 6)."""
    B, a, t = geometry(p)
    ra = a @ R.T
    d = pos + ra - B
    J = np.zeros((6, 6))
    for i in range(3):
        dW = np.hstack([np.eye(3), -_hat(ra[i])])        # dW_i / d(δp, δw)
        J[i] = t[i] @ dW
        J[3 + i] = 2 * d[i] @ dW
    return J


def legs_residual(pos, R, s, p=RPS3) -> float:
    """Worst loop error of a pose, m: the plane equation and | |W_i − B_i| − s_i | per leg."""
    B, a, t = geometry(p)
    d = pos + a @ R.T - B
    return float(max(np.abs(np.einsum("ij,ij->i", d, t)).max(),
                     np.abs(np.linalg.norm(d, axis=1) - np.asarray(s)).max()))


def continue_path(s_target, s_ref=None, p=RPS3, max_steps=200_000) -> dict:
    """Follow σ from home along s(t) = s_ref + t (s_target − s_ref). Returns {'reached': bool, 't_max': the
    largest t the branch attains before it turns back (1.0 if it reaches the target), 'pos', 'R' (at t = 1 if
    reached, else at the fold), 'path_t': the t of every step}. Raises if a corrector fails (the step is
    then too long for the curve, which no fold explains)."""
    s_ref = home_legs(p) if s_ref is None else np.asarray(s_ref, float)
    ds = np.asarray(s_target, float) - s_ref
    pos, R, t = np.array([0.0, 0.0, p["home_height"]]), np.eye(3), 0.0

    def F(pos, R, t):
        return residual(pos, R, s_ref + t * ds, p)

    def full_jac(pos, R, t):          # 6 × 7: the pose's columns and ∂F/∂t
        s = s_ref + t * ds
        return np.hstack([_jacobian(pos, R, p), np.concatenate([np.zeros(3), -2 * s * ds])[:, None]])

    def tangent(pos, R, t, prev=None):
        _, _, vt = np.linalg.svd(full_jac(pos, R, t))
        tau = vt[-1]
        if prev is None:
            return tau if tau[6] > 0 else -tau
        return tau if tau @ prev > 0 else -tau

    tau = tangent(pos, R, t)
    ts, t_max, at_max = [t], 0.0, (pos.copy(), R.copy())
    for _ in range(max_steps):
        h = STEP
        if tau[6] > 0 and t + h * tau[6] > 1.0:          # land on t = 1 exactly
            h = (1.0 - t) / tau[6]
        y = h * tau                                       # predictor (local coordinates)
        npos, nR, nt = pos + y[:3], _exp(y[3:6]) @ R, t + y[6]
        for _ in range(30):                               # corrector on [F; τᵀ(δ − y) = 0], or on t = 1
            r = F(npos, nR, nt)
            land = abs(nt - 1.0) < 1e-15
            if np.abs(r).max() <= TOL:
                break
            if land:
                dx = np.linalg.solve(_jacobian(npos, nR, p), -r)
                npos, nR = npos + dx[:3], _exp(dx[3:]) @ nR
            else:
                J = np.vstack([full_jac(npos, nR, nt), tau])
                dx = np.linalg.solve(J, np.concatenate([-r, [0.0]]))
                npos, nR, nt = npos + dx[:3], _exp(dx[3:6]) @ nR, nt + dx[6]
        else:
            raise RuntimeError(f"continuation corrector failed at t = {t:.6f}")
        pos, R, t = npos, nR, nt
        ts.append(t)
        if t > t_max:
            t_max, at_max = t, (pos.copy(), R.copy())
        if abs(t - 1.0) < 1e-15:
            return {"reached": True, "t_max": 1.0, "pos": pos, "R": R, "path_t": np.array(ts)}
        tau = tangent(pos, R, t, tau)
        if t < t_max - 10 * STEP or t < 0.0:             # well past a fold: the branch turned back
            return {"reached": False, "t_max": t_max, "pos": at_max[0], "R": at_max[1], "path_t": np.array(ts)}
    raise RuntimeError("continuation: too many steps")
