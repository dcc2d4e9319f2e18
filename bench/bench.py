"""bench.py - `make bench`: the generated code timed side by side with the alternatives; a table and out/bench.json.

The measurements are in bench_measure.py, the table and plots in bench_report.py;
this runs them in order and writes the results.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
OUT = ROOT / "out"
sys.path[:0] = [str(ROOT), str(BENCH)]

from bench_measure import (IDEAL, MECHANISMS, PAPER, SPATIAL, c_bench, c_heap_allocations,  # noqa: E402
                           casadi_vm, generation, machine, mechanism_points, median_time, numpy_per_point,
                           per_step_loop, rpdr_points, rss_of_long_run, run_scaling, say, spatial,
                           sympy_lambdify, traced_extra_bytes, whole_run)
from bench_report import plots, table  # noqa: E402
from codegen import pipeline  # noqa: E402
from codegen.files.destinations import json_text, write_file  # noqa: E402
from codegen.spec import experiment, mechanism  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split(" - ", 1)[1])
    ap.add_argument("--points", type=int, default=10_000, help="model evaluation points (default 10^4)")
    ap.add_argument("--repeats", type=int, default=21, help="repeats of each fast timing (median)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and no 60 s RSS run (a smoke test)")
    ap.add_argument("--trajectory", type=int, default=2000,
                    help="points of the spatial mechanisms' closed trajectory (default 2000)")
    ap.add_argument("--peer-points", type=int, default=200, help="of those, where the peers run (default 200)")
    ap.add_argument("--spatial-only", action="store_true", help="only the rows of `delta` and `stewart`")
    ap.add_argument("--output", default=str(OUT / "bench.json"))
    args = ap.parse_args()
    if not 1 <= args.peer_points <= args.trajectory <= 100_000 or args.points < 1:
        print("bench.py: need 1 <= --peer-points <= --trajectory <= 100000 and --points >= 1", file=sys.stderr)
        return 2
    reps = 3 if args.quick else args.repeats
    slow = 1 if args.quick else 3
    OUT.mkdir(exist_ok=True)
    names = SPATIAL if args.spatial_only else MECHANISMS
    r: dict[str, Any] = {"machine": machine(), "points": args.points, "repeats": reps, "c": {}, "spatial": {},
                         "ratios": {}}
    libs = {name: pipeline.library_for(mechanism.load(name)) for name in names}
    with tempfile.TemporaryDirectory(prefix="ccgen-bench-") as tmp:
        for name in names:
            say(f"C timings: {name}")
            # the spatial models cost µs (Newton σ): fewer points keep the run to minutes
            n = min(args.points, 2000) if name in SPATIAL else args.points
            q, qd = mechanism_points(name, libs[name], n)
            r["c"][name] = c_bench(name, q, qd, reps, Path(tmp))
            if name in SPATIAL:
                say(f"spatial: {name}, cold and warm along a trajectory, and the peers")
                r["spatial"][name] = spatial(name, r["c"][name]["exe"], Path(tmp), args.trajectory, reps,
                                             args.trajectory // args.peer_points, 1 if args.quick else 20)
        if args.spatial_only:
            for v in r["c"].values():
                v.pop("exe"), v.pop("points_file")
            say("generation from scratch (fresh processes)")
            r["generation"] = generation(1, names)
            r["ratios"] = spatial_ratios(r)
            return finish(r, args)
        q, qd = rpdr_points(args.points)
        say("C heap allocations of a whole run (valgrind)")
        r["c_heap_allocs"] = c_heap_allocations(r["c"]["rpdr"]["exe"], r["c"]["rpdr"]["points_file"])
        for v in r["c"].values():
            v.pop("exe"), v.pop("points_file")
    c = r["c"]["rpdr"]
    say("model: CasADi VM")
    m = {"generated_s": c["model_ns"] * 1e-9, "hand_s": c["hand_ns"] * 1e-9, "casadi_s": casadi_vm(q, qd, slow * 3)}
    say("model: SymPy lambdify")
    m["lambdify_s"] = sympy_lambdify(q, qd, slow * 3)
    say("model: numpy per point")
    m["numpy_s"] = numpy_per_point(q, qd, slow)
    r["model"] = m

    lib, exp = libs["rpdr"], experiment.load(PAPER)
    say("closed loop: whole-run call")
    call = whole_run(lib, exp)
    call()
    run = {"whole_s": median_time(call, reps), "samples": exp.n_samples}
    say("closed loop: per-step Python loop")
    run["per_step_s"] = median_time(lambda: per_step_loop(lib, exp), slow)
    qlog = per_step_loop(lib, exp)
    run["per_step_vs_whole_max_rad"] = float(np.max(np.abs(qlog - call()[0][:, 1:3])))
    say("closed loop: solve_ivp (a few seconds)")
    import ivp_rpdr
    ivp = ivp_rpdr.run(PAPER)
    run["ivp_s"] = float(ivp["wall_s"])
    run["ivp_vs_whole_max_rad"] = float(np.max(np.abs(ivp["q"] - call()[0][:, 1:3])))
    ideal = experiment.load(IDEAL)
    ideal_call = whole_run(lib, ideal)
    ideal_call()
    run["ideal_whole_s"] = median_time(ideal_call, reps)
    log = ideal_call()[0]
    q_run = np.ascontiguousarray(log[:, 1:3])
    _, residual, st = lib.sigma_from(q_run, lib.sigma(q_run)[0])
    run["ideal_residual_max_m"] = float(residual[st == 0].max())
    try:
        import mujoco  # noqa: F401 - only whether it is there
        import mujoco_rpdr
    except ImportError as e:
        run["mujoco_note"] = f"not installed ({e.name}; `make bench` tries `pip install mujoco`)"
        say(f"MuJoCo not installed: {e}")
    else:
        say("closed loop: MuJoCo (timed without residual logging, then with it)")
        for label, solref, solimp in (("default", None, None), ("stiff", "0.001 1", "0.9999 0.9999 0.001")):
            timed = mujoco_rpdr.run(eq_solref=solref, eq_solimp=solimp, repeats=slow, residual_every_substep=False)
            logged = mujoco_rpdr.run(eq_solref=solref, eq_solimp=solimp, repeats=1, residual_every_substep=True)
            run[f"mujoco_{label}"] = {"wall_s": timed["wall_s"], "residual_max_m": logged["residual_max_m"],
                                      "vs_ours_max_rad": float(np.max(np.abs(logged["q"] - log[:, 1:3]))),
                                      "solref": timed["eq_solref"], "solimp": timed["eq_solimp"],
                                      "version": timed["mujoco_version"]}
        run["mujoco_s"] = run["mujoco_default"]["wall_s"]
        # the ratio from interleaved pairs (one MuJoCo run, then ours), as the machine's speed drifts
        pairs = []
        for _ in range(max(3, slow)):
            mj = mujoco_rpdr.run(repeats=1, residual_every_substep=False)["wall_s"]
            pairs.append(mj / median_time(ideal_call, 5))
        run["mujoco_over_whole_paired"] = statistics.median(pairs)
    r["run"] = run
    # issue 14 §3: ours, solve_ivp and MuJoCo at equal accuracy (replaces the solve_ivp ratio at unequal accuracy)
    import work_precision
    quick_wp = {"steps": (1e-3, 1e-4), "rtols": (1e-4,), "substeps": (1, 10)} if args.quick else {}
    r["work_precision"] = work_precision.measure(max(1, reps // 3), say=say, **quick_wp)
    from dataclasses import replace
    r["memory"] = {"tracemalloc": traced_extra_bytes(call),
                   "tracemalloc_8s": traced_extra_bytes(whole_run(lib, replace(exp, duration_s=8.0)))}
    if not args.quick:
        say("memory: a 60 s run in a fresh process")
        r["memory"]["rss_60s"] = rss_of_long_run(60.0)
    say("scaling: run time against duration")
    r["scaling"] = {"run": run_scaling(lib, exp, (0.5, 1.0, 2.0, 4.0, 8.0), max(3, reps // 3))}
    say("generation from scratch (fresh processes)")
    r["generation"] = generation(slow, names)
    r["ratios"] = {**spatial_ratios(r),
        "model_generated_over_hand": c["model_over_hand"],    # median of the per-repeat ratios
        "model_numpy_over_generated": m["numpy_s"] / m["generated_s"],
        "model_casadi_over_generated": m["casadi_s"] / m["generated_s"],
        **work_precision.ratios(r["work_precision"]),
        "run_mujoco_over_whole": run.get("mujoco_over_whole_paired"),
        "run_residual_ours_m": run["ideal_residual_max_m"],
        "run_whole_ms": run["whole_s"] * 1e3,
        "generate_rpdr_s": r["generation"]["per_mechanism"]["rpdr"]["wall_s"],
        "run_tracemalloc_extra_bytes": r["memory"]["tracemalloc"]["extra_bytes"],
        "run_tracemalloc_growth_bytes": abs(r["memory"]["tracemalloc_8s"]["extra_bytes"]
                                            - r["memory"]["tracemalloc"]["extra_bytes"]),
        "rss_60s_extra_mb": r["memory"].get("rss_60s", {}).get("extra_mb"),
        "c_heap_allocs": r["c_heap_allocs"],
    }
    return finish(r, args)


def spatial_ratios(r: dict[str, Any]) -> dict[str, Any]:
    """The spatial targets' measured values (bench_report.TARGETS), µs and s."""
    sp, gen = r["spatial"], r["generation"]["per_mechanism"]
    out: dict[str, Any] = {}
    for name, v in sp.items():
        out[f"{name}_model_cold_us"] = v["model_cold_ns"] * 1e-3
        out[f"{name}_model_warm_us"] = v["forward_warm_ns"] * 1e-3
        cd = [p for p in v["peers"] if "constraintDynamics" in p["route"]]
        out[f"{name}_pin_cd_vs_ours"] = cd[0]["vs_ours_worst"] if cd else None
        out[f"{name}_generate_s"] = gen[name]["wall_s"] if name in gen else None
    return out


def finish(r: dict[str, Any], args: argparse.Namespace) -> int:
    """Plots, out/bench.json and the table."""
    output = Path(args.output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    shown = lambda p: str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)  # noqa: E731
    r["plots"] = [shown(p) for p in plots(r, output.parent)]
    write_file(output, json_text(r, default=float), "--output")     # strict JSON: a non-finite number is null
    print(f"machine: {r['machine']['cpu']}, {r['machine']['cores']} cores; {r['machine']['cc']}; "
          f"Python {r['machine']['python']}\n")
    print(table(r))
    print(f"\nwrote {shown(output)} and {', '.join(r['plots'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
