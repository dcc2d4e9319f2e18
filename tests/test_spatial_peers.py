"""bench/spatial_peers.py: its table has every available route for both mechanisms, and the agreements it prints hold."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import spatial_peers as sp  # noqa: E402

HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None


def _rows(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines()
            if line.startswith("| delta") or line.startswith("| stewart")]


def test_table_rows_and_agreement():
    # 4 points, 1 call each: the table has one row per route and mechanism, times are positive,
    # and the printed agreements are the routes' stated ones: the two pin routes are rounding away
    # from the numpy model (≤ 1e-11, as tests/test_numeric_spatial.py), MuJoCo within its softness
    # (≤ 1e-3, as tests/test_mujoco_spatial.py).
    rows = _rows(sp.table(4, 1))
    assert len(rows) == 2 * (4 if HAS_MUJOCO else 3)
    for mech, route, _, us, worst, _ in rows:
        assert float(us) > 0
        if route.startswith("numpy"):
            assert worst == "-"
        else:
            assert float(worst) <= (1e-3 if route.startswith("MuJoCo") else 1e-11), (mech, route, worst)
    assert any(r[1].startswith("MuJoCo") for r in rows) == HAS_MUJOCO


def test_refuses_bad_arguments(capsys):
    assert sp.main(["--points", "0"]) == 2
    assert "must be ≥ 1" in capsys.readouterr().err


@pytest.mark.skipif(HAS_MUJOCO, reason="checks the message printed when MuJoCo is missing")
def test_says_when_mujoco_is_missing(capsys):
    assert sp.main(["--points", "1", "--repeat", "1"]) == 0
    assert "no MuJoCo row" in capsys.readouterr().err
