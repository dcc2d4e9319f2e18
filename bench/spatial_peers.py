"""spatial_peers.py - q̈ of `delta` and `stewart` by every peer route, timed and compared with the numpy model (issue 13 §5).

Routes, at the same random (q, q̇, u) per mechanism (seeded; tests/test_numeric_spatial.py's draw):
- numpy: tests/numeric_spatial.py, Ghorbel's reduced model, from (q, q̇, u), σ included;
- pin KKT: tests/pin_spatial.py's free tree closed by multipliers, its own KKT solve, from the numpy
  σ (conversion to pin's q', ρ, pin's M, b, Φ, Φ̇q̇' and the dense solve included);
- pin constraintDynamics: Pinocchio's own closed-loop forward dynamics (CONTACT_3D per loop,
  proximal mu = 0), the library call alone at a prepared full state (q', q̇', τ');
- MuJoCo: bench/mujoco_spatial.py's stiff `connect` model, mj_forward alone at a prepared state.
Agreement: the worst and median over the points of max|q̈ − q̈_numpy| / max|q̈_numpy|.

The generated-C row (ccgen's <m>_forward from a C loop) is not here because ccgen cannot generate
spatial C yet; when it can, it is added as one more route in ROUTES, timed from its C loop, not
as an empty row now. Not part of `make bench` (it needs the bench extra, MuJoCo, in CI); run:

    .venv/bin/pip install -e '.[dev,bench]'
    .venv/bin/python bench/spatial_peers.py [--points 200] [--repeat 20]
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tests")]
import numeric_spatial as ns  # noqa: E402
import pin_spatial as ps  # noqa: E402
import pinocchio as pin  # noqa: E402

import mujoco_spatial as ms  # noqa: E402


def points(m: ns.Spatial, n: int, seed: int = 13) -> list:
    rng = np.random.default_rng(seed)
    return [(m.random_q(rng), rng.normal(size=m.n), rng.normal(size=m.n) * (1.0 if m.n == 3 else 50.0))
            for _ in range(n)]


def _timed_once(fn, pts) -> tuple[list, float]:
    """Results of fn at every point and the mean wall time per call (each point once)."""
    t0 = time.perf_counter()
    out = [fn(*p) for p in pts]
    return out, (time.perf_counter() - t0) / len(pts)


def route_numpy(name, pts, repeat):
    m = ns.Spatial(name)
    return _timed_once(lambda q, qd, u: m.forward(q, qd, u), pts)


def route_pin_kkt(name, pts, repeat):
    m, p = ns.Spatial(name), ps.PinSpatial(name)
    sgs = [m.sigma(q) for q, _, _ in pts]
    it = iter(sgs)
    return _timed_once(lambda q, qd, u: p.kkt_forward(next(it), qd, u), pts)


def route_pin_cd(name, pts, repeat):
    m, p = ns.Spatial(name), ps.PinSpatial(name)
    out, total = [], 0.0
    cmv, cdv, data = ps.constraint_models(p)
    for q, qd, u in pts:
        qp, vp, tau = p.full_state(m.sigma(q), qd, u)
        out.append(p.constraint_forward_full(qp, vp, tau)[p.indep])   # checked: converged, finite
        st = pin.ProximalSettings(*ps.PROX)
        t0 = time.perf_counter()
        for _ in range(repeat):
            pin.constraintDynamics(p.model, data, qp, vp, tau, cmv, cdv, st)
        total += time.perf_counter() - t0
    return out, total / (repeat * len(pts))


def route_mujoco(name, pts, repeat):
    m, mj = ns.Spatial(name), ms.MjSpatial(name)
    fwd, md, dd = ms.mujoco.mj_forward, mj.m, mj.d
    out, total = [], 0.0
    for q, qd, u in pts:
        mj.set_state(m.sigma(q), qd, u)
        t0 = time.perf_counter()
        for _ in range(repeat):
            fwd(md, dd)
        total += time.perf_counter() - t0
        out.append(dd.qacc[mj.indep].copy())
    return out, total / (repeat * len(pts))


# (label, what is timed, function). The generated C joins here once ccgen generates spatial C.
ROUTES = [
    ("numpy (reference)", "from (q, q̇, u), σ included", route_numpy),
    ("pin KKT", "from σ: q', ρ, M, b, Φ, dense KKT", route_pin_kkt),
    (f"pin {pin.__version__} constraintDynamics", "the call at a prepared (q', q̇', τ')", route_pin_cd),
]
if ms.mujoco is not None:
    ROUTES.append((f"MuJoCo {ms.mujoco.__version__} (stiff connect)", "mj_forward at a prepared state",
                   route_mujoco))


def cpu() -> str:
    """The CPU's model name (Linux), else the platform string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.platform()


def table(n_points: int, repeat: int) -> str:
    lines = [f"q̈ per point, {n_points} random points per mechanism; {cpu()} ({platform.machine()}), "
             f"Python {platform.python_version()}, numpy {np.__version__}",
             "",
             "| mechanism | route | timed | µs per q̈ | worst rel. diff vs numpy | median |",
             "|---|---|---|---:|---:|---:|"]
    for name in ("delta", "stewart"):
        pts = points(ns.Spatial(name), n_points)
        ref = None
        for label, what, fn in ROUTES:
            out, per = fn(name, pts, repeat)
            if ref is None:
                ref, worst, med = out, "-", "-"
            else:
                rel = [np.max(np.abs(a - r)) / np.max(np.abs(r)) for a, r in zip(out, ref)]
                worst, med = f"{max(rel):.1e}", f"{np.median(rel):.1e}"
            lines.append(f"| {name} | {label} | {what} | {per * 1e6:.1f} | {worst} | {med} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=20, help="calls per point for the library-call routes")
    args = ap.parse_args(argv)
    if args.points < 1 or args.repeat < 1:
        print("spatial_peers.py: --points and --repeat must be ≥ 1", file=sys.stderr)
        return 2
    if ms.mujoco is None:
        print(f"spatial_peers.py: no MuJoCo row: {ms.MUJOCO_ERROR}", file=sys.stderr)
    print(table(args.points, args.repeat))
    return 0


if __name__ == "__main__":
    sys.exit(main())
