"""test_user_mechanism.py - a user's own mechanism file, in a fresh folder, works end to end through the CLI."""
from __future__ import annotations

import csv
import math
import shutil
import subprocess
from pathlib import Path

import pytest

from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a user's mechanism from generate to simulate, twice

EXPERIMENT = """mechanism = "mylink.toml"
[initial]
q_deg = [10.0]
[controller]
law = "pd_full_gravity"
goal_deg = [90.0]
kp = [2.0]
kv = [0.3]
rate_hz = 500.0
[plant]
step_s = 2e-4
[run]
duration_s = 3.0
"""


def run(args, cwd):
    return subprocess.run(CCGEN + args, cwd=cwd, capture_output=True, text=True)


def test_user_file_generate_eval_simulate(tmp_path: Path):
    shutil.copy(ROOT / "tests" / "data" / "mylink.toml", tmp_path / "mylink.toml")
    (tmp_path / "exp.toml").write_text(EXPERIMENT)
    (tmp_path / "in.csv").write_text("q1,qd1\n0.1,0.0\n1.0,2.0\nnan,0\n")

    gen = run(["generate", "--mechanism", "mylink.toml"], tmp_path)
    assert gen.returncode == 0, gen.stderr
    assert "derive D', C', g'" in gen.stderr          # progress by stage, with timings
    assert (tmp_path / "generated" / "mylink" / "mylink.h").is_file()

    ev = run(["eval", "mylink.toml", "--input", "in.csv", "--output", "out.csv"], tmp_path)
    assert ev.returncode == 0, ev.stderr
    rows = list(csv.DictReader(open(tmp_path / "out.csv")))
    assert list(rows[0]) == ["q1", "qd1", "p1", "p2", "D11", "Cqd1", "g1", "passive1", "status"]
    assert [r["status"] for r in rows] == ["0", "0", "1"]
    assert float(rows[0]["D11"]) > 0 and all(float(v) == 0.0 for k, v in rows[2].items() if k not in ("q1", "status"))

    sim = run(["simulate", "--experiment", "exp.toml", "--output", "traj.csv", "--plot", "traj.png"], tmp_path)
    assert sim.returncode == 0, sim.stderr
    traj = list(csv.DictReader(open(tmp_path / "traj.csv")))
    assert list(traj[0]) == ["t", "q1", "qd1", "u1", "status"]
    assert len(traj) == 1501                      # 3 s at 500 Hz, both ends
    # PD + full gravity with no friction converges to the goal (K_v = 0.3 damps it within 3 s).
    assert abs(float(traj[-1]["q1"]) - math.radians(90.0)) < 1e-3
    assert (tmp_path / "traj.png").stat().st_size > 10_000
    assert (tmp_path / "build" / "libmylink.so").is_file()


def test_user_file_edit_regenerates(tmp_path: Path):
    """Editing the mechanism file makes eval regenerate: the generated code follows its description."""
    src = (ROOT / "tests" / "data" / "mylink.toml").read_text()
    (tmp_path / "mylink.toml").write_text(src)
    (tmp_path / "in.csv").write_text("q1,qd1\n0.1,0.0\n")
    assert run(["eval", "mylink.toml", "--input", "in.csv", "--output", "a.csv"], tmp_path).returncode == 0
    (tmp_path / "mylink.toml").write_text(src.replace("mass = 0.3\nlength = 0.15", "mass = 0.6\nlength = 0.15"))
    assert run(["eval", "mylink.toml", "--input", "in.csv", "--output", "b.csv"], tmp_path).returncode == 0
    a = next(csv.DictReader(open(tmp_path / "a.csv")))
    b = next(csv.DictReader(open(tmp_path / "b.csv")))
    assert float(b["D11"]) > float(a["D11"])     # a heavier crank, a larger inertia
