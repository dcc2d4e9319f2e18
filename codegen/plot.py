"""plot.py - the paper's Figure 8: q1, q2, q̇1, q̇2, u1, u2 against time, for one or more runs."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def figure8(runs: dict[str, dict[str, np.ndarray]], out: Path, goal_deg: tuple[float, ...] | None = None,
            title: str = "") -> Path:
    """Six panels in the paper's layout; `runs` maps a label to columns t, q1, q2, qd1, qd2, u1, u2 (SI)."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 8.5), sharex=True, constrained_layout=True)
    panels = [("q1", "q₁ (deg)", True), ("q2", "q₂ (deg)", True), ("qd1", "q̇₁ (deg/s)", True),
              ("qd2", "q̇₂ (deg/s)", True), ("u1", "u₁ (N·m)", False), ("u2", "u₂ (N·m)", False)]
    for ax, (col, label, degrees) in zip(axes.flat, panels):
        for name, data in runs.items():
            y = np.degrees(data[col]) if degrees else data[col]
            ax.plot(data["t"], y, label=name, linewidth=1.2)
        if goal_deg is not None and col in ("q1", "q2"):
            ax.axhline(goal_deg[int(col[1]) - 1], color="0.5", linestyle=":", linewidth=1, label="goal")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "PD + gravity compensation (Figure 8 layout)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
