"""test_experiments_spatial.py - experiments/delta.toml and stewart.toml run, end at their stated poses, and plot."""
from __future__ import annotations

import struct
import subprocess

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import codegen.api as cg
import numeric_spatial as ns
from codegen.figures.plot import output_paths
from codegen.pipeline import library_for
from codegen.runtime.simulate import simulate
from helpers import CCGEN, ROOT

# the workspace points the files state in their comments (m)
DELTA_START, DELTA_GOAL = np.array([0.10, 0.05, -0.42]), np.array([-0.08, -0.06, -0.50])
STEWART_START, STEWART_GOAL = np.array([0.0, 0.0, 0.85]), np.array([0.06, -0.04, 0.95])
STEWART_GOAL_ROT_DEG = np.array([4.0, -3.0, 6.0])       # rotation vector


@pytest.fixture(scope="module", params=["delta", "stewart"])
def run(request):
    exp = cg.load_experiment(request.param)      # by its shipped name (package data codegen.experiments)
    lib = library_for(exp.mech)
    return exp, lib, simulate(exp, lib)


def test_shipped_by_name_is_the_checkout_file():
    for name in ("delta", "stewart"):
        assert cg.load_experiment(name) == cg.load_experiment(ROOT / "experiments" / f"{name}.toml")


def test_start_and_goal_are_the_stated_workspace_points():
    """The joint values in the files are the inverse kinematics of the poses stated beside them, checked by
    the independent numpy model's forward kinematics (σ: three-sphere intersection; Stewart: Newton on the
    pose). The Delta's angles are written to 1e-8 deg, moving P by ~1e-10 m; 1e-8 m leaves room for that."""
    d = cg.load_experiment("delta")
    assert np.max(np.abs(ns.delta_sigma(np.array(d.q0))["P"] - DELTA_START)) < 1e-8
    assert np.max(np.abs(ns.delta_sigma(np.array(d.goal))["P"] - DELTA_GOAL)) < 1e-8
    s = cg.load_experiment("stewart")
    home, goal = ns.stewart_sigma(np.array(s.q0)), ns.stewart_sigma(np.array(s.goal))
    assert np.max(np.abs(home["pos"] - STEWART_START)) < 1e-12 and np.max(np.abs(home["R"] - np.eye(3))) < 1e-12
    assert np.max(np.abs(goal["pos"] - STEWART_GOAL)) < 1e-12
    assert np.max(np.abs(goal["R"] - Rotation.from_rotvec(np.radians(STEWART_GOAL_ROT_DEG)).as_matrix())) < 1e-12


def test_runs_settle_at_the_goal(run):
    """Every sample OK; within the settling band from 0.6 s on and a small final error at 1 s.

    Measured 2026-12-15 (docs/experiments.md): the Delta is within 1e-3 rad from 0.468 s, 8.2e-7 rad at
    1 s; Stewart within 1 mm from 0.389 s, 1.5e-6 m at 1 s. PD plus g(q_d) has q_d as its only
    equilibrium (k_p > β, docs/analyses.md), and the error then decays exponentially, so the bounds
    below (0.6 s, and 10x the measured final error) fail only if the loop stops converging or slows."""
    exp, lib, r = run
    assert r.run_status == 0 and not np.any(r.status)
    assert len(r.t) == exp.n_samples == 1001
    err = np.max(np.abs(r.q - np.array(exp.goal)), axis=1)
    band, final = (1e-3, 1e-5) if exp.mech.name == "delta" else (1e-3, 2e-5)     # rad; m for Stewart
    assert np.all(err[r.t >= 0.6] < band)
    assert err[-1] < final
    assert err[0] > 0.1      # it is a move: 0.84 rad (Delta), 0.13 m (Stewart) at the start


def test_platform_reaches_the_stated_point(run):
    """The platform's end position, by the independent model's forward kinematics of the last q, is the goal
    pose to within what the final joint error (< 2e-5) moves it through the Jacobian (|J| < 2 m/rad)."""
    exp, lib, r = run
    q_end = r.q[-1].astype(float)
    if exp.mech.name == "delta":
        P = ns.delta_sigma(q_end)["P"]
        assert np.max(np.abs(P - DELTA_GOAL)) < 4e-5
    else:
        assert np.max(np.abs(ns.stewart_sigma(q_end)["pos"] - STEWART_GOAL)) < 4e-5


def test_det_stays_clear_of_singularity_along_the_run(run):
    exp, lib, r = run
    det, st = lib.det(np.ascontiguousarray(r.q))
    assert not np.any(st)
    # 0.0237 to 0.0252 (Delta), 0.0072 to 0.0183 (Stewart), measured: 1e-3 is 7x below the smallest and
    # 1000x the singularity threshold 1e-6
    assert np.min(np.abs(det)) > 1e-3 and len(set(np.sign(det))) == 1


def test_output_paths_match_the_independent_forward_kinematics(run):
    exp, lib, r = run
    q = np.ascontiguousarray(r.q[::50])
    paths = output_paths(exp.mech, lib, q)
    assert list(paths) == ["platform"] and paths["platform"].shape == (len(q), 3)
    ref = np.array([ns.delta_sigma(x)["P"] if exp.mech.name == "delta" else ns.stewart_sigma(x)["pos"]
                    for x in q.astype(float)])
    # both solve the same closures to rounding (the numpy Newton to 1e-14; the C sigma to its 1e-12 m
    # loop tolerance), so 1e-10 m is a margin of 100 over the C's tolerance
    assert np.max(np.abs(paths["platform"] - ref)) < 1e-10


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow     # three ccgen processes (about 3 s each)
def test_cli_simulate_and_plot_draw_the_platform_path(tmp_path):
    csv, fig = tmp_path / "delta.csv", tmp_path / "delta.png"
    r = subprocess.run(CCGEN + ["simulate", "--experiment", "delta", "--output", str(csv), "--plot", str(fig)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    header = csv.read_text().splitlines()[0]
    assert header == "t,q1,q2,q3,qd1,qd2,qd3,u1,u2,u3,status"     # the contract's columns, unchanged
    with_path = _png_size(fig)
    plain, again = tmp_path / "plain.png", tmp_path / "again.png"
    r = subprocess.run(CCGEN + ["plot", str(csv), "--output", str(plain)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(CCGEN + ["plot", str(csv), "--mechanism", "delta", "--output", str(again)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # 3 joint columns at 5 in, plus the path column (0.4 n, at least 1.5 of a joint column) at 110 dpi
    assert _png_size(plain)[0] == 15 * 110
    assert with_path[0] == _png_size(again)[0] == 21 * 110 and with_path[1] == _png_size(plain)[1]


@pytest.mark.slow
def test_cli_plot_refuses_the_wrong_mechanism(tmp_path):
    csv = tmp_path / "delta.csv"
    r = subprocess.run(CCGEN + ["simulate", "--experiment", "delta", "--output", str(csv)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(CCGEN + ["plot", str(csv), "--mechanism", "stewart", "--output", str(tmp_path / "x.png")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "3 coordinates (q1..q3), but stewart has 6" in r.stderr
    assert not (tmp_path / "x.png").exists()


def test_a_safe_region_in_degrees_is_refused_for_prismatic_coordinates(tmp_path):
    """Degrees of a leg length would be converted to 'radians' and compared with metres: refused instead."""
    text = (ROOT / "experiments" / "stewart.toml").read_text(encoding="utf-8")
    bad = tmp_path / "stewart_region.toml"
    bad.write_text(text.replace('law = "pd_simple_gravity"',
                                'law = "pd_simple_gravity"\nsafe_region_deg = [0.8, 1.1, 0.8, 1.1, 0.8, 1.1, '
                                '0.8, 1.1, 0.8, 1.1, 0.8, 1.1]'), encoding="utf-8")
    with pytest.raises(cg.SpecError, match=r"safe_region_deg: s1, s2, s3, s4, s5, s6 is a travel"):
        cg.load_experiment(bad)
