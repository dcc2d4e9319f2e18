"""test_bench_wcet.py - `make wcet` (bench/wcet.py) covers the Delta: its inputs, its table and its budget verdict.

Instruction counts are not asserted (they are for `make wcet`); what is: the Delta's inputs begin with
the closed trajectory its warm-start split assumes, every entry point is counted at every input, the
full-gravity budget is 3,000 instructions, and the exit status is 1 exactly when a verdict is OVER.
"""
from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT

sys.path.insert(0, str(ROOT / "bench"))
import spatial_peers  # noqa: E402
import wcet  # noqa: E402


def test_delta_inputs_start_with_the_trajectory():
    rows = wcet.inputs("delta", 50, 1)
    q, qd, u = spatial_peers.trajectory("delta", wcet.TRAJECTORY, 1)
    assert rows.shape[1] == 9
    assert np.array_equal(rows[:wcet.TRAJECTORY], np.column_stack([q, qd, u]))
    assert len(rows) == wcet.TRAJECTORY + 50 // 5 + 15          # random points, then 5 edge q × 3 velocities
    assert wcet.BUDGETS["delta"] == {"step_full_exact": 3000, "step_full_filtered": 3000}
    assert wcet.BUDGETS["rpdr"]["step_full_exact"] == 2000      # the planar budgets are not touched


def test_report_verdicts():
    n = wcet.TRAJECTORY + 2
    counts = {"_rows": [n], "_baseline": [19], "sigma": [10] * n, "step_full_exact": [2000] * (n - 1) + [3001]}
    lines, ok = wcet.report("delta", dict(counts))
    assert not ok and any("step_full_exact" in x and "OVER" in x for x in lines)
    counts["step_full_exact"] = [2000] * n
    lines, ok = wcet.report("delta", dict(counts))
    assert ok and any("along the trajectory 2000–2000" in x for x in lines)


@pytest.mark.slow
@pytest.mark.skipif(not shutil.which("valgrind"), reason="needs valgrind")
def test_wcet_delta_table():
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "wcet.py"), "--mechanism", "delta", "--inputs", "50"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    rows = [line for line in run.stdout.splitlines() if line.startswith("| ") and not line.startswith("| function")]
    names = [r.split("|")[1].strip() for r in rows]
    assert names == wcet.ORDER, run.stdout
    calls = {r.split("|")[1].strip(): int(r.split("|")[2]) for r in rows}
    assert all(calls[k] == wcet.TRAJECTORY + 10 + 15 for k in wcet.ORDER if k != "plant_step")
    verdicts = {r.split("|")[1].strip(): r.split("|")[6].strip() for r in rows}
    assert verdicts["step_full_exact"] in ("ok", "OVER") and verdicts["sigma"] == "-"
    assert run.returncode == (1 if "OVER" in verdicts.values() else 0), run.stderr[-2000:]
    assert "delta step_full_exact: first sample" in run.stdout
