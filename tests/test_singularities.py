"""test_singularities.py - `ccgen singularities`: Figure 6 of the RPDR vs hand-computed elbows and the compiled C."""
from __future__ import annotations

import json
import math
import subprocess
import tomllib

import numpy as np
import pytest

from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: singularity scans and their CLI


# The model sheet's parameters (§3-4), typed in here by hand: nothing from the derivation.
A1 = A2 = 0.2794
A3 = A4 = 0.3048
C = 0.3048
SHEET_TYPE2_DEG = [(56.94, 123.06), (-56.94, 236.94)]


def elbow_gap(q_deg) -> np.ndarray:
    """d = F's elbow − E's elbow for rows of (q1, q2) in degrees, m (link-2 elbow minus link-1 elbow)."""
    q = np.radians(np.asarray(q_deg, dtype=float).reshape(-1, 2))
    ea = np.column_stack([A1 * np.cos(q[:, 0]), A1 * np.sin(q[:, 0])])
    eb = np.column_stack([C + A2 * np.cos(q[:, 1]), A2 * np.sin(q[:, 1])])
    return eb - ea


def gap_gradient(q_rad: np.ndarray) -> np.ndarray:
    """∇_q |d|² (m²/rad) for rows of q in rad, by hand."""
    d = elbow_gap(np.degrees(q_rad))
    q1, q2 = q_rad[:, 0], q_rad[:, 1]
    return 2 * np.column_stack([d[:, 0] * A1 * np.sin(q1) - d[:, 1] * A1 * np.cos(q1),
                                -d[:, 0] * A2 * np.sin(q2) + d[:, 1] * A2 * np.cos(q2)])


@pytest.fixture(scope="module")
def result():
    from codegen.spec import mechanism
    from codegen.certification.singularities import analyse
    return analyse(mechanism.load("rpdr"))[0]


def vertices(lines) -> np.ndarray:
    return np.array([v for line in lines for v in line], dtype=float).reshape(-1, 2)


def in_box_d(pts: np.ndarray) -> np.ndarray:
    return (np.abs(pts[:, 0]) <= 30.0) & (pts[:, 1] >= 120.0) & (pts[:, 1] <= 180.0)


# ---- type 2 ------------------------------------------------------------------

def test_type2_points_match_sheet_and_close_the_elbows(result):
    pts = sorted(map(tuple, result["type2_points"]), key=lambda p: -p[0])
    assert len(pts) == 2
    for got, want in zip(pts, SHEET_TYPE2_DEG):
        # the sheet quotes the points to 0.01 deg
        assert abs(got[0] - want[0]) <= 0.01 and abs(got[1] - want[1]) <= 0.01, (got, want)
    # Newton stops at |d| ~ 1e-16 m; 1e-9 m leaves room for the degree round trip (~1e-15 rad)
    assert np.all(np.linalg.norm(elbow_gap(pts), axis=1) < 1e-9)
    # a1 = a2: the elbows meet where q1 + q2 = 180 deg and 2 a1 cos q1 = c (isosceles triangle)
    q1 = math.degrees(math.acos(C / (2 * A1)))
    exact = [(q1, 180.0 - q1), (-q1, 180.0 + q1)]
    # the Newton solution to ~1e-10 rad is ~1e-8 deg
    assert np.allclose(pts, exact, rtol=0, atol=1e-8), (pts, exact)
    assert result["no_assembly_points"] and result["type2_curves"] == []


# ---- type 1 and the no-assembly boundary ----------------------------------------------

def test_type1_vertices_are_stretched(result):
    v = vertices(result["type1_curves"])
    assert len(v) > 1000
    gap = np.linalg.norm(elbow_gap(v), axis=1)
    # refined to rounding (~1e-16 m); 1e-9 m allows for the degree conversion and the sheet's rounding-free inputs
    assert np.max(np.abs(gap - (A3 + A4))) < 1e-9
    # the command's own residual of f = |d|^2 - (a3 + a4)^2: a few ulps of |d|^2 ~ 0.37 m^2
    assert result["residuals"]["type1_max_abs_f_m2"] < 1e-14


def test_no_assembly_boundary_is_the_stretched_curve(result):
    v = vertices(result["no_assembly_boundary"])
    assert len(v) > 1000
    d = elbow_gap(v)
    l2 = (d ** 2).sum(axis=1)
    a, b, cc = 2 * A4 * d[:, 0], 2 * A4 * d[:, 1], A3 ** 2 - A4 ** 2 - l2
    # the sheet's margin A^2 + B^2 - C^2 (about 0.28 m^4 at most): zero to rounding, 1e-12 m^4 generous
    assert np.max(np.abs(a ** 2 + b ** 2 - cc ** 2)) < 1e-12
    # for a3 = a4 it coincides with type 1 (same 1e-9 m reason as above)
    assert np.max(np.abs(np.sqrt(l2) - (A3 + A4))) < 1e-9


def test_curves_are_dense_ordered_and_split_at_the_range_edges(result):
    for key in ("type1_curves", "no_assembly_boundary"):
        assert result[key]
        for line in result[key]:
            a = np.array(line)
            # marching squares on a 0.5 deg grid: consecutive vertices share a cell, so at most 0.71 deg apart
            assert np.max(np.hypot(*np.diff(a, axis=0).T)) <= 1.0
            assert np.all(a[:, 0] >= -180.0) and np.all(a[:, 0] <= 180.0)
            assert np.all(a[:, 1] >= 0.0) and np.all(a[:, 1] <= 360.0)
            if not np.array_equal(a[0], a[-1]):       # an open polyline ends exactly on a range edge
                for end in (a[0], a[-1]):
                    assert abs(end[0]) == 180.0 or end[1] in (0.0, 360.0), end


def test_type1_curves_are_complete(result):
    """Every stretched configuration on a set of q2 lines, found by brentq on the hand formula, is on a polyline."""
    from scipy.optimize import brentq

    segs = [np.array(line) for line in result["type1_curves"]]
    f = lambda q1, q2: float(np.linalg.norm(elbow_gap([[q1, q2]]))) - (A3 + A4)  # noqa: E731
    found = 0
    for q2 in np.arange(3.0, 360.0, 7.0):
        q1s = np.linspace(-180.0, 180.0, 3601)
        vals = np.linalg.norm(elbow_gap(np.column_stack([q1s, np.full_like(q1s, q2)])), axis=1) - (A3 + A4)
        for k in np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]:
            root = np.array([brentq(f, q1s[k], q1s[k + 1], args=(q2,), xtol=1e-12), q2])
            dist = min(_segment_distance(root, s) for s in segs)
            # chords 0.7 deg long on a curve of radius > 20 deg deviate by < 0.01 deg from it
            assert dist < 0.02, (root, dist)
            found += 1
    assert found > 50


def _segment_distance(p: np.ndarray, line: np.ndarray) -> float:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def test_box_d_is_singularity_free(result):
    assert not np.any(in_box_d(vertices(result["type1_curves"])))
    assert not np.any(in_box_d(vertices(result["no_assembly_boundary"])))
    assert not np.any(in_box_d(np.array(result["type2_points"])))
    assert result["box_D"]["type1_vertices_inside"] == 0 and result["box_D"]["type2_points_inside"] == 0


# ---- the compiled C agrees --------------------------------------------------------

def test_compiled_c_agrees_at_the_type1_curve(result, lib):
    v = np.radians(vertices(result["type1_curves"])[::7])
    g = gap_gradient(v)
    n = g / np.linalg.norm(g, axis=1)[:, None]
    step = 1e-7                                        # rad, along ∇|d|²: outward is away from the workspace
    det_in, st_in = lib.det(v - step * n)
    assert np.all(np.isfinite(det_in))
    # just inside: |d| = a3 + a4 - eps with eps <= (a1 + a2) step, so the links are straight to within
    # 2 sqrt(eps / a3) rad and |det| = a3 a4 |sin| is at most 2 a3 a4 sqrt((a1 + a2) step / a3)
    # (x1.1 for the linearisation)
    bound = 1.1 * 2 * A3 * A4 * math.sqrt((A1 + A2) * step / A3)
    assert np.max(np.abs(det_in)) < bound, (np.max(np.abs(det_in)), bound)
    # far from it, in the box D, det is two orders of magnitude larger (0.07 vs < 9e-5)
    det_d, st_d = lib.det(np.radians([[0.0, 150.0]]))
    assert st_d[0] == 0 and abs(det_d[0]) > 100 * bound
    _, st_out = lib.sigma(v + step * n)
    assert np.all(st_out == 2)                          # NO_ASSEMBLY


# ---- a mechanism with l_a != l_b: type 2 becomes curves -------------------------------------

def test_unequal_links_give_type2_curves():
    from codegen.spec import mechanism
    from codegen.certification.singularities import analyse

    data = tomllib.loads((ROOT / "codegen" / "mechanisms" / "rpdr.toml").read_text())
    data["name"] = "rpdr_short4"
    a4 = 0.25
    data["link"][3]["length"] = a4
    res = analyse(mechanism.parse(data, "rpdr_short4.toml"))[0]
    assert res["type2_points"] == [] and res["type2_curves"]
    gap1 = np.linalg.norm(elbow_gap(vertices(res["type1_curves"])), axis=1)
    gap2 = np.linalg.norm(elbow_gap(vertices(res["type2_curves"])), axis=1)
    # the same 1e-9 m as for the RPDR: refined to rounding
    assert np.max(np.abs(gap1 - (A3 + a4))) < 1e-9
    assert np.max(np.abs(gap2 - (A3 - a4))) < 1e-9
    # σ stops existing on both circles: the boundary is their union
    gb = np.linalg.norm(elbow_gap(vertices(res["no_assembly_boundary"])), axis=1)
    assert np.max(np.minimum(np.abs(gb - (A3 + a4)), np.abs(gb - (A3 - a4)))) < 1e-9
    assert res["counts"]["no_assembly_boundary_vertices"] == \
        res["counts"]["type1_vertices"] + res["counts"]["type2_vertices"]


# ---- the command line ---------------------------------------------------------------

def run(*args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([*CCGEN, "singularities", *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def test_cli_writes_json_and_png(tmp_path):
    out, fig = tmp_path / "sub" / "sing.json", tmp_path / "fig6.png"
    proc = run("rpdr", "--output", out, "--plot", fig, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text(encoding="utf-8"))
    for key in ("type1_curves", "type2_points", "no_assembly_boundary"):
        assert data[key], key
    assert len(data["type2_points"]) == 2 and data["mechanism"] == "rpdr"
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []   # no temporary files left


def test_cli_quiet_prints_nothing(tmp_path):
    proc = run("rpdr", "--output", tmp_path / "sing.json", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == "" and (tmp_path / "sing.json").exists(), proc.stderr


@pytest.mark.parametrize("spec, message", [("rrr3", "supports"), ("fourbar", "supports"),
                                           ("no_such_mechanism", "unknown mechanism")])
def test_cli_bad_mechanism_exits_2(tmp_path, spec, message):
    out = tmp_path / "sing.json"
    proc = run(spec, "--output", out, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_cli_output_directory_exits_2(tmp_path):
    proc = run("rpdr", "--output", tmp_path, cwd=tmp_path)
    assert proc.returncode == 2 and "directory" in proc.stderr
