"""test_figures.py - `ccgen figures`: the three figures and the numbers, recomputed here from `ccgen simulate`."""
from __future__ import annotations

import csv
import json
import math
import subprocess

import numpy as np
import pytest

from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: the paper's figures through the CLI



@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    run = subprocess.run(CCGEN + ["figures", "--output-dir", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return out, run.stdout


def _refuse(name: str):
    raise ValueError(f"invalid JSON constant {name}")


def _traj(tmp_path, experiment):
    out = tmp_path / f"{experiment}.csv"
    subprocess.run(CCGEN + ["simulate", "--experiment", str(ROOT / "experiments" / f"{experiment}.toml"),
                            "--output", str(out)], check=True, capture_output=True)
    rows = list(csv.DictReader(open(out)))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_three_figures_and_the_summary(figures):
    out, stdout = figures
    for name in ("figure6.png", "figure7.png", "figure8.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_refuse)     # strict JSON
    assert summary["paper"]["settling_time_s"] == 0.4
    assert set(summary["runs"]) == {"paper.toml", "paper_ideal.toml"}
    assert "settling to within 1 deg" in stdout and "~0.4" in stdout
    assert len(summary["type2_points_deg"]) == 2


@pytest.mark.parametrize("experiment", ["paper", "paper_ideal"])
def test_numbers_match_an_independent_recount(figures, tmp_path, experiment):
    """Settling, overshoot and peak torque recomputed from the simulate CSV by their definitions."""
    out, _ = figures
    m = json.loads((out / "summary.json").read_text())["runs"][f"{experiment}.toml"]
    d = _traj(tmp_path, experiment)
    goal = np.radians([30.0, 180.0])
    err = np.maximum(abs(d["q1"] - goal[0]), abs(d["q2"] - goal[1]))
    for tol, key in ((1.0, "settling_time_1deg_s"), (2.0, "settling_time_2deg_s")):
        last_out = np.nonzero(err > math.radians(tol))[0][-1]
        assert m[key] == pytest.approx(d["t"][last_out + 1], abs=1e-12)
    # both joints travel in +q from (−26°, 122°) to (30°, 180°): overshoot is the excursion past the goal
    assert m["overshoot_deg"] == pytest.approx([np.degrees(d["q1"].max() - goal[0]),
                                                 np.degrees(d["q2"].max() - goal[1])], abs=1e-9)
    assert m["peak_torque_Nm"] == pytest.approx([abs(d["u1"]).max(), abs(d["u2"]).max()], abs=1e-12)


def test_settling_is_near_the_papers_figure(figures):
    """The paper reports about 0.4 s; the realistic loop (assumed friction, sheet §5) settles within 2° by 0.5 s."""
    out, _ = figures
    m = json.loads((out / "summary.json").read_text())["runs"]["paper.toml"]
    assert 0.3 < m["settling_time_2deg_s"] < 0.5
