"""paper.py - `ccgen figures`: the paper's Figures 6, 7 and 8 and the experiment's numbers beside the paper's."""
from __future__ import annotations

import io
import math
from pathlib import Path
from typing import IO, Any

import numpy as np

from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown
from codegen.files.destinations import JsonObject, check_output, check_output_dir, json_text, write_file
from codegen.files import resources
from codegen.pipeline import library_for
from codegen.runtime.simulate import Run, simulate

PAPER_SETTLING_S = 0.4          # "the robot achieved the desired goal within approximately 0.4 seconds"
DEFAULT_EXPERIMENT = resources.experiments() / "paper.toml"
DEFAULT_IDEAL = resources.experiments() / "paper_ideal.toml"


def settling_time(run: Run, goal: np.ndarray, tol_rad: float) -> float | None:
    """The first time after which every joint stays within tol of the goal to the end of the run, s."""
    err = np.max(np.abs(run.q - goal), axis=1)
    outside = np.nonzero(err > tol_rad)[0]
    if not len(outside):
        return 0.0
    if outside[-1] + 1 >= len(run.t):
        return None    # not settled by the end
    return float(run.t[outside[-1] + 1])


def metrics(run: Run, exp: experiment_mod.Experiment) -> JsonObject:
    """Settling to 1° and 2°, overshoot per joint (deg, beyond the goal in the direction of travel), peak torque."""
    goal, start = np.array(exp.goal), np.array(exp.q0)
    direction = np.sign(goal - start)
    beyond = (run.q - goal) * direction
    return {
        "settling_time_1deg_s": settling_time(run, goal, math.radians(1.0)),
        "settling_time_2deg_s": settling_time(run, goal, math.radians(2.0)),
        "overshoot_deg": [float(max(0.0, np.degrees(beyond[:, i].max()))) for i in range(goal.size)],
        "peak_torque_Nm": [float(np.max(np.abs(run.u[:, i]))) for i in range(goal.size)],
        "final_error_deg": [float(np.degrees(abs(run.q[-1, i] - goal[i]))) for i in range(goal.size)],
        "max_deg": [float(np.degrees(run.q[:, i].max())) for i in range(goal.size)],
        "min_deg": [float(np.degrees(run.q[:, i].min())) for i in range(goal.size)],
        "run_status": int(run.run_status),
        "samples": int(len(run.t)),
    }


def run_columns(run: Run) -> dict[str, np.ndarray]:
    """A run as Figure 8's columns: t (s), q1..qn (rad), qd1..qdn (rad/s), u1..un (N m)."""
    cols = {"t": run.t}
    for i in range(run.q.shape[1]):
        cols[f"q{i + 1}"], cols[f"qd{i + 1}"], cols[f"u{i + 1}"] = run.q[:, i], run.qdot[:, i], run.u[:, i]
    return cols


def figure7(runs: dict[str, Run], exp: experiment_mod.Experiment, out: IO[bytes] | Path) -> None:
    """The point-to-point path in joint space, inside the box D, as PNG to `out` (a path or a binary file)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(6, 5.5), constrained_layout=True)
    ax.add_patch(Rectangle((-30, 120), 60, 60, fill=False, edgecolor="tab:green", linewidth=1.5,
                           label="region D"))
    for (label, run), style in zip(runs.items(), ("-", "--", ":")):
        ax.plot(np.degrees(run.q[:, 0]), np.degrees(run.q[:, 1]), style, linewidth=1.4, label=label)
    q0, qd = np.degrees(exp.q0), np.degrees(exp.goal)
    ax.plot([q0[0], qd[0]], [q0[1], qd[1]], color="0.4", linewidth=0.8, label="point-to-point segment")
    ax.plot(*q0, "ko", label=f"start ({q0[0]:.0f}°, {q0[1]:.0f}°)")
    ax.plot(*qd, "k*", markersize=12, label=f"goal ({qd[0]:.0f}°, {qd[1]:.0f}°)")
    ax.set_xlabel("q1 (deg)")
    ax.set_ylabel("q2 (deg)")
    allq = np.degrees(np.concatenate([r.q for r in runs.values()]))
    ax.set_xlim(min(-40.0, allq[:, 0].min() - 3), max(40.0, allq[:, 0].max() + 3))
    ax.set_ylim(min(110.0, allq[:, 1].min() - 3), max(190.0, allq[:, 1].max() + 3))
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Figure 7: point-to-point path in joint space")
    try:
        fig.savefig(out, dpi=110, format="png")
    finally:
        plt.close(fig)


def _png(draw) -> bytes:
    """The bytes `draw(file)` writes into an in-memory file."""
    buf = io.BytesIO()
    draw(buf)
    return buf.getvalue()


FILES = ("figure6.png", "figure7.png", "figure8.png", "summary.json")     # what `figures` writes in its folder


def figures(exp_path: Path, ideal_path: Path, out_dir: Path, progress=None) -> JsonObject:
    """Write figure6.png, figure7.png, figure8.png and summary.json into out_dir; return the summary."""
    from codegen.figures.plot import figure8
    from codegen.certification import singularities

    check_output_dir(out_dir, "--output-dir")
    exp, ideal = experiment_mod.load(exp_path), experiment_mod.load(ideal_path)
    check_output([("--output-dir", out_dir / name) for name in FILES], [*exp.inputs, *ideal.inputs])
    if exp.mech.name != ideal.mech.name:
        raise SpecError(f"{shown(ideal.source)}: a different mechanism ({ideal.mech.name}) from {shown(exp.source)}")
    lib = library_for(exp.mech)
    runs = {f"{exp.source} (realistic loop, 'experiment')": simulate(exp, lib),
            f"{ideal.source} (ideal loop, simulation)": simulate(ideal, lib)}
    say = progress or (lambda s: None)

    result, grid = singularities.analyse(exp.mech)
    write_file(out_dir / "figure6.png", _png(lambda f: singularities.figure6(result, grid, f)), "--output-dir")
    say(f"wrote {shown(out_dir / 'figure6.png')}")
    write_file(out_dir / "figure7.png", _png(lambda f: figure7(runs, exp, f)), "--output-dir")
    say(f"wrote {shown(out_dir / 'figure7.png')}")
    goal_deg = tuple(math.degrees(g) for g in exp.goal)
    write_file(out_dir / "figure8.png", _png(lambda f: figure8(
        {k: run_columns(r) for k, r in runs.items()}, f, goal_deg,
        "Figure 8: realistic loop (solid) against the ideal simulation (dashed)", styles=("-", "--"))),
        "--output-dir")
    say(f"wrote {shown(out_dir / 'figure8.png')}")

    summary = {
        "paper": {"settling_time_s": PAPER_SETTLING_S,
                  "quote": "the robot achieved the desired goal within approximately 0.4 seconds"},
        "runs": {exp.source: metrics(runs[list(runs)[0]], exp), ideal.source: metrics(runs[list(runs)[1]], ideal)},
        "type2_points_deg": result["type2_points"],
        "goal_deg": list(goal_deg),
        "start_deg": [math.degrees(x) for x in exp.q0],
    }
    write_file(out_dir / "summary.json", json_text(summary), "--output-dir")
    return summary


def table(summary: JsonObject) -> str:
    """The numbers as a plain-text table, with the paper's figure beside ours."""
    def f(x, fmt="{:.3f}"):
        return "not settled" if x is None else fmt.format(x)
    lines = [f"{'':34s}{'paper':>10s}" + "".join(f"{name:>22s}" for name in summary["runs"])]
    rows = [("settling to within 2 deg (s)", "settling_time_2deg_s"), ("settling to within 1 deg (s)",
                                                                        "settling_time_1deg_s")]
    for label, key in rows:
        lines.append(f"{label:34s}{'~0.4':>10s}" + "".join(f"{f(m[key]):>22s}" for m in summary["runs"].values()))
    n = len(summary["goal_deg"])
    for i in range(n):
        lines.append(f"{f'overshoot q{i + 1} (deg)':34s}{'-':>10s}"
                     + "".join(f"{m['overshoot_deg'][i]:>22.2f}" for m in summary["runs"].values()))
    for i in range(n):
        lines.append(f"{f'peak torque u{i + 1} (N m)':34s}{'-':>10s}"
                     + "".join(f"{m['peak_torque_Nm'][i]:>22.3f}" for m in summary["runs"].values()))
    for i in range(n):
        lines.append(f"{f'range of q{i + 1} (deg)':34s}{'-':>10s}" + "".join(
            f"{m['min_deg'][i]:>12.2f} to {m['max_deg'][i]:<6.2f}" for m in summary["runs"].values()))
    for i in range(n):
        lines.append(f"{f'final error q{i + 1} (deg)':34s}{'-':>10s}"
                     + "".join(f"{m['final_error_deg'][i]:>22.4f}" for m in summary["runs"].values()))
    return "\n".join(lines)
