"""plot.py - the paper's Figure 8: q1, q2, q̇1, q̇2, u1, u2 against time, for one or more runs."""
from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def figure8(runs: dict[str, dict[str, np.ndarray]], out: Path | BinaryIO, goal_deg: tuple[float, ...] | None = None,
            title: str = "", prismatic: tuple[int, ...] = (), styles: tuple[str, ...] = (),
            fmt: str | None = None) -> Path | BinaryIO:
    """The paper's layout: rows q, q̇, u; a column per joint. `runs` maps a label to columns t, q1.., qd1.., u1.. (SI).

    Angles are drawn in degrees; `prismatic` lists the 1-based joints drawn in m instead.
    `out` is a path or a binary file; `fmt` the image format (default: the path's extension, else png).
    """
    n = 0
    first = next(iter(runs.values()))
    while f"q{n + 1}" in first:
        n += 1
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
