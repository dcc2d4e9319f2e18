"""test_safety_timing.py - the controller's sample timing on the RPDR: late samples and the watchdog.

A late sample is flagged but keeps the law's torque; the jitter bound; the watchdog trips
after exactly K late or refused samples, together, and only reset leaves it. Through the
generated ctypes binding; expected behaviour from the contract in generated/rpdr/rpdr.h.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from safety_common import NAN, PERIOD, KV, INSIDE, ccfg, deg, is_plus_zero, law_u


# ---- timing: late samples and the watchdog ------------------------------------------

def test_on_time_samples_are_ok(lib, m):
    c = lib.controller(ccfg(m))
    for dt in (PERIOD, PERIOD * 1.4, PERIOD * 0.6, None):
        _, st = c.step(INSIDE, (0.0, 0.0), dt=dt)
        assert st == 0, dt
    assert c.state.late_total == 0 and c.state.misses == 0


@pytest.mark.parametrize("dt", [1.6e-3, 0.4e-3, 1e-2, 1.0, 1e6, 1e-7])
def test_late_sample_returns_the_laws_torque(lib, m, dt):
    c = lib.controller(ccfg(m, watchdog_limit=0))
    twin = lib.controller(ccfg(m, watchdog_limit=0))
    q, qdot = deg(10.0, 160.0), (0.5, -0.25)
    u, st = c.step(q, qdot, dt=dt)
    assert st == 8, m.status_text(st)
    assert np.array_equal(u, twin.step(q, qdot)[0])
    assert c.state.late_total == 1


def test_jitter_bound_is_the_configured_one(lib, m):
    c = lib.controller(ccfg(m, max_jitter_s=1e-5, watchdog_limit=0))
    assert c.step(INSIDE, (0.0, 0.0), dt=PERIOD + 0.5e-5)[1] == 0
    assert c.step(INSIDE, (0.0, 0.0), dt=PERIOD - 0.5e-5)[1] == 0
    assert c.step(INSIDE, (0.0, 0.0), dt=PERIOD + 2e-5)[1] == 8
    assert c.step(INSIDE, (0.0, 0.0), dt=PERIOD - 2e-5)[1] == 8


def test_default_jitter_bound_is_half_a_period(lib, m):
    cfg = ccfg(m, rate_hz=500.0)
    assert cfg.max_jitter_s == 0.5 / 500.0
    assert cfg.watchdog_limit == 10
    assert cfg.region_hysteresis == math.radians(1.0)
    assert (cfg.safety_det_min, cfg.det_hysteresis, cfg.safe_action) == (0.0, 0.0, m.SAFE_ACTIONS["zero_torque"])
    c = lib.controller(cfg)
    assert c.step(INSIDE, (0.0, 0.0), dt=0.5e-3 + 0.5 / 500.0 * 0.99)[1] == 0
    assert c.step(INSIDE, (0.0, 0.0), dt=2e-3 + 0.5 / 500.0 * 1.01)[1] == 8


def test_late_sample_filter_uses_the_actual_dt(lib, m):
    """A 1 kHz controller sampled 2 ms late equals a 500 Hz controller on time (gain 1 - exp(-2 pi fc dt))."""
    c = lib.controller(ccfg(m, velocity="filtered", watchdog_limit=0))
    twin = lib.controller(ccfg(m, velocity="filtered", rate_hz=500.0))
    q_a, q_b, q_c = deg(0.0, 150.0), deg(0.4, 150.3), deg(0.7, 150.5)
    assert c.step(q_a, (0, 0))[1] == 0 and twin.step(q_a, (0, 0))[1] == 0
    u, st = c.step(q_b, (0, 0), dt=2e-3)
    u2, st2 = twin.step(q_b, (0, 0))
    assert (st, st2) == (8, 0)
    np.testing.assert_allclose(u, u2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.array(c.state.v_filt[:]), np.array(twin.state.v_filt[:]), rtol=1e-12)
    gain = 1.0 - math.exp(-2 * math.pi * 50.0 * 2e-3)
    np.testing.assert_allclose(np.array(c.state.v_filt[:]), gain * (q_b - q_a) / 2e-3, rtol=1e-12)
    # then an on-time sample: the nominal gain and the nominal period
    vf = np.array(c.state.v_filt[:])
    u, st = c.step(q_c, (0, 0), dt=PERIOD)
    assert st == 0
    expected = vf + c.state.alpha * ((q_c - q_b) / PERIOD - vf)
    np.testing.assert_allclose(np.array(c.state.v_filt[:]), expected, rtol=1e-12)
    np.testing.assert_allclose(c.state.alpha, 1.0 - math.exp(-2 * math.pi * 50.0 * PERIOD), rtol=1e-14)


K = 3


def watchdog_controller(lib, m, **kw):
    return lib.controller(ccfg(m, watchdog_limit=K, **kw))


def late(c):
    return c.step(INSIDE, (0.0, 0.0), dt=5 * PERIOD)


def refused(c):
    return c.step((NAN, INSIDE[1]), (0.0, 0.0))


def good(c, qdot=(0.0, 0.0)):
    return c.step(INSIDE, qdot, dt=PERIOD)


def test_watchdog_trips_after_exactly_k_late_samples(lib, m):
    c = watchdog_controller(lib, m)
    for _ in range(K - 1):
        u, st = late(c)
        assert st == 8 and c.state.safe == 0
    u, st = late(c)
    assert st == 11 and is_plus_zero(u) and c.state.safe == 11


def test_k_minus_1_late_samples_do_not_trip(lib, m):
    c = watchdog_controller(lib, m)
    for _ in range(K - 1):
        assert late(c)[1] == 8
    u, st = good(c)
    assert st == 0 and np.array_equal(u, law_u(lib, m, INSIDE, (0.0, 0.0)))


def test_watchdog_trips_after_exactly_k_refused_samples(lib, m):
    c = watchdog_controller(lib, m)
    for _ in range(K - 1):
        u, st = refused(c)
        assert st == 1 and is_plus_zero(u) and c.state.safe == 0
    u, st = refused(c)
    assert st == 1 and is_plus_zero(u)          # the sample itself is refused ...
    assert c.state.safe == 11                   # ... and the watchdog has tripped
    u, st = good(c)
    assert st == 11 and is_plus_zero(u)


def test_k_minus_1_refused_samples_do_not_trip(lib, m):
    c = watchdog_controller(lib, m)
    for _ in range(K - 1):
        assert refused(c)[1] == 1
    assert good(c)[1] == 0


def test_late_and_refused_samples_count_together(lib, m):
    c = watchdog_controller(lib, m)
    assert late(c)[1] == 8
    assert refused(c)[1] == 1
    assert c.state.safe == 0
    u, st = late(c)
    assert st == 11 and is_plus_zero(u)


def test_a_good_sample_resets_the_count(lib, m):
    c = watchdog_controller(lib, m)
    for _ in range(10):
        for _ in range(K - 1):
            assert late(c)[1] == 8
        assert good(c)[1] == 0
        for _ in range(K - 1):
            assert refused(c)[1] == 1
        assert good(c)[1] == 0
    assert c.state.safe == 0


@pytest.mark.parametrize("action", ["zero_torque", "damping"])
def test_only_reset_leaves_the_watchdog_safe_mode(lib, m, action):
    c = watchdog_controller(lib, m, safe_action=action)
    for _ in range(K):
        late(c)
    assert c.state.safe == 11
    qdot = np.array([0.2, -0.1])
    for _ in range(20):                          # on time, inside, far from singular: still held
        u, st = good(c, qdot)
        assert st == 11
        assert np.array_equal(u, np.zeros(2) if action == "zero_torque" else -np.array(KV) * qdot)
    assert c.reset() == 0
    u, st = good(c, qdot)
    assert st == 0 and np.array_equal(u, law_u(lib, m, INSIDE, qdot))


def test_watchdog_zero_is_off(lib, m):
    c = lib.controller(ccfg(m, watchdog_limit=0))
    for _ in range(50):
        assert late(c)[1] == 8
        assert refused(c)[1] == 1
    assert good(c)[1] == 0


@pytest.mark.parametrize("case", ["full_gravity_outside_workspace", "subnormal_dt"])
def test_one_late_and_refused_sample_counts_once(lib, m, case):
    """One sample is one miss towards the watchdog, even when it is late *and* refused."""
    if case == "full_gravity_outside_workspace":
        c = lib.controller(ccfg(m, law="pd_full_gravity", watchdog_limit=2))
        assert c.step(INSIDE, (0.0, 0.0))[1] == 0
        u, st = c.step((math.pi, 0.0), (0.0, 0.0), dt=2e-3)     # sigma fails: NO_ASSEMBLY
    else:
        c = lib.controller(ccfg(m, velocity="filtered", watchdog_limit=2))
        assert c.step(INSIDE, (0.0, 0.0))[1] == 0
        u, st = c.step(deg(1.0, 151.0), (0.0, 0.0), dt=5e-324)  # raw velocity overflows
    assert 1 <= st <= 7 and is_plus_zero(u), m.status_text(st)
    assert c.state.misses == 1, f"one sample counted {c.state.misses} times towards the watchdog"
    assert c.state.safe == 0
    u, st = c.step(INSIDE, (0.0, 0.0))
    assert st == 0, m.status_text(st)
