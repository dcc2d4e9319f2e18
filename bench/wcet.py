"""wcet.py - `make wcet`: deterministic instruction counts per call (callgrind) over 1,000+ inputs, against the budgets."""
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
BUDGETS = {"step_simple_exact": 150, "step_simple_filtered": 150, "step_full_exact": 2000,
           "step_full_filtered": 2000}
CONSTANT = ("step_simple_exact", "step_simple_filtered")   # branch-free: one count for every valid input
ORDER = ["sigma", "model", "forward_dynamics", "step_simple_exact", "step_simple_filtered", "step_full_exact",
         "step_full_filtered", "plant_step"]


def inputs(n_random: int, seed: int) -> np.ndarray:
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
        data = inputs(n_random, seed)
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
        for p in out.iterdir():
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split(" - ", 1)[1])
    ap.add_argument("--mechanism", default="rpdr")
    ap.add_argument("--inputs", type=int, default=1000, help="random points of box D, besides the edge cases")
    args = ap.parse_args()
    if not shutil.which("valgrind"):
        print("wcet: valgrind not found (apt-get install valgrind)", file=sys.stderr)
        return 2
    counts = run(args.mechanism, args.inputs)
    rows = counts.pop("_rows")[0]
    base = counts.pop("_baseline")[0]
    print(f"instructions per call (x86-64, cc -O2, callgrind), {rows} inputs each; the measurement's own "
          f"{base} instructions (an empty call) subtracted\n")
    print(f"| {'function':<22s} | {'calls':>6s} | {'min':>7s} | {'max':>7s} | {'budget':>7s} | verdict |")
    print(f"|{'-' * 24}|{'-' * 8}|{'-' * 9}|{'-' * 9}|{'-' * 9}|---------|")
    ok = True
    for name in ORDER:
        c = counts.get(name, [])
        if not c:
            continue
        budget = BUDGETS.get(name)
        verdict = "-"
        if budget is not None:
            good = max(c) <= budget and (name not in CONSTANT or min(c) == max(c))
            verdict = "ok" if good else "OVER" if max(c) > budget else "VARIES"
            ok &= good
        print(f"| {name:<22s} | {len(c):6d} | {min(c):7d} | {max(c):7d} | {budget if budget else '-':>7} | {verdict:7s} |")
    print(f"\nwcet: {'within the budgets' if ok else 'BUDGET EXCEEDED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
