"""singularity_map3d.py - the 3D singularity map's figure: the singular sets over the three motor angles."""
from __future__ import annotations

import io

import numpy as np

from codegen.files.destinations import JsonObject

STYLE = {"type2": ("tab:red", "type 2 = no-assembly boundary (fold)", 0.5),
         "type1": ("tab:blue", "type 1 (forearm normal to its elbow's motion)", 0.25),
         "gimbal_lock": ("black", "gimbal lock (forearm along the universal's axis)", 1.5)}


def figure_bytes(result: JsonObject, data: dict[str, np.ndarray], fmt: str = "png", max_points: int = 5000) -> bytes:
    """A 3D scatter of each kind's points (degrees; an even subsample of at most `max_points` per kind), one colour
    per kind, the counts in the legend. `data` holds each kind's points (N, 3) and "region_deg" (3, 2)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(6.0, 5.0), dpi=90)
    ax = fig.add_subplot(projection="3d")
    for kind, (colour, label, size) in STYLE.items():
        pts = data[kind]
        if pts.shape[0] == 0:
            continue
        sel = pts[:: max(1, pts.shape[0] // max_points)]
        ax.scatter(sel[:, 0], sel[:, 1], sel[:, 2], s=size, c=colour, alpha=0.6, linewidths=0, depthshade=False,
                   label=f"{label}: {pts.shape[0]:,} points")
    names = result["coordinates"]
    reg = data["region_deg"]
    for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        setter(*reg[k])
    ax.set_xlabel(f"{names[0]} (deg)")
    ax.set_ylabel(f"{names[1]} (deg)")
    ax.set_zlabel(f"{names[2]} (deg)")
    ax.set_title(f"{result['mechanism']}: singular sets over the motor angles", fontsize=10)
    legend = ax.legend(loc="upper left", fontsize=7, markerscale=5)
    for h in legend.legend_handles:
        if h is not None:
            h.set_alpha(1.0)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt)
    plt.close(fig)
    return buf.getvalue()
