"""Excitation design (issue 25, item 4): Fourier series, the plain multi-sine baseline, the condition number.

The regressor is tests/numeric_serial2r.py's independent 2R arm; the torque limit uses its nominal inverse
dynamics and the singularity guard its Jacobian determinant l1 l2 sin q2 (l2 = 1 m: sin q2).
"""
from __future__ import annotations

import numpy as np
import pytest

from codegen.identification.excitation import (FourierSeries, Limits, design, multisine, sample, trajectory_condition,
                                         trajectory_csv, write_trajectory)
from codegen.spec.errors import SpecError
from numeric_serial2r import NOMINAL_FILE, NOMINAL_MOTOR, Serial2R, base_map, inverse_dynamics, standard

REG = Serial2R()
K = base_map(REG)
NOMINAL = standard(NOMINAL_FILE, NOMINAL_MOTOR)
LIMITS = Limits(lower=np.array([-0.7, 0.3]), upper=np.array([1.3, 1.9]), qd_max=np.array([3.0, 3.0]),
                torque=lambda q, qd, qdd: inverse_dynamics(NOMINAL, q, qd, qdd), torque_max=np.array([8.0, 3.0]),
                det=lambda q: np.sin(q[:, 1]), det_guard=0.2)


def test_the_series_derivatives_are_its_own():
    rng = np.random.default_rng(0)
    s = FourierSeries(rng.standard_normal((2, 4)), rng.standard_normal((2, 4)), np.array([0.1, -0.2]), 0.2)
    t = np.linspace(0, 5, 2001)
    q, qd, qdd = s.evaluate(t)
    h = t[1] - t[0]
    # central differences: O(h² q''') with h = 2.5 ms and |q'''| ~ 1e2: 1e-3 absolute is loose, 1e-1 would fail a
    # sign or factor error
    assert np.max(np.abs(np.gradient(q, h, axis=0) - qd)[1:-1]) < 1e-3
    assert np.max(np.abs(np.gradient(qd, h, axis=0) - qdd)[1:-1]) < 1e-2
    # periodic with period 1/base_hz = 5 s
    q5 = s.evaluate(np.array([0.0, 5.0]))[0]
    assert np.allclose(q5[0], q5[1], rtol=0, atol=1e-12)


def test_the_baseline_meets_the_limits_and_fills_the_box():
    base = multisine(LIMITS, 10.0, 5, 2)
    t = base.times(5000)
    q, qd, qdd = base.evaluate(t)
    assert np.all(q >= LIMITS.lower) and np.all(q <= LIMITS.upper)
    assert np.all(np.abs(qd) <= LIMITS.qd_max)
    assert np.all(np.abs(inverse_dynamics(NOMINAL, q, qd, qdd)) <= LIMITS.torque_max)
    assert np.all(np.sin(q[:, 1]) >= 0.2)


def test_the_design_is_better_conditioned_than_the_plain_multisine_and_meets_the_limits():
    d = design(REG, K, LIMITS, duration=10.0, harmonics=5, samples=150, maxiter=30)
    assert d.improved, d.message
    # measured 2.3 against the baseline's 5.6 (column-scaled); 0.7 leaves room for SLSQP's path
    assert d.condition < 0.7 * d.baseline_condition, (d.condition, d.baseline_condition)
    # independent re-check on a grid 40x finer than the design's samples (the design itself checks 10x)
    t = d.series.times(6000)
    q, qd, qdd = d.series.evaluate(t)
    centre = (LIMITS.lower + LIMITS.upper) / 2
    # the design keeps 3% margin at its samples, so between them the limits hold exactly
    assert np.all(np.abs(q - centre) <= d.amplitude)
    assert np.all(np.abs(qd) <= LIMITS.qd_max)
    assert np.all(np.abs(inverse_dynamics(NOMINAL, q, qd, qdd)) <= LIMITS.torque_max)
    assert np.all(np.sin(q[:, 1]) >= 0.2)
    # the reported number is the regressor's, recomputed here from the series
    assert np.isclose(trajectory_condition(REG, K, d.series, 150), d.condition, rtol=1e-12)


def test_a_box_centred_on_a_singularity_is_refused():
    lim = Limits(lower=np.array([-0.5, -0.5]), upper=np.array([0.5, 0.5]), det=lambda q: np.sin(q[:, 1]),
                 det_guard=0.1)
    with pytest.raises(SpecError, match="det"):
        multisine(lim, 10.0, 3, 2)


def test_the_trajectory_file(tmp_path):
    s = multisine(LIMITS, 10.0, 3, 2)
    t, q, qd, qdd = sample(s, 100.0)
    assert t.size == 1000 and t[-1] == pytest.approx(9.99)
    p = tmp_path / "traj.csv"
    write_trajectory(p, t, q, qd, qdd)
    text = p.read_text(encoding="utf-8")
    assert text.splitlines()[0] == "t,q1,q2,qd1,qd2,qdd1,qdd2"
    back = np.loadtxt(p, delimiter=",", skiprows=1)
    assert np.array_equal(back, np.column_stack([t, q, qd, qdd]))      # 17 digits round-trip exactly
    assert text == trajectory_csv(t, q, qd, qdd)
