"""test_certify.py - Theorem 2.1 certification: the interval bound is rigorous and tight, failures are caught."""
from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
import sympy as sp

from helpers import CCGEN, ROOT
from codegen.certification.interval import Evaluator, Interval

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: interval certification runs

PAPER = ROOT / "experiments" / "paper.toml"
KEYS = {"region_deg", "singularity_free", "sigma_exists", "min_abs_det", "beta_upper", "beta_sampled",
        "kp_min", "certified", "level_set", "reasons"}


def strict_json(text: str):
    """json.loads refusing NaN, Infinity and -Infinity: RFC 8259 has no such numbers (Python accepts them)."""
    def refuse(name: str):
        raise ValueError(f"invalid JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def certify(args, tmp_path=None):
    run = subprocess.run(CCGEN + ["certify", *args, "--json", "--trials", "6"], capture_output=True, text=True)
    return run.returncode, (strict_json(run.stdout) if run.stdout.strip() else None), run.stderr


@pytest.fixture(scope="module")
def paper():
    code, rep, err = certify([str(PAPER)])
    assert rep is not None, err
    return code, rep


def fd_gravity_jacobian(lib, q, h=1e-6):
    """∂g/∂q by central differences of the compiled g(q): an independent route (error ~h² g''' + eps/h)."""
    cols = []
    for k in range(q.shape[1]):
        e = np.zeros(q.shape[1])
        e[k] = h
        gp, sp_ = lib.gravity(q + e)
        gm, sm = lib.gravity(q - e)
        assert (sp_ == 0).all() and (sm == 0).all()
        cols.append((gp - gm) / (2 * h))
    return np.stack(cols, axis=2)


def test_paper_box_is_certified(paper):
    code, rep = paper
    assert code == 0 and rep["certified"] and KEYS <= rep.keys()
    assert rep["region_deg"] == [-30.0, 30.0, 120.0, 180.0]
    assert rep["singularity_free"] and rep["sigma_exists"]
    assert rep["kp_min"] == 10.0
    assert rep["beta_sampled"] <= rep["beta_upper"] <= 1.10 * rep["beta_sampled"]   # the 10%
    assert 0 < rep["min_abs_det_lower_bound"] <= rep["min_abs_det"]


def test_beta_sampled_matches_finite_differences_and_peaks_at_the_corner(paper, lib):
    """β_sampled agrees with an FD Jacobian of the compiled g, and the maximum is at (30°, 120°) (sheet §7)."""
    _, rep = paper
    q1, q2 = np.meshgrid(np.radians(np.linspace(-30, 30, 61)), np.radians(np.linspace(120, 180, 61)))
    q = np.column_stack([q1.ravel(), q2.ravel()])
    norms = np.linalg.norm(fd_gravity_jacobian(lib, q), ord=2, axis=(1, 2))
    i = int(np.argmax(norms))
    assert np.allclose(np.degrees(q[i]), [30.0, 120.0])
    assert abs(norms[i] - rep["beta_sampled"]) < 1e-6 * rep["beta_sampled"]   # FD error ~1e-9 relative


def test_bound_holds_at_random_points_and_local_maxima(paper, lib):
    """The rigorous bound is never below ‖∂g/∂q‖₂ anywhere we look, including a local maximisation."""
    from scipy.optimize import minimize
    _, rep = paper
    rng = np.random.default_rng(3)
    q = np.radians(np.column_stack([rng.uniform(-30, 30, 3000), rng.uniform(120, 180, 3000)]))
    norms = np.linalg.norm(fd_gravity_jacobian(lib, q), ord=2, axis=(1, 2))
    assert norms.max() <= rep["beta_upper"]
    bounds = [(math.radians(-30), math.radians(30)), (math.radians(120), math.radians(180))]
    f = lambda x: -np.linalg.norm(fd_gravity_jacobian(lib, x[None, :])[0], ord=2)  # noqa: E731
    best = minimize(f, q[np.argmax(norms)], bounds=bounds, method="L-BFGS-B")
    assert -best.fun <= rep["beta_upper"]
    assert -best.fun >= rep["beta_sampled"] * (1 - 1e-6)   # the grid includes the corner maximum


def test_goal_on_the_boundary_gives_an_empty_level_set(paper):
    """The paper's goal (30°, 180°) is a corner of D, so no positive level set fits in D: reported, not hidden."""
    _, rep = paper
    assert rep["level_set"]["c2"] == 0.0
    assert "boundary" in rep["level_set"]["reason"]
    assert any("boundary" in r for r in rep["reasons"])


def test_interior_goal_level_set_runs_converge(tmp_path):
    exp = tmp_path / "center.toml"
    exp.write_text(PAPER.read_text().replace("goal_deg = [30.0, 180.0]", "goal_deg = [0.0, 150.0]"))
    code, rep, err = certify([str(exp)])
    assert code == 0, err
    level = rep["level_set"]
    assert level["c2"] > 0
    assert level["trials"] == 6 and level["converged"] == 6 and level["stayed_inside"] == 6
    assert all(r["W0"] < level["c2"] for r in level["runs"])


def test_low_gain_fails_certification(tmp_path):
    exp = tmp_path / "low.toml"
    exp.write_text(PAPER.read_text().replace("kp = [10.0, 10.0]", "kp = [10.0, 5.0]"))
    code, rep, _ = certify([str(exp)])
    assert code == 1 and not rep["certified"]
    assert rep["singularity_free"] and rep["kp_min"] == 5.0 < rep["beta_upper"]
    assert any("does not exceed beta" in r for r in rep["reasons"])


def test_region_with_a_type2_point_fails(tmp_path):
    """(56.94°, 123.06°) is a type-2 singularity (sheet §3): a box around it cannot be certified."""
    code, rep, _ = certify([str(PAPER), "--region=40,70,110,140"])
    assert code == 1 and not rep["certified"] and not rep["singularity_free"]
    assert rep["min_abs_det_lower_bound"] < 1e-4


def test_singular_region_is_valid_json_with_a_reason():
    """Issue 11 item 9: the bound is infinite over a box around the type-2 point; it used to print Infinity."""
    code, rep, err = certify([str(PAPER), "--region=55,58,122,124"])     # strict parse inside
    assert code == 1 and rep is not None, err
    assert rep["beta_upper"] is None
    assert "singular configuration" in rep["beta_upper_reason"]
    assert not rep["certified"] and any("no finite bound" in r for r in rep["reasons"])


@pytest.mark.parametrize("region", ["1,2,3", "a,b,c,d", "30,-30,120,180", "nan,1,2,3"])
def test_bad_region_exits_2(region):
    code, _, err = certify([str(PAPER), f"--region={region}"])
    assert code == 2 and "--region" in err


def test_interval_arithmetic_encloses_samples():
    """Random expressions of the kinds the model uses: every sampled value lies in the computed enclosure."""
    x, y = sp.symbols("x y", real=True)
    exprs = [sp.sin(x) * sp.cos(y) + x**2, sp.atan2(y + 2, x - 3) + sp.acos(sp.Max(-1, sp.Min(1, x / 4))),
             sp.sqrt(x**2 + y**2 + 1) / (2 + sp.cos(x * y)), (x - y) ** 3 - sp.exp(-x**2) * y,
             sp.cos(x + y) ** 2 + sp.sin(x - y) ** 2]
    rng = np.random.default_rng(7)
    lo = rng.uniform(-3, 3, (200, 2))
    hi = lo + rng.uniform(0, 1.5, (200, 2))
    ev = Evaluator({x: Interval(lo[:, 0], hi[:, 0]), y: Interval(lo[:, 1], hi[:, 1])}, {})
    for e in exprs:
        enc = ev(e)
        f = sp.lambdify((x, y), e, "numpy")
        for _ in range(50):
            t = rng.random((200, 2))
            pts = lo + t * (hi - lo)
            v = f(pts[:, 0], pts[:, 1])
            if e.has(sp.atan2):   # atan2's enclosure is on the box's contiguous branch: equal mod 2π
                v = v + 2 * np.pi * np.round((enc.mid() - v) / (2 * np.pi))
            assert np.all(v >= enc.lo) and np.all(v <= enc.hi), e


def test_the_delta_takes_the_three_leg_interval_route(tmp_path):
    """The planar interval bounds need the reduced expressions, which a spatial mechanism does not have; the
    Delta (a closed-form sigma of the three-leg class) is proved by interval_delta.py instead
    (tests/test_certify_delta.py checks its numbers), here with k_p = 2 over [-10, 10] deg per motor."""
    exp = tmp_path / "delta.toml"
    exp.write_text('mechanism = "delta"\n[initial]\nq = [0.0, 0.0, 0.0]\nqdot = [0.0, 0.0, 0.0]\n'
                   '[controller]\nlaw = "pd_simple_gravity"\ngoal = [0.3, 0.2, 0.1]\nkp = [2.0, 2.0, 2.0]\n'
                   'kv = [0.6, 0.6, 0.6]\nrate_hz = 1000.0\nvelocity = "exact"\n[plant]\nstep_s = 1e-4\n'
                   '[run]\nduration_s = 0.5\n', encoding="utf-8")
    code, rep, err = certify([str(exp), "--region=-10,10,-10,10,-10,10"])
    assert code == 0 and "Traceback" not in err
    assert rep["route"] == "interval" and rep["certified"] is True and rep["beta_upper"] < 2.0
    assert any("goal lies outside the region" in r for r in rep["reasons"])     # goal (17, 11, 6) deg: no level set
