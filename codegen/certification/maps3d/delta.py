"""delta.py - the singularity map of a translating platform on three legs (the Delta) in 3D.

It applies where derive/sigma_spatial_closed.py's three-sphere σ does (its structure (a)-(c)) and each leg's
elbow B_i moves with one motor angle θ_i of its own. With e_i = B_i − c_i, u = e_2 − e_1, w = e_3 − e_1,
d = u × w, h_j = |e_j − e_1|² + L_1² − L_j², x_0 = (h_2 (w × d) + h_3 (d × u))/(2|d|²), the platform's
translation is P = e_1 + x_0 ± t d with t = √disc/|d|, disc = L_1² − |x_0|². Over a cube of motor angles:

- type 2 (det φ_p = 0): the fold, disc = 0, where the two roots meet. It is also the boundary of assembly
  (disc < 0: no pose), so one set answers both; |d| = 0 (collinear centres) lies deep inside disc < 0.
  σ_min grows like √distance there, so det's sign does not change across it: the search is on disc, smooth
  and of one sign on each side. Its sign changes along every line of a grid (GRID_STEP_DEG unless told) in
  each axis direction are refined (Illinois regula falsi in the line's parameter) to rounding level;
- type 1 (a forearm normal to its elbow's motion): f_i = (C_i − B_i)·∂B_i/∂θ_i / (L_i |∂B_i/∂θ_i|) = 0 on
  each root, where assembled; found and refined the same way;
- gimbal lock: a universal joint's forearm along its first axis a_1 (|c''| = 0 in sigma_spatial_closed),
  where that joint's first angle is undetermined and φ_p has a zero column (det φ_p = 0 although P is
  regular). A curve (two conditions): seeded at grid points within GIMBAL_SEED_DEG of it and moved onto it
  by minimum-norm Gauss-Newton on the two components of the forearm's direction across a_1.

Each point's branch is the side of the base plane z = 0 its platform is on ("below": P_z < 0; "above")."""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from codegen.files.destinations import JsonObject
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import Mechanism
if TYPE_CHECKING:
    import sympy as sp

RANGE_DEG = (-180.0, 180.0)
GRID_STEP_DEG = 1.0          # grid lines 1° apart: points on each surface at most ~1° apart
STEP_RANGE_DEG = (0.1, 10.0)  # --step accepted: finer than 0.1° is hours for the full cube, coarser than 10° misses sheets
GIMBAL_SEED_DEG = 2.0        # a grid point whose forearm is within this of a_1 seeds a gimbal-lock point
CHUNK = 40_000               # points per vectorised evaluation (memory bound)
ROOT_TOL_RAD = 4e-15         # a bracket this narrow (rad, a few ulps of π) is refined to rounding level
GIMBAL_TOL = 1e-13           # |forearm × a_1| / L accepted as gimbal lock (rad, rounding level)
DIGITS = 10                  # decimals of a degree kept in the JSON: 1e-10° = 1.7e-12 rad, far below the 1e-9 rad asked

Progress = Callable[[str], None]
Fn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Geometry:
    """The numbers of the three-sphere closed form: each leg's elbow and its universal's first axis as functions of
    its motor angle (rad -> (3, N), m and unit), its rate ∂B_i/∂θ_i, the platform offsets c_i and L_i² (m²)."""

    names: tuple[str, str, str]
    motor: tuple[int, int, int]          # leg i's elbow moves with independent coordinate motor[i]
    elbow: tuple[Fn, Fn, Fn]
    rate: tuple[Fn, Fn, Fn]
    axis1: tuple[Fn, Fn, Fn]
    c: np.ndarray                        # (3, 3): c_i per row
    L2: np.ndarray                       # (3,)
    A: np.ndarray                        # P = A s: the platform's slides
    slides: tuple[int, ...]              # the slides' indices in q'


def _vector_fn(expr: sp.Matrix, sym: sp.Symbol) -> Fn:
    """A 3-vector expression in one angle as a numpy function: angles (N,) -> (3, N)."""
    import sympy as sp
    f = sp.lambdify(sym, list(expr), "numpy")

    def fn(th: np.ndarray) -> np.ndarray:
        return np.stack([np.broadcast_to(np.asarray(v, dtype=float), th.shape) for v in f(th)])
    return fn


def geometry(mech: Mechanism) -> Geometry | None:
    """The closed form's geometry of `mech`, or None when the map does not cover it (not of that class)."""
    if mech.dimension != 3:
        return None
    import sympy as sp

    from codegen.derive.kinematics_spatial import kinematics3d
    from codegen.derive.sigma_spatial_closed import sphere_legs
    from codegen.spec.mechanism_spatial import SpatialMechanism

    smech = cast(SpatialMechanism, mech)
    if len(smech.independent) != 3 or any(lp.reduced for lp in smech.loops):
        return None
    kin = kinematics3d(smech)
    found = sphere_legs(kin)
    if found is None:
        return None
    legs, slides, A, cs = found
    names = list(smech.coordinates)
    indep = [names.index(c) for c in smech.independent]
    syms = {kin.q[i]: i for i in indep}
    elbows, rates, axes, motors, L2 = [], [], [], [], []
    for j, v in legs:
        k1 = names.index(j.coordinates[0])
        B = kin.expand(kin.screws[k1].point).xreplace(kin.params)
        R = sp.eye(3) if j.parent == "base" else kin.expand(kin.frames[j.parent].rotation).xreplace(kin.params)
        a1 = R * sp.Matrix([float(x) for x in j.axes[0]])
        used = (B.free_symbols | a1.free_symbols) & set(syms)
        if len(used) != 1 or (B.free_symbols | a1.free_symbols) - set(syms):
            return None              # an elbow moved by two motors (or by something else): not covered
        (s,) = used
        if smech.coordinate_kinds[syms[s]] != "revolute":
            return None
        motors.append(indep.index(syms[s]))
        elbows.append(_vector_fn(B, s))
        rates.append(_vector_fn(B.diff(s), s))
        axes.append(_vector_fn(a1, s))
        L2.append(float(v.dot(v)))
    if sorted(motors) != [0, 1, 2]:
        return None
    return Geometry(cast(tuple[str, str, str], tuple(smech.independent)), (motors[0], motors[1], motors[2]),
                    (elbows[0], elbows[1], elbows[2]), (rates[0], rates[1], rates[2]), (axes[0], axes[1], axes[2]),
                    np.array([[float(x) for x in c] for c in cs]), np.array(L2),
                    np.array(A.tolist(), dtype=float), tuple(slides))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (3, N) arrays (explicit: np.cross is several times slower here)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def core(g: Geometry, th: np.ndarray, gimbal: bool = True) -> dict[str, np.ndarray]:
    """At rows th (N, 3) of motor angles (rad): disc (m², NaN-free, -inf-like where |d| = 0), |d|² (m⁴),
    the roots P (2, 3, N) (root 0: e_1 + x_0 + t d), the type-1 cosines (2, 3, N) per root and leg, and with
    `gimbal` the forearm direction × a_1 (2, 3, 3, N)."""
    T = th.T
    e = [g.elbow[i](T[g.motor[i]]) - g.c[i][:, None] for i in range(3)]
    u, w = e[1] - e[0], e[2] - e[0]
    d = _cross(u, w)
    r2 = _dot(d, d)
    h2 = _dot(u, u) + g.L2[0] - g.L2[1]
    h3 = _dot(w, w) + g.L2[0] - g.L2[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = (h2 * _cross(w, d) + h3 * _cross(d, u)) / (2 * r2)
        disc = g.L2[0] - _dot(x0, x0)
        t = np.sqrt(np.maximum(disc, 0.0) / r2)
    base = e[0] + x0
    P = np.stack([base + t * d, base - t * d])
    L = np.sqrt(g.L2)
    cos = np.empty((2, 3, th.shape[0]))
    gim = np.empty((2, 3, 3, th.shape[0])) if gimbal else None
    for i in range(3):
        m = T[g.motor[i]]
        rate = g.rate[i](m)
        scale = L[i] * np.sqrt(_dot(rate, rate))
        a1 = g.axis1[i](m) if gimbal else None
        for r in range(2):
            fore = P[r] - e[i]
            cos[r, i] = _dot(fore, rate) / scale
            if gim is not None and a1 is not None:
                gim[r, i] = _cross(fore / L[i], a1)
    out = {"disc": disc, "r2": r2, "P": P, "cos": cos}
    if gim is not None:
        out["gimbal"] = gim
    return out


def spheres(g: Geometry, th: np.ndarray) -> dict[str, np.ndarray]:
    """disc (m²), |d|² and the two roots P as (N, 2, 3) at rows th (N, 3) (rad)."""
    c = core(g, th, gimbal=False)
    return {"disc": c["disc"], "r2": c["r2"], "P": np.transpose(c["P"], (2, 0, 1))}


def check_library(mech: Mechanism, g: Geometry, progress: Progress | None) -> float:
    """The largest distance (m) between the compiled σ's platform and the nearer of this module's two roots at a few
    assembled points; SpecError if it exceeds 1e-9 m (the geometry read from the file and the C disagree)."""
    from codegen.pipeline import library_for
    lib = library_for(mech, progress=progress)
    rng = np.random.default_rng(7)
    q = rng.uniform(-0.4, 0.6, size=(40, 3))
    qp, st = lib.sigma(q)
    ok = st == 0
    if not np.any(ok):
        raise SpecError(f"{mech.source}: the compiled sigma assembles none of the check points")
    P_lib = qp[ok][:, list(g.slides)] @ g.A.T
    P = spheres(g, q[ok])["P"]             # q's columns are the independent coordinates, in g.names' order
    err = float(np.max(np.min(np.linalg.norm(P - P_lib[:, None], axis=-1), axis=1)))
    if not err <= 1e-9:
        raise SpecError(f"{mech.source}: the three-sphere geometry read from the file disagrees with the compiled "
                        f"sigma by {err:.3g} m; the map would be wrong")
    return err


def _axes(region: np.ndarray, step_deg: float) -> list[np.ndarray]:
    out = []
    for lo, hi in region:
        n = int(math.ceil((hi - lo) / math.radians(step_deg) - 1e-9)) + 1
        out.append(np.linspace(lo, hi, max(n, 2)))
    return out


def _evaluate(g: Geometry, th: np.ndarray) -> np.ndarray:
    """(N, 13): disc / L_1², the six type-1 cosines (root-major), the six |forearm × a_1|; NaN where unassembled."""
    out = np.empty((th.shape[0], 13))
    for a in range(0, th.shape[0], CHUNK):
        sl = slice(a, a + CHUNK)
        c = core(g, th[sl])
        out[sl, 0] = c["disc"] / g.L2[0]
        cos = c["cos"].reshape(6, -1).T
        gap = np.sqrt(np.sum(c["gimbal"] ** 2, axis=2)).reshape(6, -1).T
        bad = ~(c["disc"] > 0)
        cos[bad] = np.nan
        gap[bad] = np.nan
        out[sl, 1:7], out[sl, 7:] = cos, gap
    return out


def _column(g: Geometry, col: int) -> Fn:
    """Column `col` (< 7) of _evaluate as a function of rows of angles (what a bracket refines)."""
    def fn(th: np.ndarray) -> np.ndarray:
        c = core(g, th, gimbal=False)
        if col == 0:
            return c["disc"] / g.L2[0]
        return np.where(c["disc"] > 0, c["cos"].reshape(6, -1)[col - 1], np.nan)
    return fn


def refine(fun: Fn, a: np.ndarray, b: np.ndarray, fa: np.ndarray, fb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The zero of fun on each segment [a, b] (rows, fa and fb of opposite signs), by Illinois regula falsi with a
    bisection every fourth step, to ROOT_TOL_RAD: (points, |fun| there); NaN rows where fun became undefined."""
    n = a.shape[0]
    lo, hi = np.zeros(n), np.ones(n)
    flo, fhi = fa.astype(float).copy(), fb.astype(float).copy()
    last = np.zeros(n, dtype=np.int8)            # which end moved last (-1 lo, +1 hi): Illinois halves the other
    width = np.linalg.norm(b - a, axis=1)
    done = np.zeros(n, dtype=bool)
    bad = np.zeros(n, dtype=bool)
    for it in range(220):
        act = np.flatnonzero(~done)
        if not act.size:
            break
        l, h, fl, fh = lo[act], hi[act], flo[act], fhi[act]
        t = (l * fh - h * fl) / (fh - fl)
        mid = 0.5 * (l + h)
        t = np.where((it % 4 == 3) | ~((t > l) & (t < h)), mid, t)
        ft = fun(a[act] + t[:, None] * (b - a)[act])
        nan = ~np.isfinite(ft)
        bad[act[nan]] = True
        done[act[nan]] = True
        same = np.sign(ft) == np.sign(fl)        # the root lies in [t, h]: move lo
        mv_lo = same & ~nan
        mv_hi = ~same & ~nan
        i_lo, i_hi = act[mv_lo], act[mv_hi]
        lo[i_lo], flo[i_lo] = t[mv_lo], ft[mv_lo]
        fhi[i_lo] = np.where(last[i_lo] == -1, fhi[i_lo] / 2, fhi[i_lo])
        hi[i_hi], fhi[i_hi] = t[mv_hi], ft[mv_hi]
        flo[i_hi] = np.where(last[i_hi] == 1, flo[i_hi] / 2, flo[i_hi])
        last[i_lo], last[i_hi] = -1, 1
        zero = (ft == 0) | ((hi[act] - lo[act]) * width[act] < ROOT_TOL_RAD)
        done[act[zero]] = True
    t = np.where(np.abs(flo) <= np.abs(fhi), lo, hi)    # flo/fhi may be halved: re-evaluate below
    x = a + t[:, None] * (b - a)
    f = np.abs(fun(x))
    f[bad] = np.nan
    x[bad] = np.nan
    return x, f


def _grid_pass(g: Geometry, axes: list[np.ndarray], progress: Progress | None):
    """Evaluate the grid slab by slab (axis 0), collecting sign-change brackets per column along all three axis
    directions, gimbal-lock seeds, and the grid's extremes. Returns (brackets, seeds, stats)."""
    n0, n1, n2 = (len(x) for x in axes)
    J, K = np.meshgrid(axes[1], axes[2], indexing="ij")
    brackets: list[list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in range(7)]
    seeds: list[tuple[np.ndarray, np.ndarray]] = []
    seed_sin = math.sin(math.radians(GIMBAL_SEED_DEG))
    prev = prev_th = None
    assembled = 0
    min_r2 = math.inf
    t0 = time.perf_counter()
    for i in range(n0):
        th = np.stack([np.full(J.size, axes[0][i]), J.ravel(), K.ravel()], axis=1)
        full = _evaluate(g, th)
        vals = full[:, :7].reshape(n1, n2, 7)
        thg = th.reshape(n1, n2, 3)
        assembled += int(np.count_nonzero(vals[..., 0] > 0))
        min_r2 = min(min_r2, float(np.min(core(g, th[:: max(1, th.shape[0] // 4000)], gimbal=False)["r2"])))
        r, col = np.nonzero(full[:, 7:] < seed_sin)
        if r.size:
            seeds.append((th[r], col))
        pairs = [(vals[:-1], vals[1:], thg[:-1], thg[1:]), (vals[:, :-1], vals[:, 1:], thg[:, :-1], thg[:, 1:])]
        if prev is not None and prev_th is not None:
            pairs.append((prev, vals, prev_th, thg))
        for va, vb, ta, tb in pairs:
            for c in range(7):
                fa, fb = va[..., c], vb[..., c]
                m = np.isfinite(fa) & np.isfinite(fb) & ((fa > 0) != (fb > 0))
                if np.any(m):
                    brackets[c].append((ta[m], tb[m], fa[m], fb[m]))
        prev, prev_th = vals, thg
        if progress is not None and (i % 30 == 0 or i == n0 - 1):
            progress(f"singularities: grid slab {i + 1}/{n0} ({time.perf_counter() - t0:.1f} s)")
    return brackets, seeds, {"assembled": assembled, "min_r2": min_r2}


def _gimbal(g: Geometry, seeds: list[tuple[np.ndarray, np.ndarray]], region: np.ndarray) -> tuple[np.ndarray, ...]:
    """Gimbal-lock points from the seeds: minimum-norm Gauss-Newton on forearm × a_1 = 0 (finite-difference
    Jacobian), kept where it converges inside the region and assembled, one per 0.25° cell."""
    if not seeds:
        return np.zeros((0, 3)), np.zeros(0, dtype=int), np.zeros(0)
    th = np.concatenate([s[0] for s in seeds])
    col = np.concatenate([s[1] for s in seeds])
    root, leg = col // 3, col % 3
    idx = np.arange(th.shape[0])

    def h(x: np.ndarray) -> np.ndarray:
        c = core(g, x)
        v = c["gimbal"][root, leg, :, idx]
        return np.where((c["disc"] > 0)[:, None], v, np.nan)
    step = 1e-7                                            # rad: FD step, Newton's fixed point is still h = 0
    for _ in range(12):
        f = h(th)
        jac = np.stack([(h(th + step * np.eye(3)[k]) - f) / step for k in range(3)], axis=-1)
        ok = np.isfinite(f).all(axis=1) & np.isfinite(jac).all(axis=(1, 2))
        dx = np.zeros_like(th)
        dx[ok] = -np.einsum("nij,nj->ni", np.linalg.pinv(jac[ok], rcond=1e-10), f[ok])
        th = th + np.clip(dx, -0.05, 0.05)
    f = h(th)
    res = np.linalg.norm(f, axis=1)
    keep = (res < GIMBAL_TOL) & np.all((th >= region[:, 0]) & (th <= region[:, 1]), axis=1)
    th, res, root, leg = th[keep], res[keep], root[keep], leg[keep]
    cells = np.round(np.degrees(th) / 0.25).astype(np.int64)
    key = np.concatenate([cells, (root * 3 + leg)[:, None]], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return th[first], leg[first], res[first]


def parse_region(region_deg: tuple[float, ...] | None) -> np.ndarray:
    """--region's six numbers (degrees) as a (3, 2) array in rad; the full cube when None; SpecError if malformed."""
    if region_deg is None:
        region_deg = RANGE_DEG * 3
    vals = [float(x) for x in region_deg]
    if len(vals) != 6:
        raise SpecError(f"--region: expected 6 numbers (min,max per motor angle, degrees), got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise SpecError(f"--region: expected finite numbers, got {vals}")
    r = np.radians(np.array(vals).reshape(3, 2))
    if not np.all(r[:, 1] > r[:, 0]):
        raise SpecError(f"--region: every max must exceed its min, got {vals}")
    if np.any(r[:, 1] - r[:, 0] > 2 * math.pi + 1e-12):
        raise SpecError(f"--region: a range wider than 360 degrees covers an angle twice, got {vals}")
    return r


def _branch(g: Geometry, th: np.ndarray, root: np.ndarray | None) -> np.ndarray:
    """Per point 0 ("below", P_z < 0) or 1 ("above"); `root` None: the fold's double root."""
    P = spheres(g, th)["P"]
    z = P.mean(axis=1)[:, 2] if root is None else P[np.arange(th.shape[0]), root, 2]
    return (z >= 0).astype(int)


def _refined(g: Geometry, col: int, found: list, progress: Progress | None, thin_deg: float):
    """The crossings of column `col` refined, each kept only if found along the axis of its function's largest
    partial derivative (so each surface is written once, as a height field over the other two angles), or
    if no kept one lies within `thin_deg` (the grid's step):
    (kept points, |f|, distance estimate |f|/|grad f| in rad, the dropped points, how many failed, and every
    crossing found along the third axis: the plot's surface)."""
    a, b, fa, fb = (np.concatenate([x[k] for x in found]) for k in range(4))
    if progress is not None:
        progress(f"singularities: refining {a.shape[0]:,} {'fold' if col == 0 else 'type-1'} crossings")
    fun = _column(g, col)
    x, f = np.empty_like(a), np.empty(a.shape[0])
    step = 4 * CHUNK
    for s in range(0, a.shape[0], step):
        x[s:s + step], f[s:s + step] = refine(fun, a[s:s + step], b[s:s + step], fa[s:s + step], fb[s:s + step])
    ok = np.isfinite(f)
    x, f, axis = x[ok], f[ok], np.argmax(np.abs(b - a), axis=1)[ok]
    h = 1e-7                   # rad: a forward difference good to ~1e-7 relative, for the axis choice and |f|/|grad|
    f0 = fun(x)
    grad = np.stack([(fun(x + h * np.eye(3)[k]) - f0) / h for k in range(3)], axis=1)
    keep = np.argmax(np.abs(grad), axis=1) == axis
    if np.any(keep) and not np.all(keep):   # a crossing far from every kept one stays too (region edges, switches)
        from scipy.spatial import cKDTree
        near, _ = cKDTree(np.degrees(x[keep])).query(np.degrees(x[~keep]))
        keep[np.flatnonzero(~keep)[near > thin_deg]] = True
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = f / np.linalg.norm(grad, axis=1)
    return x[keep], f[keep], dist[keep], x[~keep], int(np.count_nonzero(~ok)), x[axis == 2]


def _kind(g: Geometry, x: np.ndarray, res: np.ndarray, dist: np.ndarray | None, dropped: np.ndarray | None,
          root: np.ndarray | None, leg: np.ndarray | None, residual_name: str) -> tuple[JsonObject, np.ndarray]:
    """One kind's JSON entry (points in degrees, branch and leg codes, spacing, residuals) and its points (deg)."""
    deg = np.degrees(x)
    entry: JsonObject = {"count": int(x.shape[0]), "points": np.round(deg, DIGITS).tolist(),
                         "branch": _branch(g, x, root).tolist()}
    if leg is not None:
        entry["leg"] = (leg + 1).tolist()
    entry[residual_name] = float(np.max(res)) if res.size else None
    entry["max_distance_rad"] = float(np.max(np.abs(dist))) if dist is not None and dist.size else None
    from scipy.spatial import cKDTree
    tree = cKDTree(deg) if x.shape[0] > 1 else None     # nearest-neighbour distances (deg): their max and 99th %
    nn = tree.query(deg, k=2)[0][:, 1] if tree is not None else None
    entry["nearest_neighbour_max_deg"] = round(float(nn.max()), 4) if nn is not None else None
    entry["nearest_neighbour_p99_deg"] = round(float(np.percentile(nn, 99)), 4) if nn is not None else None
    near = tree.query(np.degrees(dropped))[0] if tree is not None and dropped is not None and dropped.size else None
    entry["coverage_radius_deg"] = round(float(np.max(near)), 4) if near is not None else None
    return entry, deg


def analyse(mech: Mechanism, region: tuple[float, ...] | None = None, progress: Progress | None = None,
            geom: Geometry | None = None, step_deg: float = GRID_STEP_DEG) -> tuple[JsonObject, dict[str, np.ndarray]]:
    """The map over `region` (6 numbers, degrees; default the full cube) on a grid of `step_deg`: (the JSON
    object, points for the plot). `geom`: geometry(mech) if the caller has it. SpecError if `mech` is not a
    translating platform on three motor-driven legs, or the region or step is malformed."""
    t0 = time.perf_counter()
    reg = parse_region(region)
    if not (math.isfinite(step_deg) and STEP_RANGE_DEG[0] <= step_deg <= STEP_RANGE_DEG[1]):
        raise SpecError(f"--step: expected a grid spacing between {STEP_RANGE_DEG[0]:g} and {STEP_RANGE_DEG[1]:g} "
                        f"degrees, got {step_deg!r}")
    g = geom if geom is not None else geometry(mech)
    if g is None:
        raise SpecError(f"{mech.source}: the 3D map covers a translating platform on three universal-joint legs, "
                        "each elbow moved by one revolute motor (the three-sphere closed form, such as delta)")
    lib_err = check_library(mech, g, progress)
    axes = _axes(reg, step_deg)
    if progress is not None:
        progress(f"singularities: {mech.name}: grid {' x '.join(str(len(a)) for a in axes)} "
                 f"({math.prod(len(a) for a in axes):,} points, {step_deg:g} deg)")
    brackets, seeds, stats = _grid_pass(g, axes, progress)
    empty = (np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 3)), 0, np.zeros((0, 3)))
    parts = [_refined(g, c, brackets[c], progress, step_deg) if brackets[c] else empty for c in range(7)]
    if progress is not None:
        progress(f"singularities: gimbal lock from {sum(s[0].shape[0] for s in seeds):,} seeds")
    gx, gleg, gres = _gimbal(g, seeds, reg)
    gimbal_root = np.zeros(0, dtype=int)
    if gx.shape[0]:           # the root a gimbal point is on: the one whose forearm is along a_1
        gim = core(g, gx)["gimbal"]                                            # (2, 3, 3, N)
        gap = np.linalg.norm(gim[:, gleg, :, np.arange(gx.shape[0])], axis=-1)   # (N, 2)
        gimbal_root = np.argmin(gap, axis=1)
    t1 = parts[1:]
    cat = np.concatenate
    type2, d2 = _kind(g, parts[0][0], parts[0][1] * g.L2[0], parts[0][2], parts[0][3], None, None,
                      "max_abs_disc_m2")
    type1, d1 = _kind(g, cat([p[0] for p in t1]), cat([p[1] for p in t1]), cat([p[2] for p in t1]),
                      cat([p[3] for p in t1]), cat([np.full(p[0].shape[0], k // 3) for k, p in enumerate(t1)]),
                      cat([np.full(p[0].shape[0], k % 3) for k, p in enumerate(t1)]), "max_abs_cos")
    gimbal, dg = _kind(g, gx, gres, None, None, gimbal_root, gleg, "max_abs_sin")
    result: JsonObject = {
        "mechanism": mech.name,
        "units": {"angles": "deg", "disc": "m^2", "cos": "1 (cosine of forearm to elbow velocity)",
                  "sin": "1 (sine of forearm to the universal's first axis)", "distance": "rad", "runtime_s": "s"},
        "coordinates": list(g.names),
        "region_deg": np.degrees(reg).ravel().round(9).tolist(),
        "grid_step_deg": step_deg,
        "grid_points": int(math.prod(len(a) for a in axes)),
        "assembled_grid_points": stats["assembled"],
        "branch_codes": {"0": "below: the platform below the base plane (P_z < 0)", "1": "above: P_z >= 0"},
        "type2": type2, "type1": type1, "gimbal_lock": gimbal,
        "no_assembly_boundary": "the type2 set: for a three-sphere platform the fold (disc = 0) is where the "
                                "loops stop closing (disc < 0 on the far side); the degenerate |d| = 0 (collinear "
                                f"sphere centres) lies inside disc < 0 (min |d|^2 on the grid "
                                f"{stats['min_r2']:.3g} m^4)",
        "counts": {"type2": type2["count"], "type1": type1["count"], "gimbal_lock": gimbal["count"],
                   "refinement_failed": sum(p[4] for p in parts)},
        "residuals": {"type2_max_abs_disc_m2": type2["max_abs_disc_m2"], "type1_max_abs_cos": type1["max_abs_cos"],
                      "type2_max_distance_rad": type2["max_distance_rad"],
                      "type1_max_distance_rad": type1["max_distance_rad"],
                      "gimbal_lock_max_abs_sin": gimbal["max_abs_sin"], "library_check_max_m": lib_err},
        "method": (f"disc = L1^2 - |x0|^2 of the three-sphere intersection (sigma_spatial_closed) and the type-1 "
                   f"cosines (per root and leg) sampled on a {step_deg:g}-degree grid of the region; every sign "
                   "change along a grid line in each of the three axis directions refined by regula falsi "
                   f"(Illinois) in the line's parameter to {ROOT_TOL_RAD:g} rad, and kept once: from the axis of "
                   "the function's largest partial derivative, or if no kept point lies within "
                   f"{step_deg:g} degrees (coverage_radius_deg: the farthest a refined crossing lies from a written "
                   "one); type 1 only where assembled, a bracket that leaves the assembled set dropped "
                   "(refinement_failed). Gimbal lock (forearm along its universal's first "
                   f"axis): Gauss-Newton from grid points within {GIMBAL_SEED_DEG:g} degrees of it, kept at "
                   f"|sin| < {GIMBAL_TOL:g}, one per 0.25-degree cell. The numpy geometry is checked against the "
                   "compiled sigma at 40 random points (library_check_max_m)."),
    }
    result["runtime_s"] = round(time.perf_counter() - t0, 3)
    return result, {"type2": d2, "type1": d1, "gimbal_lock": dg, "region_deg": np.degrees(reg),
                    "fold_lines": np.degrees(parts[0][5]), "grid_step_deg": np.array(step_deg)}


def summary(result: JsonObject) -> str:
    """One line for stderr, like the planar command's."""
    c, r = result["counts"], result["residuals"]
    return (f"singularities: {result['mechanism']}: {c['type2']} type-2 / no-assembly points (max |disc| "
            f"{r['type2_max_abs_disc_m2'] or 0:.2g} m^2), {c['type1']} type-1 points (max |cos| "
            f"{r['type1_max_abs_cos'] or 0:.2g}), {c['gimbal_lock']} gimbal-lock points; "
            f"grid {result['grid_step_deg']:g} deg over {result['region_deg']}")


def map_json(result: JsonObject) -> str:
    """The map as `ccgen singularities --output` writes it: compact JSON (the point lists are long)."""
    from codegen.files.destinations import json_text
    return json_text(result, indent=None)
