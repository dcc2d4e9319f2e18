"""test_hypothesis_control.py - property tests of the RPDR's controller, plant, plant_run and simulate: hostile inputs.

Every call either returns, with statuses in the documented set, finite outputs and state
(zero torque where the status says so, the state kept where the contract says so), or raises
ValueError naming the argument. Never a crash, never another exception.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from helpers import vec
from hostile import (CONTROLLER_STATUSES, MODEL_STATUSES, SLOW, ZERO_STATUSES, any_arg, assert_names_argument,
                     expected_rows, good_arrays, hostile_float)

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: property-based search over many inputs


# ---- controller ----------------------------------------------------------------------

def controller_configs(m):
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    return st.builds(
        lambda law, vel, counts, limit, region, det_min, action, watchdog, jitter: m.ControllerConfig(
            law=law, velocity=vel, rate_hz=1000.0, filter_cutoff_hz=50.0, encoder_counts=counts,
            goal=arr((math.radians(30.0), math.radians(180.0))), kp=arr((10.0, 10.0)), kv=arr((0.65, 0.6)),
            coulomb_feedforward=arr((0.05, 0.05)), torque_limit=arr(limit),
            region_min=arr(region[0]), region_max=arr(region[1]), region_hysteresis=math.radians(1.0),
            safety_det_min=det_min, det_hysteresis=det_min / 2, safe_action=action, watchdog_limit=watchdog,
            max_jitter_s=jitter),
        st.sampled_from([0, 1]), st.sampled_from([0, 1]), st.sampled_from([0, 8000]),
        st.sampled_from([(math.inf, math.inf), (1.0, 0.5)]),
        st.sampled_from([((-math.inf, -math.inf), (math.inf, math.inf)), ((-0.6, 1.9), (0.7, 3.6))]),
        st.sampled_from([0.0, 2e-3]), st.sampled_from([0, 1]), st.sampled_from([0, 1, 3]),
        st.sampled_from([0.5e-3, 1e-5]),
    )


hostile_dt = st.one_of(
    st.none(), st.just(1e-3), st.just(1e-3), hostile_float, st.sampled_from([0.0, -1e-3, 2e-3, 1e6, 1e6 + 1]),
    st.integers(-3, 3), st.booleans(), st.text(max_size=3), st.just(1j), st.just(np.float32(1e-3)),
    st.just(np.int64(1)), st.just(np.float64(math.nan)), st.just([1e-3]),
)


def finite_state(h) -> bool:
    return all(np.all(np.isfinite(np.array(getattr(h.state, f)[:]))) for f in ("q_prev", "v_filt"))


def core(h):
    """The state without the fault counters and the safe-mode flag (a refused sample may trip the watchdog)."""
    s = type(h.state).from_buffer_copy(h.state)
    s.misses, s.bad_total, s.late_total, s.safe = 0, 0, 0, 0
    return bytes(s)


CONTROLLER_ARGS = ["q", "qdot", "dt"]


@SLOW
@given(data=st.data())
def test_controller_step_with_hostile_inputs(lib, m, data):
    h = lib.controller(data.draw(controller_configs(m)))
    steps = data.draw(st.lists(st.tuples(st.one_of(good_arrays(2, 1), any_arg(2)),
                                         st.one_of(good_arrays(2, 1), any_arg(2)), hostile_dt),
                               min_size=1, max_size=8))
    for q, qd, dt in steps:
        if data.draw(st.integers(0, 9)) == 0:
            assert h.reset() == 0
        before_all, before, safe_before = bytes(h.state), core(h), h.state.safe
        try:
            u, status = h.step(q, qd, dt)
        except ValueError as exc:
            assert_names_argument(exc, CONTROLLER_ARGS)
            assert bytes(h.state) == before_all          # nothing reached C
            continue
        assert status in CONTROLLER_STATUSES, status
        assert u.shape == (2,) and np.all(np.isfinite(u)), u
        if status in ZERO_STATUSES:
            assert np.all(u == 0.0), (u, status)
        if status == 1:
            assert core(h) == before                     # the filter and the previous sample are kept
            assert h.state.safe in (safe_before, 11)
        assert finite_state(h)


# ---- plant, plant_run, simulate ----------------------------------------------------------

def plant_config(m, period=1e-3, step=1e-4):
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    return m.PlantConfig(period_s=period, step_s=step, viscous=arr((0.1, 0.1)), coulomb=arr((0.05, 0.05)),
                         static_friction=arr((0.07, 0.07)), stribeck_velocity=0.05, smoothing_velocity=0.01)


def plant_configs(m):
    return st.one_of(st.just(plant_config(m)), st.just(plant_config(m)),
                     st.builds(lambda p, s: plant_config(m, p, s), hostile_float, hostile_float))


torques = st.one_of(st.floats(-2.0, 2.0), hostile_float)


@SLOW
@given(data=st.data())
def test_plant_step_with_hostile_inputs(lib, m, data):
    q0 = data.draw(st.one_of(st.just((-0.2, 2.4)), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    try:
        p = lib.plant(plant_config(m), q0, qd0)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0"])
        return
    except RuntimeError as exc:                       # documented for a configuration it cannot start from
        assert "plant_init" in str(exc)
        return
    us = data.draw(st.lists(st.one_of(st.tuples(torques, torques), any_arg(2)), min_size=1, max_size=6))
    for u in us:
        before = bytes(p.state)
        try:
            status = p.step(u)
        except ValueError as exc:
            assert_names_argument(exc, ["u"])
            assert bytes(p.state) == before
            continue
        assert status in MODEL_STATUSES, status
        if status:
            assert bytes(p.state) == before           # "On error the state is left as it was."
        assert np.all(np.isfinite(p.q)) and np.all(np.isfinite(p.qdot))


@SLOW
@given(data=st.data())
def test_plant_run_with_hostile_inputs(lib, m, data):
    cfg = data.draw(plant_configs(m))
    q0 = data.draw(st.one_of(st.just((-0.2, 2.4)), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    u = data.draw(st.one_of(hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(2)), elements=torques),
                            any_arg(2)))
    try:
        log, status = lib.plant_run(cfg, q0, qd0, u)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0", "u"])
        return
    assert status in MODEL_STATUSES, status
    assert log.ndim == 2 and log.shape[1] == 4
    n = expected_rows([u])
    if n is not None:
        assert log.shape[0] <= n
        if status == 0:
            assert log.shape[0] == n
    assert np.all(np.isfinite(log))


n_samples_values = st.one_of(st.integers(1, 25), st.integers(1, 25).map(np.int64),
                             st.sampled_from([0, -1, 1.0, 2.5, math.nan, "3", None, [3], 3j]))   # bools: test below


def hostile_controller_configs(m):
    """Valid configurations, and ones with hostile values in any float field."""
    float_fields = ["rate_hz", "filter_cutoff_hz", "region_hysteresis", "safety_det_min", "det_hysteresis",
                    "max_jitter_s"]
    vec_fields = ["goal", "kp", "kv", "coulomb_feedforward", "torque_limit", "region_min", "region_max"]

    def spoil(cfg, field, value, index):
        if field in vec_fields:
            getattr(cfg, field)[index] = value
        else:
            setattr(cfg, field, value)
        return cfg

    return st.one_of(controller_configs(m),
                     st.builds(spoil, controller_configs(m), st.sampled_from(float_fields + vec_fields),
                               hostile_float, st.integers(0, 1)))


@SLOW
@given(data=st.data())
def test_simulate_with_hostile_inputs(lib, m, data):
    ccfg = data.draw(hostile_controller_configs(m))
    pcfg = data.draw(plant_configs(m))
    q0 = data.draw(st.one_of(st.just((-0.45, 2.13)), st.tuples(torques, torques), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    n = data.draw(n_samples_values)
    try:
        log, status, run_status = lib.simulate(ccfg, pcfg, q0, qd0, n)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0", "n_samples"])
        return
    assert run_status in MODEL_STATUSES, run_status
    assert log.ndim == 2 and log.shape[1] == 7 and status.shape == (log.shape[0],)
    assert log.shape[0] <= int(n)
    assert set(status.tolist()) <= CONTROLLER_STATUSES, status
    assert np.all(np.isfinite(log))
    # a row whose controller status is 1-7 has u = 0; only the last row of a run stopped by the plant
    # carries the plant's status with the controller's torque
    rows = log.shape[0] - (1 if run_status else 0)
    for k in range(rows):
        if status[k] in ZERO_STATUSES:
            assert np.all(log[k, 5:] == 0.0), (k, status[k], log[k])


def test_simulate_n_samples_bool_is_a_value_error_or_a_run(lib, m):
    """n_samples=True passes the isinstance(int) check; it must not surface as a ctypes TypeError."""
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    ccfg = m.ControllerConfig(law=0, velocity=0, rate_hz=1000.0, filter_cutoff_hz=50.0,
                              torque_limit=arr((math.inf, math.inf)))
    try:
        log, status, st_ = lib.simulate(ccfg, plant_config(m), (-0.45, 2.13), (0.0, 0.0), True)
    except ValueError as exc:
        assert "n_samples" in str(exc)
    else:
        assert log.shape[0] == 1 and st_ == 0


@pytest.mark.parametrize("call", ["sigma", "controller_dt", "plant_step"])
def test_python_int_beyond_double_range_is_a_value_error(lib, m, call):
    big = 10**400
    with pytest.raises(ValueError) as exc:
        if call == "sigma":
            lib.sigma([big, 0.0])
        elif call == "controller_dt":
            h = lib.controller(m.ControllerConfig(law=0, velocity=0, rate_hz=1000.0, filter_cutoff_hz=50.0,
                                                  torque_limit=vec(m, math.inf, math.inf)))
            h.step((0.5, 2.5), (0.0, 0.0), big)
        else:
            lib.plant(plant_config(m), (-0.2, 2.4), (0.0, 0.0)).step([0.0, big])
    assert str(exc.value).split(":")[0] in ("sigma", "dt", "u")
