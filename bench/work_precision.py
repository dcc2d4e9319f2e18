"""work_precision.py - error against cost of the 2 s ideal paper run: our RK4 at several step_s, solve_ivp, MuJoCo.

Issue 14 §3: a work–precision comparison instead of one ratio at unequal accuracy.
Every route runs experiments/paper_ideal.toml (PD + simple gravity, 1 kHz zero-order
hold, exact velocity, no friction: the loop all three can run alike; `same_experiment`
checks that MuJoCo's script has the same numbers):

- ours: the generated C's whole run (`codegen.runtime.simulate`: one C call, Python
  set-up and log included) with the plant's RK4 at step_s in STEPS (s);
- solve_ivp: bench/ivp_rpdr.py (one adaptive call per control period on the numpy
  model) at the rtol in RTOLS (atol = rtol / 100), RK45;
- MuJoCo: bench/mujoco_rpdr.py with stiff `connect` equalities (their softness is its
  error floor) at SUBSTEPS timesteps per period, RK4.

Error: max over the 2,001 samples and both joints of |q − q_ref| (rad), with q_ref
the DOP853 run at rtol 1e-13 (atol 1e-15). Its convergence is checked two ways and
reported: against DOP853 with steps of at most 1e-4 s (the same integrator, ten times
more steps), and against our RK4 at 1e-5 s (an independent integrator of an
independent model); both must agree to far below the smallest target. Cost: wall
seconds per run, the median of `repeats`. The cost of a route at an error e is
interpolated log-log between the two settings that bracket e; when even its cheapest
setting is already below e, that setting's cost (it can go no cheaper: one step per
control period); when no setting reaches e, None ("not reached", never extrapolated).

    python bench/work_precision.py [--output out/bench_work_precision.png] [--json out/work_precision.json]

`make bench` runs `measure` and draws `plot` (bench/bench.py).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(Path(__file__).resolve().parent), str(ROOT)]

EXPERIMENT = ROOT / "experiments" / "paper_ideal.toml"
STEPS = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5)
RTOLS = (1e-4, 1e-6, 1e-8, 1e-10)
SUBSTEPS = (1, 2, 5, 10, 20, 50)
STIFF = ("0.0002 1", "0.9999 0.9999 0.001")      # solref, solimp: as bench/mujoco_spatial.py
REPEATS = 3
TARGETS = (1e-6, 1e-9)
REF_RTOL, REF_ATOL = 1e-13, 1e-15
MUJOCO_DURATION_S = 2.0                          # what mujoco_run asks for (same_experiment compares)
ROUTES = {"ours": "ours (RK4, step_s)", "solve_ivp": "solve_ivp (RK45, rtol)",
          "mujoco": "MuJoCo (RK4, stiff connect, substeps)"}


def ours(step_s: float, repeats: int) -> tuple[np.ndarray, float]:
    import codegen as cg
    from codegen.pipeline import library_for
    from codegen.runtime.simulate import simulate
    exp = dataclasses.replace(cg.load_experiment(EXPERIMENT), step_s=step_s)
    lib = library_for(exp.mech)
    simulate(exp, lib)                               # loaded and touched once, not timed
    walls, q = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = simulate(exp, lib)
        walls.append(time.perf_counter() - t0)
        q = np.asarray(run.q)
    return q, float(np.median(walls))


def ivp(rtol: float, repeats: int, method: str = "RK45", atol: float | None = None,
        max_step: float = math.inf) -> tuple[np.ndarray, float]:
    import ivp_rpdr
    walls, q = [], None
    for _ in range(repeats):
        r = ivp_rpdr.run(EXPERIMENT, rtol=rtol, atol=rtol / 100 if atol is None else atol, method=method,
                         max_step=max_step)
        if r["status"] != "ok":
            raise RuntimeError(f"solve_ivp at rtol {rtol}: {r['status']}")
        walls.append(r["wall_s"])
        q = r["q"]
    return q, float(np.median(walls))


def mujoco_run(substeps: int, repeats: int) -> tuple[np.ndarray, float] | None:
    try:
        import mujoco_rpdr
    except ImportError:                              # MuJoCo is the [bench] extra
        return None
    r = mujoco_rpdr.run(duration_s=MUJOCO_DURATION_S, substeps=substeps, eq_solref=STIFF[0], eq_solimp=STIFF[1],
                        repeats=repeats, residual_every_substep=False)
    return r["q"], r["wall_s"]


def same_experiment() -> list[str]:
    """Where bench/mujoco_rpdr.py's hard-coded experiment differs from EXPERIMENT (empty: none), so that
    every route runs the same loop: start, goal, gains, rate, duration, law, exact velocity, no friction."""
    import codegen as cg
    exp = cg.load_experiment(EXPERIMENT)
    out = []
    f = exp.friction
    if (any(f.viscous + f.coulomb + f.static) or exp.velocity != "exact" or exp.encoder_counts != 0
            or any(exp.coulomb_feedforward) or any(math.isfinite(t) for t in exp.torque_limit)):
        out.append("the experiment is not ideal (friction, velocity filter, encoder, feed-forward or torque limit)")
    try:
        import mujoco_rpdr as mj
    except ImportError:
        return out
    pairs = (("q0", exp.q0, np.radians(mj.Q0_DEG)), ("goal", exp.goal, np.radians(mj.QD_DEG)),
             ("kp", exp.kp, mj.KP), ("kv", exp.kv, mj.KV), ("rate_hz", exp.rate_hz, mj.RATE_HZ),
             ("qdot0", exp.qdot0, (0.0, 0.0)), ("duration_s", exp.duration_s, MUJOCO_DURATION_S))
    out += [f"MuJoCo's {k}" for k, a, b in pairs if not np.allclose(a, b, rtol=1e-15, atol=0.0)]
    if exp.law != "pd_simple_gravity":
        out.append(f"the law is {exp.law}; MuJoCo's script runs pd_simple_gravity")
    return out


def cost_at(errors: list[float], costs: list[float], target: float) -> tuple[float | None, str]:
    """The cost at which a route reaches `target` and how it was found: "interpolated" log-log between the
    two settings (in cost order) whose errors bracket it, "cheapest" when the cheapest setting is already at
    or below it, or (None, "not reached")."""
    pts = sorted(zip(costs, errors))
    if pts and 0 < pts[0][1] <= target:
        return pts[0][0], "cheapest"
    for (c0, e0), (c1, e1) in zip(pts, pts[1:]):
        if e0 > target >= e1 > 0:
            w = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(c0) + w * (math.log(c1) - math.log(c0))), "interpolated"
    hits = [c for c, e in pts if e <= target]
    return (min(hits), "cheapest") if hits else (None, "not reached")


def measure(repeats: int = REPEATS, steps: tuple = STEPS, rtols: tuple = RTOLS, substeps: tuple = SUBSTEPS,
            say: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """The three curves, the reference's convergence checks and the ratios at TARGETS (strict-JSON-able)."""
    unfair = same_experiment()
    if unfair:
        raise RuntimeError("work-precision: the routes would not run the same experiment: " + "; ".join(unfair))
    say("work-precision: the reference (DOP853, rtol 1e-13) and its checks")
    q_ref, ref_s = ivp(REF_RTOL, 1, method="DOP853", atol=REF_ATOL)
    q_fine, _ = ivp(REF_RTOL, 1, method="DOP853", atol=REF_ATOL, max_step=1e-4)
    q_rk4, _ = ours(1e-5, 1)
    reference = {"route": "solve_ivp DOP853", "rtol": REF_RTOL, "atol": REF_ATOL, "wall_s": ref_s,
                 "vs_dop853_max_step_1e-4_rad": float(np.abs(q_fine - q_ref).max()),
                 "vs_ours_rk4_step_1e-5_rad": float(np.abs(q_rk4 - q_ref).max())}
    routes: dict[str, dict[str, Any]] = {}

    def curve(key: str, params: tuple, run: Callable[[Any], tuple[np.ndarray, float] | None]) -> None:
        r: dict[str, Any] = {"label": ROUTES[key], "param": list(params), "error_rad": [], "cost_s": []}
        for p in params:
            say(f"work-precision: {ROUTES[key]} at {p:g}")
            got = run(p)
            if got is None:
                return
            r["error_rad"].append(float(np.abs(got[0] - q_ref).max()))
            r["cost_s"].append(got[1])
        routes[key] = r
    curve("ours", steps, lambda h: ours(h, repeats))
    curve("solve_ivp", rtols, lambda t: ivp(t, max(1, repeats // 3)))
    curve("mujoco", substeps, lambda s: mujoco_run(s, repeats))
    at: dict[str, dict[str, Any]] = {}
    for target in TARGETS:
        row = {}
        for key, r in routes.items():
            c, how = cost_at(r["error_rad"], r["cost_s"], target)
            row[key] = {"cost_s": c, "how": how}
        mine = row["ours"]["cost_s"]
        for key in routes:
            if key != "ours":
                c = row[key]["cost_s"]
                row[key]["over_ours"] = None if c is None or mine is None else c / mine
        at[f"{target:g}"] = row
    return {"experiment": str(EXPERIMENT.relative_to(ROOT)), "repeats": repeats, "reference": reference,
            "routes": routes, "at": at, "mujoco_missing": "mujoco" not in routes}


def ratios(wp: dict[str, Any]) -> dict[str, float | None]:
    """{"wp_<peer>_over_ours_<target>": cost ratio} for bench.json's ratios (None: not reached)."""
    return {f"wp_{key}_over_ours_{t}": v.get("over_ours") for t, row in wp["at"].items()
            for key, v in row.items() if key != "ours"}


def table(wp: dict[str, Any]) -> list[str]:
    """The curves' points, the reference's checks and the cost ratios at the targets, as markdown."""
    ref = wp["reference"]
    lines = ["| route | setting | error (rad) | cost per run |", "|---|---:|---:|---:|"]
    for r in wp["routes"].values():
        for p, e, c in zip(r["param"], r["error_rad"], r["cost_s"]):
            lines.append(f"| {r['label']} | {p:g} | {e:.2e} | {c * 1e3:.3g} ms |")
    lines += ["", f"reference: DOP853 rtol {ref['rtol']:g} (atol {ref['atol']:g}); against DOP853 with steps "
              f"≤ 1e-4 s {ref['vs_dop853_max_step_1e-4_rad']:.1e} rad, against our RK4 at 1e-5 s "
              f"{ref['vs_ours_rk4_step_1e-5_rad']:.1e} rad"
              + ("; MuJoCo not installed: its curve is missing" if wp["mujoco_missing"] else ""), "",
              "| error | ours: cost | peer | peer: cost | ours faster by |", "|---:|---:|---|---:|---:|"]
    for t, row in wp["at"].items():
        o = row["ours"]
        for key, v in row.items():
            if key == "ours":
                continue
            ours_c = "not reached" if o["cost_s"] is None else f"{o['cost_s'] * 1e3:.3g} ms ({o['how']})"
            peer_c = "not reached" if v["cost_s"] is None else f"{v['cost_s'] * 1e3:.3g} ms ({v['how']})"
            ratio = "-" if v["over_ours"] is None else f"{v['over_ours']:.0f}×"
            lines.append(f"| {t} rad | {ours_c} | {ROUTES[key]} | {peer_c} | {ratio} |")
    return lines


def plot(wp: dict[str, Any], path: Path) -> Path:
    """The three curves, error against cost, log-log, with the targets dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 5))
    for r in wp["routes"].values():
        ax.loglog(r["cost_s"], r["error_rad"], "o-", label=r["label"])
        stack = 0
        for k, (p, e, c) in enumerate(zip(r["param"], r["error_rad"], r["cost_s"])):
            near = k > 0 and abs(math.log(e / r["error_rad"][k - 1])) < 0.3 and abs(math.log(c / r["cost_s"][k - 1])) < 0.3
            stack = stack + 1 if near else 0        # settings on one spot (solve_ivp's): labels stacked, not overprinted
            ax.annotate(f"{p:g}", (c, e), textcoords="offset points", xytext=(4, 4 + 9 * stack), fontsize=7)
    for target in TARGETS:
        ax.axhline(target, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("wall time per 2 s run (s)")
    ax.set_ylabel("max |q - q_ref| over the run (rad)")
    ax.set_title("Work-precision, RPDR ideal paper run (paper_ideal.toml)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from codegen.files.destinations import json_text, write_file
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", default=str(ROOT / "out" / "bench_work_precision.png"))
    ap.add_argument("--json", default=str(ROOT / "out" / "work_precision.json"))
    ap.add_argument("--repeats", type=int, default=REPEATS)
    args = ap.parse_args(argv)
    if args.repeats < 1:
        print("work_precision.py: --repeats must be at least 1", file=sys.stderr)
        return 2
    wp = measure(args.repeats, say=lambda m: print(m, file=sys.stderr, flush=True))
    print("\n".join(table(wp)))
    plot(wp, Path(args.output))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    write_file(Path(args.json), json_text(wp, default=float), "--json")     # strict JSON
    print(f"wrote {args.output} and {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
