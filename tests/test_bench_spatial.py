"""test_bench_spatial.py - `make bench`'s spatial rows: a quick `bench.py --spatial-only` run has every row, column
and target of `delta` and `stewart`, and our warm and cold C and the peers agree. Timings are not asserted
(speed targets are for `make bench` on a quiet machine, never for unit tests)."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import pytest

from helpers import ROOT


HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None
TIMINGS = ("sigma_cold_ns", "sigma_warm_ns", "model_cold_ns", "forward_cold_ns", "forward_warm_ns")


@pytest.mark.slow      # compiles stewart_model.c (about 30 s at -O2) and runs the peers
def test_spatial_rows(tmp_path):
    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "bench.py"), "--spatial-only", "--quick",
                          "--trajectory", "200", "--peer-points", "8", "--output", str(out)],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    print("\n" + run.stdout)
    r = json.loads(out.read_text())
    assert set(r["spatial"]) == {"delta", "stewart"}
    for name, v in r["spatial"].items():
        assert v["points"] == 200 and all(v[k] > 0 for k in TIMINGS), name
        # every trajectory point assembles, cold and warm; the warm chain stays on the cold branch:
        # Newton stops at max|φ| ≤ 1e-12 m, so q' agrees to about that over the conditioning of φ_p',
        # and q̈ to 1e-9 relative (the agreement bound)
        assert v["refused"] == 0
        assert v["warm_vs_cold_qp_max"] < 1e-10
        assert v["warm_vs_cold_qdd_rel_max"] < 1e-9
        routes = {p["route"].split(" (")[0].split(" 4.")[0]: p for p in v["peers"]}
        assert all(p["points"] == 8 and p["per_s"] > 0 for p in v["peers"])
        # independent rigid routes: the 1e-9 relative in q̈ (measured 1e-13 and below)
        assert routes["numpy model"]["vs_ours_worst"] <= 1e-9
        assert routes["pin KKT"]["vs_ours_worst"] <= 1e-9
        cd = next(p for p in v["peers"] if "constraintDynamics" in p["route"])
        assert cd["vs_ours_worst"] <= 1e-9
        assert r["ratios"][f"{name}_pin_cd_vs_ours"] == cd["vs_ours_worst"]
        # MuJoCo's connect equalities are soft (ε ≈ 1e-4 of the constraint-space inertia; up to 1.4e-3 seen)
        mj = [p for p in v["peers"] if p["route"].startswith("MuJoCo")]
        assert len(mj) == HAS_MUJOCO and all(p["vs_ours_worst"] <= 5e-3 for p in mj)
        # generation from scratch, with its stages; every generated C file compiled and timed
        g = r["generation"]["per_mechanism"][name]
        assert g["wall_s"] > 0 and "derive D', C', g' (Jacobian forms)" in g["stages_s"]
        assert set(r["c"][name]["compile_s"]) == {f"{name}_{p}.c" for p in ("controller", "model", "plant")}
        for key in ("model_cold_us", "generate_s"):
            assert r["ratios"][f"{name}_{key}"] > 0
    assert r["ratios"]["stewart_model_warm_us"] > 0
    text = run.stdout
    for header in ("| mechanism | route | timed | per point | q̈ vs ours, worst | median |",
                   "| mechanism | `ccgen generate` from scratch | where the time goes | C compile, -O2 |",
                   "| target | measured | bound | met |"):
        assert header in text
    for what in ("delta: σ, D, C q̇, g per point", "stewart: σ warm-started", "stewart: σ, D, C q̇, g per point",
                 "`ccgen generate` of the Delta", "`ccgen generate` of Stewart"):
        row = next(line for line in text.splitlines() if line.startswith(f"| {what}"))
        assert row.endswith("| yes |") or row.endswith("| NO |"), row
    assert "model per point: (a)" not in text           # --spatial-only leaves the planar rows out


@pytest.mark.parametrize("args", [["--peer-points", "0"], ["--trajectory", "10", "--peer-points", "20"]])
def test_refuses_bad_point_counts(args):
    run = subprocess.run([sys.executable, str(ROOT / "bench" / "bench.py"), "--spatial-only", *args],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "need 1 <= --peer-points <= --trajectory" in run.stderr
