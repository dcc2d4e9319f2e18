"""test_assembly_rule.py - an assembly rule holds wherever the generated sigma is used, or ccgen says so."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from helpers import CCGEN, DATA, ROOT
import numeric_generic as ng

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: generates and compiles in both assembly modes

WRONG_BRANCH = 12


def _circles(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> list[np.ndarray]:
    """The intersections of two circles (empty when they miss): plain geometry, nothing from ccgen."""
    d = c2 - c1
    dist = math.hypot(*d)
    a = (r1**2 - r2**2 + dist**2) / (2 * dist)
    h2 = r1**2 - a**2
    if dist == 0 or h2 < 0:
        return []
    mid = c1 + a * d / dist
    off = math.sqrt(h2) * np.array([-d[1], d[0]]) / dist
    return [mid + off, mid - off]


def _library(text: str, tmp_path: Path, name: str):
    from codegen.spec import mechanism
    from codegen.pipeline import library_for
    (tmp_path / f"{name}.toml").write_text(text)
    mech = mechanism.load(str(tmp_path / f"{name}.toml"))
    return mech, library_for(mech, generated=tmp_path / "generated", build=tmp_path / "build")


def test_rule_that_no_branch_satisfies_is_refused(tmp_path: Path):
    """The biglide's "end effector above the rail" flips branch where the sliders cross: exit 2, nothing written."""
    (tmp_path / "biglide.toml").write_text((DATA / "biglide.toml").read_text())
    (tmp_path / "in.csv").write_text("q1,q2,qd1,qd2\n0.05660733056869355,0.07639704421155674,0,0\n")
    run = subprocess.run([*CCGEN, "eval", "biglide.toml", "--input", "in.csv", "--output", "out.csv"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    last = run.stderr.strip().splitlines()[-1]          # after the progress lines, one error line
    assert last.startswith("ccgen eval: error:") and "no single branch" in last and "arm1.tip" in last
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "out.csv").exists() and not (tmp_path / "generated" / "biglide").exists()


def test_biglide_by_det_sign_agrees_with_geometry(tmp_path: Path):
    """With a det_sign rule the biglide builds (prismatic independent coordinates, closed form) and its sigma,
    D, C qdot and g agree with circle intersection and the independent Lagrange-multiplier model."""
    text = (DATA / "biglide.toml").read_text().replace('point = "arm1.tip"\naxis = "y"\nsign = 1', "det_sign = 1")
    mech, lib = _library(text, tmp_path, "biglide")
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.8, 0.8, (300, 2))
    qd = rng.uniform(-1.0, 1.0, (300, 2))
    res = lib.model(q, qd)
    checked = 0
    for k in range(len(q)):
        e1, e2 = np.array([-0.3 + q[k, 0], 0.0]), np.array([0.3 + q[k, 1], 0.0])
        tips = _circles(e1, 0.6, e2, 0.6)
        if not tips:
            assert res["status"][k] == 2           # the arms cannot meet: no assembly
            continue
        cands = [np.array([q[k, 0], q[k, 1], math.atan2(*(p - e1)[::-1]), math.atan2(*(p - e2)[::-1])])
                 for p in tips]
        dets = [ng.psi_det(mech, c) for c in cands]
        if min(abs(d) for d in dets) < 1e-3:       # near the singularities the comparison is ill-conditioned
            continue
        assert res["status"][k] == 0
        want = cands[0] if dets[0] > 0 else cands[1]   # det_sign = 1: det psi_q' > 0
        got = res["qp"][k]
        assert all(abs(math.remainder(got[i] - want[i], 2 * math.pi)) < 1e-9 for i in range(4))
        ref = ng.reduced(mech, q[k], qd[k], want)
        # rounding in both routes, amplified by 1/|det| <= 1e3 at most: 1e-9 relative is ample
        assert np.allclose(res["D"][k], ref["D"], rtol=1e-9, atol=1e-12)
        assert np.allclose(res["Cqdot"][k], ref["Cqd"], rtol=1e-9, atol=1e-10)
        assert np.allclose(res["g"][k], ref["g"], rtol=1e-9, atol=1e-10)
        checked += 1
    assert checked > 100


def test_rule_is_checked_at_every_evaluation(tmp_path: Path):
    """A four-bar whose rocker pivot is lowered: on part of the crank's turn both assemblies put the rocker's
    tip below the x axis, so the rule "rocker.tip y > 0" holds on neither. There the C returns WRONG_BRANCH
    and zeros; elsewhere it returns the assembly whose tip is above the axis."""
    text = (ROOT / "codegen" / "mechanisms" / "fourbar.toml").read_text()
    text = text.replace('name = "fourbar"', 'name = "lowbar"').replace("position = [0.4, 0.0]",
                                                                      "position = [0.4, -0.27]")
    assert 'point = "rocker.tip"\naxis = "y"\nsign = 1' in text
    mech, lib = _library(text, tmp_path, "lowbar")
    q = np.linspace(-math.pi, math.pi, 721).reshape(-1, 1)
    res = lib.model(q, np.zeros_like(q))
    pivot = np.array([0.4, -0.27])
    seen = {0: 0, WRONG_BRANCH: 0}
    for k, (th,) in enumerate(q):
        crank_tip = 0.1 * np.array([math.cos(th), math.sin(th)])
        tips = _circles(crank_tip, 0.35, pivot, 0.3)     # the coupler-rocker joint, both assemblies
        ys = sorted(p[1] for p in tips)
        st = int(res["status"][k])
        if ys[-1] < -1e-6:
            assert st == WRONG_BRANCH, f"q = {th}: no assembly has the tip above the axis, status {st}"
            assert not res["qp"][k].any() and not res["D"][k].any() and not res["g"][k].any()
        elif ys[-1] > 1e-6:
            assert st == 0, f"q = {th}: status {st}"
            tip = ng.point_position(mech, res["qp"][k], "rocker", "tip")
            assert tip[1] > 0
        else:
            continue
        seen[st] += 1
    assert seen[0] > 100 and seen[WRONG_BRANCH] > 100


@pytest.mark.parametrize("mode", ["default", "mirror"])
def test_builtin_rules_hold(mode: str, tmp_path: Path):
    """Every built-in's rule holds on its branch across the whole range: no WRONG_BRANCH anywhere."""
    from codegen.runtime.binding import library
    gen = tmp_path / "generated"
    for name in ("fourbar", "slidercrank", "rpdr"):
        subprocess.run([*CCGEN, "generate", "--quiet", "--assembly", mode, "--mechanism", name,
                        "--output-dir", str(gen)], check=True)
        lib = library(name, generated=gen, build=tmp_path / "build")
        n = 2 if name == "rpdr" else 1
        q = np.random.default_rng(0).uniform(-math.pi, math.pi, (5000, n))
        st = lib.model(q, np.zeros_like(q))["status"]
        assert WRONG_BRANCH not in set(st.tolist()), name
        assert (st == 0).sum() > 2000
