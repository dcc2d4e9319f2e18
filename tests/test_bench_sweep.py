"""test_bench_sweep.py - bench/sweep_throughput.py (run by `make bench`) keeps working; its targets are not asserted."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import ROOT

pytestmark = pytest.mark.slow      # it starts a LocalCluster twice


def test_sweep_throughput_measures_every_route(tmp_path):
    out = tmp_path / "st.json"
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "sweep_throughput.py"), "--runs", "8", "--repeats", "1",
                        "--json", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]    # 1 if the routes' results differ (the script compares them)
    res = json.loads(out.read_text())
    assert res["runs"] == 8 and set(res["runs_per_s"]) == {"bare", "workers1", "workers2_cold", "workers2_warm"}
    assert all(v > 0 for v in res["runs_per_s"].values())
    assert set(res["ratios"]) == {"workers2_over_workers1", "workers2_cold_over_workers1", "workers1_over_bare",
                                  "cpu_bare_over_workers1", "cpu_workers1_over_workers2"}
    assert all(v > 0 for v in res["cpu_ms_per_run"].values()), "CPU time of each route, workers' included"
    assert "| ccgen sweep --workers 1 (in process) |" in r.stdout
