"""spatial_common.py - what the spatial C tests share: the built-ins' libraries, seeded points and the numpy references.

The points are drawn by tests/numeric_spatial.py's Spatial.random_q (the Delta's θ ± 0.5 rad, Stewart's
legs home ± 0.08 m) with a fixed seed; the references (σ, D, C, C q̇, g) come from that independent
model, computed once per mechanism and shared by the test modules.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

import numeric_spatial as ns

NAMES = ["delta", "stewart"]
N_POINTS = 200      # issue 13 §4: 200 random points per mechanism
SEED = 1313
U_SCALE = {"delta": 1.0, "stewart": 50.0}    # N m, N: the size of a motor torque / leg force (g is ~1 and ~50)
QDD_SCALE = {"delta": 5.0, "stewart": 1.0}   # rad/s², m/s²: brisk motions of each


@lru_cache(maxsize=None)
def lib_of(name: str):
    """The compiled generated library of a built-in (generated/<name>, built on demand into build/)."""
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load
    return library_for(load(name))


@lru_cache(maxsize=None)
def points(name: str, n: int = N_POINTS) -> dict[str, np.ndarray]:
    """n seeded random (q, q̇, u, q̈) of the mechanism's workspace near home."""
    m = ns.Spatial(name)
    rng = np.random.default_rng(SEED)
    q = np.array([m.random_q(rng) for _ in range(n)])
    return {"q": q, "qd": rng.normal(size=q.shape), "u": U_SCALE[name] * rng.normal(size=q.shape),
            "qdd": QDD_SCALE[name] * rng.uniform(-1.0, 1.0, size=q.shape)}


@lru_cache(maxsize=None)
def reference(name: str, n: int = N_POINTS) -> dict:
    """The numpy model at points(name, n): sigma (list of dicts), D, C, Cqd, g (stacked)."""
    m, p = ns.Spatial(name), points(name, n)
    rows = [m.model(q, qd) for q, qd in zip(p["q"], p["qd"])]
    out = {k: np.array([r[k] for r in rows]) for k in ("D", "C", "Cqd", "g")}
    out["sigma"] = [r["sigma"] for r in rows]
    return out


def relmax(a, b) -> float:
    """Worst over rows of max|a − b| / max|b| (each row one point: relative to that point's largest entry)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    k = a.shape[0]
    a, b = a.reshape(k, -1), b.reshape(k, -1)
    return float(np.max(np.max(np.abs(a - b), axis=1) / np.max(np.abs(b), axis=1)))


def platform_pose(name: str, sg: dict) -> np.ndarray:
    """The numpy σ's platform pose as the `outputs` columns: position (3), then R row-major (9)."""
    if name == "delta":
        return np.concatenate([sg["P"], np.eye(3).ravel()])     # the platform only translates
    return np.concatenate([sg["pos"], sg["R"].ravel()])


def residual_from_outputs(name: str, q: np.ndarray, out: np.ndarray) -> float:
    """The loop residual (m) of the platform pose in `out` (the outputs' columns) at q, by numeric_spatial."""
    if name == "delta":
        _, u, _ = ns.delta_geometry()
        P = out[:3]
        return ns.delta_residual({"B": ns.delta_elbows(q), "C": P + ns.DELTA["r_p"] * u})
    return ns.stewart_residual({"pos": out[:3], "R": out[3:12].reshape(3, 3), "s": q})
