"""bench/spatial_peers.py: the trajectory `make bench` times the spatial built-ins along, and the peer routes it runs."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import spatial_peers as sp  # noqa: E402
import numeric_spatial as ns  # noqa: E402

HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None


@pytest.mark.parametrize("name", ["delta", "stewart"])
def test_trajectory_is_closed_and_its_points_near(name):
    # The warm start takes the previous point's q' (the last point's for the first): the curve must close,
    # with every step, the wrap-around included, 2πa/n or less in each coordinate.
    n = 400
    q, qd, u = sp.trajectory(name, n)
    dof = 3 if name == "delta" else 6
    assert q.shape == qd.shape == u.shape == (n, dof)
    steps = np.abs(np.diff(np.vstack([q, q[:1]]), axis=0))
    assert steps.max() <= 2 * np.pi * sp.TRAJECTORY_AMPLITUDE[name] / n * (1 + 1e-12)
    m = ns.Spatial(name)
    for x in q[::50]:                      # inside the workspace: the numpy σ assembles it
        assert m.residual(m.sigma(x)) < 1e-12


@pytest.mark.parametrize("name", ["delta", "stewart"])
def test_peers_agree_with_the_reference_they_are_given(name):
    # 4 points, 1 call each, against the numpy model's q̈ as the reference: the numpy route is that
    # reference (0), the two pin routes are rounding away (≤ 1e-11, as tests/test_numeric_spatial.py),
    # MuJoCo within its softness (≤ 5e-3: its regularisation ε ≈ 1e-4 of the constraint-space inertia,
    # observed up to 1.4e-3 over 200 points).
    q, qd, u = (a[::100] for a in sp.trajectory(name, 400))
    m = ns.Spatial(name)
    ref = np.array([m.forward(*p) for p in zip(q, qd, u)])
    rows = sp.peers(name, q, qd, u, ref, repeat=1)
    assert len(rows) == (4 if HAS_MUJOCO else 3)
    for r in rows:
        assert r["per_s"] > 0 and r["points"] == 4
        bound = 0.0 if r["route"].startswith("numpy") else 5e-3 if r["route"].startswith("MuJoCo") else 1e-11
        assert r["vs_ours_worst"] <= bound, r
        assert r["vs_ours_median"] <= r["vs_ours_worst"]
    assert any(r["route"].startswith("MuJoCo") for r in rows) == HAS_MUJOCO
    assert bool(sp.missing()) != HAS_MUJOCO


def test_relative_difference_is_per_point_and_normwise():
    got = [np.array([1.0, 2.0]), np.array([0.0, 1.0])]
    ref = [np.array([1.0, 4.0]), np.array([0.0, 2.0])]
    assert sp.relative(got, ref).tolist() == [0.5, 0.5]
