"""bench.py - `make bench`: the generated code timed side by side with the alternatives; a table and out/bench.json."""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
OUT = ROOT / "out"
sys.path[:0] = [str(ROOT), str(BENCH)]

from codegen.spec import experiment

from codegen.spec import mechanism

from codegen import pipeline  # noqa: E402
from codegen.runtime import simulate as runtime  # noqa: E402
from codegen.runtime.compile import STRICT  # noqa: E402
from codegen.files.outputs import json_text, write_file  # noqa: E402

MECHANISMS = ("fourbar", "slidercrank", "rpdr", "rrr3")
PAPER = ROOT / "experiments" / "paper.toml"
IDEAL = ROOT / "experiments" / "paper_ideal.toml"     # what MuJoCo runs: exact velocity, no friction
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
)


def say(msg: str) -> None:
    print(f"bench: {msg}", file=sys.stderr, flush=True)


def median_time(fn: Callable[[], Any], repeats: int) -> float:
    """Median wall time of fn() over `repeats` calls, s."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# ---- points ---------------------------------------------------------------

def rpdr_points(n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, q̇) in the paper's box D: q1 in [-30, 30] deg, q2 in [120, 180] deg, |q̇| <= 5 rad/s."""
    rng = np.random.default_rng(seed)
    q = np.radians(np.column_stack([rng.uniform(-30, 30, n), rng.uniform(120, 180, n)]))
    return q, rng.uniform(-5, 5, (n, 2))


def mechanism_points(name: str, lib: Any, n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, q̇) where the model of `name` evaluates (status 0): box D for the RPDR, else near
    the reference configuration (Newton) or over a full turn (closed form)."""
    if name == "rpdr":
        return rpdr_points(n, seed)
    mech = mechanism.load(name)
    rng = np.random.default_rng(seed)
    idx = [mech.coordinates.index(c) for c in mech.independent]
    ref = mech.assembly.reference
    keep_q, keep_qd = [], []
    for _ in range(50):
        m = 4 * n
        if ref is not None:
            q = np.array([ref[i] for i in idx]) + rng.uniform(-0.2, 0.2, (m, len(idx)))
        else:
            q = rng.uniform(-np.pi, np.pi, (m, len(idx)))
        qd = rng.uniform(-5, 5, (m, len(idx)))
        ok = lib.model(q, qd)["status"] == 0
        keep_q.append(q[ok]), keep_qd.append(qd[ok])
        if sum(len(x) for x in keep_q) >= n:
            break
    q, qd = np.concatenate(keep_q)[:n], np.concatenate(keep_qd)[:n]
    if len(q) < n:
        raise RuntimeError(f"{name}: found only {len(q)} valid points")
    return q, qd


# ---- C timings ------------------------------------------------------------

def c_bench(name: str, q: np.ndarray, qd: np.ndarray, repeats: int, tmp: Path) -> dict[str, Any]:
    """Build bench/bench.c against generated/<name> (and the hand-written RPDR) at -O2; run it."""
    gen = ROOT / "generated" / name
    exe = tmp / f"bench_{name}"
    extra = [f"-I{BENCH}", "-DHAND", str(BENCH / "rpdr_hand.c")] if name == "rpdr" else []
    subprocess.run(["cc", "-O2", *STRICT, f"-I{gen}", f"-DMECH={name}", f"-DMECHU={name.upper()}", "-o", str(exe),
                    str(BENCH / "bench.c"), *extra, *sorted(str(p) for p in gen.glob("*.c")), "-lm"], check=True)
    pts = tmp / f"points_{name}.bin"
    np.ascontiguousarray(np.column_stack([q, qd]), dtype=np.float64).tofile(pts)
    out = subprocess.run([str(exe), str(pts), str(len(q)), str(repeats)], check=True, capture_output=True, text=True)
    res = json.loads(out.stdout)
    res["exe"], res["points_file"] = exe, pts
    from codegen.derive.sigma import closed_form_possible
    res["closed_form"] = closed_form_possible(mechanism.load(name))
    return res


def c_heap_allocations(exe: Path, points: Path) -> int | None:
    """Heap allocations of a whole closed-loop C run (valgrind), or None without valgrind."""
    if not shutil.which("valgrind"):
        return None
    run = subprocess.run(["valgrind", str(exe), "run", str(points)], capture_output=True, text=True)
    m = re.search(r"total heap usage: ([\d,]+) allocs", run.stderr)
    if run.returncode != 0 or not m:
        raise RuntimeError(f"valgrind run failed: {run.stderr[-500:]}")
    return int(m.group(1).replace(",", ""))


# ---- the Python-side model routes -------------------------------------------

def casadi_vm(q: np.ndarray, qd: np.ndarray, repeats: int) -> float:
    """(c): σ + model as one CasADi Function in the virtual machine, batched with map; s per point."""
    import casadi as ca
    from codegen.emit.kernels import derivation, kernels
    mech = mechanism.load("rpdr")
    reg = kernels(derivation(mech))          # the very kernels the C is generated from
    fn = reg["sigma_model"].function
    n_full = fn.size1_out(2)
    x, v = ca.SX.sym("q", 2), ca.SX.sym("qdot", 2)
    cq = ca.vertcat(ca.cos(x[0]), ca.sin(x[0]), ca.cos(x[1]), ca.sin(x[1]))
    _, _, qp, rc, _, _, D, Cqd, g = fn(x, cq, v)
    angles = [mech.coordinates.index(c) for c in mech.passive]
    qp = ca.vertcat(*[ca.atan2(rc[2 * i + 1], rc[2 * i]) if i in angles else qp[i] for i in range(n_full)])
    f = ca.Function("rpdr_model_vm", [x, v], [qp, D, Cqd, g]).map(len(q))
    Q, QD = q.T.copy(), qd.T.copy()
    f(Q, QD)
    return median_time(lambda: f(Q, QD), repeats) / len(q)


def sympy_lambdify(q: np.ndarray, qd: np.ndarray, repeats: int) -> float:
    """(d): the SymPy derivation lambdified for numpy, evaluated over all points at once; s per point."""
    from codegen.derive.symbols import lambdify   # positional argument names: the derivation's are not identifiers
    from codegen.emit.kernels import derivation
    der = derivation(mechanism.load("rpdr"))      # the one the C is generated from (link angles)
    kin, red, sig = der.kin, der.red, der.sig
    params = kin.params
    args = list(sig.q) + [red.qdot[i] for i in range(2)]
    steps = []
    for sym, expr in sig.defs:
        steps.append((sym, lambdify(args, expr.xreplace(params), "numpy")))
        args.append(sym)
    for i in red.passive:
        steps.append((kin.q[i], lambdify(args, sig.qp[i].xreplace(params), "numpy")))
        args.append(kin.q[i])
    for sym, expr in red.defs:
        steps.append((sym, lambdify(args, expr.xreplace(params), "numpy")))
        args.append(sym)
    outs = lambdify(args, [e.xreplace(params) for e in (*red.D, *red.Cqd, *red.g)], "numpy")

    def run() -> list:
        vals = [q[:, 0], q[:, 1], qd[:, 0], qd[:, 1]]
        for _, f in steps:
            vals.append(f(*vals))
        return outs(*vals)
    run()
    return median_time(run, repeats) / len(q)


def numpy_per_point(q: np.ndarray, qd: np.ndarray, repeats: int) -> float:
    """(e): the sheet's formulas in plain numpy (bench/numpy_rpdr.py), one call per point; s per point."""
    import numpy_rpdr

    def run() -> None:
        for k in range(len(q)):
            numpy_rpdr.model(q[k], qd[k])
    return median_time(run, repeats) / len(q)


# ---- closed-loop runs -------------------------------------------------------

def whole_run(lib: Any, exp: Any) -> Callable[[], tuple]:
    c, p = runtime.configs(exp, lib)
    return lambda: lib.simulate(c, p, exp.q0, exp.qdot0, exp.n_samples)


def per_step_loop(lib: Any, exp: Any) -> np.ndarray:
    """(b): the same run as the whole-run call, sample by sample from Python; returns the q log."""
    c, p = runtime.configs(exp, lib)
    ctl, plant = lib.controller(c), lib.plant(p, exp.q0, exp.qdot0)
    n = exp.n_samples
    qlog = np.empty((n, len(exp.q0)))
    for k in range(n):
        q, qdot = plant.q, plant.qdot
        qlog[k] = q
        u, _ = ctl.step(q, qdot)
        plant.step(u)
    return qlog


def rss_of_long_run(seconds: float) -> dict[str, float]:
    """Peak RSS of a `seconds`-long paper run in a fresh process, beyond its RSS before the run, MB
    (the peak is reset just before the run through /proc/self/clear_refs)."""
    code = f"""
import json, resource, sys
sys.path.insert(0, {str(ROOT)!r})
from dataclasses import replace
from codegen.spec import experiment
from codegen.runtime import simulate as runtime
exp = experiment.load({str(PAPER)!r})
exp = replace(exp, duration_s={seconds})
from codegen import pipeline
lib = pipeline.library_for(exp.mech)
c, p = runtime.configs(exp, lib)
lib.simulate(c, p, exp.q0, exp.qdot0, 10)     # the code paths loaded and touched once, 10 samples

def status(key):
    line = next(x for x in open("/proc/self/status") if x.startswith(key + ":"))
    return int(line.split()[1]) / 1024        # kB -> MB

with open("/proc/self/clear_refs", "w") as f:
    f.write("5")                              # reset the peak RSS (VmHWM) to the current RSS
before = status("VmRSS")
log, status_rows, st = lib.simulate(c, p, exp.q0, exp.qdot0, exp.n_samples)
after = status("VmHWM")
status = status_rows
size = (log.base if log.base is not None else log).nbytes + (status.base if status.base is not None else status).nbytes
print(json.dumps({{"before_mb": before, "after_mb": after, "log_mb": size / 2**20, "samples": int(log.shape[0]),
                  "run_status": st}}, allow_nan=False))
"""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    res = json.loads(out.stdout)
    res["extra_mb"] = res["after_mb"] - res["before_mb"] - res["log_mb"]
    return res


def traced_extra_bytes(fn: Callable[[], tuple]) -> dict[str, int]:
    """tracemalloc around one whole-run call: peak traced bytes beyond the arrays it returns."""
    fn()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    result = fn()
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    arrays = sum(x.nbytes for x in result if isinstance(x, np.ndarray))
    # the outputs are views of the arrays the call allocated: count their bases once
    owned = sum(x.base.nbytes if x.base is not None else x.nbytes for x in result if isinstance(x, np.ndarray))
    return {"peak_bytes": peak - base, "output_bytes": owned, "returned_bytes": arrays,
            "extra_bytes": max(0, peak - base - owned)}


# ---- generation -------------------------------------------------------------

def generation(repeats: int) -> dict[str, Any]:
    """Wall time of `ccgen generate` from scratch (a fresh process and an empty folder) and its stages."""
    ccgen = [sys.executable, "-m", "codegen.cli"]
    res: dict[str, Any] = {"per_mechanism": {}}
    for name in MECHANISMS:
        walls, stages = [], {}
        for _ in range(repeats if name == "rpdr" else 1):
            with tempfile.TemporaryDirectory(prefix="ccgen-bench-gen-") as d:
                t0 = time.perf_counter()
                run = subprocess.run([*ccgen, "generate", "--mechanism", name, "--output-dir", d], cwd=ROOT,
                                     check=True, capture_output=True, text=True)
                walls.append(time.perf_counter() - t0)
            for line in (run.stdout + run.stderr).splitlines():
                m = re.match(rf"\s*{name}: (.+?)\s+([\d.]+) s$", line)
                if m:
                    stages[m.group(1)] = float(m.group(2))
        mech = mechanism.load(name)
        res["per_mechanism"][name] = {"wall_s": statistics.median(walls), "stages_s": stages,
                                      "coordinates": len(mech.coordinates), "independent": len(mech.independent),
                                      "loops": len(mech.loops)}
    with tempfile.TemporaryDirectory(prefix="ccgen-bench-gen-") as d:
        t0 = time.perf_counter()
        subprocess.run([*ccgen, "generate", "--output-dir", d], cwd=ROOT, check=True, capture_output=True)
        res["all_s"] = time.perf_counter() - t0
    return res


def run_scaling(lib: Any, exp: Any, durations: tuple[float, ...], repeats: int) -> dict[str, Any]:
    """Whole-run time against the simulated duration, with a least-squares line through the origin's neighbourhood."""
    from dataclasses import replace
    times = []
    for d in durations:
        e = replace(exp, duration_s=d)
        times.append(median_time(whole_run(lib, e), repeats))
    slope, intercept = np.polyfit(durations, times, 1)
    fit = np.polyval([slope, intercept], durations)
    r2 = 1 - np.sum((np.array(times) - fit) ** 2) / np.sum((np.array(times) - np.mean(times)) ** 2)
    return {"duration_s": list(durations), "wall_s": times, "slope_s_per_s": float(slope),
            "intercept_s": float(intercept), "r2": float(r2)}


# ---- report ---------------------------------------------------------------

def _fmt_time(s: float | None) -> str:
    if s is None:
        return "not run"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6), ("ns", 1e-9)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s / 1e-9:.3g} ns"


def table(r: dict[str, Any]) -> str:
    """The markdown table of every row, and the targets."""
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
        ("2 s paper run: (a) binding whole-run call", run["whole_s"], "1×"),
        ("2 s paper run: (b) binding, Python loop per step", run["per_step_s"], f"{run['per_step_s'] / run['whole_s']:.0f}×"),
        ("2 s paper run: (c) solve_ivp on the numpy model", run["ivp_s"], f"{run['ivp_s'] / run['whole_s']:.0f}×"),
        ("2 s ideal run: binding whole-run call", run["ideal_whole_s"], "1×"),
        ("2 s ideal run: (d) MuJoCo, connect constraint, RK4, default softness", run.get("mujoco_s"),
         f"{run['mujoco_s'] / run['ideal_whole_s']:.0f}×" if run.get("mujoco_s") else run.get("mujoco_note", "")),
        ("`ccgen generate`, RPDR, from scratch", gen["per_mechanism"]["rpdr"]["wall_s"], ""),
        ("`ccgen generate`, all four built-ins", gen["all_s"], ""),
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
    lines += ["", "| target | measured | bound | met |", "|---|---:|---:|---|"]
    for key, op, bound, what in TARGETS:
        val = r["ratios"].get(key)
        if val is None:
            lines.append(f"| {what} | not run | {op} {bound:g} | - |")
            continue
        ok = val <= bound if op == "<=" else val >= bound
        lines.append(f"| {what} | {val:.3g} | {op} {bound:g} | {'yes' if ok else 'NO'} |")
    return "\n".join(lines)


def plots(r: dict[str, Any], out: Path) -> list[Path]:
    """The three scaling curves into `out`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    sc = r["scaling"]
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


def machine() -> dict[str, str]:
    cpu = ""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    cc = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "system": platform.platform(), "cc": cc[0] if cc else "", "numpy": np.__version__}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split(" - ", 1)[1])
    ap.add_argument("--points", type=int, default=10_000, help="model evaluation points (default 10^4)")
    ap.add_argument("--repeats", type=int, default=21, help="repeats of each fast timing (median)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and no 60 s RSS run (a smoke test)")
    ap.add_argument("--output", default=str(OUT / "bench.json"))
    args = ap.parse_args()
    reps = 3 if args.quick else args.repeats
    slow = 1 if args.quick else 3
    OUT.mkdir(exist_ok=True)
    r: dict[str, Any] = {"machine": machine(), "points": args.points, "repeats": reps, "c": {}}
    libs = {name: pipeline.library_for(mechanism.load(name)) for name in MECHANISMS}
    with tempfile.TemporaryDirectory(prefix="ccgen-bench-") as tmp:
        for name in MECHANISMS:
            say(f"C timings: {name}")
            q, qd = mechanism_points(name, libs[name], args.points)
            r["c"][name] = c_bench(name, q, qd, reps, Path(tmp))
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
    from dataclasses import replace
    r["memory"] = {"tracemalloc": traced_extra_bytes(call),
                   "tracemalloc_8s": traced_extra_bytes(whole_run(lib, replace(exp, duration_s=8.0)))}
    if not args.quick:
        say("memory: a 60 s run in a fresh process")
        r["memory"]["rss_60s"] = rss_of_long_run(60.0)
    say("scaling: run time against duration")
    r["scaling"] = {"run": run_scaling(lib, exp, (0.5, 1.0, 2.0, 4.0, 8.0), max(3, reps // 3))}
    say("generation from scratch (fresh processes)")
    r["generation"] = generation(slow)
    r["ratios"] = {
        "model_generated_over_hand": c["model_over_hand"],    # median of the per-repeat ratios
        "model_numpy_over_generated": m["numpy_s"] / m["generated_s"],
        "model_casadi_over_generated": m["casadi_s"] / m["generated_s"],
        "run_ivp_over_whole": run["ivp_s"] / run["whole_s"],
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
