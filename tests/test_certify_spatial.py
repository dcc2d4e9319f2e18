"""test_certify_spatial.py - `ccgen certify`'s sampled route, run here on the Delta through certify_sampled: its numbers from an independent model, its honesty.

The Delta itself now takes the interval route (tests/test_certify_delta.py); the sampled route is what a spatial
mechanism with a Newton sigma (or outside the three-leg class) gets, and the Delta with its independent numpy
model is the best place to check it.
"""
from __future__ import annotations

import json
import math
import subprocess
import time

import numpy as np
import pytest

import numeric_spatial as ns
from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # each sampled run evaluates ~30,000 grid points (~10 s)

DELTA_EXP = ROOT / "experiments" / "delta.toml"
KEYS = {"route", "status", "region_deg", "singularity_free", "sigma_exists", "min_abs_det", "beta_upper",
        "beta_sampled", "beta_estimate", "kp_min", "certified", "level_set", "reasons", "sampled"}
MODEL = ns.Spatial("delta")


def strict_json(text: str):
    """json.loads refusing NaN and Infinity (RFC 8259 has no such numbers)."""
    def refuse(name: str):
        raise ValueError(f"invalid JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def certify(*args: str, json_out: bool = True):
    argv = CCGEN + ["certify", *args, "--trials", "4"] + (["--json"] if json_out else [])
    run = subprocess.run(argv, capture_output=True, text=True)
    return run.returncode, (strict_json(run.stdout) if json_out and run.stdout.strip() else run.stdout), run.stderr


def sampled(path=DELTA_EXP, region_deg=(-15.0, 45.0) * 3, trials: int = 4):
    """The sampled route's report on the Delta (certify_sampled, as certify() runs it for a Newton sigma): its
    JSON re-read, and its text."""
    from codegen.certification import certify as cert
    from codegen.pipeline import library_for
    from codegen.spec import experiment
    exp = experiment.load(str(path))
    rep = cert.certify_sampled(exp, library_for(exp.mech), cert.region_si(exp.mech, region_deg), region_deg,
                               "called directly by the test", trials, 1, None, time.perf_counter())
    return strict_json(cert.json_report(rep)), cert.text_report(rep, exp)


def numeric_dg(q: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """∂g/∂q of the independent numpy model by central differences (numeric_spatial.gravity_jacobian)."""
    return ns.gravity_jacobian(MODEL, q, h)


def norm(q) -> float:
    return float(np.linalg.norm(numeric_dg(np.asarray(q, dtype=float)), 2))


@pytest.fixture(scope="module")
def delta():
    rep, _ = sampled()
    return (0 if rep["certified"] else 1), rep      # the CLI's exit status for this report


def test_the_delta_itself_takes_the_interval_route():
    """certify() sends the Delta (a closed-form sigma of the three-leg class) to the interval route, not this one."""
    code, rep, err = certify(str(DELTA_EXP), "--region", "0,20,0,20,0,20")
    assert code == 0, err
    assert rep["route"] == "interval" and rep["certified"] is True and "sampled" not in rep


def test_delta_holds_on_samples_and_is_not_called_certified(delta):
    code, rep = delta
    assert KEYS <= rep.keys()
    assert rep["route"] == "sampled" and rep["status"] == "holds_on_samples"
    assert rep["certified"] is False and code == 1         # nothing is proved: never exit 0
    assert rep["beta_upper"] is None and "proves no bound" in rep["beta_upper_reason"]
    assert rep["singularity_free"] is False and rep["sigma_exists"] is False      # not proved
    assert rep["region_deg"] == [-15.0, 45.0] * 3           # the Delta's default box
    s = rep["sampled"]
    assert s["points"] == s["per_axis"] ** 3 == s["assembled"]
    assert s["sigma_at_all_samples"] and s["det_clear_at_all_samples"] and s["kp_exceeds_beta_estimate"]
    assert rep["kp_min"] == 20.0 > rep["beta_estimate"] >= rep["beta_sampled"]
    assert s["fd_asymmetry"] < 1e-6 * rep["beta_sampled"]   # the differenced Hessian is symmetric
    assert rep["level_set"]["c2"] > 0 and rep["level_set"]["converged"] == rep["level_set"]["trials"] == 4
    assert any("not proved" in r for r in rep["reasons"])


def test_beta_sampled_agrees_with_the_independent_model(delta):
    _, rep = delta
    s = rep["sampled"]
    at = np.array(s["beta_at"])
    # the same point through the numpy model: both sides difference g at h = 1e-5 (errors ~1e-10 N m/rad),
    # and the models agree to 1e-14 (docs/tests.md), so 1e-7 relative is a generous bound
    assert norm(at) == pytest.approx(rep["beta_sampled"], rel=1e-7)
    # every point of a coarser grid (7 per axis: every 5th point of the 31-point grid) stays at or below it
    axis = np.radians(np.linspace(-15.0, 45.0, 7))
    coarse = max(norm([a, b, c]) for a in axis for b in axis for c in axis)
    assert coarse <= rep["beta_sampled"] * (1 + 1e-7)


def test_beta_estimate_covers_points_between_the_samples(delta):
    """The neighbour-step margin is a heuristic: here it does cover off-grid points, found by the numpy model."""
    from scipy.optimize import minimize
    _, rep = delta
    lo, hi = math.radians(-15.0), math.radians(45.0)
    rng = np.random.default_rng(7)
    off_grid = rng.uniform(lo, hi, (150, 3))
    worst = max(norm(q) for q in off_grid)
    # a local search for the true maximum from the sampled maximiser (Nelder-Mead: |dg/dq| is not smooth
    # where its two largest singular values cross, and is differenced, so no gradients)
    best = minimize(lambda q: -norm(q), np.array(rep["sampled"]["beta_at"]), method="Nelder-Mead",
                    bounds=[(lo, hi)] * 3, options={"xatol": 1e-6, "fatol": 1e-10, "maxfev": 400})
    assert max(worst, -best.fun) <= rep["beta_estimate"]
    assert -best.fun >= rep["beta_sampled"] * (1 - 1e-7)     # the search started at the sampled maximum


def test_low_gain_is_not_certified(tmp_path):
    text = DELTA_EXP.read_text(encoding="utf-8")
    assert "kp = [20.0, 20.0, 20.0]" in text
    low = tmp_path / "delta_low.toml"
    low.write_text(text.replace("kp = [20.0, 20.0, 20.0]", "kp = [1.0, 1.0, 1.0]"), encoding="utf-8")
    rep, _ = sampled(low)
    assert rep["status"] == "not_certified" and rep["certified"] is False
    assert rep["sampled"]["kp_exceeds_beta_estimate"] is False
    assert any("k_p,min = 1 does not exceed beta_estimate" in r for r in rep["reasons"])
    assert rep["level_set"]["c2"] is None


def test_region_where_sigma_fails_is_not_certified():
    # theta1 = theta2 = -170 deg (both arms folded up behind the base): sigma does not assemble
    rep, _ = sampled(region_deg=(-170.0, -150.0, -170.0, -150.0, -20.0, 20.0))
    assert rep["status"] == "not_certified"
    assert rep["sampled"]["assembled"] < rep["sampled"]["points"]
    assert any("sigma fails at" in r for r in rep["reasons"])
    # the interval route refuses it too, naming a point (CLI: exit 1; "=": a leading minus)
    code, rep, _ = certify(str(DELTA_EXP), "--region=-170,-150,-170,-150,-20,20")
    assert code == 1 and rep["route"] == "interval" and rep["status"] == "not_certified"
    assert any("sigma fails at q = (" in r for r in rep["reasons"])


def test_text_output_says_sampled_and_not_proved(tmp_path):
    _, out = sampled(region_deg=(0.0, 20.0) * 3)
    assert "route: SAMPLED" in out and "not a proof" in out
    assert "holds on the samples: NOT proved" in out
    assert "certified                                        False" in out
    assert "True" not in out


def test_bad_region_exits_2():
    code, _, err = certify(str(DELTA_EXP), "--region", "0,20,0,20", json_out=False)
    assert code == 2 and "expected 6 numbers" in err


def test_stewart_region_is_reported_in_metres_not_as_degrees():
    """Issue 21 item 12: `certify stewart --region ...` read the region in metres and reported "region_deg"."""
    region = [0.89, 0.90] * 6                  # leg lengths, m: around the experiment's start, 0.896 m
    code, rep, err = certify("stewart", "--region", ",".join(map(str, region)))
    assert isinstance(rep, dict), err
    assert "region_deg" not in rep
    assert rep["region"] == region and rep["region_units"] == ["m"] * 6
    code, text, err = certify("stewart", "--region", ",".join(map(str, region)), json_out=False)
    assert "q1 in [0.89, 0.9] m" in text.splitlines()[0] and "deg" not in text.splitlines()[0], text


def test_region_fields_keep_region_deg_for_an_all_revolute_mechanism():
    from codegen.certification.certify import region_fields, region_text
    from codegen.spec.mechanism import load
    rep = region_fields(load("delta"), (-15.0, 45.0) * 3)
    assert rep == {"region_deg": [-15.0, 45.0] * 3}
    assert region_text(rep) == "[-15.0, 45.0, -15.0, 45.0, -15.0, 45.0] deg"
    mixed = {"region": [0.1, 0.2, -30.0, 30.0], "region_units": ["m", "deg"]}
    assert region_text(mixed) == "q1 in [0.1, 0.2] m, q2 in [-30, 30] deg"
