"""spatial_peers.py - the peer q̈ routes of `delta` and `stewart` for `make bench`: numpy, Pinocchio, MuJoCo (issue 13 §5).

`make bench` (bench/bench.py, bench_measure.spatial) times ccgen's generated C from a C loop
along a closed trajectory and calls `peers` at a subset of the same points (q, q̇, u); the
table compares every route's q̈ with ours. The routes:
- numpy: tests/numeric_spatial.py, Ghorbel's reduced model, from (q, q̇, u), σ included (the
  independent reference, written for clarity, not speed);
- pin KKT: tests/pin_spatial.py's free tree closed by multipliers, its own dense KKT solve,
  from the numpy σ (conversion to pin's q', ρ, pin's M, b, Φ, Φ̇q̇' and the solve included);
- pin constraintDynamics: Pinocchio's own closed-loop forward dynamics (CONTACT_3D per loop,
  proximal mu = 0), the library call alone at a prepared full state (q', q̇', τ');
- MuJoCo: bench/mujoco_spatial.py's stiff `connect` model, mj_forward alone at a prepared state.
The library calls are timed without σ and ρ (they are given the full state); ours includes σ.
A route whose package is missing is left out, with the reason in `missing()`.
"""
from __future__ import annotations

import time
from pathlib import Path
import sys

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tests")]
import numeric_spatial as ns  # noqa: E402

import mujoco_spatial as ms  # noqa: E402

try:
    import pinocchio as pin
    import pin_spatial as ps
except ImportError as exc:  # pragma: no cover - pin is in the dev extra
    pin, ps, PIN_ERROR = None, None, f"Pinocchio is not importable ({exc}); install the dev extra"
else:
    PIN_ERROR = ""

TRAJECTORY_AMPLITUDE = {"delta": 0.4, "stewart": 0.06}   # rad about θ = 0; m about the home leg lengths


def trajectory(name: str, n: int, seed: int = 13) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q̇, u) at n points of a closed curve through the workspace, q_k = c + a sin(2πk/n + 2πj/dof)
    (consecutive points 2πa/n apart: 1.3 mrad or 0.19 mm at n = 2000, a sample at 1 kHz of a motion at
    1.3 rad/s or 0.19 m/s), q̇ and u random (tests/test_numeric_spatial.py's scales)."""
    dof = 3 if name == "delta" else 6
    centre = np.zeros(3) if name == "delta" else ns.HOME_S
    rng = np.random.default_rng(seed)
    k = np.arange(n)[:, None] / n
    q = centre + TRAJECTORY_AMPLITUDE[name] * np.sin(2 * np.pi * (k + np.arange(dof) / dof))
    return q, rng.normal(size=(n, dof)), rng.normal(size=(n, dof)) * (1.0 if dof == 3 else 50.0)


def _numpy(name, pts, sigmas, repeat):
    m = ns.Spatial(name)
    t0 = time.perf_counter()
    out = [m.forward(q, qd, u) for q, qd, u in pts]
    return out, (time.perf_counter() - t0) / len(pts)


def _pin_kkt(name, pts, sigmas, repeat):
    p = ps.PinSpatial(name)
    t0 = time.perf_counter()
    out = [p.kkt_forward(sg, qd, u) for sg, (_, qd, u) in zip(sigmas, pts)]
    return out, (time.perf_counter() - t0) / len(pts)


def _pin_cd(name, pts, sigmas, repeat):
    p = ps.PinSpatial(name)
    out, total = [], 0.0
    cmv, cdv, data = ps.constraint_models(p)
    for sg, (_, qd, u) in zip(sigmas, pts):
        qp, vp, tau = p.full_state(sg, qd, u)
        out.append(p.constraint_forward_full(qp, vp, tau)[p.indep])   # checked: converged, finite
        st = pin.ProximalSettings(*ps.PROX)
        t0 = time.perf_counter()
        for _ in range(repeat):
            pin.constraintDynamics(p.model, data, qp, vp, tau, cmv, cdv, st)
        total += time.perf_counter() - t0
    return out, total / (repeat * len(pts))


def _mujoco(name, pts, sigmas, repeat):
    mj = ms.MjSpatial(name)
    fwd, md, dd = ms.mujoco.mj_forward, mj.m, mj.d
    out, total = [], 0.0
    for sg, (_, qd, u) in zip(sigmas, pts):
        mj.set_state(sg, qd, u)
        t0 = time.perf_counter()
        for _ in range(repeat):
            fwd(md, dd)
        total += time.perf_counter() - t0
        out.append(dd.qacc[mj.indep].copy())
    return out, total / (repeat * len(pts))


def routes() -> list[tuple[str, str, object]]:
    """(label, what is timed, function) of every route whose package is importable."""
    out = [("numpy model (tests/numeric_spatial.py)", "from (q, q̇, u), σ included, one call per point", _numpy)]
    if pin is not None:
        out += [("pin KKT (tests/pin_spatial.py)", "from the numpy σ: q', ρ, M, b, Φ, dense KKT", _pin_kkt),
                (f"pin {pin.__version__} constraintDynamics", "the call alone at a prepared (q', q̇', τ')", _pin_cd)]
    if ms.mujoco is not None:
        out.append((f"MuJoCo {ms.mujoco.__version__} (stiff connect)", "mj_forward alone at a prepared state",
                    _mujoco))
    return out


def missing() -> list[str]:
    """Why a route is absent, one line each."""
    return [e for e in (PIN_ERROR, ms.MUJOCO_ERROR) if e]


def relative(out, ref) -> np.ndarray:
    """Per point max|q̈ − q̈_ref| / max|q̈_ref|."""
    return np.array([np.max(np.abs(np.asarray(a) - r)) / np.max(np.abs(r)) for a, r in zip(out, ref)])


def peers(name: str, q: np.ndarray, qd: np.ndarray, u: np.ndarray, ours: np.ndarray, repeat: int) -> list[dict]:
    """Every route at the points (q, q̇, u): its time per q̈ (s) and its agreement with our q̈ `ours`
    (the worst and the median over the points of the relative difference)."""
    pts = list(zip(q, qd, u))
    sigmas = [ns.Spatial(name).sigma(x) for x in q]
    rows = []
    for label, what, fn in routes():
        out, per = fn(name, pts, sigmas, repeat)
        rel = relative(out, ours)
        rows.append({"route": label, "timed": what, "per_s": per, "vs_ours_worst": float(rel.max()),
                     "vs_ours_median": float(np.median(rel)), "points": len(pts)})
    return rows
