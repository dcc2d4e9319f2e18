"""test_singularities_delta.py - `ccgen singularities delta`: the 3D map checked against an independent mpmath model."""
from __future__ import annotations

import json
import math
import subprocess

import mpmath as mp
import numpy as np
import pytest

import mp_delta as md
from helpers import CCGEN, ROOT

# A 60-degree box holding all three kinds (the fold, type 1 and gimbal lock), so one run (~3 s) serves every test.
BOX = (120.0, 180.0, 30.0, 90.0, -30.0, 30.0)
ONE_NRAD_DEG = math.degrees(1e-9)


def run(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    # cwd ROOT: the built-in's compiled library is cached in ROOT/build, as the other analysis tests do
    return subprocess.run([*CCGEN, "singularities", *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def mapped(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sing3d")
    out, fig = tmp / "sing.json", tmp / "map.png"
    proc = run("delta", "--output", out, "--plot", fig, "--region", ",".join(str(x) for x in BOX))
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text(encoding="utf-8")), fig, proc.stderr


def _sample(rows: list, n: int) -> list:
    step = max(1, len(rows) // n)
    return list(range(0, len(rows), step))[:n]


def test_cli_writes_the_map_with_units_and_a_small_png(mapped):
    data, fig, err = mapped
    assert data["mechanism"] == "delta" and data["units"]["angles"] == "deg"
    assert data["region_deg"] == list(BOX) and data["grid_step_deg"] == 1.0
    for kind in ("type2", "type1", "gimbal_lock"):
        assert data[kind]["count"] == len(data[kind]["points"]) == len(data[kind]["branch"]) > 0, kind
        pts = np.array(data[kind]["points"])
        assert np.all((pts >= np.array(BOX[::2]) - 1e-9) & (pts <= np.array(BOX[1::2]) + 1e-9)), kind
    assert "type-2" in err and "grid slab" in err          # the summary and the progress lines
    png = fig.read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and 20_000 < len(png) < 150_000


def test_geometry_agrees_with_the_independent_model():
    """The module's numpy disc (read from the file through the kinematics) against mp_delta's at random points."""
    from codegen.certification.maps3d import delta as sd
    from codegen.spec import mechanism
    g = sd.geometry(mechanism.load("delta"))
    assert g is not None
    rng = np.random.default_rng(11)
    th = rng.uniform(-180, 180, size=(20, 3))
    got = sd.spheres(g, np.radians(th))["disc"]
    want = np.array([float(md.spheres(list(p))[0]) for p in th])
    # both are L_f^2 - |x|^2 of a few-term construction in m^2 (~0.3): float64 rounding with |x0| up to ~10 L
    assert np.allclose(got, want, rtol=1e-9, atol=1e-11)


def test_type2_points_lie_on_the_fold_and_are_singular(mapped):
    data, _, _ = mapped
    t2 = data["type2"]
    for k in _sample(t2["points"], 30):
        p = t2["points"][k]
        assert md.near_fold(p, ONE_NRAD_DEG), p        # disc changes sign within 1e-9 rad of the point
        roots = md.roots(p, clamp=True)
        # at the fold the two roots meet: phi_p's sigma_min ~ sqrt(|disc|) ~ 1e-8 there against sigma_max ~ 1
        assert md.sigma_ratio(p, roots[0]) <= 1e-6, p
        z = float((roots[0][2] + roots[1][2]) / 2)
        assert abs(z) < 1e-9 or t2["branch"][k] == (0 if z < 0 else 1)     # within 1e-9 m of the base: either


def test_fold_points_found_independently_are_covered(mapped):
    data, _, _ = mapped
    fold = md.fold_on_lines(BOX[::2], BOX[1::2], n_lines=40, seed=5)
    assert fold.shape[0] >= 10                          # the box was chosen to hold the fold
    pts = np.array(data["type2"]["points"])
    dist = np.min(np.linalg.norm(fold[:, None, :] - pts[None, :, :], axis=-1), axis=1)
    assert np.mean(dist <= 1.0) >= 0.8, np.sort(dist)[-5:]


def test_type1_points_have_a_forearm_normal_to_its_elbow_motion(mapped):
    data, _, _ = mapped
    t1 = data["type1"]
    for k in _sample(t1["points"], 30):
        p, leg, branch = t1["points"][k], t1["leg"][k] - 1, t1["branch"][k]
        # the branch is the platform's side of the base plane; a platform within 1e-9 m of it may carry either label
        cands = [P for P in md.roots(p, clamp=True) if abs(float(P[2])) < 1e-9 or (0 if P[2] < 0 else 1) == branch]
        # refined to ~1e-14 rad and written to 1e-10 deg (1.7e-12 rad); |d cos / d theta| is O(1), so 1e-9 is margin
        assert min(abs(md.type1_cos(p, P, leg)) for P in cands) <= 1e-9, (p, leg)


def test_gimbal_lock_points_are_singular(mapped):
    data, _, _ = mapped
    gl = data["gimbal_lock"]
    for k in _sample(gl["points"], 12):
        p, leg = gl["points"][k], gl["leg"][k] - 1
        P = min(md.roots(p), key=lambda P: md.gimbal_sin(p, P, leg))
        assert md.gimbal_sin(p, P, leg) <= 1e-9, p     # 1e-13 at refinement, 1e-10 deg rounding of the point
        assert md.sigma_ratio(p, P) <= 1e-6, p         # phi_p's column of that joint's first angle vanishes


def test_residuals_are_at_rounding_level(mapped):
    data, _, _ = mapped
    r = data["residuals"]
    assert r["type2_max_distance_rad"] < 1e-12 and r["type1_max_distance_rad"] < 1e-12
    assert r["library_check_max_m"] < 1e-9


@pytest.mark.parametrize("region, message", [("1,2,3", "expected 6 numbers"), ("0,a,0,10,0,10", "comma-separated"),
                                             ("0,10,0,10,10,0", "must exceed"), ("0,nan,0,10,0,10", "finite")])
def test_bad_region_is_refused(tmp_path, region, message):
    proc = run("delta", "--output", tmp_path / "s.json", "--region", region)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s.json").exists()


def test_planar_map_refuses_a_region():
    import codegen as cg
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match="region"):
        cg.singularities(cg.load_mechanism("rpdr"), region=(0, 1, 0, 1))


def test_mp_model_fold_is_where_the_roots_meet():
    """The independent model's own consistency: on a bisected fold point disc ~ 0 and phi_p is singular."""
    fold = md.fold_on_lines((120, 30, -30), (180, 90, 30), n_lines=4, seed=2)
    assert fold.shape[0] > 0
    p = fold[0]
    assert abs(md.spheres([mp.mpf(x) for x in p])[0]) < 1e-9     # bisected to 1e-10 deg; |d disc/d theta| ~ 1 m^2/rad


def test_fold_triangles_join_neighbouring_lines_of_one_sheet():
    """Two sheets z = x/10 and z = 20 + x/10 over a 5 x 4 grid: 2 triangles per cell and sheet, none between them."""
    from codegen.figures.singularity_map3d import fold_triangles
    x, y = np.meshgrid(np.arange(5.0), np.arange(4.0), indexing="ij")
    low = np.stack([x.ravel(), y.ravel(), x.ravel() / 10], axis=1)
    pts = np.concatenate([low, low + [0, 0, 20]])[::-1]         # order must not matter
    tris = fold_triangles(pts, np.zeros(2), 1.0)
    assert tris.shape == (2 * 2 * 4 * 3, 3)
    z = pts[tris, 2]
    assert np.all(z.max(axis=1) - z.min(axis=1) < 1)            # each triangle on one sheet
