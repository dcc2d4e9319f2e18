"""gen_scaling.py - generation time against the number of degrees of freedom: a table and out/gen_scaling.json.

The mechanisms are tests/chain_family.py's n-link serial chains closed by a dyad
(n degrees of freedom). Each n runs `ccgen generate` in a fresh process (so no
SymPy cache carries over from the previous n), into a temporary folder, and the
stage times are read from its progress lines. `PYTHONPATH=<another checkout>`
times another version of the code the same way.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from chain_family import write_chain  # noqa: E402

STAGE = re.compile(r"^\s+\S+: (?P<label>.+?)\s+(?P<seconds>\d+\.\d+) s$")
DERIVE = "derive D', C', g'"        # the stage label of kinematics and free dynamics (codegen/generate.py)


def run_one(n: int, timeout: float) -> dict:
    """Generate the n-link member; its stage times (s), wall time (s) and generated kernel size (bytes)."""
    with tempfile.TemporaryDirectory(prefix="gen_scaling_") as tmp:
        path = write_chain(n, Path(tmp))
        out = Path(tmp) / "generated"
        t0 = time.perf_counter()
        try:
            res = subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--mechanism", str(path),
                                  "--output-dir", str(out)], capture_output=True, text=True, timeout=timeout,
                                 cwd=tmp, env={**os.environ})
        except subprocess.TimeoutExpired:
            return {"n": n, "timed_out_s": timeout}
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            return {"n": n, "error": res.stderr.strip().splitlines()[-1] if res.stderr.strip() else res.returncode}
        stages: dict[str, float] = {}
        for line in res.stderr.splitlines():
            m = STAGE.match(line)
            if m:
                stages[m["label"]] = stages.get(m["label"], 0.0) + float(m["seconds"])
        inc = out / f"chain{n}" / f"chain{n}_casadi.inc"
        return {"n": n, "derive_s": stages.get(DERIVE), "generate_s": sum(stages.values()), "wall_s": wall,
                "stages_s": stages, "casadi_inc_bytes": inc.stat().st_size if inc.is_file() else None}


def table(rows: list[dict]) -> str:
    """A markdown table of the results."""
    lines = ["| n | derive stage (s) | all stages (s) | process wall (s) | kernels (`_casadi.inc`, kB) |",
             "|---|---|---|---|---|"]
    for r in rows:
        if "timed_out_s" in r:
            lines.append(f"| {r['n']} | over {r['timed_out_s']:.0f} (stopped) | | | |")
        elif "error" in r:
            lines.append(f"| {r['n']} | error: {r['error']} | | | |")
        else:
            kb = f"{r['casadi_inc_bytes'] / 1000:.0f}" if r["casadi_inc_bytes"] else "-"
            lines.append(f"| {r['n']} | {r['derive_s']:.2f} | {r['generate_s']:.2f} | {r['wall_s']:.2f} | {kb} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=list(range(3, 9)), help="chain lengths (default 3..8)")
    ap.add_argument("--timeout", type=float, default=600.0, help="per n, s; a longer member is reported as stopped")
    ap.add_argument("--json", type=Path, default=ROOT / "out" / "gen_scaling.json", help="where to write the results")
    args = ap.parse_args(argv)
    rows = []
    for n in args.n:
        rows.append(run_one(n, args.timeout))
        print(f"gen_scaling: n = {n}: {rows[-1]}", file=sys.stderr, flush=True)
        if "timed_out_s" in rows[-1]:
            break       # the next n takes longer still
    print(table(rows))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"family": "tests/chain_family.py", "rows": rows}, indent=2, allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
