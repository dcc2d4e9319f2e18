"""test_certify_stewart.py - Stewart's interval route: the Krawczyk pose enclosure and the det bound against an independent model."""
from __future__ import annotations

import math
import subprocess
import time

import numpy as np
import pytest
from scipy.optimize import brentq

import numeric_spatial as ns
from helpers import CCGEN, ROOT
from spatial_common import lib_of

from codegen.certification import certify, interval_stewart as S, interval_stewart_beta as SB
from codegen.certification.interval import Interval
from codegen.spec import experiment
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import load

MECH = load("stewart")
GEO = S.geometry(MECH)
EXP = experiment.load(ROOT / "experiments" / "stewart.toml")
SLACK = 1e-12   # the independent Newton stops at |residual| < 1e-14 m: its pose is the exact one to ~1e-14
B, A = ns.stewart_geometry()


def rpy(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), written here from the definition."""
    return np.array([math.atan2(R[2, 1], R[2, 2]), math.asin(-R[2, 0]), math.atan2(R[1, 0], R[0, 0])])


def box(centre, h: float) -> np.ndarray:
    return np.stack([np.asarray(centre) - h, np.asarray(centre) + h], axis=1)


def enclose(centre, h: float):
    """The Krawczyk test over the box of half-width h around `centre`, from the independent model's pose there."""
    sg = ns.stewart_sigma(centre)
    Q = Interval(np.asarray(centre) - h, np.asarray(centre) + h)
    return S.krawczyk(GEO, np.concatenate([sg["pos"], rpy(sg["R"])]), Q), Q


# the home leg directions and the joints' axes, from the independent model's geometry (not the TOML's numbers)
HOME_L = np.array(ns.STEWART["home_position"]) + A - B
X0 = HOME_L / np.linalg.norm(HOME_L, axis=1)[:, None]
AX1 = np.cross([0.0, 0.0, 1.0], X0)
AX1 /= np.linalg.norm(AX1, axis=1)[:, None]          # the universal joints' first axes: horizontal, across the leg
K3 = np.cross(X0[0], AX1[0])                          # leg 1's wrist last axis (platform frame = world at home)


def det_psi_independent(s) -> tuple[float, float]:
    """(|det J6|, |det J6| |cos r2| prod s_i^2 |cos u_i2|) from the independent model's pose at s."""
    sg = ns.stewart_sigma(s)
    n = (sg["pos"] + A @ sg["R"].T - B) / np.asarray(s)[:, None]
    dj6 = abs(np.linalg.det(ns._stewart_jac(sg["pos"], sg["R"])))
    gimbal = np.sqrt(1 - np.sum(n * AX1, axis=1) ** 2)
    wrist = math.sqrt(1 - float(n[0] @ (sg["R"] @ K3)) ** 2)
    return dj6, dj6 * wrist * float(np.prod(np.asarray(s) ** 2 * gimbal))


def test_the_geometry_read_from_the_file_is_the_independent_models():
    assert GEO is not None
    assert np.allclose(GEO.b, B, atol=1e-14) and np.allclose(GEO.a, A, atol=1e-14)
    assert np.allclose(GEO.ax1, AX1, atol=1e-12) and np.allclose(GEO.k3, K3, atol=1e-12)   # TOML to 16 digits
    assert S.geometry(load("delta")) is None


@pytest.mark.parametrize("where", ["home", "goal"])
def test_the_enclosure_holds_the_independent_pose_and_ccgens_sigma(where):
    centre = ns.HOME_S if where == "home" else np.array(EXP.goal)
    enc, Q = enclose(centre, 1e-3)
    assert enc.proved, enc.reason
    P = enc.pose
    rng = np.random.default_rng(24)
    s = centre + rng.uniform(-1e-3, 1e-3, (12, 6))
    s[0], s[1] = centre - 1e-3, centre + 1e-3                    # two corners
    b = S.bounds(GEO, P, Q)
    qp, st = lib_of("stewart").sigma(s)
    assert np.all(st == 0)
    names = list(MECH.coordinates)
    for k, sk in enumerate(s):
        sg = ns.stewart_sigma(sk)
        x = np.concatenate([sg["pos"], rpy(sg["R"])])
        assert np.all(x >= P.lo - SLACK) and np.all(x <= P.hi + SLACK), (k, x, P.lo, P.hi)
        for name, iv in b.passive.items():                      # ccgen's passive coordinates in their enclosures
            v = qp[k, names.index(name)]
            assert iv.lo - SLACK <= v <= iv.hi + SLACK, (name, v, iv.lo, iv.hi)
    # tight: the enclosure's half-widths within 1.5x of the pose's linearised spread |dx/ds| h (measured 1.25x)
    sg = ns.stewart_sigma(centre)
    x = np.concatenate([sg["pos"], rpy(sg["R"])])
    dx = np.array([(np.concatenate([ns.stewart_sigma(centre + 1e-6 * e)["pos"],
                                    rpy(ns.stewart_sigma(centre + 1e-6 * e)["R"])]) - x) / 1e-6 for e in np.eye(6)]).T
    assert np.all((P.hi - P.lo) / 2 <= 1.5 * np.abs(dx).sum(axis=1) * 1e-3)      # differencing error ~1e-6 relative


def test_det_enclosure_holds_sampled_values_and_lib_det_is_the_product():
    centre = np.array(EXP.goal)
    enc, Q = enclose(centre, 1e-3)
    b = S.bounds(GEO, enc.pose, Q)
    assert b.dominant and b.det_j6.hi < 0 < b.abs_det_psi.lo
    rng = np.random.default_rng(7)
    s = centre + rng.uniform(-1e-3, 1e-3, (10, 6))
    det, st = lib_of("stewart").det(s)
    assert np.all(st == 0)
    for k, sk in enumerate(s):
        dj6, dpsi = det_psi_independent(sk)
        assert -b.det_j6.hi <= dj6 <= -b.det_j6.lo
        assert b.abs_det_psi.lo <= abs(det[k]) <= b.abs_det_psi.hi
        # ccgen's det psi_q' (15 x 15, on its loop equations) is the product: rounding of two LU's, ~1e-15
        assert det[k] == pytest.approx(dpsi, rel=1e-12)


def test_a_box_too_wide_is_not_proved():
    enc, _ = enclose(ns.HOME_S, 5e-3)
    assert not enc.proved and enc.pose is None and "contract" in enc.reason


def classical_singularity() -> np.ndarray:
    """Leg lengths of the platform at (0, 0, 0.9) turned about the vertical axis to where det J6 = 0 (the
    independent model's Jacobian, bisected)."""
    def det(yaw: float) -> float:
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return float(np.linalg.det(ns._stewart_jac(np.array([0.0, 0.0, 0.9]), R)))
    assert det(math.radians(80.0)) < 0 < det(math.radians(100.0))     # measured: -0.0022 and 0.0017
    yaw = brentq(det, math.radians(80.0), math.radians(100.0), xtol=1e-14)   # 90 deg: the classical case
    c, s = math.cos(yaw), math.sin(yaw)
    return ns.stewart_lengths(np.array([0.0, 0.0, 0.9]), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


def report(region: np.ndarray, exp=EXP) -> dict:
    """certify's Stewart route (what certify.certify returns for this mechanism, without its derivation)."""
    return certify.certify_stewart_interval(exp, lib_of("stewart"), GEO, region, tuple(region.ravel()), 2, 1, None,
                                            time.perf_counter())


STEWART = ns.Spatial("stewart")


def numeric_dg_norm(s: np.ndarray, h: float = 1e-6) -> float:
    """||dg/dq||_2 of the independent model, g differenced centrally (error: h^2 |g'''| / 6 ~ 1e-9 and
    eps |g| / h ~ 1e-8 N/m, for |g| ~ 50 N and |dg/dq| ~ 1e3 N/m)."""
    cols = []
    for e in np.eye(6):
        cols.append((STEWART.model(s + h * e, np.zeros(6))["g"] - STEWART.model(s - h * e, np.zeros(6))["g"]) / (2 * h))
    J = np.stack(cols, axis=1)
    return float(np.linalg.norm(0.5 * (J + J.T), 2))


def test_the_conditions_prove_a_1mm_box_at_the_goal():
    region = box(EXP.goal, 1e-3)
    rep = SB.conditions(GEO, lib_of("stewart"), region, MECH.singular_det_tol, MECH.coordinates, min(EXP.kp))
    assert rep["sigma_exists"] and rep["singularity_free"]
    assert 0 < rep["min_abs_det_lower_bound"] <= rep["sampled"]["min_abs_det"]
    assert rep["beta_status"] == "proved" and rep["beta_upper"] < min(EXP.kp), rep["reasons"]
    # beta_upper covers the independent model's |dg/dq| at random points and two corners of the box
    rng = np.random.default_rng(11)
    s = region[:, 0] + rng.random((6, 6)) * (region[:, 1] - region[:, 0])
    norms = [numeric_dg_norm(sk) for sk in np.vstack([s, region[:, 0], region[:, 1]])]
    assert max(norms) <= rep["beta_upper"]
    # ccgen's sampled maximum is the independent model's over the box to 1% (the grid holds the corners)
    assert max(norms) <= rep["sampled"]["beta_sampled"] * 1.01


@pytest.mark.slow     # a full `ccgen certify` (derivation ~5 s, the level set's 37,500 boundary points ~5 s)
def test_ccgen_certify_certifies_the_1mm_box_and_exits_0():
    region = ",".join(repr(float(v)) for v in box(EXP.goal, 1e-3).ravel())
    run = subprocess.run(CCGEN + ["certify", str(ROOT / "experiments" / "stewart.toml"), "--region", region,
                                  "--trials", "2", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    import json
    rep = json.loads(run.stdout)
    assert rep["route"] == "interval" and rep["certified"] and rep["beta_upper"] < rep["kp_min"]
    assert rep["level_set"]["c2"] > 0 and rep["level_set"]["converged"] == 2


def test_beta_above_kp_is_refused():
    import dataclasses
    low = dataclasses.replace(EXP, kp=(900.0,) * 6)       # below the sampled |dg/dq| ~ 1015 N/m
    rep = report(box(EXP.goal, 1e-4), low)
    assert rep["sigma_exists"] and rep["singularity_free"] and not rep["certified"]
    assert rep["beta_upper"] > 900.0 and any("does not exceed" in r for r in rep["reasons"])
    assert rep["level_set"]["c2"] is None
    from codegen.certification import certify as cert
    text = cert.text_report(rep, low)             # leg lengths in m: the gains and beta are in N/m
    assert "(b) beta_upper (N/m)" in text and "(c) k_p,min (N/m)" in text


def test_a_wide_box_and_a_singular_box_are_refused():
    wide = report(box(EXP.goal, 1e-2))
    assert not wide["sigma_exists"] and not wide["certified"] and math.isnan(wide["min_abs_det_lower_bound"])
    assert any("Krawczyk" in r for r in wide["reasons"])
    s_star = classical_singularity()
    singular = report(box(s_star, 5e-4))      # ccgen's sigma does not reach it from its reference: refused
    assert not singular["singularity_free"] and not singular["certified"] and singular["reasons"]
    # started at the singular pose itself, the test cannot contract (J is singular there)
    for h in (5e-4, 1e-5):
        enc = S.krawczyk(GEO, np.array([0.0, 0.0, 0.9, 0.0, 0.0, math.pi / 2]), Interval(s_star - h, s_star + h))
        assert not enc.proved and enc.pose is None, h


@pytest.mark.parametrize("region, what", [((0.9, 0.91) * 5, "expected 12 numbers"),
                                          ((0.91, 0.9) + (0.9, 0.91) * 5, "must exceed")])
def test_malformed_regions_are_refused(region, what):
    with pytest.raises(SpecError, match=what):
        certify.certify(EXP, region, trials=2)


def test_a_non_finite_region_is_refused():
    with pytest.raises(SpecError, match="finite"):
        report(np.array([[0.9, math.inf]] + [[0.9, 0.91]] * 5))
