"""animate.py - `ccgen animate`: the mechanism drawn at each logged sample of a trajectory, as a GIF or an MP4."""
from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Required, TypedDict, Unpack

import numpy as np

from codegen.spec.errors import SpecError, number, shown
from codegen.spec.mechanism import LinkLike, Mechanism, PlanarMechanism, PointRef, SpatialMechanism
from codegen.files.table import header as csv_header
from codegen.files.table import read_columns

FPS = 30                    # frames per second, the default
DPI = 80                    # 6.4 x 4.8 in at 80 dpi: 512 x 384 px frames
SIZE_IN = (6.4, 4.8)
EFFECTOR = "#ff00ff"        # the end effector's marker: a colour nothing else is drawn in, so it can be found
GHOST = "0.55"              # the goal pose: grey, faint
MAX_GIF_FRAMES = 1000       # Pillow's writer holds every frame (0.8 MB at 512 x 384) until the end
# the drawn end effector against the C's outputs: both evaluate one expression in doubles (about 1e-16 m
# apart at this size); a pixel is about 2 mm
OUTPUT_AGREE_M = 1e-9
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
# ffmpeg: no encoder string or creation time in the file, one thread, so the same frames give the same bytes
if TYPE_CHECKING:
    import sympy as sp
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

    from codegen.derive.kinematics_planar import Kinematics
    from codegen.derive.kinematics_spatial import Kinematics3D
    from codegen.runtime.ctypes_binding import Library

FFMPEG_ARGS = ["-pix_fmt", "yuv420p", "-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1",
               "-threads", "1"]


@dataclass(frozen=True)
class Skeleton:
    """What is drawn of a mechanism: world points (m) as functions of q', and the segments between them.

    points names each point "link.point"; segments are index pairs (their ends are drawn as joints); base
    the points on the base
    (the joints whose parent is the base); effector the end effector's index: the mechanism's first
    `outputs` entry, else the first loop's point a.
    """

    dim: int
    points: tuple[str, ...]
    segments: tuple[tuple[int, int], ...]
    base: tuple[int, ...]
    effector: int
    world: Callable[..., Sequence[np.ndarray]]   # lambdified: q'_1 .. q'_n' (arrays) -> len(points) * dim of them

    def at(self, qp: np.ndarray) -> np.ndarray:
        """The drawn points at rows of q': (rows, points, dim), m."""
        qp = np.atleast_2d(np.asarray(qp, dtype=float))
        vals = self.world(*qp.T)
        flat = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (qp.shape[0],)) for v in vals], axis=1)
        return flat.reshape(qp.shape[0], len(self.points), self.dim)


def _carrier(link: LinkLike) -> bool:
    """A massless frame with no tip and no points of its own (the Delta's x, y frames): a modelling device,
    not drawn, and so are the segments to the joints it carries."""
    return link.mass == 0.0 and link.length == 0.0 and not link.points


def skeleton(mech: Mechanism) -> Skeleton:
    """The drawn points of `mech` from the derivation's own kinematics (the chain walk the C was generated
    from), every parameter substituted, lambdified for numpy: a link is its joint point joined to its tip,
    its named points and the joints of its children (the centre of mass is not drawn)."""
    from codegen.derive.symbols import lambdify

    kin: Kinematics3D | Kinematics
    if isinstance(mech, SpatialMechanism):
        from codegen.derive.kinematics_spatial import kinematics3d
        kin = kin3 = kinematics3d(mech)     # points in its chain symbols (kin.defs), evaluated in order below
        origin = lambda link: kin3.frames[link].origin         # noqa: E731
    else:
        assert isinstance(mech, PlanarMechanism), "a mechanism is planar or spatial"
        from codegen.derive.kinematics_planar import kinematics
        kin = kin2 = kinematics(mech)
        origin = lambda link: kin2.poses[link].origin          # noqa: E731
    expr = lambda e: e.xreplace(kin.params)                    # noqa: E731
    links = {lk.name: lk for lk in mech.links}
    names: list[str] = []
    exprs: list[sp.Expr] = []

    def add(label: str, value: Iterable[sp.Expr]) -> int:
        names.append(label)
        exprs.extend(expr(x) for x in value)
        return len(names) - 1

    joint_of = {j.link: j for j in mech.joints}
    at = {lk: add(f"{lk}.joint", kin.point(PointRef(lk, "joint"))) for lk in links}
    segments, base = [], []
    for name, lk in links.items():
        if _carrier(lk):
            continue
        if joint_of[name].parent == "base":
            base.append(at[name])
        own = [p for p in lk.point_names if p not in ("joint", "com") and (p != "tip" or lk.length > 0.0)]
        ring = []
        for p in own:
            segments.append((at[name], add(f"{name}.{p}", kin.point(PointRef(name, p)))))
            ring.append(segments[-1][1])
        if len(ring) >= 3:          # a plate (the Delta's, Stewart's platform): its points joined round,
            local = np.array([lk.point(p)[:2] for p in own])        # in their order about the centre
            c = local - local.mean(axis=0)
            ring = [ring[i] for i in np.argsort(np.arctan2(c[:, 1], c[:, 0]), kind="stable")]
            segments += list(zip(ring, ring[1:] + ring[:1]))
        for child in (j.link for j in mech.joints if j.parent == name):
            segments.append((at[name], at[child]))
    if mech.outputs:
        out = mech.outputs[0]
        value = origin(out.link) if out.point is None else kin.point(PointRef(out.link, out.point))
        effector = add(f"effector:{out.name}", value)
    else:           # a mechanism closed by couplings alone has no loop point: its last link's tip
        ref = mech.loops[0].a if mech.loops else PointRef(mech.links[-1].name, "tip")
        effector = add(f"effector:{ref}", kin.point(ref))
    if mech.dimension == 3:
        world = _chain_function(list(kin3.q), [(d, expr(e)) for d, e in kin3.defs], exprs)
    else:
        world = lambdify(list(kin.q), exprs, "numpy", cse=True)
    return Skeleton(mech.dimension, tuple(names), tuple(segments), tuple(base), effector, world)


def _chain_function(args: list[sp.Symbol], defs: list[tuple[sp.Symbol, sp.Expr]],
                    exprs: list[sp.Expr]) -> Callable[..., Sequence[np.ndarray]]:
    """exprs (in args and the intermediate symbols of defs) as one numpy function of args: each definition
    one assignment, in order (kinematics3d's chain products, formed once per link, as the C forms them),
    rather than every expression expanded in q' (seconds for Stewart's). Every symbol is renamed to a
    plain Python name first: the derivation's internal names are not identifiers."""
    import sympy as sp

    names = {a: sp.Symbol(f"_x{i}") for i, a in enumerate(args)}
    names.update({d: sp.Symbol(f"_d{i}") for i, (d, _) in enumerate(defs)})
    steps = [(names[d], sp.sympify(e).xreplace(names)) for d, e in defs]
    body = [sp.sympify(e).xreplace(names) for e in exprs]
    return sp.lambdify([names[a] for a in args], body, "numpy", cse=lambda ex: (steps, ex))


@dataclass(frozen=True)
class Layout:
    """Where the drawing landed in each frame: data coordinates (m) to pixels (column, row from the top-left).

    For a planar mechanism the map is affine, recorded as the axes' pixel box (x0, y0, width, height: display
    pixels, origin bottom-left) and its data limits after drawing; for a spatial one, matplotlib's 3D
    projection of the fixed view. frames: the sample indices drawn, in order; size: (width, height) px.
    """

    frames: tuple[int, ...]
    size: tuple[int, int]
    box: tuple[float, float, float, float]
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    project: Callable[[np.ndarray], np.ndarray] | None = None

    def pixels(self, xyz: np.ndarray) -> np.ndarray:
        """(rows, dim) data points to (rows, 2) pixel coordinates (column, row), the image's top-left (0, 0)."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=float))
        if self.project is not None:
            disp = self.project(xyz)
        else:
            x0, y0, w, h = self.box
            disp = np.column_stack([x0 + (xyz[:, 0] - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * w,
                                    y0 + (xyz[:, 1] - self.ylim[0]) / (self.ylim[1] - self.ylim[0]) * h])
        return np.column_stack([disp[:, 0], self.size[1] - disp[:, 1]])


def default_every(t: np.ndarray, fps: float) -> int:
    """Samples per frame so the animation plays in real time: the log's median step into 1/fps."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return max(1, int(round(1.0 / (fps * dt)))) if dt > 0.0 else 1


def frame_rows(rows: int, every: int) -> list[int]:
    """Every `every`-th sample from the first, and the last sample whether or not it falls on the grid."""
    idx = list(range(0, rows, every))
    return idx + [rows - 1] if idx[-1] != rows - 1 else idx


def _label(mech: Mechanism, q: np.ndarray, t: float, status: int) -> str:
    """The corner text: the time, and each coordinate (deg, or mm for a travel)."""
    parts = []
    for name, x in zip(mech.independent, q):
        kind = mech.coordinate_kinds[mech.coordinates.index(name)]
        parts.append(f"{name} = {1e3 * x:7.2f} mm" if kind == "prismatic" else f"{name} = {math.degrees(x):7.2f}°")
    lines = [f"t = {t:.3f} s"] + ["   ".join(parts[i:i + 3]) for i in range(0, len(parts), 3)]
    if status:
        lines.append(f"σ failed (status {status}): not drawn")
    return "\n".join(lines)


def _limits(pts: np.ndarray, dim: int) -> list[tuple[float, float]]:
    """Axis limits over every drawn point of the run: the box with a 10% margin (and in 2D a band on top for
    the text), one span on every axis in 3D."""
    flat = pts.reshape(-1, dim)
    flat = flat[np.isfinite(flat).all(axis=1)]
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    span = max(float((hi - lo).max()), 1e-3)
    mid = (lo + hi) / 2
    half = (hi - lo) / 2 + 0.1 * span
    if dim == 3:
        half = np.full(3, half.max())
    else:                   # a band above the drawing for the corner text
        mid[1] += 0.08 * span
        half[1] += 0.08 * span
    return [(float(m - h), float(m + h)) for m, h in zip(mid, half)]


def render(mech: Mechanism, lib: Library, t: np.ndarray, q: np.ndarray, out: Path, every: int, fps: float = FPS,
           goal: tuple[float, ...] | None = None, progress: Callable[[str], None] | None = None,
           size_in: tuple[float, float] = SIZE_IN, dpi: int = DPI, title: str | None = None) -> Layout:
    """Draw `mech` at rows frame_rows(len(t), every) of (t, q) into `out` (a GIF by Pillow, an MP4 by ffmpeg,
    chosen by its suffix), written in place: callers pass a temporary path. The poses are q' = σ(q) from the
    compiled C (`lib.sigma`), drawn by `skeleton`; a row whose σ fails is a blank frame that says so."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import LineCollection

    sk = skeleton(mech)
    rows = frame_rows(len(t), every)
    qp, status = lib.sigma(np.ascontiguousarray(q[rows], dtype=float))
    pts = sk.at(qp)
    pts[status != 0] = np.nan
    _check_outputs(mech, lib, q[rows], pts[:, sk.effector])
    ghost = None
    if goal is not None:
        gqp, gst = lib.sigma(np.array([goal], dtype=float))
        if gst[0]:
            raise SpecError(f"goal {_vec(goal)}: σ fails there ({lib.status_text(int(gst[0]))}); no goal pose to draw")
        ghost = sk.at(gqp)[0]
    if not np.isfinite(pts).any():
        raise SpecError(f"σ fails at every drawn sample ({lib.status_text(int(status[0]))}); nothing to draw")
    lims = _limits(pts if ghost is None else np.concatenate([pts, ghost[None]]), sk.dim)
    seg = np.array(sk.segments, dtype=int).reshape(-1, 2)
    ends = sorted(set(seg.ravel().tolist()))
    ground = list(sk.base) + list(sk.base[:1]) * (len(sk.base) > 2)     # the base: its joints joined, closed

    fig = plt.figure(figsize=size_in, dpi=dpi)
    if sk.dim == 3:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        ax = fig.add_subplot(projection="3d")
        ax.set_xlim(*lims[0]), ax.set_ylim(*lims[1]), ax.set_zlim(*lims[2])
        ax.set_box_aspect((1, 1, 1))
        ax.set_zlabel("z (m)")
        collection = Line3DCollection
    else:
        ax = fig.add_subplot()
        fig.subplots_adjust(left=0.14, right=0.96, bottom=0.13, top=0.92)     # room for the labels, fixed
        ax.set_xlim(*lims[0]), ax.set_ylim(*lims[1])
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
        collection = LineCollection
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{mech.name}", fontsize=10)
    if ghost is not None:
        ax.add_collection(collection(ghost[seg], colors=GHOST, linewidths=2.5, alpha=0.35, label="goal"))
    links = collection(pts[0][seg], colors="tab:blue", linewidths=2.5)
    ax.add_collection(links)
    joints, = ax.plot(*pts[0][ends].T, "o", color="0.15", markersize=3.5, linestyle="none")
    bases, = ax.plot(*pts[0][ground].T, "s-", color="black", markersize=6, linewidth=0.8)
    eff, = ax.plot(*pts[0][[sk.effector]].T, "o", color=EFFECTOR, markersize=7, linestyle="none", zorder=10)
    place = ax.text2D if sk.dim == 3 else ax.text
    text = place(0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=8, family="monospace")

    def draw(k: int) -> None:
        p = pts[k]
        links.set_segments(p[seg])
        for line, sel in ((joints, ends), (bases, ground), (eff, [sk.effector])):
            if sk.dim == 3:
                line.set_data_3d(*p[sel].T)
            else:
                line.set_data(*p[sel].T)
        text.set_text(_label(mech, q[rows[k]], float(t[rows[k]]), int(status[k])))

    draw(0)
    fig.canvas.draw()      # the layout as every frame has it: fixed limits, so fixed transforms
    layout = _layout(fig, ax, rows, sk.dim)
    writer_name = FORMATS[out.suffix.lower()]
    # matplotlib's stubs say fps: int; its writers take any positive number of frames a second
    writer = (animation.PillowWriter(fps=fps) if writer_name == "pillow"  # type: ignore[arg-type]
              else animation.FFMpegWriter(fps=fps, extra_args=FFMPEG_ARGS))  # type: ignore[arg-type]
    say = progress or (lambda s: None)
    step = max(1, len(rows) // 10)
    try:
        with writer.saving(fig, str(out), dpi):
            for k in range(len(rows)):
                draw(k)
                writer.grab_frame()
                if (k + 1) % step == 0 or k + 1 == len(rows):
                    say(f"animate: {k + 1}/{len(rows)} frames")
    finally:
        plt.close(fig)
    return layout


def _check_outputs(mech: Mechanism, lib: Library, q: np.ndarray, drawn: np.ndarray) -> None:
    """Where the mechanism has `outputs`, the drawn end effector against the C's own (plot.output_paths):
    the same expressions evaluated twice, so any difference above rounding (OUTPUT_AGREE_M) is a defect,
    refused rather than drawn."""
    if not mech.outputs:
        return
    from codegen.figures.plot import output_paths
    c = output_paths(mech, lib, q)[mech.outputs[0].name]
    both = np.isfinite(c).all(axis=1) & np.isfinite(drawn).all(axis=1)
    err = float(np.max(np.abs(c[both] - drawn[both]), initial=0.0))
    if not err <= OUTPUT_AGREE_M:
        raise SpecError(f"{mech.name}: the drawn {mech.outputs[0].name} is {err:.3g} m from the generated "
                        f"C's outputs; not drawing a pose the model does not have (regenerate: ccgen generate)")


def _layout(fig: Figure, ax: Axes, rows: list[int], dim: int) -> Layout:
    size = (int(round(fig.get_figwidth() * fig.dpi)), int(round(fig.get_figheight() * fig.dpi)))
    bb = ax.get_window_extent()
    box = (float(bb.x0), float(bb.y0), float(bb.width), float(bb.height))
    project = None
    if dim == 3:
        from mpl_toolkits.mplot3d import proj3d
        ax3: Axes3D = ax
        M, trans = ax3.get_proj(), ax3.transData.frozen()

        def project(xyz: np.ndarray) -> np.ndarray:
            x, y, _ = proj3d.proj_transform(xyz[:, 0], xyz[:, 1], xyz[:, 2], M)
            return trans.transform(np.column_stack([x, y]))
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return Layout(tuple(rows), size, box, (float(x0), float(x1)), (float(y0), float(y1)), project)


def _vec(v: Iterable[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


class RenderOptions(TypedDict, total=False):
    """render()'s options after its first five arguments, as animation_bytes passes them on."""

    every: Required[int]
    fps: float
    goal: tuple[float, ...] | None
    progress: Callable[[str], None] | None
    size_in: tuple[float, float]
    dpi: int
    title: str | None


def animation_bytes(mech: Mechanism, lib: Library, t: np.ndarray, q: np.ndarray, suffix: str = ".gif",
                    **kw: Unpack[RenderOptions]) -> bytes:
    """render() into a temporary file; its bytes (what the report embeds, and what `ccgen animate` writes)."""
    with tempfile.TemporaryDirectory(prefix="ccgen-animate-") as tmp:
        path = Path(tmp) / f"animation{suffix}"
        render(mech, lib, t, q, path, **kw)
        return path.read_bytes()


def check_format(path: str) -> str:
    """The writer for an output's suffix; SpecError for another suffix, or for .mp4 without ffmpeg."""
    from matplotlib import animation

    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise SpecError(f"--output {shown(path)}: expected a .gif or .mp4 file name")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise SpecError(f"--output {shown(path)}: an MP4 needs ffmpeg, which is not installed "
                        f"(matplotlib found no `ffmpeg` program); write a .gif instead")
    return suffix


def read_trajectory(path: Path, mech: Mechanism,
                    warn: Callable[[str], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """t (s) and q (rad, m) of a `ccgen simulate` CSV; SpecError naming the file for a missing file, other
    coordinates than the mechanism's, no rows, or a t that is not finite and non-decreasing. `warn`, if given,
    is told of columns it does not know."""
    if not path.is_file():
        raise SpecError(f"{shown(path)}: no such trajectory file")
    head = csv_header(path)
    k = 0
    while f"q{k + 1}" in head:
        k += 1
    n = len(mech.independent)
    if k != n:
        raise SpecError(f"{shown(path)}: {k} coordinates (q1..q{k}), but {mech.name} has {n} "
                        f"({', '.join(mech.independent)}); is it a trajectory of {mech.name}?")
    cols = ["t"] + [f"q{i + 1}" for i in range(n)]
    known = [f"{c}{i + 1}" for c in ("qd", "u") for i in range(n)] + ["status"]
    data = read_columns(path, cols, known, warn)
    if data.shape[0] == 0:
        raise SpecError(f"{shown(path)}: no rows")
    t = data[:, 0]
    bad = np.nonzero(~np.isfinite(t) | np.r_[False, np.diff(t) < 0])[0]
    if len(bad):
        raise SpecError(f"{shown(path)}: t at data row {bad[0] + 1} is {number(t[bad[0]])}: expected finite, "
                        f"non-decreasing times")
    return t, data[:, 1:]
