"""test_sweep_metrics.py - the sweep metrics against signals with closed-form answers, and one real paper run."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from codegen.sweep.metrics import independent_kinds, metrics, report_scale, run_metrics
from helpers import ccgen

ROOT = Path(__file__).resolve().parent.parent
DEG = 180.0 / math.pi
REV = ("revolute",)


def first_order(g: float, tau: float, dt: float, t_end: float):
    t = np.arange(0.0, t_end + dt / 2, dt)
    return t, (g * (1.0 - np.exp(-t / tau)))[:, None]


@pytest.mark.parametrize("g, tau, b", [(0.5, 0.1, 0.01), (-0.3, 0.05, 0.002), (1.0, 0.2, 0.5)])
def test_first_order_settles_at_tau_log_g_over_b(g, tau, b):
    dt = 1e-3
    t, q = first_order(g, tau, dt, 2.0)
    u = np.zeros_like(q)
    m = metrics(t, q, u, np.zeros(len(t), int), [g], b, REV)
    exact = tau * math.log(abs(g) / b)     # |q - g| = |g| e^{-t/tau} = b
    assert m.settled
    # the first sample at or after the exact time; 1e-9 s allows the rounding of t and of exp at the crossing
    assert exact - 1e-9 <= m.settle_time_s < exact + dt + 1e-9
    assert m.overshoot_deg == 0.0                                       # monotone: never beyond the goal
    # final error |g| e^{-2/tau}, in degrees; q = g (1 - x) then q - g cancel: a few ulps of |g| absolute
    assert math.isclose(m.final_error_deg, abs(g) * math.exp(-2.0 / tau) * DEG, rel_tol=0, abs_tol=8e-16 * abs(g) * DEG)
    assert m.worst_status == 0 and m.peak_abs_u == 0.0


def test_never_settles_and_band_exactly():
    dt = 1e-3
    t, q = first_order(0.5, 1.0, dt, 1.0)        # at t = 1, |e| = 0.5/e = 0.18 > 0.01
    m = metrics(t, q, q, np.zeros(len(t), int), [0.5], 0.01, REV)
    assert not m.settled and m.settle_time_s is None
    q = np.full((5, 1), 0.25)                      # exactly on the band edge counts as within
    m = metrics(np.arange(5.0), q, q, np.zeros(5, int), [0.5], 0.25, REV)
    assert m.settled and m.settle_time_s == 0.0


def test_underdamped_overshoot_closed_form():
    g, zeta, wn, dt = 0.4, 0.2, 20.0, 1e-5
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(0.0, 3.0, dt)
    e = np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    q = np.column_stack([g * (1 - e), -g * (1 - e)])    # joint 2 moves the other way: its overshoot is below -g
    goal = [g, -g]
    m = metrics(t, q, q, np.zeros(len(t), int), goal, 0.02, REV + REV)
    peak = g * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))       # the peak excursion at t = pi / wd
    # sampled peak: the true maximum minus at most (1/2) q'' dt^2 ~ g wn^2 dt^2 = 2e-8 rad
    assert abs(m.overshoot_deg - peak * DEG) < 1e-7 * DEG
    # settling: the last time |e| g exceeds the band lies under the envelope time ln(g/b)/(zeta wn)
    envelope = math.log(g / 0.02 / math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert m.settled and 0.5 * envelope < m.settle_time_s <= envelope + dt
    assert m.peak_abs_u == pytest.approx(g + peak, abs=1e-7)   # u := q here: |q| peaks at g + overshoot


def test_joint_at_its_goal_counts_any_excursion():
    t = np.linspace(0, 1, 101)
    q = np.column_stack([0.1 * np.sin(2 * np.pi * t), np.ones_like(t)])   # joint 1 starts at its goal 0
    m = metrics(t, q, np.zeros_like(q), np.zeros(101, int), [0.0, 1.0], 1.0, REV + REV)
    assert math.isclose(m.overshoot_deg, 0.1 * DEG, rel_tol=1e-12)        # max |sin| at t = 0.25, a sample


def test_prismatic_units_and_mixed_refused():
    t, q = first_order(0.05, 0.1, 1e-3, 1.0)
    m = metrics(t, q, q, np.zeros(len(t), int), [0.05], 1e-3, ("prismatic",))
    # metres, not degrees; a few ulps of g absolute (the cancellation of q - g)
    assert math.isclose(m.final_error_deg, 0.05 * math.exp(-10.0), rel_tol=0, abs_tol=8e-16 * 0.05)
    assert report_scale(("revolute", "revolute")) == DEG
    with pytest.raises(ValueError, match="mixing"):
        metrics(t, np.hstack([q, q]), np.hstack([q, q]), np.zeros(len(t), int), [0.05, 0.05], 1e-3,
                ("revolute", "prismatic"))


def test_status_cut_short_and_nan():
    t, q = first_order(0.5, 0.01, 1e-3, 1.0)
    st = np.zeros(len(t), int)
    st[[300, 500]] = [9, 3]
    m = metrics(t, q, q, st, [0.5], 0.01, REV)
    assert m.worst_status == 9 and m.settled          # the first non-zero status, in time
    m = metrics(t, q, q, np.zeros(len(t), int), [0.5], 0.01, REV, run_status=4)
    assert m.worst_status == 4 and not m.settled and m.settle_time_s is None
    m = metrics(t, q, q, np.zeros(len(t), int), [0.5], 0.01, REV, n_expected=len(t) + 1)
    assert not m.settled
    q2 = q.copy()
    q2[-1] = np.nan
    m = metrics(t, q2, q2, np.zeros(len(t), int), [0.5], 0.01, REV)
    assert not m.settled and math.isnan(m.overshoot_deg) and math.isnan(m.peak_abs_u)
    with pytest.raises(ValueError):
        metrics(t, q, q, st, [0.5], 0.0, REV)


def test_paper_run_against_a_plain_loop_over_its_csv(tmp_path, lib):
    from codegen.runtime import simulate as runtime
    from codegen.spec import experiment
    exp = experiment.load(ROOT / "experiments" / "paper.toml")
    run = runtime.simulate(exp, lib)
    band = math.radians(1.0)
    m = run_metrics(run, exp, 1.0)
    assert m == metrics(run.t, run.q, run.u, run.status, exp.goal, band, REV + REV)
    r = ccgen("simulate", "--experiment", ROOT / "experiments" / "paper.toml", "--output", "p.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    t, q, u, status = data[:, 0], data[:, 1:3], data[:, 5:7], data[:, 7].astype(int)
    goal = [math.radians(30.0), math.radians(180.0)]            # paper.toml's goal_deg, read by hand
    q0 = [math.radians(-26.0), math.radians(122.0)]             # its q_deg: both joints move in +q
    settle = None
    for k in range(len(t)):                                     # the first sample after which all stay in
        if all(abs(q[j, i] - goal[i]) <= band for j in range(k, len(t)) for i in range(2)):
            settle = t[k]
            break
    over = 0.0
    for k in range(len(t)):
        for i in range(2):
            over = max(over, (q[k, i] - goal[i]) * (1 if goal[i] > q0[i] else -1))
    first_bad = next((s for s in status if s != 0), 0)
    # the CSV carries every double exactly (test_cli checks it), so the answers agree exactly
    assert m.settle_time_s == settle and m.settled == (settle is not None)
    assert m.overshoot_deg == over * DEG
    assert m.peak_abs_u == max(abs(x) for x in u.ravel())
    assert m.final_error_deg == max(abs(q[-1, i] - goal[i]) for i in range(2)) * DEG
    assert m.worst_status == first_bad
    print(m)


def test_kinds_of_the_builtins_and_the_band_of_a_prismatic_coordinate():
    from codegen.pipeline import library_for
    from codegen.runtime import simulate as runtime
    from codegen.spec import experiment
    assert independent_kinds(experiment.load(ROOT / "experiments" / "delta.toml")) == REV * 3
    stewart = experiment.load(ROOT / "experiments" / "stewart.toml")
    assert independent_kinds(stewart) == ("prismatic",) * 6
    run = runtime.simulate(stewart, library_for(stewart.mech))
    band = 2e-3                                    # metres: settle_m, not settle_deg, applies to a leg
    m = run_metrics(run, stewart, 1e-9, band)      # a revolute band of 1e-9 deg would never settle
    e = np.abs(run.q - np.asarray(stewart.goal))
    outside = [k for k in range(len(run.t)) if any(e[k, i] > band for i in range(6))]   # a plain loop
    k = 0 if not outside else outside[-1] + 1
    assert m.settled == (k < len(run.t)) and m.settled, "the Stewart run settles within 2 mm"
    assert m.settle_time_s == run.t[k]
    assert m.final_error_deg == max(e[-1])         # in m: the unit rule for prismatic coordinates
