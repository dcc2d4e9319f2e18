"""wcet.py - `make wcet`: deterministic instruction counts per call (callgrind) over 1,000+ inputs, against the budgets.

The RPDR at random points of box D and its edge cases; the Delta along a closed trajectory (what a
controller at 1 kHz sees: each sample near the previous one, so the full-gravity step's σ is
warm-started from it), then at random points of its workspace and edge cases (each a jump from the
previous input: the warm start may fail and σ fall back to its cold continuation).
"""
from __future__ import annotations

import argparse
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BUDGETS = {"rpdr": {"step_simple_exact": 150, "step_simple_filtered": 150, "step_full_exact": 2000,
                    "step_full_filtered": 2000},
           # issue 13 §5: the Delta's full-gravity step (σ by a generic Newton today: missed until σ
           # is in closed form)
           "delta": {"step_full_exact": 3000, "step_full_filtered": 3000}}
MECHANISMS = tuple(BUDGETS)
TRAJECTORY = 1000     # the Delta's trajectory rows (the first rows of its inputs)
CONSTANT = ("step_simple_exact", "step_simple_filtered")   # branch-free: one count for every valid input
ORDER = ["sigma", "model", "forward_dynamics", "step_simple_exact", "step_simple_filtered", "step_full_exact",
         "step_full_filtered", "plant_step"]


def inputs(mech: str, n_random: int, seed: int) -> np.ndarray:
    """Rows (q, q̇, u) of `mech`."""
    return rpdr_inputs(n_random, seed) if mech == "rpdr" else delta_inputs(n_random, seed)


def delta_inputs(n_random: int, seed: int) -> np.ndarray:
    """The Delta: TRAJECTORY rows of bench/spatial_peers.py's closed trajectory (θ = 0.4 sin(...), 2.5 mrad
    apart), then n_random // 5 random points of θ ∈ [−0.5, 0.5]³ (tests/numeric_spatial.py's workspace
    draw) and the edge cases: home, zero and large velocity, and points outside the workspace."""
    sys.path.insert(0, str(ROOT / "bench"))
    import spatial_peers
    q, qd, u = spatial_peers.trajectory("delta", TRAJECTORY, seed)
    rng = np.random.default_rng(seed)
    m = max(1, n_random // 5)
    rows = [np.column_stack([q, qd, u]),
            np.column_stack([rng.uniform(-0.5, 0.5, (m, 3)), rng.normal(size=(m, 3)), rng.normal(size=(m, 3))])]
    for e in ([0.0, 0.0, 0.0], [0.5, 0.5, 0.5], [-0.5, -0.5, -0.5], [1.2, -0.3, 0.4], [2.5, 2.5, 2.5]):
        for qdot in ([0.0] * 3, [40.0, -40.0, 40.0], [1e-3, 0.0, 0.0]):
            rows.append(np.array([[*e, *qdot, 0.5, -0.5, 0.2]]))
    return np.concatenate(rows)


def rpdr_inputs(n_random: int, seed: int) -> np.ndarray:
    """Rows (q, q̇, u) for the RPDR: random points of box D and the edge cases the issue names."""
    rng = np.random.default_rng(seed)
    q = np.radians(np.column_stack([rng.uniform(-30, 30, n_random), rng.uniform(120, 180, n_random)]))
    qd = rng.uniform(-5, 5, (n_random, 2))
    u = rng.uniform(-3, 3, (n_random, 2))
    edge_q = [
        # near the type-2 singularity (56.944°, 123.056°), still above the det threshold
        [56.0, 123.056], [56.9, 123.2], [57.5, 122.5],
        # near the workspace edge (type-1 curve through about (-80°, 100°) and (120°, 260°))
        [-75.0, 100.0], [110.0, 250.0], [-90.0, 60.0],
        # the paper's start and goal
        [-26.0, 122.0], [30.0, 180.0],
    ]
    rows = [np.concatenate([q, qd, u], axis=1)]
    for e in edge_q:
        for qdot in ([0.0, 0.0], [40.0, -40.0], [1e-3, 0.0]):          # zero, large and small velocity
            rows.append(np.array([[*np.radians(e), *qdot, 0.5, -0.5]]))
    rows.append(np.column_stack([q[:50], np.zeros((50, 2)), u[:50]]))   # zero velocity in D
    rows.append(np.column_stack([q[:50], 50 * np.sign(qd[:50]), u[:50]]))  # large velocity in D
    return np.concatenate(rows)


def run(mech: str = "rpdr", n_random: int = 1000, seed: int = 1) -> dict[str, list[int]]:
    gen = ROOT / "generated" / mech
    with tempfile.TemporaryDirectory(prefix="ccgen-wcet-") as tmp:
        t = Path(tmp)
        data = inputs(mech, n_random, seed)
        data.astype(np.float64).tofile(t / "inputs.bin")
        exe = t / "wcet"
        srcs = sorted(str(p) for p in gen.glob("*.c"))
        # -z now binds every libm symbol at load, as a static image on a target would: otherwise the
        # first call of each pays the dynamic linker's lazy binding (thousands of instructions).
        subprocess.run(["cc", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{gen}", f"-DMECH={mech}",
                        f"-DMECHU={mech.upper()}", "-Wl,-z,now", "-o", str(exe), str(ROOT / "bench" / "wcet.c"), *srcs,
                        "-lm"], check=True)
        out = t / "cg"
        out.mkdir()
        subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--dump-instr=no",
                        f"--callgrind-out-file={out}/cg.%p", str(exe), str(t / "inputs.bin")],
                       check=True, capture_output=True)
        counts: dict[str, list[int]] = {}
        # in call order (callgrind numbers its dumps cg.<pid>.<n>): rows of a label stay in input order
        for p in sorted(out.iterdir(), key=lambda f: int(f.name.rsplit(".", 1)[1]) if f.name.count(".") > 1 else 0):
            text = p.read_text()
            label = re.search(r"Client Request: (\w+)", text)
            total = re.search(r"^totals: (\d+)", text, re.M)
            if label and total:
                counts.setdefault(label.group(1), []).append(int(total.group(1)))
        base = counts.pop("baseline")
        if min(base) != max(base):
            raise RuntimeError(f"wcet: the measurement's own cost varies: {min(base)}..{max(base)} instructions")
        counts = {k: [c - base[0] for c in v] for k, v in counts.items()}
        counts["_rows"] = [len(data)]
        counts["_baseline"] = [base[0]]
        return counts


def report(mech: str, counts: dict[str, list[int]]) -> tuple[list[str], bool]:
    """The table of one mechanism's counts against its budgets, and whether every budget held."""
    rows = counts.pop("_rows")[0]
    base = counts.pop("_baseline")[0]
    budgets = BUDGETS.get(mech, {})
    lines = [f"{mech}: instructions per call (x86-64, cc -O2, callgrind), {rows} inputs each; the measurement's own "
             f"{base} instructions (an empty call) subtracted", "",
             f"| {'function':<22s} | {'calls':>6s} | {'min':>7s} | {'max':>7s} | {'budget':>7s} | verdict |",
             f"|{'-' * 24}|{'-' * 8}|{'-' * 9}|{'-' * 9}|{'-' * 9}|---------|"]
    ok = True
    for name in ORDER:
        c = counts.get(name, [])
        if not c:
            continue
        budget = budgets.get(name)
        verdict = "-"
        if budget is not None:
            good = max(c) <= budget and (name not in CONSTANT or min(c) == max(c))
            verdict = "ok" if good else "OVER" if max(c) > budget else "VARIES"
            ok &= good
        lines.append(f"| {name:<22s} | {len(c):6d} | {min(c):7d} | {max(c):7d} | {budget if budget else '-':>7} "
                     f"| {verdict:7s} |")
    if mech != "rpdr":     # the controller steps split: along the trajectory (warm σ), then after jumps
        lines.append("")
        for name in ORDER:
            c = counts.get(name, [])
            if name.startswith("step_") and len(c) == rows:
                t, j = c[1:TRAJECTORY], c[TRAJECTORY:]   # the first sample has no previous one
                lines.append(f"{mech} {name}: first sample (no previous q': cold σ) {c[0]}; along the trajectory "
                             f"{min(t)}–{max(t)}, median {int(np.median(t))}; after a jump {min(j)}–{max(j)}")
    return lines, ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split(" - ", 1)[1].split("\n")[0])
    ap.add_argument("--mechanism", action="append", choices=MECHANISMS,
                    help=f"one of {', '.join(MECHANISMS)} (repeatable; default all)")
    ap.add_argument("--inputs", type=int, default=1000, help="random points (the Delta: 5× fewer), besides the edge cases")
    args = ap.parse_args()
    if not shutil.which("valgrind"):
        print("wcet: valgrind not found (apt-get install valgrind)", file=sys.stderr)
        return 2
    ok = True
    for mech in args.mechanism or MECHANISMS:
        lines, good = report(mech, run(mech, args.inputs))
        print("\n".join(lines) + "\n")
        ok &= good
    print(f"wcet: {'within the budgets' if ok else 'BUDGET EXCEEDED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
