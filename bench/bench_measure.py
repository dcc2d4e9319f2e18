"""bench_measure.py - the measurements of `make bench`: every timing, memory figure and generation run, in SI units."""
from __future__ import annotations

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

from codegen.runtime import simulate as runtime
from codegen.runtime.compile import STRICT
from codegen.spec import mechanism

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
PLANAR = ("fourbar", "slidercrank", "rpdr", "rrr3")
SPATIAL = ("delta", "stewart")
MECHANISMS = PLANAR + SPATIAL
PAPER = ROOT / "experiments" / "paper.toml"
IDEAL = ROOT / "experiments" / "paper_ideal.toml"     # what MuJoCo runs: exact velocity, no friction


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
            # ±0.2 rad about an angle, ±0.05 m about a length (Stewart's legs)
            spread = np.array([0.2 if mech.coordinate_kinds[i] == "revolute" else 0.05 for i in idx])
            q = np.array([ref[i] for i in idx]) + rng.uniform(-1.0, 1.0, (m, len(idx))) * spread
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
    """Build bench/bench.c against generated/<name> (and the hand-written RPDR) at -O2, each generated
    file compiled on its own and timed (`compile_s`); run it."""
    gen = ROOT / "generated" / name
    exe = tmp / f"bench_{name}"
    extra = [f"-I{BENCH}", "-DHAND", str(BENCH / "rpdr_hand.c")] if name == "rpdr" else []
    objs, compile_s = [], {}
    for src in sorted(gen.glob("*.c")):
        obj = tmp / f"{src.stem}.o"
        t0 = time.perf_counter()
        subprocess.run(["cc", "-O2", *STRICT, f"-I{gen}", "-c", "-o", str(obj), str(src)], check=True)
        compile_s[src.name] = time.perf_counter() - t0
        objs.append(str(obj))
    subprocess.run(["cc", "-O2", *STRICT, f"-I{gen}", f"-DMECH={name}", f"-DMECHU={name.upper()}", "-o", str(exe),
                    str(BENCH / "bench.c"), *extra, *objs, "-lm"], check=True)
    pts = tmp / f"points_{name}.bin"
    np.ascontiguousarray(np.column_stack([q, qd]), dtype=np.float64).tofile(pts)
    out = subprocess.run([str(exe), str(pts), str(len(q)), str(repeats)], check=True, capture_output=True, text=True)
    res = json.loads(out.stdout)
    res["exe"], res["points_file"], res["compile_s"] = exe, pts, compile_s
    res["generated_bytes"] = {f.name: f.stat().st_size for f in sorted(gen.iterdir()) if f.suffix in (".c", ".inc")}
    # what was generated, not what could be: the Newton path's C has the <m>__newton function
    res["closed_form"] = f"{name}__newton(" not in (gen / f"{name}_model.c").read_text()
    return res


def spatial(name: str, exe: Path, tmp: Path, n: int, repeats: int, stride: int, peer_repeat: int) -> dict[str, Any]:
    """The spatial rows of one mechanism: σ and the model cold and warm-started from the previous point's
    q' (`bench traj`, n points of spatial_peers.trajectory), and every peer route at every `stride`-th of
    those points, its q̈ against the q̈ of our warm-started C loop."""
    import spatial_peers
    q, qd, u = spatial_peers.trajectory(name, n)
    traj, qdd = tmp / f"traj_{name}.bin", tmp / f"qdd_{name}.bin"
    np.ascontiguousarray(np.column_stack([q, qd, u]), dtype=np.float64).tofile(traj)
    run = subprocess.run([str(exe), "traj", str(traj), str(n), str(repeats), str(qdd)], check=True,
                         capture_output=True, text=True)
    res = json.loads(run.stdout)
    ours = np.fromfile(qdd).reshape(n, -1)
    pick = slice(0, n, stride)
    res["peers"] = spatial_peers.peers(name, q[pick], qd[pick], u[pick], ours[pick], peer_repeat)
    res["missing"] = spatial_peers.missing()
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
    from codegen.derive.derivation import derivation
    from codegen.emit.kernels_planar import kernels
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
    from codegen.derive.derivation import derivation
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

def generation(repeats: int, names: tuple[str, ...] = MECHANISMS) -> dict[str, Any]:
    """Wall time of `ccgen generate` from scratch (a fresh process and an empty folder) and its stages,
    per mechanism, then of all the built-ins at once (when `names` are all of them)."""
    ccgen = [sys.executable, "-m", "codegen.cli"]
    res: dict[str, Any] = {"per_mechanism": {}}
    for name in names:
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
    if set(names) != set(MECHANISMS):
        return res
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


def machine() -> dict[str, str]:
    """The machine the figures were measured on: CPU, cores, Python, system, C compiler, numpy."""
    cpu = ""
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    cc = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout.splitlines()[:1]
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "system": platform.platform(), "cc": cc[0] if cc else "", "numpy": np.__version__}
