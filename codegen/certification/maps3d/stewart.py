"""stewart.py - type-2 points of a 6-UPS platform (Stewart) along rays and on slices of pose space.

A grid of a 6-D pose space is out of reach, so this search says what it searched
(the JSON's "search"). The platform (six independent prismatic legs, each on a
universal joint at a base point B_i and ending at a platform point a_i) is
recognised from the file's structure and checked against the compiled library at
the reference. det φ_p, the 6 × 6 matrix of rows (n_iᵀ, (R a_i × n_i)ᵀ), n_i the
unit leg vectors, is a polynomial in the pose (times 1/∏ L_i > 0), so it changes
sign across the type-2 surface. It is evaluated in numpy from the file's B_i and
a_i (a) along rays from the reference pose, in a pose space scaled by POSE_SCALE
(the 12 signed axis directions and N_RANDOM seeded random unit directions), each
sign change refined by brentq to rounding, and (b) on two 2-D slices of pose
space through the reference (yaw × z, roll × pitch), each sign change along a
grid line refined by brentq along that line. Each point is reported with its
pose (position m; roll, pitch, yaw in deg, R = Rz(yaw) Ry(pitch) Rx(roll) R_ref)
and its six leg lengths q, and checked with the library (library_check).
search.py is the entry point (and the route for other spatial
mechanisms).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from codegen.files.destinations import JsonObject
from codegen.spec.errors import SpecError

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.mechanism import Mechanism

Progress = Callable[[str], None] | None

POSE_SCALE = np.array([0.1, 0.1, 0.1, 10.0, 10.0, 10.0])   # one unit of the ray parameter: 0.1 m, 10 deg
RAY_EXTENT = 10.0          # rays run to t = 10 units (1 m, 100 deg) from the reference
RAY_STEP = 0.01            # sign changes are looked for between samples 0.01 units (1 mm, 0.1 deg) apart
N_RANDOM = 40              # seeded random unit directions, besides the 12 signed axes
SEED = 24
POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
SLICES = (                 # (name, axis a, range a, axis b, range b, grid a × b): offsets from the reference
    ("yaw-z", 5, (-180.0, 180.0), 2, (-0.6, 0.6), (241, 121)),
    ("roll-pitch", 3, (-90.0, 90.0), 4, (-90.0, 90.0), (181, 181)),
)
CHECK_TOL = 1e-6           # sigma_min/sigma_max of phi_p at a point above this: not refined to a zero (refused)
MATCH_TOL_M = 1e-9         # the file's geometry must give the library's reference leg lengths to this, m



# ---- Stewart: geometry from the file, det phi_p in numpy --------------------------

@dataclass(frozen=True)
class Platform:
    """A 6-UPS platform: base points B (6, 3) and platform points a (6, 3) in the platform frame, the reference pose."""

    legs: tuple[str, ...]
    B: np.ndarray
    a: np.ndarray
    p_ref: np.ndarray
    R_ref: np.ndarray


def platform_of(mech: Mechanism) -> tuple[tuple[str, ...], np.ndarray, np.ndarray] | None:
    """(leg coordinates, B, a) if `mech` is a 6-UPS platform (each independent coordinate a prismatic leg on a
    universal joint at the base, its piston's tip on a platform point), else None."""
    from codegen.spec.mechanism_spatial import SpatialMechanism

    if not isinstance(mech, SpatialMechanism) or len(mech.independent) != 6:
        return None
    joints = {j.name: j for j in mech.joints}
    by_link = {j.link: j for j in mech.joints}
    tips = {lp.a.link: lp.b for lp in mech.loops if lp.a.point == "tip" and lp.kind == "point"}
    plats = {tips[joints[c].link].link for c in mech.independent if c in joints and joints[c].link in tips}
    if len(plats) != 1:
        return None
    (plat,) = plats
    B, a = [], []
    for name in mech.independent:
        leg = joints.get(name)
        if leg is None or leg.kind != "prismatic" or leg.parent not in by_link:
            return None
        u = by_link[leg.parent]
        if u.kind != "universal" or u.parent != "base":
            return None
        B.append(u.position)
        if leg.link in tips:
            if tips[leg.link].link != plat:
                return None
            a.append(mech.link(plat).point(tips[leg.link].point))
            continue
        # the leg that carries the platform: revolutes at its piston's tip, meeting the platform at a point
        link, first = leg.link, True
        while link != plat:
            nxt = [j for j in mech.joints if j.parent == link]
            if len(nxt) != 1 or nxt[0].kind != "revolute":
                return None
            at = mech.link(link).point("tip") if first else (0.0, 0.0, 0.0)
            if nxt[0].position != at or (nxt[0].link != plat and nxt[0].child_position != (0.0, 0.0, 0.0)):
                return None
            link, first, last = nxt[0].link, False, nxt[0]
        a.append(last.child_position)
    return tuple(mech.independent), np.array(B, dtype=float), np.array(a, dtype=float)


def rotations(rpy_deg: np.ndarray) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) for rows of (roll, pitch, yaw), deg: (n, 3, 3)."""
    r, p, y = np.radians(np.asarray(rpy_deg, dtype=float)).T
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
        np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def leg_vectors(pf: Platform, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For rows of pose offsets (dx, dy, dz m, roll, pitch, yaw deg): the leg vectors (n, 6, 3) and R a_i (n, 6, 3)."""
    pose = np.atleast_2d(pose)
    R = rotations(pose[:, 3:]) @ pf.R_ref
    Ra = np.einsum("nij,kj->nki", R, pf.a)
    return (pf.p_ref + pose[:, :3])[:, None, :] + Ra - pf.B[None], Ra


def phi_p(pf: Platform, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 6 × 6 matrices of rows (n_iᵀ, (R a_i × n_i)ᵀ) at rows of pose (n, 6, 6), and the leg lengths (n, 6)."""
    legs, Ra = leg_vectors(pf, pose)
    L = np.linalg.norm(legs, axis=2)
    n = legs / L[..., None]
    return np.concatenate([n, np.cross(Ra, n)], axis=2), L


def det_pose(pf: Platform, pose: np.ndarray) -> np.ndarray:
    return np.linalg.det(phi_p(pf, pose)[0])


def platform(mech: Mechanism, lib: Library) -> Platform | None:
    """The file's platform geometry with the library's reference pose; SpecError if the two disagree."""
    found = platform_of(mech)
    if found is None:
        return None
    legs, B, a = found
    names = [c for c in mech.coordinates]
    q_ref = np.array([mech.assembly.reference[names.index(c)] for c in legs]) \
        if mech.assembly.reference is not None else None
    if q_ref is None:
        return None
    out, st = lib.outputs(q_ref[None])
    cols = list(lib.output_columns)
    plat = next((c[:-4] for c in cols if c.endswith("_R11")), None)
    if st[0] != 0 or plat is None:
        raise SpecError(f"{mech.source}: the library gives no platform pose at the reference leg lengths "
                        f"(status {lib.status_text(int(st[0]))}); the Stewart search needs the platform among "
                        "the file's outputs")
    k = cols.index(f"{plat}_x")
    pf = Platform(legs, B, a, out[0, k:k + 3].copy(), out[0, k + 3:k + 12].reshape(3, 3).copy())
    L = phi_p(pf, np.zeros(6))[1][0]
    if np.max(np.abs(L - q_ref)) > MATCH_TOL_M:
        raise SpecError(f"{mech.source}: the base and platform points read from the file give leg lengths "
                        f"{np.round(L, 9).tolist()} m at the library's reference pose, not the reference "
                        f"{q_ref.tolist()} m; the Stewart search does not cover this mechanism")
    return pf


def brentq_zero(f: Callable[[float], float], lo: float, hi: float) -> float:
    from scipy.optimize import brentq

    flo, fhi = f(lo), f(hi)
    if flo == 0.0 or fhi == 0.0:
        return lo if flo == 0.0 else hi
    return float(brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))


def ray_directions(n_random: int, seed: int, dim: int) -> np.ndarray:
    """The 2·dim signed axis directions, then n_random seeded random unit directions (scaled space)."""
    axes = np.concatenate([np.eye(dim), -np.eye(dim)])
    rnd = np.random.default_rng(seed).normal(size=(n_random, dim))
    return np.concatenate([axes, rnd / np.linalg.norm(rnd, axis=1, keepdims=True)])


def _in_region(L: np.ndarray, region: np.ndarray | None) -> np.ndarray:
    """Rows of leg lengths inside the --region bounds (all rows when there is none)."""
    if region is None:
        return np.ones(L.shape[:-1], dtype=bool)
    return np.all((L >= region[:, 0]) & (L <= region[:, 1]), axis=-1)


def stewart_rays(pf: Platform, dirs: np.ndarray, region: np.ndarray | None, extent: float = RAY_EXTENT,
                 step: float = RAY_STEP) -> list[JsonObject]:
    """Every sign change of det φ_p along each ray, refined by brentq in t; a ray ends where it leaves --region."""
    t = np.arange(0.0, extent + step / 2, step)
    found = []
    for k, d in enumerate(dirs):
        v = d * POSE_SCALE
        poses = t[:, None] * v
        mats, L = phi_p(pf, poses)
        det = np.linalg.det(mats)
        inside = _in_region(L, region)
        end = len(t) if inside.all() else int(np.argmin(inside))
        hits = np.nonzero(np.sign(det[1:end]) * np.sign(det[:end - 1]) < 0)[0]
        for n, i in enumerate(hits):
            ts = brentq_zero(lambda s: float(det_pose(pf, s * v)[0]), t[i], t[i + 1])
            found.append({"found_by": f"ray {k}", "ray": k, "hit": n + 1, "t": ts, "pose": ts * v})
    return found


def stewart_slices(pf: Platform, region: np.ndarray | None, slices: Sequence = SLICES) \
        -> tuple[list[JsonObject], dict[str, np.ndarray]]:
    """Sign changes of det φ_p along the grid lines of each slice, refined by brentq along the line; the grids."""
    found: list[JsonObject] = []
    grids: dict[str, np.ndarray] = {}
    for name, ia, (a0, a1), ib, (b0, b1), (na, nb) in slices:
        A, Bv = np.linspace(a0, a1, na), np.linspace(b0, b1, nb)
        P = np.zeros((nb, na, 6))
        P[..., ia], P[..., ib] = A[None, :], Bv[:, None]
        mats, L = phi_p(pf, P.reshape(-1, 6))
        det = np.linalg.det(mats).reshape(nb, na)
        ok = _in_region(L, region).reshape(nb, na)
        grids[name], grids[name + ":a"], grids[name + ":b"] = np.where(ok, det, np.nan), A, Bv
        for axis in (0, 1):            # 0: along a (rows), 1: along b (columns)
            s = np.sign(det)
            ch = (s[:, 1:] * s[:, :-1] < 0) & ok[:, 1:] & ok[:, :-1] if axis == 0 else \
                (s[1:] * s[:-1] < 0) & ok[1:] & ok[:-1]
            for j, i in zip(*np.nonzero(ch)):
                base = P[j, i].copy()
                col = ia if axis == 0 else ib
                lo, hi = (A[i], A[i + 1]) if axis == 0 else (Bv[j], Bv[j + 1])

                def f(x: float, base: np.ndarray = base, col: int = col) -> float:
                    p = base.copy()
                    p[col] = x
                    return float(det_pose(pf, p)[0])
                x = brentq_zero(f, lo, hi)
                pose = base.copy()
                pose[col] = x
                found.append({"found_by": f"slice {name}", "pose": pose})
    return found, grids


def classical(pf: Platform, heights: Sequence[float] = (-0.6, -0.4, -0.2, 0.0, 0.2, 0.4)) -> JsonObject:
    """The first yaw (±) at which det φ_p vanishes turning the platform about the vertical axis through its
    centre, at the reference height and at offsets dz; whether it depends on the height."""
    out = []
    for dz in heights:
        row: dict[str, float | None] = {"dz_m": dz}
        for sgn, key in ((1.0, "yaw_plus_deg"), (-1.0, "yaw_minus_deg")):
            ys = np.arange(0.0, 180.0 + 1e-9, 0.05)
            P = np.zeros((len(ys), 6))
            P[:, 2], P[:, 5] = dz, sgn * ys
            det = det_pose(pf, P)
            i = np.nonzero(np.sign(det[1:]) * np.sign(det[:-1]) < 0)[0]

            def f(y: float, dz: float = dz, sgn: float = sgn) -> float:
                return float(det_pose(pf, np.array([0, 0, dz, 0, 0, sgn * y]))[0])
            row[key] = sgn * brentq_zero(f, ys[i[0]], ys[i[0] + 1]) if len(i) else None
        out.append(row)
    plus = [r["yaw_plus_deg"] for r in out if r["yaw_plus_deg"] is not None]
    minus = [r["yaw_minus_deg"] for r in out if r["yaw_minus_deg"] is not None]
    spread = max(np.ptp(plus) if plus else 0.0, np.ptp(minus) if minus else 0.0)
    ref = next(r for r in out if r["dz_m"] == 0.0)
    return {
        "ray": "yaw about the vertical axis through the platform's centre, position and roll, pitch fixed",
        "at_reference_height": {"z_m": float(pf.p_ref[2]), "yaw_plus_deg": ref["yaw_plus_deg"],
                                "yaw_minus_deg": ref["yaw_minus_deg"]},
        "by_height": out,
        "spread_over_heights_deg": float(spread),
        "independent_of_height": bool(len(plus) == len(out) and len(minus) == len(out) and spread < 1e-9),
        "expected": "Fichter (1986): for semi-regular hexagons, +/-90 deg at every height",
        "agrees_with_90_deg": bool(ref["yaw_plus_deg"] is not None and ref["yaw_minus_deg"] is not None
                                   and abs(ref["yaw_plus_deg"] - 90.0) < 1e-9
                                   and abs(ref["yaw_minus_deg"] + 90.0) < 1e-9),
    }


APPROACH = (0.02, 0.03, 0.04)   # the library is asked at pose* (1 - δ), δ relative to the offset from the reference
EXTRAPOLATED_TOL = 0.2     # |det ψ_q'| extrapolated to the point over its value at δ = 2 %: confirmed at or below
                           # (measured on Stewart: at most 0.093, the cubic term); a det that does not vanish there
DISAGREE_TOL = 0.5         # gives about 1 (a constant) or more: above this the library disagrees with the search


def library_check(pf: Platform, lib: Library, poses: np.ndarray) -> list[JsonObject]:
    """Each point seen by the compiled library: its cold σ at the leg lengths of pose·(1 − δ) for the three δ
    of APPROACH (the cold σ stops about 0.1° short of a fold: its least step, so not at the point itself).
    Reached when all three give the pose this search computed (within 1e-6 m and 1e-6 in R); confirmed when
    det ψ_q' there, extrapolated to δ = 0 by the quadratic through the three (6 d1 − 8 d2 + 3 d3), is below
    EXTRAPOLATED_TOL of d1: the library's det vanishes at the point."""
    if len(poses) == 0:
        return []
    dets, match, status = [], [], []
    cols = list(lib.output_columns)
    k = next(i for i, c in enumerate(cols) if c.endswith("_x") and f"{c[:-2]}_R11" in cols)
    for d in APPROACH:
        near = poses * (1.0 - d)
        legs, _ = leg_vectors(pf, near)
        L = np.linalg.norm(legs, axis=2)
        det, st = lib.det(L)
        out, _ = lib.outputs(L)
        R = rotations(near[:, 3:]) @ pf.R_ref
        err = np.maximum(np.max(np.abs(out[:, k:k + 3] - (pf.p_ref + near[:, :3])), axis=1),
                         np.max(np.abs(out[:, k + 3:k + 12] - R.reshape(-1, 9)), axis=1))
        dets.append(det)
        match.append(err)
        status.append(st)
    res = []
    for i in range(len(poses)):
        reached = all(int(s[i]) in (0, 3) and e[i] <= 1e-6 for s, e in zip(status, match))
        d1, d2, d3 = (float(d[i]) for d in dets)
        rel = abs(6 * d1 - 8 * d2 + 3 * d3) / abs(d1) if reached and d1 != 0 else None
        res.append({"det_at_approach": [d1, d2, d3],
                    "status_at_approach": [lib.status_text(int(s[i])).split(" ")[0] for s in status],
                    "pose_error": float(max(e[i] for e in match)) if reached else None,
                    "reached": bool(reached), "extrapolated_det_relative": rel,
                    "confirmed": bool(rel is not None and rel <= EXTRAPOLATED_TOL),
                    "disagrees": bool(rel is not None and rel > DISAGREE_TOL)})
    return res


def _point(pf: Platform, p: JsonObject, lib_row: JsonObject) -> JsonObject:
    pose = np.asarray(p["pose"], dtype=float)
    mats, L = phi_p(pf, pose[None])
    sv = np.linalg.svd(mats[0], compute_uv=False)
    row = {"kind": "type2", "found_by": p["found_by"]}
    if "t" in p:
        row.update({"ray": p["ray"], "hit": p["hit"], "t": p["t"]})
    row.update({
        "pose": {"position_m": (pf.p_ref + pose[:3]).tolist(), "roll_pitch_yaw_deg": pose[3:].tolist(),
                 "offset": dict(zip(POSE_NAMES, pose.tolist()))},
        "q_m": dict(zip(pf.legs, L[0].tolist())),
        "abs_det_phi_p": float(abs(np.linalg.det(mats[0]))),
        "sigma_ratio": float(sv[-1] / sv[0]),
        "library": lib_row,
    })
    return row


# ---- --region ------------------------------------------------------------------------

def parse_region(region: Sequence[float] | None, n: int, what: str) -> np.ndarray | None:
    """--region's numbers (the CLI's parse_region read the text) as (n, 2) bounds: 2 numbers (the same bounds
    for every coordinate) or 2n; SpecError otherwise."""
    if region is None:
        return None
    vals = [float(x) for x in region]
    if len(vals) not in (2, 2 * n):
        raise SpecError(f"--region: expected 2 numbers (lo,hi for every coordinate) or {2 * n} "
                        f"(lo,hi per coordinate), {what}; got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise SpecError(f"--region: expected finite numbers, got {vals}")
    b = np.array(vals * n if len(vals) == 2 else vals).reshape(n, 2)
    if np.any(b[:, 0] >= b[:, 1]):
        raise SpecError(f"--region: every lower bound must be below its upper bound, got {vals}")
    return b


# ---- the analysis ---------------------------------------------------------------------

def _say(progress: Progress, text: str) -> None:
    if progress is not None:
        progress(text)


def analyse_stewart(mech: Mechanism, lib: Library, pf: Platform, region: Sequence[float] | None,
                    progress: Progress = None, n_random: int = N_RANDOM,
                    slices: Sequence = SLICES) -> tuple[JsonObject, dict[str, np.ndarray]]:
    """Stewart's type-2 points along rays and on slices, each checked with the library."""
    t0 = time.perf_counter()
    bounds = parse_region(region, 6, "leg lengths in m")
    L_ref = phi_p(pf, np.zeros(6))[1][0]
    if bounds is not None and not _in_region(L_ref, bounds):
        raise SpecError(f"--region: the reference leg lengths {np.round(L_ref, 6).tolist()} m are outside it")
    dirs = ray_directions(n_random, SEED, 6)
    _say(progress, f"singularities: {mech.name}: {len(dirs)} rays from the reference pose")
    rays = stewart_rays(pf, dirs, bounds)
    _say(progress, f"singularities: {mech.name}: {len(slices)} slices of pose space")
    sl, grids = stewart_slices(pf, bounds, slices)
    found = rays + sl
    poses = np.array([p["pose"] for p in found]).reshape(-1, 6)
    _say(progress, f"singularities: {mech.name}: {len(found)} points checked with the compiled library")
    checks = library_check(pf, lib, poses)
    every = [_point(pf, p, c) for p, c in zip(found, checks)]
    # a refined zero that is not singular (a sign change through a pole, never seen on Stewart) is not reported
    # as a point; it is listed and counted apart, and the command then exits 1
    points = [p for p in every if p["sigma_ratio"] <= CHECK_TOL]
    checks = [p["library"] for p in points]
    not_singular = [p for p in every if not p["sigma_ratio"] <= CHECK_TOL]
    q_all = np.array([list(p["q_m"].values()) for p in points]).reshape(-1, 6)
    ratios = [p["sigma_ratio"] for p in points]
    result: JsonObject = {
        "mechanism": mech.name, "source": mech.source, "route": "stewart",
        "units": {"length": "m", "angle": "deg", "q": "m (leg lengths)"},
        "coordinates": list(pf.legs),
        "geometry": {"base_points_m": pf.B.tolist(), "platform_points_m": pf.a.tolist(),
                     "reference_position_m": pf.p_ref.tolist(), "reference_rotation": pf.R_ref.tolist(),
                     "reference_q_m": L_ref.tolist(),
                     "checked": f"the file's points give the library's reference leg lengths to {MATCH_TOL_M:g} m"},
        "search": {
            "function": "det phi_p, rows (n_i^T, (R a_i x n_i)^T), n_i the unit leg vectors, from the file's "
                        "base and platform points (numpy); a sign change is a type-2 point",
            "pose": "offset (dx, dy, dz) m of the platform origin from the reference, and (roll, pitch, yaw) "
                    "deg: R = Rz(yaw) Ry(pitch) Rx(roll) R_ref",
            "rays": {"count": len(dirs), "directions": "the 12 signed axes of (x, y, z, roll, pitch, yaw), then "
                     f"{n_random} random unit directions (numpy default_rng({SEED}).normal, normalised) in the "
                     "scaled pose space", "scale": dict(zip(POSE_NAMES, POSE_SCALE.tolist())),
                     "scale_units": "m per unit (x, y, z), deg per unit (roll, pitch, yaw)",
                     "max_extent_units": RAY_EXTENT, "step_units": RAY_STEP,
                     "direction_vectors": dirs.tolist(),
                     "refinement": "brentq on det phi_p in t between the samples of a sign change"},
            "slices": [{"name": n, "axes": [POSE_NAMES[a], POSE_NAMES[b]], "range": [list(ra), list(rb)],
                        "grid": list(g), "others": "at the reference",
                        "refinement": "brentq along the grid line between the nodes of a sign change"}
                       for n, a, ra, b, rb, g in slices],
            "region": None if bounds is None else {"leg_lengths_m": bounds.tolist(),
                                                   "effect": "rays end, and slice nodes are dropped, where a leg "
                                                             "length leaves the bounds"},
            "joint_limits": "the mechanism file declares none; leg lengths are reported as found",
        },
        "points": points,
        "not_singular": not_singular,
        "counts": {"points": len(points), "not_singular": len(not_singular),
                   "from_rays": sum("ray" in p for p in points),
                   "from_slices": sum("ray" not in p for p in points),
                   "rays_with_a_hit": len({p["ray"] for p in points if "ray" in p}),
                   **{f"slice_{n}": sum(p["found_by"] == f"slice {n}" for p in points) for n, *_ in slices},
                   "library_reached": sum(c["reached"] for c in checks),
                   "library_confirmed": sum(c["confirmed"] for c in checks),
                   "library_disagrees": sum(c["disagrees"] for c in checks)},
        "residuals": {"max_sigma_ratio": max(ratios, default=0.0),
                      "max_abs_det_phi_p": max((p["abs_det_phi_p"] for p in points), default=0.0),
                      "q_range_m": [float(q_all.min()), float(q_all.max())] if len(points) else None},
        "library_check": {
            "how": f"the library's cold sigma and det psi_q' at the leg lengths of pose (1 - d), d in {APPROACH}; "
                   "reached: the library's platform pose is the search's (1e-6); confirmed: det psi_q' "
                   f"extrapolated to d = 0 (quadratic) is at most {EXTRAPOLATED_TOL} of its value at d = 2 %; "
                   f"disagrees: above {DISAGREE_TOL}",
            "not_reached": "the cold sigma follows a straight line in leg space from the reference, which may "
                           "stop short (NOT_CONVERGED) or reach another assembly: such a point is not checked",
        },
        "classical_check": classical(pf),
    }
    result["runtime_s"] = round(time.perf_counter() - t0, 3)
    return result, {**grids, "directions": dirs}
