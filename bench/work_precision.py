"""work_precision.py - error against cost of the 2 s paper run: our RK4 at several step_s, solve_ivp, MuJoCo.

Issue 14 §3 asks for a work–precision comparison instead of one ratio at unequal
accuracy. Every route runs experiments/paper_ideal.toml (PD + simple gravity, 1 kHz
zero-order hold, exact velocity, no friction: the loop all three can run alike):

- ours: the generated C's whole run (`codegen.runtime.simulate`, one C call per chunk)
  with the plant's RK4 at step_s in STEPS (s);
- solve_ivp: bench/ivp_rpdr.py (one adaptive call per control period on the numpy
  model) at the rtol in RTOLS (atol = rtol / 100), RK45;
- MuJoCo: bench/mujoco_rpdr.py with stiff `connect` equalities (its softness is its
  error floor) at SUBSTEPS timesteps per period, RK4.

Error: max over the 2,001 samples and both joints of |q − q_ref| (rad), with q_ref
the DOP853 run at rtol 1e-13 (atol 1e-15); the script checks that reference against
our RK4 at step 1e-5 s (two independent integrators of two independent models must
agree to well below the smallest error plotted). Cost: wall seconds per run, the
median of REPEATS. "How many times faster at an error e" compares the costs each
route needs to reach e, interpolated log-log along its curve (None if it never does).

    python bench/work_precision.py [--output out/bench_work_precision.png] [--json out/work_precision.json]

Not part of `make bench` yet (issue 14); measured figures are in its report.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(Path(__file__).resolve().parent), str(ROOT)]

EXPERIMENT = ROOT / "experiments" / "paper_ideal.toml"
STEPS = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5)
RTOLS = (1e-4, 1e-6, 1e-8, 1e-10)
SUBSTEPS = (1, 2, 5, 10, 20)
STIFF = ("0.0002 1", "0.9999 0.9999 0.001")      # solref, solimp: as bench/mujoco_spatial.py
REPEATS = 3
TARGETS = (1e-6, 1e-9)


def ours(step_s: float, repeats: int) -> tuple[np.ndarray, float]:
    import codegen as cg
    from codegen.pipeline import library_for
    from codegen.runtime.simulate import simulate
    exp = dataclasses.replace(cg.load_experiment(EXPERIMENT), step_s=step_s)
    lib = library_for(exp.mech)
    walls, q = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = simulate(exp, lib)
        walls.append(time.perf_counter() - t0)
        q = np.asarray(run.q)
    return q, float(np.median(walls))


def ivp(rtol: float, repeats: int, method: str = "RK45", atol: float | None = None) -> tuple[np.ndarray, float]:
    import ivp_rpdr
    walls, q = [], None
    for _ in range(repeats):
        r = ivp_rpdr.run(EXPERIMENT, rtol=rtol, atol=rtol / 100 if atol is None else atol, method=method)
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
    r = mujoco_rpdr.run(substeps=substeps, eq_solref=STIFF[0], eq_solimp=STIFF[1], repeats=repeats,
                        residual_every_substep=False)
    return r["q"], r["wall_s"]


def cost_at(errors: list[float], costs: list[float], target: float) -> float | None:
    """The cost at which a route reaches `target`, log-log between its two bracketing points (or None)."""
    pts = sorted(zip(costs, errors))
    best = None
    for (c0, e0), (c1, e1) in zip(pts, pts[1:]):
        if e0 > target >= e1 and e0 > 0 and e1 > 0:
            w = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            best = math.exp(math.log(c0) + w * (math.log(c1) - math.log(c0)))
            break
    if best is None:
        hits = [c for c, e in pts if e <= target]
        best = min(hits) if hits else None
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", default=str(ROOT / "out" / "bench_work_precision.png"))
    ap.add_argument("--json", default=str(ROOT / "out" / "work_precision.json"))
    ap.add_argument("--repeats", type=int, default=REPEATS)
    args = ap.parse_args(argv)
    q_ref, _ = ivp(1e-13, 1, method="DOP853", atol=1e-15)
    q_check, _ = ours(1e-5, 1)
    check = float(np.abs(q_check - q_ref).max())
    print(f"reference: DOP853 rtol 1e-13; against our RK4 at 1e-5 s: {check:.2e} rad")
    routes: dict[str, dict] = {}
    routes["ours (RK4, step_s)"] = {"param": list(STEPS), "error": [], "cost_s": []}
    for h in STEPS:
        q, w = ours(h, args.repeats)
        routes["ours (RK4, step_s)"]["error"].append(float(np.abs(q - q_ref).max()))
        routes["ours (RK4, step_s)"]["cost_s"].append(w)
    routes["solve_ivp (RK45, rtol)"] = {"param": list(RTOLS), "error": [], "cost_s": []}
    for r in RTOLS:
        q, w = ivp(r, max(1, args.repeats // 3))
        routes["solve_ivp (RK45, rtol)"]["error"].append(float(np.abs(q - q_ref).max()))
        routes["solve_ivp (RK45, rtol)"]["cost_s"].append(w)
    mj = {"param": list(SUBSTEPS), "error": [], "cost_s": []}
    for s in SUBSTEPS:
        got = mujoco_run(s, args.repeats)
        if got is None:
            mj = None
            break
        mj["error"].append(float(np.abs(got[0] - q_ref).max()))
        mj["cost_s"].append(got[1])
    if mj is not None:
        routes["MuJoCo (RK4, stiff connect, substeps)"] = mj
    print("| route | parameter | error (rad) | cost per run |\n|---|---:|---:|---:|")
    for name, r in routes.items():
        for p, e, c in zip(r["param"], r["error"], r["cost_s"]):
            print(f"| {name} | {p:g} | {e:.2e} | {c * 1e3:.2f} ms |")
    ratios = {}
    mine = routes["ours (RK4, step_s)"]
    for target in TARGETS:
        c_ours = cost_at(mine["error"], mine["cost_s"], target)
        for name, r in routes.items():
            if name.startswith("ours"):
                continue
            c = cost_at(r["error"], r["cost_s"], target)
            ratios[f"{name} @ {target:g} rad"] = None if (c is None or c_ours is None) else c / c_ours
    for k, v in ratios.items():
        print(f"ours faster than {k}: " + ("not reached" if v is None else f"{v:.0f}x"))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"reference_check_rad": check, "routes": routes, "ratios": ratios},
                                          indent=1, allow_nan=False) + "\n", encoding="utf-8")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 5))
    for name, r in routes.items():
        ax.loglog(r["cost_s"], r["error"], "o-", label=name)
    for target in TARGETS:
        ax.axhline(target, color="0.7", lw=0.8, ls="--")
    ax.set_xlabel("wall time per 2 s run (s)")
    ax.set_ylabel("max |q - q_ref| over the run (rad)")
    ax.set_title("Work-precision, RPDR paper run (paper_ideal.toml)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output} and {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
