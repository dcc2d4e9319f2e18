"""sweep_throughput.py - `ccgen sweep` runs per second (issue 14 §3): 2 workers against 1, and 1 against a bare C loop.

The sweep: experiments/paper.toml (2 s, the paper's loop with friction) over a
10 x 10 grid of kp, kv with 20 friction draws each, 2,000 runs. Four routes, each
timed as wall seconds for all the runs (the median of --repeats, interleaved, so a
change in the machine's load hits every route alike):

- bare: a Python loop of whole-run C calls (the binding's `simulate`), the
  configurations built beforehand, outside the timing; nothing else;
- workers 1: `run_sweep(workers=1)`, in this process: per run its experiment,
  configuration, the C call and the metrics, plus the chunk files and the output;
- workers 2, cold: `run_sweep(workers=2)`, its LocalCluster started (and closed)
  inside the timing: what `ccgen sweep --workers 2` costs end to end;
- workers 2, warm: the same sweep on a 2-worker LocalCluster started just before,
  in each repeat (`scheduler=` its address): cluster start-up excluded, the
  workers' first library load included.

Ratios: 2 workers (warm and cold) over 1 worker (targets: >= 1.7), 1 worker over
bare (target: >= 0.9). The machine's load average is recorded before and after:
the cores are shared, and a second busy process makes 1.7 unreachable. So the CPU
seconds of each route are recorded too (this process's, plus the workers' for the
warm cluster: `time.process_time` in each), which the load does not change: CPU
per run of bare over workers 1 is the engine's overhead on one core, and workers 1
over workers 2 what the cluster costs on top (1 = nothing).

    python bench/sweep_throughput.py [--runs 2000] [--repeats 3] [--json out/sweep_throughput.json]
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT)]

from codegen.sweep.engine import run_sweep  # noqa: E402
from codegen.files.destinations import json_text, write_file  # noqa: E402
from codegen.pipeline import library_for  # noqa: E402
from codegen.runtime import simulate as sim  # noqa: E402
from codegen.spec import sweep as sweep_mod  # noqa: E402

PAPER = ROOT / "experiments" / "paper.toml"
TARGETS = {"workers2_over_workers1": 1.7, "workers1_over_bare": 0.9}


def sweep_text(runs: int) -> str:
    """A paper sweep of `runs` runs: a g x g grid of kp, kv and runs / g^2 friction draws (g = 10 for 2,000)."""
    g = 10 if runs >= 100 else 2
    samples = max(1, math.ceil(runs / (g * g)))
    kp = [round(5.0 + 2.5 * i, 3) for i in range(g)]
    kv = [round(0.3 + 0.1 * i, 3) for i in range(g)]
    return (f'experiment = "{PAPER.as_posix()}"\n[grid]\n"controller.kp" = {kp}\n"controller.kv" = {kv}\n'
            f'[random]\nsamples = {samples}\nseed = 14\n"plant.friction.coulomb" = [0.0, 0.1]\n')


def bare(sweep: sweep_mod.Sweep, lib: Any) -> tuple[float, float]:
    """(wall s, CPU s) of the whole-run C calls alone, one per run, configurations built beforehand."""
    calls = []
    for pt in sweep_mod.points(sweep):
        exp, plant = sweep_mod.run_inputs(sweep, pt)
        calls.append((*sim.configs(exp, lib, plant), exp.q0, exp.qdot0, exp.n_samples))
    return timed(lambda: [lib.simulate(c, p, q0, qd0, n) for c, p, q0, qd0, n in calls])


def timed(fn, client: Any = None) -> tuple[float, float]:
    """(wall s, CPU s) of fn(): the CPU of this process, plus that of the client's workers if given."""
    def cpu() -> float:
        workers = sum(client.run(time.process_time).values()) if client is not None else 0.0
        return time.process_time() + workers
    c0, t0 = cpu(), time.perf_counter()
    fn()
    t1 = time.perf_counter()
    return t1 - t0, cpu() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split(" - ", 1)[1].split("\n")[0])
    ap.add_argument("--runs", type=int, default=2000, help="runs in the sweep (default 2000)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats of each route (median)")
    ap.add_argument("--json", default=str(ROOT / "out" / "sweep_throughput.json"))
    args = ap.parse_args()
    if args.runs < 4 or args.repeats < 1:
        print("sweep_throughput.py: need --runs >= 4 and --repeats >= 1", file=sys.stderr)
        return 2
    from distributed import Client, LocalCluster
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="ccgen-sweep-bench-") as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(sweep_text(args.runs), encoding="utf-8")
        sweep = sweep_mod.load(path)
        lib = library_for(sweep.experiment.mech)
        n = sweep.n_runs
        routes = ("bare", "workers1", "workers2_cold", "workers2_warm")
        times: dict[str, list[float]] = {k: [] for k in routes}
        cpu: dict[str, list[float]] = {k: [] for k in routes if k != "workers2_cold"}
        for k in range(args.repeats):
            print(f"sweep_throughput: repeat {k + 1} of {args.repeats} ({n} runs per route)", file=sys.stderr)
            out = Path(tmp) / f"r{k}"
            measured = {
                "bare": bare(sweep, lib),
                "workers1": timed(lambda: run_sweep(path, f"{out}-1.parquet", workers=1, quiet=True)),
                "workers2_cold": timed(lambda: run_sweep(path, f"{out}-2c.parquet", workers=2, quiet=True))}
            # started here, not for the whole script: its threads in this process would count in the other routes
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                              silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
                measured["workers2_warm"] = timed(lambda: run_sweep(path, f"{out}-2w.parquet",
                                                                    scheduler=cluster.scheduler_address,
                                                                    quiet=True), client)
            for route, (wall, cpu_s) in measured.items():
                times[route].append(wall)
                if route in cpu:
                    cpu[route].append(cpu_s)
            same = {(Path(f"{out}{s}.parquet")).read_bytes() for s in ("-1", "-2c", "-2w")}
            if len(same) != 1:
                print("sweep_throughput: the routes' results differ", file=sys.stderr)
                return 1
    med = {k: statistics.median(v) for k, v in times.items()}
    rate = {k: n / v for k, v in med.items()}
    cpu_med = {k: statistics.median(v) for k, v in cpu.items()}
    r = {"runs": n, "repeats": args.repeats, "cores": len(os.sched_getaffinity(0)),
         "loadavg_before": load_before, "loadavg_after": os.getloadavg(), "seconds": times, "median_s": med,
         "runs_per_s": rate, "targets": TARGETS, "cpu_s": cpu, "cpu_ms_per_run": {k: v / n * 1e3 for k, v in
                                                                                 cpu_med.items()},
         "ratios": {"workers2_over_workers1": rate["workers2_warm"] / rate["workers1"],
                    "workers2_cold_over_workers1": rate["workers2_cold"] / rate["workers1"],
                    "workers1_over_bare": rate["workers1"] / rate["bare"],
                    # load-independent: the CPU a run costs on each route (bare / route: 1 = no overhead)
                    "cpu_bare_over_workers1": cpu_med["bare"] / cpu_med["workers1"],
                    "cpu_workers1_over_workers2": cpu_med["workers1"] / cpu_med["workers2_warm"]}}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    write_file(args.json, json_text(r), "--json")
    print(table(r))
    return 0


def table(r: dict[str, Any]) -> str:
    """The markdown table `make bench` prints."""
    rate, ratio, la, lb = r["runs_per_s"], r["ratios"], r["loadavg_after"], r["loadavg_before"]
    rows = [("bare loop of whole-run C calls", rate["bare"], "", ""),
            ("ccgen sweep --workers 1 (in process)", rate["workers1"], f"{ratio['workers1_over_bare']:.2f} x bare",
             "≥ 0.9 x bare"),
            ("--workers 2, cluster started beforehand", rate["workers2_warm"],
             f"{ratio['workers2_over_workers1']:.2f} x workers 1", "≥ 1.7 x workers 1"),
            ("--workers 2, cluster start-up included", rate["workers2_cold"],
             f"{ratio['workers2_cold_over_workers1']:.2f} x workers 1", "≥ 1.7 x workers 1")]
    out = [f"sweep throughput: {r['runs']} RPDR paper runs (2 s each), median of {r['repeats']}; "
           f"{r['cores']} cores, load average {lb[0]:.2f} before, {la[0]:.2f} after",
           "", "| route | runs/s | ratio | target |", "|---|---:|---:|---|"]
    out += [f"| {a} | {b:.1f} | {c} | {d} |" for a, b, c, d in rows]
    c = r["cpu_ms_per_run"]
    out += ["", f"CPU per run (independent of the load): bare {c['bare']:.2f} ms, workers 1 {c['workers1']:.2f} ms "
            f"(bare / workers 1 = {ratio['cpu_bare_over_workers1']:.2f}), workers 2 {c['workers2_warm']:.2f} ms "
            f"(client and workers; workers 1 / workers 2 = {ratio['cpu_workers1_over_workers2']:.2f})"]
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
