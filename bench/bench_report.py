"""bench_report.py - what `make bench` prints and draws: the markdown table against the targets, and the plots."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bench_measure import MECHANISMS

# The issue's targets: (key in the results, comparison, bound, what it says).
TARGETS = (
    ("model_generated_over_hand", "<=", 1.3, "model: generated / hand-written time (median of paired passes)"),
    ("model_numpy_over_generated", ">=", 300.0, "model: numpy per point / generated"),
    ("model_casadi_over_generated", ">=", 10.0, "model: CasADi VM (map) / generated"),
    ("run_ivp_over_whole", ">=", 1000.0, "closed loop: solve_ivp / whole-run call"),
    ("run_mujoco_over_whole", ">=", 20.0, "closed loop (ideal): MuJoCo / whole-run call (median of paired runs)"),
    ("run_residual_ours_m", "<=", 1e-12, "closed loop (ideal): our loop-closure residual, m"),
    ("run_whole_ms", "<=", 20.0, "closed loop: whole-run call, ms"),
    ("generate_rpdr_s", "<=", 10.0, "`ccgen generate` of the RPDR from scratch, s"),
    ("run_tracemalloc_extra_bytes", "<=", 8192.0, "whole-run call: peak traced bytes beyond its outputs (2 s)"),
    ("run_tracemalloc_growth_bytes", "<=", 512.0, "the same, 8 s run less 2 s run (outputs only scale)"),
    ("rss_60s_extra_mb", "<=", 50.0, "60 s run: peak RSS beyond the log, MB"),
    ("c_heap_allocs", "<=", 0.0, "C whole run: heap allocations (valgrind)"),
    # issue 13 §5: the spatial built-ins. "warm": σ warm-started from the previous point's q' (Newton),
    # measured through <m>_forward_dynamics_from, which also solves D q̈ = u − C q̇ − g (an upper bound).
    ("delta_model_cold_us", "<=", 1.0, "delta: σ, D, C q̇, g per point (`delta_model`, cold), µs"),
    ("stewart_model_warm_us", "<=", 5.0, "stewart: σ warm-started + D, C q̇, g (+ the q̈ solve), µs"),
    ("stewart_model_cold_us", "<=", 50.0, "stewart: σ, D, C q̇, g per point (`stewart_model`, cold), µs"),
    ("delta_pin_cd_vs_ours", "<=", 1e-9, "delta: q̈, pin constraintDynamics against ours, worst relative"),
    ("stewart_pin_cd_vs_ours", "<=", 1e-9, "stewart: q̈, pin constraintDynamics against ours, worst relative"),
    ("delta_generate_s", "<=", 30.0, "`ccgen generate` of the Delta from scratch, s"),
    ("stewart_generate_s", "<=", 120.0, "`ccgen generate` of Stewart from scratch, s"),
)


def _fmt_time(s: float | None) -> str:
    if s is None:
        return "not run"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6), ("ns", 1e-9)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s / 1e-9:.3g} ns"


def table(r: dict[str, Any]) -> str:
    """The markdown tables: the planar rows (when measured), the spatial rows, and the targets."""
    lines = planar_table(r) if "model" in r else []
    if r.get("spatial"):
        lines += spatial_table(r)
    lines += ["", "| target | measured | bound | met |", "|---|---:|---:|---|"]
    for key, op, bound, what in TARGETS:
        if key not in r["ratios"]:
            continue                                   # not part of this run (--spatial-only)
        val = r["ratios"][key]
        if val is None:
            lines.append(f"| {what} | not run | {op} {bound:g} | - |")
            continue
        ok = val <= bound if op == "<=" else val >= bound
        lines.append(f"| {what} | {val:.3g} | {op} {bound:g} | {'yes' if ok else 'NO'} |")
    return "\n".join(lines)


def planar_table(r: dict[str, Any]) -> list[str]:
    m, c, run = r["model"], r["c"]["rpdr"], r["run"]
    gen = r["generation"]
    ref = m["generated_s"]
    rows = [
        ("model per point: (a) generated C, C loop", m["generated_s"], "1×"),
        ("model per point: (b) hand-written C, C loop", m["hand_s"], f"{m['hand_s'] / ref:.2f}×"),
        ("model per point: (c) CasADi VM, map over 10⁴", m["casadi_s"], f"{m['casadi_s'] / ref:.0f}×"),
        ("model per point: (d) SymPy lambdify, numpy over 10⁴", m["lambdify_s"], f"{m['lambdify_s'] / ref:.0f}×"),
        ("model per point: (e) numpy, one call per point", m["numpy_s"], f"{m['numpy_s'] / ref:.0f}×"),
        ("controller step, simple gravity (C)", c["step_simple_ns"] * 1e-9, ""),
        ("controller step, full gravity (C)", c["step_full_ns"] * 1e-9, ""),
        ("plant step: one period, 10 RK4 substeps (C)", c["plant_step_ns"] * 1e-9, ""),
        ("plant step, run-time inertial parameters (C)", c["plant_step_params_ns"] * 1e-9,
         f"{c['plant_step_params_ns'] / c['plant_step_ns']:.2f}× the folded plant"),
        ("2 s paper run: (a) binding whole-run call", run["whole_s"], "1×"),
        ("2 s paper run: (b) binding, Python loop per step", run["per_step_s"], f"{run['per_step_s'] / run['whole_s']:.0f}×"),
        ("2 s paper run: (c) solve_ivp on the numpy model", run["ivp_s"], f"{run['ivp_s'] / run['whole_s']:.0f}×"),
        ("2 s ideal run: binding whole-run call", run["ideal_whole_s"], "1×"),
        ("2 s ideal run: (d) MuJoCo, connect constraint, RK4, default softness", run.get("mujoco_s"),
         f"{run['mujoco_s'] / run['ideal_whole_s']:.0f}×" if run.get("mujoco_s") else run.get("mujoco_note", "")),
        ("`ccgen generate`, RPDR, from scratch", gen["per_mechanism"]["rpdr"]["wall_s"], ""),
        ("`ccgen generate`, all built-ins", gen.get("all_s"), ""),
    ]
    lines = ["| measurement | median | relative |", "|---|---:|---:|"]
    lines += [f"| {a} | {_fmt_time(b)} | {c_} |" for a, b, c_ in rows]
    lines += ["", f"loop closure along the ideal run: ours {run['ideal_residual_max_m']:.2g} m"]
    for label in ("default", "stiff"):
        mj = run.get(f"mujoco_{label}")
        if mj:
            lines[-1] += (f"; MuJoCo {label} (solref {mj['solref']}, solimp {mj['solimp']}) "
                          f"{mj['residual_max_m']:.2g} m in {_fmt_time(mj['wall_s'])}, q off ours by "
                          f"{mj['vs_ours_max_rad']:.2g} rad")
    return lines


# Our C rows of the spatial table: (key of `bench traj`'s JSON, route, what is timed).
OURS = (("sigma_cold_ns", "σ, cold (`<m>_sigma`)", "closed form, or continuation from the reference"),
        ("sigma_warm_ns", "σ, warm (`<m>_sigma_from`)", "closed form (guess unused), or Newton from the previous q'"),
        ("model_cold_ns", "σ, D, C q̇, g, cold (`<m>_model`)", "the issue's model evaluation"),
        ("forward_cold_ns", "q̈, cold (`<m>_forward_dynamics`)", "σ + D, C q̇, g + the solve"),
        ("forward_warm_ns", "q̈, warm (`<m>_forward_dynamics_from`)", "the same, σ from the previous q'"))


def spatial_table(r: dict[str, Any]) -> list[str]:
    """Per spatial mechanism: our C (cold and warm along the trajectory) beside every peer route's q̈ at
    the same points, each route's time and its agreement with our q̈; then generation and compile times."""
    lines = ["", "| mechanism | route | timed | per point | q̈ vs ours, worst | median |",
             "|---|---|---|---:|---:|---:|"]
    for name, v in r["spatial"].items():
        for key, route, what in OURS:
            ref = "ours" if key == "forward_warm_ns" else ""
            if key.startswith("sigma_"):      # say which: the generated C's σ path
                closed = r["c"].get(name, {}).get("closed_form")
                what = what.split(", or ")[0] if closed else what.split(", or ")[-1] if closed is not None else what
            lines.append(f"| {name} | generated C, C loop: {route} | {what} | {_fmt_time(v[key] * 1e-9)} | "
                         f"{ref or '-'} | {ref or '-'} |")
        for p in v["peers"]:
            lines.append(f"| {name} | {p['route']} | {p['timed']} | {_fmt_time(p['per_s'])} | "
                         f"{p['vs_ours_worst']:.1e} | {p['vs_ours_median']:.1e} |")
    lines.append("")
    for name, v in r["spatial"].items():
        lines.append(f"{name}: {v['points']} trajectory points, peers at {v['peers'][0]['points']} of them; "
                     f"warm against cold: q' within {v['warm_vs_cold_qp_max']:.1e}, q̈ within "
                     f"{v['warm_vs_cold_qdd_rel_max']:.1e} relative, {v['refused']} refused"
                     + "".join(f"; {m}" for m in v["missing"]))
    lines += ["", "| mechanism | `ccgen generate` from scratch | where the time goes | C compile, -O2 |",
              "|---|---:|---|---|"]
    gen = r["generation"]["per_mechanism"]
    for name in r["spatial"]:
        g, c = gen.get(name, {}), r["c"][name]
        stages = ", ".join(f"{k} {t:.2f} s" for k, t in g.get("stages_s", {}).items())
        comp = ", ".join(f"{f} {t:.1f} s ({c['generated_bytes'].get(f, 0) / 1e3:.0f} kB)"
                         for f, t in c["compile_s"].items())
        inc = {f: b for f, b in c["generated_bytes"].items() if f.endswith(".inc")}
        comp += "".join(f"; {f} {b / 1e6:.2f} MB" for f, b in inc.items())
        lines.append(f"| {name} | {_fmt_time(g.get('wall_s'))} | {stages} | {comp} |")
    return lines


def plots(r: dict[str, Any], out: Path) -> list[Path]:
    """The three scaling curves into `out`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    sc = r.get("scaling")
    names = [n for n in MECHANISMS if n in r["c"]]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    xs = [r["generation"]["per_mechanism"][n]["coordinates"] for n in names]
    ax.plot(xs, [r["c"][n]["model_ns"] / 1e3 for n in names], "o-")
    for x, n in zip(xs, names):
        label = n if r["c"][n].get("closed_form", True) else f"{n}\n(Newton σ, cold start)"
        ax.annotate(label, (x, r["c"][n]["model_ns"] / 1e3), textcoords="offset points", xytext=(-4, 6),
                    ha="right" if x == max(xs) else "left")
    ax.set(xlabel="coordinates n' of the free system", ylabel="model evaluation per point, µs",
           title="Generated model cost against size", yscale="log")
    ax.grid(True, alpha=0.3)
    paths.append(out / "bench_model_scaling.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)

    if sc is None:                  # --spatial-only: no run-scaling measurement
        return paths
    fig, ax = plt.subplots(figsize=(5.5, 4))
    d, w = np.array(sc["run"]["duration_s"]), np.array(sc["run"]["wall_s"]) * 1e3
    ax.plot(d, w, "o", label="measured")
    ax.plot(d, (sc["run"]["slope_s_per_s"] * d + sc["run"]["intercept_s"]) * 1e3, "-",
            label=f"linear fit, R² = {sc['run']['r2']:.5f}")
    ax.set(xlabel="simulated duration, s", ylabel="whole-run call, ms", title="Closed-loop run cost against duration")
    ax.grid(True, alpha=0.3), ax.legend()
    paths.append(out / "bench_run_scaling.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 4))
    gm = r["generation"]["per_mechanism"]
    xs = [gm[n]["coordinates"] for n in names]
    ax.plot(xs, [gm[n]["wall_s"] for n in names], "o-")
    for x, n in zip(xs, names):
        ax.annotate(n, (x, gm[n]["wall_s"]), textcoords="offset points", xytext=(-4, 6),
                    ha="right" if x == max(xs) else "left")
    ax.set(xlabel="coordinates n' of the free system", ylabel="`ccgen generate` wall time, s",
           title="Generation time against size")
    ax.grid(True, alpha=0.3)
    paths.append(out / "bench_generation_scaling.png")
    fig.tight_layout(), fig.savefig(paths[-1], dpi=120), plt.close(fig)
    return paths
