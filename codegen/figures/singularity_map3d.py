"""singularity_map3d.py - the 3D singularity map's figure: the singular sets over the three motor angles."""
from __future__ import annotations

import io

import numpy as np

from codegen.files.destinations import JsonObject

STYLE = {"type2": ("tab:red", "type 2 = no-assembly boundary (fold)", 0.5),
         "type1": ("tab:blue", "type 1 (forearm normal to its elbow's motion)", 0.25),
         "gimbal_lock": ("black", "gimbal lock (forearm along the universal's axis)", 1.5)}


MAX_JUMP_DEG = 4.0      # a quad whose corners' third angles differ by more joins two sheets: not drawn


def fold_triangles(pts: np.ndarray, lo: np.ndarray, step: float) -> np.ndarray:
    """Triangles (M, 3) over `pts`, the fold's crossings along the third axis (degrees): on each grid line
    (θ1, θ2) its crossings sorted by θ3 are the sheets' heights; a grid cell whose four lines have the same
    count joins their k-th crossings (two triangles), unless the quad spans more than MAX_JUMP_DEG."""
    if pts.shape[0] < 3:
        return np.zeros((0, 3), dtype=int)
    i = np.rint((pts[:, 0] - lo[0]) / step).astype(int)
    j = np.rint((pts[:, 1] - lo[1]) / step).astype(int)
    order = np.lexsort((pts[:, 2], j, i))
    i, j = i[order], j[order]
    n1, n2 = i.max() + 2, j.max() + 2
    key = i * n2 + j
    uniq, start, count = np.unique(key, return_index=True, return_counts=True)
    first = np.full(n1 * n2, -1)
    num = np.zeros(n1 * n2, dtype=int)
    first[uniq], num[uniq] = start, count
    first, num = first.reshape(n1, n2), num.reshape(n1, n2)
    c00, c10, c01, c11 = num[:-1, :-1], num[1:, :-1], num[:-1, 1:], num[1:, 1:]
    same = (c00 > 0) & (c00 == c10) & (c00 == c01) & (c00 == c11)
    z = pts[order, 2]
    tris = []
    for k in range(int(num.max())):
        cells = np.argwhere(same & (c00 > k))
        a, b = cells[:, 0], cells[:, 1]
        q = np.stack([first[a, b], first[a + 1, b], first[a + 1, b + 1], first[a, b + 1]], axis=1) + k
        zq = z[q]
        q = q[zq.max(axis=1) - zq.min(axis=1) <= MAX_JUMP_DEG]
        tris += [q[:, [0, 1, 2]], q[:, [0, 2, 3]]]
    return order[np.concatenate(tris)] if tris else np.zeros((0, 3), dtype=int)


def figure_bytes(result: JsonObject, data: dict[str, np.ndarray], fmt: str = "png", max_points: int = 5000) -> bytes:
    """A 3D scatter of each kind's points (degrees; an even subsample of at most `max_points` per kind), one colour
    per kind, the counts in the legend. `data` holds each kind's points (N, 3) and "region_deg" (3, 2)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(6.0, 5.0), dpi=90)
    ax = fig.add_subplot(projection="3d")
    lines = data.get("fold_lines", np.zeros((0, 3)))
    tris = fold_triangles(lines, data["region_deg"][:, 0], float(data.get("grid_step_deg", 1.0)))
    if tris.shape[0]:          # the fold as a surface where it is a graph over (θ1, θ2); its points below too
        ax.plot_trisurf(lines[:, 0], lines[:, 1], lines[:, 2], triangles=tris, color="tab:red", alpha=0.35,
                        linewidth=0, antialiased=False, shade=True)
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
