"""test_safety_region.py - the controller's safe modes on the RPDR: the safe region and the near-singular guard.

The safe region (enter, hold inside the hysteresis margin, leave; the zero-torque and the
damping actions) and the near-singular safe mode with its det hysteresis, through the
generated ctypes binding. Expected behaviour comes from the contract in generated/rpdr/rpdr.h.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import core_bytes
from safety_common import INF, PERIOD, KV, SINGULAR_DEG, INSIDE, REGION_DEG, ccfg, deg, is_plus_zero, law_u


# ---- safe region -----------------------------------------------------------------

@pytest.mark.parametrize("coord, outside, margin_in, clear_in", [
    (0, 41.0, 39.5, 38.5),      # beyond q1's max
    (0, -31.0, -29.5, -28.5),   # beyond q1's min
    (1, 99.0, 100.5, 101.5),    # beyond q2's min
    (1, 201.0, 199.5, 198.5),   # beyond q2's max
])
def test_safe_region_enter_hold_and_leave_with_hysteresis(lib, m, coord, outside, margin_in, clear_in):
    c = lib.controller(ccfg(m, region_deg=REGION_DEG, region_hysteresis=math.radians(1.0)))
    qdot = (0.3, -0.2)

    def at(value):
        q = list(np.degrees(INSIDE))
        q[coord] = value
        return deg(*q)

    u, st = c.step(at(np.degrees(INSIDE[coord])), qdot)
    assert st == 0 and np.array_equal(u, law_u(lib, m, at(np.degrees(INSIDE[coord])), qdot))
    u, st = c.step(at(outside), qdot)
    assert st == 9, m.status_text(st)
    assert is_plus_zero(u)                                   # zero_torque is the default safe action
    assert c.state.safe == 9
    # back inside, but not by the hysteresis margin: still in safe mode
    u, st = c.step(at(margin_in), qdot)
    assert st == 9 and is_plus_zero(u)
    # inside by more than the margin: the law again, as a controller that never left would compute it
    u, st = c.step(at(clear_in), qdot)
    assert st == 0 and c.state.safe == 0
    assert np.array_equal(u, law_u(lib, m, at(clear_in), qdot))


def test_inside_the_margin_does_not_enter_safe_mode(lib, m):
    """Entering uses the region itself; only leaving needs the margin."""
    c = lib.controller(ccfg(m, region_deg=REGION_DEG, region_hysteresis=math.radians(1.0)))
    for q in (deg(39.5, 150.0), deg(-29.5, 199.5), deg(39.999, 100.001)):
        u, st = c.step(q, (0.0, 0.0))
        assert st == 0 and np.array_equal(u, law_u(lib, m, q, (0.0, 0.0)))


@pytest.mark.parametrize("limit", [(INF, INF), (1.0, 0.5)])
def test_damping_safe_action_is_minus_kv_v_saturated(lib, m, limit):
    c = lib.controller(ccfg(m, region_deg=REGION_DEG, safe_action="damping", limit=limit))
    qdot = np.array([3.0, -2.0])
    u, st = c.step(deg(45.0, 150.0), qdot)
    assert st == 9
    expected = np.clip(-np.array(KV) * qdot, -np.array(limit), np.array(limit))
    assert np.array_equal(u, expected), (u, expected)
    if limit[0] != INF:
        assert np.array_equal(u, [-1.0, 0.5])           # both joints saturated
    # the damping action holds while in safe mode, whatever the position error
    u, st = c.step(deg(39.5, 150.0), qdot)
    assert st == 9 and np.array_equal(u, expected)


def test_damping_safe_action_uses_the_filtered_velocity(lib, m):
    c = lib.controller(ccfg(m, velocity="filtered", region_deg=REGION_DEG, safe_action="damping"))
    q_a, q_b = deg(39.0, 150.0), deg(40.5, 150.5)
    _, st = c.step(q_a, (0.0, 0.0))
    assert st == 0
    u, st = c.step(q_b, (99.0, 99.0))      # qdot is not read in filtered mode
    assert st == 9
    v = np.array(c.state.v_filt[:])
    alpha = 1.0 - math.exp(-2 * math.pi * 50.0 * PERIOD)
    np.testing.assert_allclose(v, alpha * (q_b - q_a) / PERIOD, rtol=1e-12)
    assert np.array_equal(u, -np.array(KV) * v)


def test_safe_mode_needs_no_sigma(lib, m):
    """Full gravity outside the region and the workspace: the safe action, not an assembly error."""
    c = lib.controller(ccfg(m, law="pd_full_gravity", region_deg=REGION_DEG))
    q = np.array([math.pi, 0.0])
    assert lib.sigma(q)[1][0] == 2                 # outside the workspace
    u, st = c.step(q, (0.0, 0.0))
    assert st == 9 and is_plus_zero(u)


def test_reset_leaves_safe_mode_immediately(lib, m):
    c = lib.controller(ccfg(m, velocity="filtered", region_deg=REGION_DEG))
    c.step(deg(0.0, 150.0), (0.0, 0.0))
    _, st = c.step(deg(41.0, 150.0), (0.0, 0.0))
    assert st == 9
    assert c.reset() == 0
    assert c.state.safe == 0 and c.state.primed == 0 and c.state.misses == 0
    assert list(c.state.v_filt) == [0.0, 0.0] and list(c.state.q_prev) == [0.0, 0.0]
    # within the hysteresis margin, which would have held the old safe mode: the law, as a fresh controller
    q = deg(39.5, 150.0)
    u, st = c.step(q, (0.0, 0.0))
    fresh = lib.controller(ccfg(m, velocity="filtered", region_deg=REGION_DEG))
    assert (st, u.tobytes()) == (0, fresh.step(q, (0.0, 0.0))[0].tobytes())
    assert core_bytes(c) == core_bytes(fresh)


def test_no_region_means_no_region_safe_mode(lib, m):
    cfg = ccfg(m)
    assert list(cfg.region_min) == [-INF, -INF] and list(cfg.region_max) == [INF, INF]
    c = lib.controller(cfg)
    for q in (deg(170.0, -170.0), (1e6, -1e6)):
        _, st = c.step(q, (0.0, 0.0))
        assert st == 0


# ---- near-singular safe mode -------------------------------------------------------

def near_singular(d_deg):
    """A point d degrees (in both coordinates) from the type-2 singularity."""
    return deg(SINGULAR_DEG[0] + d_deg, SINGULAR_DEG[1] + d_deg)


DET_MIN, DET_HYST = 2e-3, 1e-3


@pytest.fixture(scope="module")
def det_points(lib):
    """(far, near, between, clear): |det| well above, below safety_det_min, in the band, above min + hyst."""
    pts = {"far": near_singular(8.0), "near": near_singular(0.5), "between": near_singular(1.5),
           "clear": near_singular(2.5), "singular": near_singular(0.0)}
    d = {k: abs(float(lib.det(q)[0][0])) for k, q in pts.items()}
    assert all(lib.det(q)[1][0] == 0 for q in pts.values())   # det is reported even when tiny
    assert d["singular"] < 1e-5
    assert d["near"] < DET_MIN <= d["between"] < DET_MIN + DET_HYST <= d["clear"] < d["far"], d
    return pts


@pytest.mark.parametrize("action", ["zero_torque", "damping"])
def test_near_singular_safe_mode_with_det_hysteresis(lib, m, det_points, action):
    c = lib.controller(ccfg(m, safety_det_min=DET_MIN, det_hysteresis=DET_HYST, safe_action=action))
    qdot = np.array([0.4, -0.7])
    safe_u = np.zeros(2) if action == "zero_torque" else -np.array(KV) * qdot
    u, st = c.step(det_points["far"], qdot)
    assert st == 0 and np.array_equal(u, law_u(lib, m, det_points["far"], qdot))
    for key in ("near", "singular", "between"):
        u, st = c.step(det_points[key], qdot)
        assert st == 10, (key, m.status_text(st))
        assert np.array_equal(u, safe_u) and not np.any(np.signbit(u) & (u == 0))
    u, st = c.step(det_points["clear"], qdot)
    assert st == 0 and np.array_equal(u, law_u(lib, m, det_points["clear"], qdot))


def test_det_band_does_not_enter_safe_mode(lib, m, det_points):
    """|det| >= safety_det_min is enough not to enter; the hysteresis applies only to leaving."""
    c = lib.controller(ccfg(m, safety_det_min=DET_MIN, det_hysteresis=DET_HYST))
    _, st = c.step(det_points["between"], (0.0, 0.0))
    assert st == 0


def test_det_check_off_by_default(lib, m, det_points):
    c = lib.controller(ccfg(m))
    _, st = c.step(det_points["near"], (0.0, 0.0))
    assert st == 0          # the simple law evaluates no sigma online


def test_reset_leaves_near_singular_safe_mode(lib, m, det_points):
    c = lib.controller(ccfg(m, safety_det_min=DET_MIN, det_hysteresis=DET_HYST))
    assert c.step(det_points["near"], (0.0, 0.0))[1] == 10
    assert c.reset() == 0
    assert c.step(det_points["between"], (0.0, 0.0))[1] == 0
