"""test_certify_delta.py - `ccgen certify` on the Delta by interval arithmetic (issue 24 item 3), checked by an independent model.

The expected values come from tests/numeric_spatial.py (its own closed-form σ and g, not ccgen's code):
‖∂g/∂q‖₂ by central differences of its g, maximised by random points and Nelder-Mead; |det ψ_q'| from its
forearms C_i − B_i and the motor axes t_i (for the Delta, (ω_1 × ω_2)·a_i = ±|t_i × a_i|, the universal's
first axis being the motor's and its second normal to both); whether σ exists from its own root.
"""
from __future__ import annotations

import json
import math
import re
import subprocess
import time

import numpy as np
import pytest
from scipy.optimize import minimize

import numeric_spatial as ns
from helpers import CCGEN, ROOT

DELTA_EXP = ROOT / "experiments" / "delta.toml"
MODEL = ns.Spatial("delta")
KEYS = {"route", "status", "region_deg", "singularity_free", "sigma_exists", "min_abs_det", "min_abs_det_lower_bound",
        "beta_upper", "beta_sampled", "kp_min", "certified", "level_set", "reasons", "boxes", "seconds",
        "seconds_per_box", "method"}


def strict_json(text: str):
    """json.loads refusing NaN and Infinity (RFC 8259 has no such numbers)."""
    def refuse(name: str):
        raise ValueError(f"invalid JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def numeric_dg(q: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """∂g/∂q of the independent numpy model by central differences (numeric_spatial.gravity_jacobian)."""
    return ns.gravity_jacobian(MODEL, q, h)


def norm(q) -> float:
    return float(np.linalg.norm(numeric_dg(np.asarray(q, dtype=float)), 2))


def abs_det(q) -> float:
    """|det ψ_q'| of the independent model: |det[C_i − B_i]| Π |t_i × (C_i − B_i)|."""
    s = ns.delta_sigma(np.asarray(q, dtype=float))
    a = s["C"] - s["B"]
    _, _, t = ns.delta_geometry()
    return float(abs(np.linalg.det(a)) * np.prod(np.linalg.norm(np.cross(t, a), axis=1)))


def extreme(f, lo, hi, n: int, seed: int, sign: float) -> float:
    """max of sign·f over the box [lo, hi]³ (rad): n random points and its corners, then Nelder-Mead from the best
    (no gradients: ‖·‖₂ has kinks where singular values cross, and f is differenced)."""
    rng = np.random.default_rng(seed)
    pts = list(rng.uniform(lo, hi, (n, 3))) + [np.array([a, b, c]) for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                                                 for c in (lo[2], hi[2])]
    vals = [sign * f(p) for p in pts]
    best = minimize(lambda q: -sign * f(np.clip(q, lo, hi)), pts[int(np.argmax(vals))], method="Nelder-Mead",
                    options={"xatol": 1e-7, "fatol": 1e-12, "maxfev": 300})
    return max(max(vals), -best.fun)


@pytest.fixture(scope="module")
def setup():
    from codegen.certification import delta_proof, interval_delta
    from codegen.derive.derivation import derivation
    from codegen.pipeline import library_for
    from codegen.spec import experiment
    exp = experiment.load(str(DELTA_EXP))
    m = interval_delta.model(derivation(exp.mech))
    assert not isinstance(m, str), m
    return exp, m, library_for(exp.mech), interval_delta, delta_proof


def in_process(setup, region_deg, kp=None):
    """certify.certify on the Delta (shares the derivation and library of this process), its JSON re-read."""
    from codegen.certification import certify
    exp = setup[0]
    if kp is not None:
        import dataclasses
        exp = dataclasses.replace(exp, kp=tuple([kp] * 3))
    rep = certify.certify(exp, tuple(float(x) for x in region_deg), trials=2)
    return strict_json(certify.json_report(rep)), certify.text_report(rep, exp)


def test_det_factorization_matches_the_library_and_the_independent_model(setup):
    _, m, lib, iv, _ = setup
    rng = np.random.default_rng(3)
    q = np.radians(rng.uniform(-60.0, 110.0, (200, 3)))
    det_lib, st = lib.det(q)
    ok = (st == 0) & iv.sample(m, q).exists
    assert ok.sum() > 150                   # most of this cube assembles (the fold is near its far corners)
    # the factored det against the compiled Householder det: both are rounding away from the same number
    mine = iv.det_signs(m, q[ok])
    assert np.max(np.abs(mine - det_lib[ok]) / np.abs(det_lib[ok])) < 1e-10
    # and against the independent geometry (its own σ, to ~1e-15 m): the same magnitude
    ind = np.array([abs_det(x) for x in q[ok]])
    assert np.max(np.abs(np.abs(det_lib[ok]) - ind) / ind) < 1e-9


def test_enclosures_hold_the_independent_values_inside_each_box(setup):
    """Soundness: on random boxes (0.5 to 8 deg wide) every ∂g/∂q entry and |det| at random points inside lies in
    the box's enclosure (to the differencing error, 1e-8)."""
    _, m, _, iv, _ = setup
    rng = np.random.default_rng(5)
    lo = np.radians(rng.uniform(-20.0, 60.0, (12, 3)))
    hi = lo + np.radians(rng.uniform(0.5, 8.0, (12, 3)))
    enc = iv.enclose(m, lo, hi)
    assert enc.exists.all()
    for b in range(len(lo)):
        for q in rng.uniform(lo[b], hi[b], (4, 3)):
            H = numeric_dg(q)
            for j in range(3):
                for k in range(3):
                    x = enc.H[j][k]
                    assert x.lo[b] - 1e-8 <= H[j, k] <= x.hi[b] + 1e-8, (b, j, k)
            assert norm(q) <= enc.beta[b]
            assert enc.det_lo[b] <= abs_det(q)


def test_a_box_is_proved_with_a_tight_bound(setup):
    """A 30-degree box holding the default box's maximiser: beta_upper covers the independent maximum and is within
    1.25 of it; the det bound lies under the independent minimum."""
    _, m, _, _, dp = setup
    region = np.radians([[15.0, 45.0], [0.0, 30.0], [15.0, 45.0]])
    p = dp.prove(m, region, 20.0, 0.10)
    assert p.sigma_exists and p.singularity_free and not p.reasons
    lo, hi = region[:, 0], region[:, 1]
    beta_ind = extreme(norm, lo, hi, 120, 11, 1.0)
    assert beta_ind <= p.beta_upper <= 1.25 * beta_ind
    # the sampled maximum is a true value: the independent model's at the same point (differencing 1e-10)
    assert norm(p.beta_at) == pytest.approx(p.beta_sampled, rel=1e-7)
    det_ind = -extreme(lambda q: -abs_det(q), lo, hi, 120, 12, 1.0)
    assert 0 < p.min_abs_det_lower_bound <= det_ind <= p.min_abs_det * (1 + 1e-9)
    assert p.boxes > 0 and p.seconds / p.boxes < 0.01       # measured ~6e-5 s per box on 2 cores


def _point(reason: str) -> np.ndarray:
    """The q named in a reason, "(a deg, b deg, c deg)", in rad."""
    found = re.search(r"q = \(([-0-9.]+) deg, ([-0-9.]+) deg, ([-0-9.]+) deg\)", reason)
    assert found, reason
    return np.radians([float(x) for x in found.groups()])


def test_a_box_across_the_fold_is_refused_at_a_point_that_does_not_assemble(setup):
    # theta1 from -175 to -160 deg with the others near 0: the three-sphere fold is at about -167 deg
    rep, text = in_process(setup, (-175, -160, -5, 5, -5, 5))
    assert rep["route"] == "interval" and rep["certified"] is False and rep["status"] == "not_certified"
    assert rep["sigma_exists"] is False and rep["beta_upper"] is None and rep["min_abs_det_lower_bound"] is None
    reason = next(r for r in rep["reasons"] if "sigma fails at" in r)
    with pytest.raises(ns.NoAssembly):              # the independent model has no root there either
        ns.delta_sigma(_point(reason))
    assert "certified                                    False" in text


def test_a_box_next_to_the_fold_where_beta_exceeds_kp_is_refused(setup):
    # theta1 in [-160, -155] deg: clear of the fold (-167 deg), but |dg/dq| there is ~70 N m/rad against k_p = 20
    rep, _ = in_process(setup, (-160, -155, 0, 5, 0, 5))
    assert rep["certified"] is False and rep["sigma_exists"] is True and rep["singularity_free"] is True
    reason = next(r for r in rep["reasons"] if "beta > k_p" in r)
    assert norm(_point(reason)) > 20.0 == rep["kp_min"]          # the independent model agrees it exceeds k_p
    assert rep["beta_upper"] >= rep["beta_sampled"] > 20.0
    assert rep["level_set"]["c2"] is None
    # and the box is clear of the fold by the independent model's root (a grid of it assembles)
    axis = [np.radians(np.linspace(a, b, 5)) for a, b in ((-160, -155), (0, 5), (0, 5))]
    for q in np.stack([g.ravel() for g in np.meshgrid(*axis, indexing="ij")], axis=1):
        ns.delta_sigma(q)


def test_low_gain_is_refused_with_beta_upper(setup):
    # k_p = 0.5 on [0, 20] deg per motor: |dg/dq| is 0.54 at home already (the independent model below)
    rep, _ = in_process(setup, (0, 20, 0, 20, 0, 20), kp=0.5)
    assert norm([0.0, 0.0, 0.0]) > 0.5
    assert rep["certified"] is False and rep["sigma_exists"] is True and math.isfinite(rep["beta_upper"])
    assert rep["beta_upper"] >= rep["beta_sampled"] > 0.5
    assert any("beta > k_p" in r for r in rep["reasons"]) and rep["level_set"]["c2"] is None


def certify_cli(*args: str):
    run = subprocess.run(CCGEN + ["certify", *args, "--trials", "4", "--json"], capture_output=True, text=True)
    return run.returncode, (strict_json(run.stdout) if run.stdout.strip() else None), run.stderr


@pytest.mark.parametrize("region, message", [("0,20,0,20", "expected 6 numbers"),
                                             ("20,0,0,20,0,20", "every max must exceed its min"),
                                             ("0,nan,0,20,0,20", "finite")])
def test_a_malformed_region_exits_2(region, message):
    code, rep, err = certify_cli(str(DELTA_EXP), f"--region={region}")
    assert code == 2 and rep is None and message in err and "Traceback" not in err


@pytest.mark.slow           # the default box: ~50,000 boxes, ~10 s with the derivation and the level set's runs
def test_default_box_is_certified_by_the_cli():
    t0 = time.perf_counter()
    code, rep, err = certify_cli(str(DELTA_EXP))
    assert code == 0, err
    assert KEYS <= rep.keys() and rep["route"] == "interval" and rep["status"] == "certified"
    assert rep["certified"] is True and rep["sigma_exists"] is True and rep["singularity_free"] is True
    assert rep["region_deg"] == [-15.0, 45.0] * 3
    assert rep["beta_sampled"] < rep["beta_upper"] <= 1.25 * rep["beta_sampled"] < rep["kp_min"] == 20.0
    # the sampled maximum agrees with the independent model at its point (differencing 1e-10 of 1.7)
    assert norm(np.radians(rep["beta_sampled_at_deg"])) == pytest.approx(rep["beta_sampled"], rel=1e-6)
    assert 0 < rep["min_abs_det_lower_bound"] <= rep["min_abs_det"]
    assert rep["level_set"]["c2"] > 0 and rep["level_set"]["converged"] == rep["level_set"]["trials"] == 4
    assert rep["seconds_per_box"] * rep["boxes"] < time.perf_counter() - t0
