"""plot.py - the paper's Figure 8: q, q̇, u against time for one or more runs, beside the path of the outputs."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.gridspec import SubplotSpec

    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.mechanism import Mechanism


def output_paths(mech: Mechanism, lib: Library, q: np.ndarray) -> dict[str, np.ndarray]:
    """The world positions (m) of the mechanism's `outputs` at rows of q: name -> (rows, 2 or 3), in the
    mechanism's dimension; NaN rows where σ failed (a gap in the drawn line, never a made-up point)."""
    if not mech.outputs or len(q) == 0:
        return {}
    poses, status = lib.outputs(np.ascontiguousarray(q, dtype=float))
    axes = ("x", "y", "z")[:mech.dimension]
    cols = list(lib.output_columns)
    paths = {}
    for o in mech.outputs:
        xyz = poses[:, [cols.index(f"{o.stem}_{a}") for a in axes]].astype(float)
        xyz[status != 0] = np.nan
        paths[o.name] = xyz
    return paths


def _path_panel(fig: Figure, cell: SubplotSpec, paths: dict[str, dict[str, np.ndarray]], dim: int,
                marks: dict[str, np.ndarray], styles: tuple[str, ...]) -> None:
    """One panel: each run's output paths (3D line for a spatial mechanism, x-y for a planar one)."""
    ax = fig.add_subplot(cell, projection="3d") if dim == 3 else fig.add_subplot(cell)
    for k, (run, outs) in enumerate(paths.items()):
        for name, xyz in outs.items():
            ax.plot(*xyz.T, styles[k] if k < len(styles) else "-", linewidth=1.4, label=f"{name}: {run}")
            ok = np.isfinite(xyz).all(axis=1)
            if ok.any():
                ax.plot(*xyz[ok][0], "ko", markersize=5)
                ax.plot(*xyz[ok][-1], "ks", markersize=5)
    for label, xyz in marks.items():
        ax.plot(*xyz, "r*", markersize=12, linestyle="none", label=label)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if dim == 3:
        ax.set_zlabel("z (m)")  # type: ignore[union-attr]     # a 3D axes (mpl_toolkits has no types)
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    ax.set_title("path of the outputs (o start, ■ end)", fontsize=10)


def figure8(runs: dict[str, dict[str, np.ndarray]], out: Path | BinaryIO, goal_deg: tuple[float, ...] | None = None,
            title: str = "", prismatic: tuple[int, ...] = (), styles: tuple[str, ...] = (),
            fmt: str | None = None, paths: dict[str, dict[str, np.ndarray]] | None = None, dim: int = 2,
            marks: dict[str, np.ndarray] | None = None) -> Path | BinaryIO:
    """The paper's layout: rows q, q̇, u; a column per joint. `runs` maps a label to columns t, q1.., qd1.., u1.. (SI).

    Angles are drawn in degrees; `prismatic` lists the 1-based joints drawn in m instead (`goal_deg` is in
    the drawn units: deg, or m for those). `out` is a path or a binary file; `fmt` the image format
    (default: the path's extension, else png). `paths` (run label -> output name -> (rows, dim) positions,
    output_paths) adds a last column with the outputs' path, a 3D line when dim is 3; `marks` names points
    drawn on it (the goal's pose). Without `paths` the figure is the paper's, unchanged.
    """
    n = 0
    first = next(iter(runs.values()))
    while f"q{n + 1}" in first:
        n += 1
    if paths:
        fig = plt.figure(figsize=(5 * n + 6, 8.5), constrained_layout=True)
        grid = fig.add_gridspec(3, n + 1, width_ratios=[1.0] * n + [max(1.5, 0.4 * n)])
        axes = np.empty((3, n), dtype=object)
        for row in range(3):
            for j in range(n):
                axes[row, j] = fig.add_subplot(grid[row, j], sharex=axes[0, 0] if row or j else None)
        _path_panel(fig, grid[:, n], paths, dim, marks or {}, styles)
    else:
        fig, axes = plt.subplots(3, n, figsize=(5 * n, 8.5), sharex=True, constrained_layout=True, squeeze=False)
    panels = []
    for row, (key, label, unit, unit_lin) in enumerate([("q", "q", "deg", "m"), ("qd", "q̇", "deg/s", "m/s"),
                                                      ("u", "u", "N·m", "N")]):
        for j in range(n):
            lin = (j + 1) in prismatic
            deg = key != "u" and not lin
            unit_j = unit if key == "u" and not lin else unit_lin if lin else unit
            panels.append((axes[row, j], f"{key}{j + 1}", f"{label}{j + 1} ({unit_j})", deg))
    for ax, col, label, degrees in panels:
        for k, (name, data) in enumerate(runs.items()):
            y = np.degrees(data[col]) if degrees else data[col]
            ax.plot(data["t"], y, styles[k] if k < len(styles) else "-", label=name, linewidth=1.2)
        if goal_deg is not None and col[0] == "q" and col[1] != "d":
            ax.axhline(goal_deg[int(col[1:]) - 1], color="0.5", linestyle=":", linewidth=1, label="goal")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "PD + gravity compensation (Figure 8 layout)")
    try:
        if isinstance(out, Path):
            out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110, format=fmt or (None if isinstance(out, Path) else "png"))
    finally:
        plt.close(fig)
    return out
