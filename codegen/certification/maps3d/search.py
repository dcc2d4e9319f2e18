"""search.py - `ccgen singularities` for spatial mechanisms by search: Stewart, or any, along rays.

analyse(mech, region, progress) -> (result, data) and figure_bytes(result, data,
fmt) are the entry points. A 6-UPS platform (Stewart) goes to
stewart.py: type-2 points along rays and on slices of pose space.
Any other spatial mechanism is searched in its independent coordinates q:
rays from the reference q (the assembly reference's independent coordinates),
sampled through the compiled library, whose cold σ continues from the reference
along the straight line to each sample, i.e. along the ray itself. On each ray:

- a sign change of det ψ_q' between two assembled samples is a "type2" point,
  refined by brentq on the library's det;
- the first sample where σ's status is no longer OK (or NEAR_SINGULAR) ends the
  ray: the boundary is refined by bisection on the status, and recorded as a
  "no_assembly_boundary" point (with |det ψ_q'| on its assembled side: at a fold,
  where the branch ends, det grows like √distance, so it is small but a sign
  change is never seen).

The search (rays, step, extent, region) is written into the result.
"""
from __future__ import annotations

import io
import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from codegen.certification.maps3d import stewart
from codegen.files.destinations import JsonObject
from codegen.spec.errors import SpecError

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.mechanism import Mechanism

Progress = Callable[[str], None] | None

Q_SCALE_REV = 1.0          # a revolute coordinate's unit on a ray: 1 rad
Q_SCALE_PRI = 0.1          # a prismatic coordinate's unit: 0.1 m
Q_EXTENT = 3.0             # rays run to t = 3 units from the reference
Q_STEP = 0.01              # samples 0.01 units apart (0.57 deg, 1 mm)
Q_RANDOM = 16              # seeded random unit directions, besides the 2n signed axes
BISECT_TOL = 1e-12         # units: the width of a refined bracket
FOLD_H = 1e-3              # units: the samples inside a boundary that det²'s fold extrapolation uses
ASSEMBLED = (0, 3)         # OK, NEAR_SINGULAR: σ exists (det is reported below the threshold too)


def _lib(mech: Mechanism, progress: Progress) -> Library:
    from codegen.pipeline import library_for

    return library_for(mech, progress=progress)


def analyse(mech: Mechanism, region: Sequence[float] | None = None, progress: Progress = None, *,
            lib: Library | None = None, n_random: int | None = None,
            slices: Sequence | None = None) -> tuple[JsonObject, dict[str, np.ndarray]]:
    """The search's JSON-ready result and the data of its figure; SpecError for a mechanism it does not cover.

    region: for Stewart, bounds on the leg lengths in m (lo, hi for every leg, or 12 numbers, lo, hi per leg);
    otherwise bounds on q (lo, hi for every coordinate or 2n numbers; deg for a revolute coordinate, m for a
    prismatic one). n_random and slices shrink the search (tests)."""
    if mech.dimension != 3:
        raise SpecError(f"{mech.source}: a planar mechanism; this search is for spatial ones")
    lib = lib or _lib(mech, progress)
    pf = stewart.platform(mech, lib)
    if pf is not None:
        return stewart.analyse_stewart(mech, lib, pf, region, progress,
                                       stewart.N_RANDOM if n_random is None else n_random,
                                       stewart.SLICES if slices is None else slices)
    return analyse_q(mech, lib, region, progress, Q_RANDOM if n_random is None else n_random)


# ---- any spatial mechanism: rays in q ---------------------------------------------------

def reference_q(mech: Mechanism) -> np.ndarray:
    """The independent coordinates of the assembly reference (rad, m); SpecError without one."""
    ref = mech.assembly.reference
    if ref is None:
        raise SpecError(f"{mech.source}: no [assembly] reference; the search starts its rays from the "
                        "reference configuration")
    names = list(mech.coordinates)
    return np.array([ref[names.index(c)] for c in mech.independent], dtype=float)


def analyse_q(mech: Mechanism, lib: Library, region: Sequence[float] | None, progress: Progress = None,
              n_random: int = Q_RANDOM) -> tuple[JsonObject, dict[str, np.ndarray]]:
    """Type-2 and no-assembly boundary points along rays in q from the reference, through the library."""
    t0 = time.perf_counter()
    n = len(mech.independent)
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    rev = np.array([kinds[c] == "revolute" for c in mech.independent])
    scale = np.where(rev, Q_SCALE_REV, Q_SCALE_PRI)
    q0 = reference_q(mech)
    bounds = stewart.parse_region(region, n, "deg for a revolute coordinate, m for a prismatic one")
    box = None if bounds is None else np.where(rev[:, None], np.radians(bounds), bounds)
    if box is not None and not np.all((q0 >= box[:, 0]) & (q0 <= box[:, 1])):
        raise SpecError(f"--region: the reference q {q0.tolist()} (rad, m) is outside it")
    _, st0 = lib.det(q0[None])
    if int(st0[0]) != 0:
        raise SpecError(f"{mech.source}: sigma fails at the reference q ({lib.status_text(int(st0[0]))})")
    dirs = stewart.ray_directions(n_random, stewart.SEED, n)
    t = np.arange(0.0, Q_EXTENT + Q_STEP / 2, Q_STEP)
    _say(progress, f"singularities: {mech.name}: {len(dirs)} rays of {len(t)} samples in q")

    def det_at(v: np.ndarray, s: float) -> tuple[float, int]:
        d, st = lib.det((q0 + s * v)[None])
        return float(d[0]), int(st[0])

    points: list[JsonObject] = []
    hits_t: list[list[float]] = []
    for k, d in enumerate(dirs):
        v = d * scale
        q = q0 + t[:, None] * v
        det, st = lib.det(q)
        ok = np.isin(st, ASSEMBLED)
        if box is not None:
            ok &= np.all((q >= box[:, 0]) & (q <= box[:, 1]), axis=1)
        end = len(t) if ok.all() else int(np.argmin(ok))
        ray_t = []
        for i in np.nonzero(np.sign(det[1:end]) * np.sign(det[:end - 1]) < 0)[0]:
            ts = stewart.brentq_zero(lambda s: det_at(v, s)[0], t[i], t[i + 1])
            points.append(_q_point(mech, lib, "type2", k, ts, q0 + ts * v, rev, det_at(v, ts)))
            ray_t.append(ts)
        if end < len(t):
            outside_box = box is not None and not np.all((q[end] >= box[:, 0]) & (q[end] <= box[:, 1]))
            if not outside_box:        # σ stopped before the region did: bisect on the status
                lo, hi = t[end - 1], t[end]
                while hi - lo > BISECT_TOL:
                    mid = 0.5 * (lo + hi)
                    if det_at(v, mid)[1] in ASSEMBLED:
                        lo = mid
                    else:
                        hi = mid
                row = _q_point(mech, lib, "no_assembly_boundary", k, lo, q0 + lo * v, rev, det_at(v, lo))
                row["status_beyond"] = lib.status_text(det_at(v, hi)[1]).split(" ")[0]
                row["fold_extrapolated_t"] = _fold(lambda s: det_at(v, s), lo)
                points.append(row)
                ray_t.append(lo)
        hits_t.append(ray_t)
    names = list(mech.independent)
    result: JsonObject = {
        "mechanism": mech.name, "source": mech.source, "route": "rays in q",
        "units": {"revolute": "deg", "prismatic": "m"},
        "coordinates": names,
        "reference_q": _shown(q0, rev),
        "search": {
            "function": "det psi_q' and sigma's status from the compiled library (its cold sigma continues "
                        "from the reference along the straight line to each sample: along the ray)",
            "rays": {"count": len(dirs), "directions": f"the {2 * n} signed axes of q, then {n_random} random "
                     f"unit directions (numpy default_rng({stewart.SEED}).normal, normalised) in the scaled space",
                     "scale": {c: (f"{math.degrees(s):.4g} deg" if r else f"{s:g} m")
                               for c, s, r in zip(names, scale, rev)},
                     "max_extent_units": Q_EXTENT, "step_units": Q_STEP,
                     "direction_vectors": dirs.tolist()},
            "type2": "a sign change of det psi_q' between assembled samples, refined by brentq",
            "no_assembly_boundary": f"the first sample whose status is not OK or NEAR_SINGULAR ends the ray; the "
                                    f"change is bisected to {BISECT_TOL:g} units and the assembled side reported "
                                    "(at a fold |det| grows like sqrt(distance): small there, with no sign change); "
                                    "fold_extrapolated_t: where det^2, linear in the distance to a fold, "
                                    f"extrapolates to 0 from t - {FOLD_H:g} k, k = 1, 2, 3 (the library's sigma "
                                    "may stop short of the fold: the gap says by how much)",
            "region": None if bounds is None else {"bounds": bounds.tolist(), "effect": "rays end at its edge"},
        },
        "points": points,
        "counts": {"points": len(points), "type2": sum(p["kind"] == "type2" for p in points),
                   "no_assembly_boundary": sum(p["kind"] == "no_assembly_boundary" for p in points),
                   "rays": len(dirs), "rays_with_a_point": sum(bool(h) for h in hits_t)},
        "runtime_s": round(time.perf_counter() - t0, 3),
    }
    return result, {"hits_t": np.array([h[0] if h else np.nan for h in hits_t])}


def _fold(det_at: Callable[[float], tuple[float, int]], lo: float, h: float = FOLD_H) -> float | None:
    """Where det² extrapolates to 0 beyond `lo` (det² is linear in the distance to a fold), from its values at
    lo − h, lo − 2h, lo − 3h (least squares); None if they are not all assembled or det² does not fall."""
    s = lo - h * np.arange(1.0, 4.0)
    vals = [det_at(float(x)) for x in s]
    if any(st not in ASSEMBLED for _, st in vals):
        return None
    slope, icpt = np.polyfit(s, [d * d for d, _ in vals], 1)
    return float(-icpt / slope) if slope < 0 else None


def _shown(q: np.ndarray, rev: np.ndarray) -> list[float]:
    return [math.degrees(x) if r else float(x) for x, r in zip(q, rev)]


def _q_point(mech: Mechanism, lib: Library, kind: str, k: int, ts: float, q: np.ndarray, rev: np.ndarray,
             det_status: tuple[float, int]) -> JsonObject:
    d, st = det_status
    return {"kind": kind, "found_by": f"ray {k}", "ray": k, "t": ts,
            "q": dict(zip(mech.independent, _shown(q, rev))), "q_si": q.tolist(),
            "abs_det_psi": abs(d), "status": lib.status_text(st).split(" ")[0]}


def _say(progress: Progress, text: str) -> None:
    if progress is not None:
        progress(text)


# ---- the figure ------------------------------------------------------------------------

def figure_bytes(result: JsonObject, data: dict[str, np.ndarray], fmt: str = "png") -> bytes:
    """The search drawn: for Stewart the sign of det φ_p on each slice with its type-2 points, and the rays'
    first hits; otherwise the rays' first points. The bytes of a `fmt` image."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if result.get("route") == "stewart":
        names = [s["name"] for s in result["search"]["slices"]]
        fig, axes = plt.subplots(1, len(names) + 1, figsize=(5.0 * (len(names) + 1), 4.6), constrained_layout=True)
        for ax, s in zip(axes, result["search"]["slices"]):
            nm = s["name"]
            A, Bv, det = data[nm + ":a"], data[nm + ":b"], data[nm]
            ax.contourf(A, Bv, np.sign(det), levels=[-1.5, 0, 1.5], colors=["#f4d6d6", "#d6e4f4"])
            pts = np.array([[p["pose"]["offset"][s["axes"][0]], p["pose"]["offset"][s["axes"][1]]]
                            for p in result["points"] if p["found_by"] == f"slice {nm}"]).reshape(-1, 2)
            ax.plot(pts[:, 0], pts[:, 1], ".", color="tab:red", markersize=2, label="type 2 (det φ_p = 0)")
            ax.plot([0], [0], "k+", markersize=10, label="reference")
            if nm == "yaw-z":
                c = result["classical_check"]["at_reference_height"]
                for y in (c["yaw_plus_deg"], c["yaw_minus_deg"]):
                    if y is not None:
                        ax.axvline(y, color="k", linestyle=":", linewidth=1)
                ax.set_title("yaw × z: the classical yaw "
                             f"{c['yaw_plus_deg']:.2f}° (dotted)" if c["yaw_plus_deg"] is not None else "yaw × z")
            else:
                ax.set_title(f"{s['axes'][0]} × {s['axes'][1]}")
            u = ["m" if a in ("x", "y", "z") else "deg" for a in s["axes"]]
            ax.set_xlabel(f"{s['axes'][0]} offset ({u[0]})")
            ax.set_ylabel(f"{s['axes'][1]} offset ({u[1]})")
            ax.legend(loc="upper right", fontsize=7)
        ax = axes[-1]
        rays = [p for p in result["points"] if "ray" in p and p["hit"] == 1]
        n = result["search"]["rays"]["count"]
        ext = result["search"]["rays"]["max_extent_units"]
        first = {p["ray"]: p["t"] for p in rays}
        ks = np.arange(n)
        ts = np.array([first.get(k, np.nan) for k in ks])
        ax.bar(ks, np.where(np.isnan(ts), 0, ts), color=["tab:red" if k < 12 else "tab:gray" for k in ks])
        ax.plot(ks[np.isnan(ts)], np.full(np.isnan(ts).sum(), ext), "x", color="0.4", label=f"no hit up to {ext:g}")
        ax.set_xlabel("ray (0-5: +x .. +yaw, 6-11: −x .. −yaw, then random)")
        ax.set_ylabel("first type-2 point, units (0.1 m, 10°)")
        ax.set_title(f"Rays from the reference: {len(rays)} of {n} hit")
        ax.legend(fontsize=7)
        fig.suptitle(f"Type-2 singularities of {result['mechanism']} (det φ_p sign: blue +, red −)")
    else:
        fig, ax = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
        ht = data["hits_t"]
        ks = np.arange(len(ht))
        ax.bar(ks, np.where(np.isnan(ht), 0, ht), color="tab:blue")
        ext = result["search"]["rays"]["max_extent_units"]
        ax.plot(ks[np.isnan(ht)], np.full(np.isnan(ht).sum(), ext), "x", color="0.4", label=f"none up to {ext:g}")
        ax.set_xlabel("ray")
        ax.set_ylabel("first point (type 2 or no-assembly boundary), units")
        ax.set_title(f"{result['mechanism']}: rays in q from the reference")
        ax.legend(fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=80)
    plt.close(fig)
    return buf.getvalue()
