"""test_bench.py - `make bench` keeps working: a quick run measures every row and writes its JSON and plots.

This checks that the benchmark runs and that what it measures is sane, not the
speed targets themselves (those are for `make bench` on a quiet machine; timed
unit tests would be flaky). The facts asserted do not depend on timing.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen.spec.mechanism import builtin_names
from helpers import ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: the quick benchmark


def test_quick_bench_measures_every_row(tmp_path):
    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "bench.py"), "--quick", "--points", "2000",
                          "--output", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    r = json.loads(out.read_text())
    print("\n" + run.stdout)
    for key in ("generated_s", "hand_s", "casadi_s", "lambdify_s", "numpy_s"):
        assert r["model"][key] > 0, key
    for name in builtin_names():
        c = r["c"][name]
        assert c["model_ns"] > 0 and c["step_simple_ns"] > 0 and c["step_full_ns"] > 0 and c["plant_step_ns"] > 0, name
    run_ = r["run"]
    assert run_["whole_s"] > 0 and run_["per_step_s"] > 0 and run_["ivp_s"] > 0 and run_["ideal_whole_s"] > 0
    # The per-step Python loop drives the same C controller and plant as the whole-run call:
    # the same operations in the same order, so the same numbers bit for bit.
    assert run_["per_step_vs_whole_max_rad"] == 0.0
    # solve_ivp (RK45, rtol 1e-10) against RK4 at 1e-4 s: encoder counts may flip (one count is
    # 2π/8000 = 7.9e-4 rad), so agreement within one count is what the two integrators allow.
    assert run_["ivp_vs_whole_max_rad"] < 7.9e-4
    # σ is closed form: the loop closes to rounding along the whole run.
    assert run_["ideal_residual_max_m"] < 1e-12
    if shutil.which("valgrind"):
        assert r["c_heap_allocs"] == 0
    # only the output arrays grow with the run length
    assert r["memory"]["tracemalloc_8s"]["extra_bytes"] - r["memory"]["tracemalloc"]["extra_bytes"] < 512
    # The scaling row measured every duration (how linear the times are is for `make bench` on a quiet
    # machine: timing under load is no unit-test fact).
    sc = r["scaling"]["run"]
    assert len(sc["wall_s"]) == len(sc["duration_s"]) >= 3 and all(t > 0 for t in sc["wall_s"])
    assert all(np.isfinite([sc["slope_s_per_s"], sc["intercept_s"], sc["r2"]]))
    # work-precision (issue 14 §3): our curve and solve_ivp's at least, with the ratios in `ratios`
    # (bench/work_precision.py and tests/test_bench_work_precision.py check the measurement itself)
    wp = r["work_precision"]
    assert {"ours", "solve_ivp"} <= set(wp["routes"]) and set(wp["at"]) == {"1e-06", "1e-09"}
    assert "wp_solve_ivp_over_ours_1e-06" in r["ratios"] and "run_ivp_over_whole" not in r["ratios"]
    assert len(r["plots"]) == 4 and any(p.endswith("bench_work_precision.png") for p in r["plots"])
    for p in r["plots"]:
        assert Path(p).parent == tmp_path and Path(p).stat().st_size > 10_000, p
    assert "| target | measured | bound | met |" in run.stdout
