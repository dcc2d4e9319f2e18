"""Issue 24 item 2: `ccgen singularities stewart` and the search on a user's spatial mechanism, checked
against independent models (tests/mp_stewart.py in mpmath; a numpy 3-RPS model written here from
tests/data/rps3.toml's header), never against ccgen's own numbers."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import mp_stewart  # noqa: E402

from codegen.certification.maps3d import search  # noqa: E402
from codegen.certification.maps3d import stewart  # noqa: E402
from codegen.spec.errors import SpecError  # noqa: E402
from codegen.spec.mechanism import load  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CCGEN = [sys.executable, "-m", "codegen.cli"]
# a smaller search than the default (52 rays, 241 x 121 and 181 x 181 slices), to stay fast
SLICES = (("yaw-z", 5, (-180.0, 180.0), 2, (-0.6, 0.6), (61, 5)),
          ("roll-pitch", 3, (-90.0, 90.0), 4, (-90.0, 90.0), (31, 31)))


@pytest.fixture(scope="module")
def lib():
    from codegen.pipeline import library_for
    return library_for(load("stewart"))


@pytest.fixture(scope="module")
def found(lib):
    result, data = search.analyse(load("stewart"), lib=lib, n_random=8, slices=SLICES)
    return result, data


def test_every_type2_point_is_singular_by_the_mpmath_model(found):
    result, _ = found
    pts = result["points"]
    assert result["counts"]["from_rays"] >= 6 and result["counts"]["from_slices"] >= 50
    for p in pts:
        assert p["kind"] == "type2"
        pos, rpy = p["pose"]["position_m"], p["pose"]["roll_pitch_yaw_deg"]
        # a float64 pose at a brentq zero: the mpmath ratio is rounding (~1e-16) times the conditioning
        assert mp_stewart.sigma_ratio(pos, rpy) <= 1e-6, p["found_by"]
        L = mp_stewart.leg_lengths(pos, rpy)
        # leg lengths of ~1 m computed in float64 from the same pose: a few ulps
        assert max(abs(mp.mpf(q) - l) for q, l in zip(p["q_m"].values(), L)) <= 1e-12


def test_ray_points_lie_on_their_rays_and_are_first_hits(found):
    result, _ = found
    dirs = np.array(result["search"]["rays"]["direction_vectors"])
    scale = np.array(list(result["search"]["rays"]["scale"].values()))
    assert len(dirs) == 12 + 8 and np.allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-12)  # unit directions
    for p in (p for p in result["points"] if "ray" in p):
        off = np.array(list(p["pose"]["offset"].values()))
        assert np.allclose(off, p["t"] * dirs[p["ray"]] * scale, atol=1e-12)   # the pose is t on its ray
        if p["hit"] == 1:   # no sign change of the mpmath det between the reference and the hit
            home = mp_stewart.det(mp_stewart.HOME, (0, 0, 0))
            for s in np.linspace(0.0, 0.99, 12):
                o = s * off
                pos = [float(mp_stewart.HOME[i]) + o[i] for i in range(3)]
                assert mp_stewart.det(pos, o[3:]) * home > 0


def test_classical_yaw_matches_an_mpmath_bisection(found):
    c = found[0]["classical_check"]
    z = c["at_reference_height"]["z_m"]
    mp_plus, mp_minus = mp_stewart.yaw_singularity(z), mp_stewart.yaw_singularity(z, sign=-1)
    # brentq to 4 eps relative on ~90 deg: 1e-13 deg; 1e-9 leaves room for det's rounding near the zero
    assert abs(c["at_reference_height"]["yaw_plus_deg"] - mp_plus) <= 1e-9
    assert abs(c["at_reference_height"]["yaw_minus_deg"] - mp_minus) <= 1e-9
    for row in c["by_height"][::2]:      # every other height: the mpmath bisection costs ~0.3 s each
        assert abs(row["yaw_plus_deg"] - mp_stewart.yaw_singularity(z + row["dz_m"], tol="1e-15")) <= 1e-9
    # the mpmath model says the yaw does not depend on the height (Fichter's +/-90 deg); so must the output.
    # Bisection to 1e-20 deg at 40 digits: 1e-18 is the bracket's width plus room
    for zz in ("0.35", "1.6"):
        assert abs(mp_stewart.yaw_singularity(zz, tol="1e-20") - 90) < 1e-18
    assert c["independent_of_height"] is True and c["agrees_with_90_deg"] is True


def test_the_library_confirms_the_points(found):
    result, _ = found
    c = result["counts"]
    assert c["library_disagrees"] == 0
    assert c["library_confirmed"] >= 0.8 * c["points"]     # measured 93 % on the default search
    for p in result["points"]:
        if p["library"]["confirmed"]:
            d = p["library"]["det_at_approach"]
            assert abs(d[0]) < abs(d[1]) < abs(d[2])           # the library's det falls towards the point


def test_a_file_whose_geometry_differs_from_the_library_is_refused(lib):
    mech = load("stewart")
    plat = mech.link("platform")
    # leg 2 meets the platform at its point a2 (a loop); move it by 1 cm, as a file edited after generation
    pts = tuple((n, (0.222, 0.212, 0.0)) if n == "a2" else (n, v) for n, v in plat.points)
    moved = dataclasses.replace(plat, points=pts)
    bad = dataclasses.replace(mech, links=tuple(moved if lk.name == "platform" else lk for lk in mech.links))
    with pytest.raises(SpecError, match="reference leg lengths|reference pose"):
        stewart.platform(bad, lib)


@pytest.mark.parametrize("region, message", [((0.5,), "expected 2 numbers"), ((1.2, 0.5), "lower bound"),
                                             ((float("nan"), 1.0), "finite"), ((0.5, 1.0, 2.0), "expected 2 numbers"),
                                             ((1.0, 2.0), "outside")])   # text that is not numbers: the CLI's test
def test_bad_region_is_refused(lib, region, message):
    with pytest.raises(SpecError, match=message):
        search.analyse(load("stewart"), region, lib=lib, n_random=0, slices=SLICES)


def test_region_bounds_the_leg_lengths(lib):
    result, _ = search.analyse(load("stewart"), (0.6, 1.2), lib=lib, n_random=8, slices=SLICES)
    qs = np.array([list(p["q_m"].values()) for p in result["points"]])
    assert len(qs) and qs.min() >= 0.6 and qs.max() <= 1.2


def _cli(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(CCGEN + ["singularities", *args], cwd=ROOT, capture_output=True, text=True)


def test_cli_writes_json_and_plot(tmp_path):
    out, fig = tmp_path / "s.json", tmp_path / "s.png"
    proc = _cli(tmp_path, "stewart", "--output", str(out), "--plot", str(fig), "--region", "0.8,1.1")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["units"]["length"] == "m" and data["units"]["angle"] == "deg"
    assert data["points"] and data["counts"]["points"] == len(data["points"])
    assert {"rays", "slices", "region"} <= set(data["search"]) and data["classical_check"]["independent_of_height"]
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and 10_000 < fig.stat().st_size < 150_000


def test_cli_bad_region_exits_2(tmp_path):
    out = tmp_path / "s.json"
    proc = _cli(tmp_path, "stewart", "--output", str(out), "--region", "1,x")
    assert proc.returncode == 2 and "--region" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


# ---- the generic route on a user's spatial mechanism: tests/data/rps3.toml ------------------------

def rps3_model():
    """From rps3.toml's header: B_i radius 0.4 m at 0, 120, 240 deg, revolute about the tangent t_i (the leg
    stays in the plane through B_i normal to t_i); platform points a_i radius 0.2 m at the same angles; home
    p = (0, 0, 0.5), level. Unknowns (p, w), R = exp([w]); 6 equations: |p + R a_i - B_i|^2 = s_i^2 and
    (p + R a_i - B_i) . t_i = 0."""
    phi = np.radians([0.0, 120.0, 240.0])
    u = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
    t = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], 1)
    B, a = 0.4 * u, 0.2 * u

    def rot(w):
        th = np.linalg.norm(w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.eye(3) if th == 0 else np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K

    def F(x, s):
        W = x[:3] + a @ rot(x[3:]).T - B
        return np.concatenate([np.einsum("ij,ij->i", W, W) - s**2, np.einsum("ij,ij->i", W, t)])

    def J(x, s, h=1e-7):     # central differences: error ~h^2 |F'''| ~ 1e-14, rounding ~eps/h ~ 1e-9
        return np.stack([(F(x + h * e, s) - F(x - h * e, s)) / (2 * h) for e in np.eye(6)], 1)

    def solve(path):
        """Newton continued along the rows of leg lengths `path`, from home; the poses."""
        x, out = np.array([0, 0, 0.5, 0, 0, 0.0]), []
        for s in path:
            for _ in range(30):
                r = F(x, s)
                if np.max(np.abs(r)) < 1e-14:
                    break
                x = x - np.linalg.solve(J(x, s), r)
            assert np.max(np.abs(F(x, s))) < 1e-12
            out.append(x.copy())
        return out
    return J, solve


@pytest.fixture(scope="module")
def rps3():
    mech = load(ROOT / "tests" / "data" / "rps3.toml")
    return mech, search.analyse(mech, n_random=2)[0]


def test_generic_route_states_its_search(rps3):
    mech, result = rps3
    s = result["search"]
    assert result["route"] == "rays in q" and s["rays"]["count"] == 2 * 3 + 2
    assert s["rays"]["max_extent_units"] > 0 and s["rays"]["step_units"] > 0 and "no_assembly_boundary" in s
    assert result["counts"]["no_assembly_boundary"] >= 3 and result["counts"]["points"] == len(result["points"])


def test_generic_boundaries_are_folds_by_an_independent_model(rps3):
    """Each no-assembly boundary the library reports is a fold of the independent model: its constraint
    Jacobian's sigma_min^2, linear in the distance to a fold, extrapolates to 0 at the reported point."""
    mech, result = rps3
    J, solve = rps3_model()
    q0 = search.reference_q(mech)
    checked = 0
    for p in result["points"]:
        if p["kind"] != "no_assembly_boundary":
            continue
        q1 = np.array(p["q_si"])
        ts = p["t"] - np.array([6e-3, 4e-3, 2e-3])          # units inside the boundary
        path = [q0 + (q1 - q0) * s for s in np.concatenate([np.linspace(0, 1, 80)[:-1] * ts[0], ts]) / p["t"]]
        poses = solve(path)[-3:]
        smin2 = [np.linalg.svd(J(x, s), compute_uv=False)[-1] ** 2 for x, s in zip(poses, path[-3:])]
        slope, icpt = np.polyfit(ts, smin2, 1)
        assert slope < 0                                    # sigma_min falls towards the boundary
        # the library's sigma stops within ~3e-4 units of its fold (measured); the fit's curvature error
        # over 2e-3..6e-3 units is below that
        assert abs(-icpt / slope - p["t"]) < 1e-3, p["found_by"]
        checked += 1
    assert checked >= 3


def test_cli_on_a_users_spatial_file(tmp_path):
    out, fig = tmp_path / "r.json", tmp_path / "r.png"
    proc = _cli(tmp_path, str(ROOT / "tests" / "data" / "rps3.toml"), "--output", str(out), "--plot", str(fig),
                "--region", "0.3,0.8")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["route"] == "rays in q" and data["search"]["region"]["bounds"] == [[0.3, 0.8]] * 3
    assert all(0.3 <= v <= 0.8 for p in data["points"] for v in p["q"].values())   # m: all three are prismatic
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "rays" in proc.stderr           # progress on stderr, and none with --quiet
    quiet = _cli(tmp_path, str(ROOT / "tests" / "data" / "rps3.toml"), "--output", str(out), "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == ""
    bad = _cli(tmp_path, str(ROOT / "tests" / "data" / "rps3.toml"), "--output", str(out), "--region", "0.3,0.8,1")
    assert bad.returncode == 2 and "--region" in bad.stderr and "Traceback" not in bad.stderr
