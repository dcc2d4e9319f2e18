"""singularities.py - the singularity map (the paper's Figure 6): where det ψ_q' = 0 and where σ stops existing.

For a 2-DOF mechanism whose single loop is a revolute–revolute dyad (loop-point
radii ℓ_a, ℓ_b about the two elbows, d = E_b − E_a the elbow-to-elbow vector,
a function of q alone), det ψ_q' ∝ sin(ψ_a − ψ_b), so

- type 1 (stretched, ψ_a − ψ_b = odd·π): |d| = ℓ_a + ℓ_b, a set of curves;
- type 2 (folded, even·π): |d| = |ℓ_a − ℓ_b|, curves, or for ℓ_a = ℓ_b the
  isolated points where d(q) = 0;
- the loop closes iff A² + B² > 0 and the margin A² + B² − C² ≥ 0
  (`Sigma.margin`), so the boundary of the region where σ exists is the zero
  set of the margin (for ℓ_a = ℓ_b it is the type-1 curve).

Curves: the function is sampled on a grid over the whole range (the first
coordinate in [−180°, 180°], the second in [0°, 360°]), its zero contour is
traced by marching squares (contourpy, shipped with matplotlib), and every
vertex is moved to the true zero by brentq along the grid edge it lies on, so
the residual is at rounding level and each polyline stays ordered, ending
exactly on the range edge where it leaves the range. Points: Newton on
d(q) = 0 from the grid's local minima of |d|².
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable
from typing import IO, TYPE_CHECKING

import numpy as np

from codegen.spec.errors import SpecError
from codegen.files.destinations import JsonObject, json_text
from codegen.spec.mechanism import Mechanism

if TYPE_CHECKING:
    import casadi as ca
    import sympy as sp

RANGE_DEG = ((-180.0, 180.0), (0.0, 360.0))
BOX_D_DEG = ((-30.0, 30.0), (120.0, 180.0))     # the paper's singularity-free box D
GRID_STEP_DEG = 0.5      # marching-squares cell; vertices end up at most √2·step apart
NEWTON_TOL_M = 1e-14     # |d| at which the Newton solve for a type-2 point stops, m
POINT_TOL_M = 1e-12      # |d| below which a Newton end point is accepted as a type-2 point, m

SUPPORTED = ("this analysis supports mechanisms with 2 independent revolute coordinates and a single loop "
             "closed by a revolute-revolute dyad (closed-form sigma), such as rpdr")


@dataclass(frozen=True)
class Problem:
    """The numeric pieces of one mechanism's singularity analysis (angles in rad, lengths in m)."""

    mech: Mechanism
    names: tuple[str, str]
    loop: tuple[str, str]
    la: float                                              # loop-point radius about elbow a, m
    lb: float                                              # about elbow b, m
    d_grid: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    d_scalar: Callable[[float, float], tuple[float, float]]
    d_jac: Callable[[float, float], list[list[float]]]
    closure: ca.Function                                   # q -> (reach, margin)


def problem(mech: Mechanism) -> Problem:
    """Check that `mech` is covered and build d(q), its Jacobian and the closure margin; SpecError otherwise."""
    import casadi as ca     # only when mapping: the CLI starts without it
    if mech.dimension != 2:
        raise SpecError(f"{mech.source}: a spatial mechanism (dimension 3); {SUPPORTED} in the plane "
                        "(docs/analyses.md says what a 3D map would take)")
    if len(mech.independent) != 2:
        raise SpecError(f"{mech.source}: {len(mech.independent)} independent coordinate(s); {SUPPORTED}")
    if len(mech.loops) != 1:
        raise SpecError(f"{mech.source}: {len(mech.loops)} loops; {SUPPORTED}")
    kinds = {j.name: j.kind for j in mech.joints}
    if any(kinds[c] != "revolute" for c in mech.independent):
        raise SpecError(f"{mech.source}: a prismatic independent coordinate; {SUPPORTED}")
    import sympy as sp
    from codegen.derive.sigma_planar import def_name, dyads as loop_dyads
    from codegen.derive.symbols import lambdify
    from codegen.derive.derivation import derivation
    from codegen.emit.kernels_planar import kernels

    der = derivation(mech)
    assert der.red is not None, "a planar mechanism's derivation has its reduced model"
    dyads = loop_dyads(der.red)
    if der.sig.kind != "closed" or not dyads or dyads[0].prismatic:
        raise SpecError(f"{mech.source}: the loop is not a revolute-revolute dyad; {SUPPORTED}")
    dy = dyads[0]
    la, lb = (math.hypot(*mech.link(ref.link).point(ref.point)) for ref in (dy.rev, dy.other))
    if not (la > 0 and lb > 0):
        raise SpecError(f"{mech.source}: a loop point sits on its joint (radius 0); {SUPPORTED}")
    full: dict[sp.Symbol, sp.Expr] = {}
    for sym, expr in der.sig.defs:
        full[sym] = expr.xreplace(full)
    by_name = {sym.name: sym for sym, _ in der.sig.defs}
    q = list(der.sig.q)
    d = [full[by_name[def_name(f"{c}_{dy.index}")]].xreplace(der.kin.params) for c in ("dx", "dy")]
    jac = [[sp.diff(e, v) for v in q] for e in d]
    np_d = lambdify(q, d, "numpy")

    def d_grid(q1: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx, dy_ = np_d(q1, q2)
        shape = np.broadcast(q1, q2).shape
        return np.broadcast_to(dx, shape).astype(float), np.broadcast_to(dy_, shape).astype(float)

    sigma = kernels(der)["sigma"].function            # (q, cq) -> (reach, margin, q', cs, rc, det, side)
    qs = ca.SX.sym("q", sigma.size1_in(0))
    cq = ca.vertcat(*[f(qs[i]) for i in range(qs.numel()) for f in (ca.cos, ca.sin)])  # unread where prismatic
    # CasADi's stubs type a call with several outputs as one SX; it gives them as a tuple
    closure = ca.Function("closure", [qs], sigma(qs, cq)[:2])  # type: ignore[call-overload]
    return Problem(mech, (mech.independent[0], mech.independent[1]), (str(dy.rev), str(dy.other)), la, lb,
                   d_grid, lambdify(q, d, "math"), lambdify(q, jac, "math"), closure)


# ---- curves ----------------------------------------------------------------------

def _grid() -> tuple[np.ndarray, np.ndarray]:
    """The grid lines of the whole range, rad (both range edges included)."""
    (a0, a1), (b0, b1) = RANGE_DEG
    n1, n2 = (round((hi - lo) / GRID_STEP_DEG) + 1 for lo, hi in RANGE_DEG)
    return np.radians(np.linspace(a0, a1, n1)), np.radians(np.linspace(b0, b1, n2))


def _refine(x: np.ndarray, y: np.ndarray, line: np.ndarray, f: Callable[[float, float], float]) -> np.ndarray:
    """Move each marching-squares vertex of `line` to the zero of f on the grid edge it lies on (brentq)."""
    from scipy.optimize import brentq

    out = np.empty_like(line)
    for k, (px, py) in enumerate(line):
        i, j = int(np.argmin(np.abs(x - px))), int(np.argmin(np.abs(y - py)))
        on_x, on_y = abs(x[i] - px) <= 1e-12, abs(y[j] - py) <= 1e-12
        if on_x and not on_y:           # a vertical edge x = x[i]: solve in y
            j0 = j if y[j] < py else j - 1
            g, lo, hi, fixed = (lambda t: f(x[i], t)), y[j0], y[j0 + 1], "x"
        elif on_y and not on_x:         # a horizontal edge y = y[j]: solve in x
            i0 = i if x[i] < px else i - 1
            g, lo, hi, fixed = (lambda t: f(t, y[j])), x[i0], x[i0 + 1], "y"
        else:                           # on a grid node: f is zero there already
            out[k] = (x[i], y[j])
            continue
        glo, ghi = g(lo), g(hi)
        if glo == 0.0 or ghi == 0.0:
            t = lo if glo == 0.0 else hi
        elif glo * ghi > 0:
            raise RuntimeError("marching squares put a vertex on an edge without a sign change")
        else:
            t = brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        out[k] = (x[i], t) if fixed == "x" else (t, y[j])
    return out


def zero_curves(z: np.ndarray, f: Callable[[float, float], float]) -> list[np.ndarray]:
    """The zero set of f as ordered polylines (rad), from its samples `z` on the grid (shape (n2, n1))."""
    import contourpy

    x, y = _grid()
    gen = contourpy.contour_generator(x, y, z, name="serial", line_type=contourpy.LineType.Separate)
    return [_refine(x, y, np.asarray(line, dtype=float), f) for line in gen.lines(0) if len(line) >= 2]


def type2_points(p: Problem, dd: np.ndarray) -> list[tuple[float, float]]:
    """The solutions of d(q) = 0 (rad; q1 in [−π, π), q2 in [0, 2π)), by Newton from the grid's minima of |d|²."""
    x, y = _grid()
    core = dd[:-1, :-1]                 # one period: drop the repeated last row and column
    mins = np.ones(core.shape, dtype=bool)
    for s2 in (-1, 0, 1):
        for s1 in (-1, 0, 1):
            if s1 or s2:
                mins &= core <= np.roll(np.roll(core, s2, axis=0), s1, axis=1)
    found: list[tuple[float, float]] = []
    for j, i in zip(*np.nonzero(mins)):
        v = np.array([x[i], y[j]])
        for _ in range(60):
            r = np.array(p.d_scalar(*v))
            if math.hypot(*r) <= NEWTON_TOL_M:
                break
            try:
                v = v - np.linalg.solve(np.array(p.d_jac(*v), dtype=float), r)
            except np.linalg.LinAlgError:
                break
        if not np.all(np.isfinite(v)) or math.hypot(*p.d_scalar(*v)) > POINT_TOL_M:
            continue                    # a local minimum of |d| that is not a zero
        v = np.array([math.remainder(v[0], 2 * math.pi), v[1] % (2 * math.pi)])
        if v[0] >= math.pi:
            v[0] -= 2 * math.pi
        if all(math.hypot(math.remainder(v[0] - a, 2 * math.pi), math.remainder(v[1] - b, 2 * math.pi)) > 1e-8
               for a, b in found):
            found.append((float(v[0]), float(v[1])))
    return sorted(found)


# ---- the analysis ------------------------------------------------------------------

def _deg(lines: list[np.ndarray]) -> list[list[list[float]]]:
    return [np.degrees(line).tolist() for line in lines]


def _inside_box(pts: np.ndarray) -> int:
    (a0, a1), (b0, b1) = BOX_D_DEG
    pts = np.degrees(np.asarray(pts, dtype=float).reshape(-1, 2))
    return int(np.count_nonzero((pts[:, 0] >= a0) & (pts[:, 0] <= a1) & (pts[:, 1] >= b0) & (pts[:, 1] <= b1)))


def _spacing_deg(lines: list[np.ndarray]) -> float:
    steps = [np.max(np.hypot(*np.diff(np.degrees(line), axis=0).T)) for line in lines if len(line) > 1]
    return float(max(steps, default=0.0))


def analyse(mech: Mechanism) -> tuple[JsonObject, dict[str, np.ndarray]]:
    """The singularity map of `mech`: the JSON-ready result (degrees) and the grid samples for the figure."""
    p = problem(mech)
    x, y = _grid()
    Q1, Q2 = np.meshgrid(x, y)
    dx, dy = p.d_grid(Q1, Q2)
    dd = dx**2 + dy**2
    stretched, folded = (p.la + p.lb) ** 2, (p.la - p.lb) ** 2

    def sq(a: float, b: float) -> float:
        u, v = p.d_scalar(a, b)
        return u * u + v * v

    type1 = zero_curves(dd - stretched, lambda a, b: sq(a, b) - stretched)
    equal = abs(p.la - p.lb) <= 1e-12 * max(p.la, p.lb)
    points = type2_points(p, dd) if equal else []
    type2 = [] if equal else zero_curves(dd - folded, lambda a, b: sq(a, b) - folded)

    closure = p.closure.map(Q1.size)
    reach, margin = (np.asarray(o).reshape(Q1.shape) for o in closure(np.vstack([Q1.ravel(), Q2.ravel()])))
    boundary = zero_curves(margin, lambda a, b: float(p.closure([a, b])[1]))
    no_assembly_points = points if equal else []     # reach = 4 l_b^2 |d|^2 vanishes where d = 0

    f1 = [abs(sq(a, b) - stretched) for line in type1 for a, b in line]
    f2 = [abs(sq(a, b) - folded) for line in type2 for a, b in line]
    fb = [abs(float(p.closure([a, b])[1])) for line in boundary for a, b in line]
    scale = float(np.max(np.abs(margin)))
    names = list(p.names)
    result = {
        "mechanism": mech.name,
        "source": mech.source,
        "coordinates": names,
        "range_deg": {names[0]: list(RANGE_DEG[0]), names[1]: list(RANGE_DEG[1])},
        "loop": {"a": p.loop[0], "b": p.loop[1], "radius_a_m": p.la, "radius_b_m": p.lb},
        "type1_curves": _deg(type1),
        "type2_points": [list(map(math.degrees, pt)) for pt in points],
        "type2_curves": _deg(type2),
        "no_assembly_boundary": _deg(boundary),
        "no_assembly_points": [list(map(math.degrees, pt)) for pt in no_assembly_points],
        "counts": {
            "type1_curves": len(type1), "type1_vertices": sum(map(len, type1)),
            "type2_points": len(points), "type2_curves": len(type2), "type2_vertices": sum(map(len, type2)),
            "no_assembly_boundary_curves": len(boundary),
            "no_assembly_boundary_vertices": sum(map(len, boundary)),
        },
        "residuals": {
            "type1_max_abs_f_m2": max(f1, default=0.0),
            "type2_curves_max_abs_f_m2": max(f2, default=0.0),
            "type2_points_max_abs_d_m": max((math.hypot(*p.d_scalar(*pt)) for pt in points), default=0.0),
            "no_assembly_boundary_max_abs_margin_m4": max(fb, default=0.0),
            "no_assembly_boundary_max_abs_margin_relative": max(fb, default=0.0) / scale if scale else 0.0,
            "max_vertex_spacing_deg": max(_spacing_deg(type1), _spacing_deg(type2), _spacing_deg(boundary)),
        },
        "box_D": {
            "range_deg": {names[0]: list(BOX_D_DEG[0]), names[1]: list(BOX_D_DEG[1])},
            "type1_vertices_inside": sum(_inside_box(line) for line in type1),
            "type2_points_inside": _inside_box(np.array(points)),
            "type2_vertices_inside": sum(_inside_box(line) for line in type2),
            "no_assembly_boundary_vertices_inside": sum(_inside_box(line) for line in boundary),
        },
        "method": {
            "grid_step_deg": GRID_STEP_DEG,
            "type1": f"zero contour of |d|^2 - (l_a + l_b)^2, d = E_b - E_a from sigma's dx_{0}, dy_{0}: "
                     "marching squares (contourpy) on the grid, each vertex refined by brentq along its grid edge",
            "type2": ("Newton on d(q) = 0 (2 equations) from every local minimum of |d|^2 on the grid"
                      if equal else "zero contour of |d|^2 - (l_a - l_b)^2, refined as type 1"),
            "no_assembly_boundary": "zero contour of the closure margin A^2 + B^2 - C^2 (the CasADi closure "
                                    "kernel compiled into the C), refined as type 1",
            "no_assembly_points": "for l_a = l_b, sigma also fails (A^2 + B^2 = 0) at the isolated points "
                                  "d = 0, which are the type-2 points",
            "periodicity": "both coordinates are angles; polylines are split at the range edges, where their "
                           "end points lie exactly on the edge",
        },
    }
    return result, {"q1": x, "q2": y, "margin": margin, "reach": reach}


# ---- the figure and the command --------------------------------------------------------

def figure6(result: JsonObject, grid: dict[str, np.ndarray], out: IO[bytes] | Path,
            fmt: str | None = "png") -> None:
    """The paper's Figure 6: type-1 curves, type-2 points, the no-assembly region shaded, the box D; `fmt` to `out`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    n1, n2 = result["coordinates"]
    fig, ax = plt.subplots(figsize=(6.4, 7.2), constrained_layout=True)
    X, Y = np.degrees(grid["q1"]), np.degrees(grid["q2"])
    bad = (grid["margin"] < 0).astype(float)
    ax.contourf(X, Y, bad, levels=[0.5, 1.5], colors=["0.85"], zorder=0)
    for k, line in enumerate(result["type1_curves"]):
        a = np.array(line)
        ax.plot(a[:, 0], a[:, 1], color="k", linewidth=1.6, label="type 1 singularity" if k == 0 else None)
    for k, line in enumerate(result["type2_curves"]):
        a = np.array(line)
        ax.plot(a[:, 0], a[:, 1], color="tab:red", linewidth=1.6, linestyle="--",
                label="type 2 singularity" if k == 0 else None)
    if result["type2_points"]:
        a = np.array(result["type2_points"])
        ax.plot(a[:, 0], a[:, 1], "o", color="tab:red", markersize=7, label="type 2 singularity", zorder=5)
        for px, py in a:
            ax.annotate(f"({px:.2f}°, {py:.2f}°)", (px, py), textcoords="offset points", xytext=(8, -14),
                        fontsize=8, color="tab:red")
    (b0, b1), (c0, c1) = BOX_D_DEG
    ax.add_patch(Rectangle((b0, c0), b1 - b0, c1 - c0, fill=False, edgecolor="tab:blue", linewidth=1.8, zorder=4))
    ax.text((b0 + b1) / 2, (c0 + c1) / 2, "D", color="tab:blue", fontsize=13, ha="center", va="center")
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(facecolor="0.85", edgecolor="0.6", label="no assembly (σ does not exist)"),
                Rectangle((0, 0), 1, 1, fill=False, edgecolor="tab:blue", linewidth=1.8, label="box D")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=8, frameon=False)
    (x0, x1), (y0, y1) = RANGE_DEG
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xticks(np.arange(x0, x1 + 1, 60))
    ax.set_yticks(np.arange(y0, y1 + 1, 60))
    ax.set_aspect("equal")
    ax.grid(True, color="0.6", linewidth=0.6, alpha=0.6)
    ax.set_xlabel(f"Joint 1, {n1} (deg)")
    ax.set_ylabel(f"Joint 2, {n2} (deg)")
    ax.set_title(f"Singular configurations of {result['mechanism']} and the region D (Figure 6)")
    fig.savefig(out, format=fmt, dpi=120)
    plt.close(fig)


def figure6_bytes(result: JsonObject, grid: dict[str, np.ndarray], fmt: str = "png") -> bytes:
    """Figure 6 (figure6) drawn in memory, as the bytes of a `fmt` image."""
    buf = io.BytesIO()
    figure6(result, grid, buf, fmt)
    return buf.getvalue()


def map_json(result: JsonObject) -> str:
    """The map as `ccgen singularities --output` writes it: one JSON object (NaN and infinities as null)."""
    return json_text(result, indent=1)
