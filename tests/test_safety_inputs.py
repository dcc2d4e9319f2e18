"""test_safety_inputs.py - what the RPDR's controller and plant refuse: bad samples, torques and safety configurations.

A refused sample gives u = +0 and keeps the state (recovery is bitwise the same), dt <= 0 is
refused, the INPUT_LIMIT itself is accepted, saturation is NaN-safe; the plant refuses a bad
torque and keeps its state; controller_init and simulate refuse bad safety fields. Through
the generated ctypes binding; expected behaviour from the contract in generated/rpdr/rpdr.h.
"""
from __future__ import annotations

import numpy as np
import pytest

from helpers import ROOT, core_bytes, vec
from safety_common import INF, NAN, PERIOD, ccfg, pcfg, deg, is_plus_zero


# ---- refused inputs ---------------------------------------------------------------

BAD = [NAN, INF, -INF, 1e6 + 1, 1e300, -1e300]
BAD_IDS = ["nan", "inf", "-inf", "1e6+1", "1e300", "-1e300"]
SEQ = [deg(-10.0, 140.0), deg(-9.0, 141.0), deg(-7.5, 142.0), deg(-6.0, 143.5)]
QDOTS = [(0.1, 0.2), (0.3, -0.1), (-0.2, 0.4), (0.5, 0.5)]


@pytest.mark.parametrize("bad", BAD, ids=BAD_IDS)
@pytest.mark.parametrize("where", ["q1", "q2", "qdot1", "qdot2", "dt"])
@pytest.mark.parametrize("law", ["pd_simple_gravity", "pd_full_gravity"])
def test_refused_input_zero_u_state_kept_and_recovery_bitwise(lib, m, bad, where, law):
    velocity = "exact" if where.startswith("qdot") else "filtered"
    c = lib.controller(ccfg(m, law=law, velocity=velocity))
    twin = lib.controller(ccfg(m, law=law, velocity=velocity))
    for q, qd in zip(SEQ[:2], QDOTS[:2]):
        assert c.step(q, qd)[1] == 0 and twin.step(q, qd)[1] == 0
    before = core_bytes(c)
    q, qd, dt = SEQ[2].copy(), np.array(QDOTS[2]), PERIOD
    if where == "dt":
        dt = bad
    elif where.startswith("qdot"):
        qd[int(where[-1]) - 1] = bad
    else:
        q[int(where[-1]) - 1] = bad
    u, st = c.step(q, qd, dt=dt)
    assert st == 1, m.status_text(st)
    assert is_plus_zero(u)
    assert core_bytes(c) == before                     # filter, previous sample, warm start kept
    assert c.state.bad_total == 1 and c.state.misses == 1
    for q, qd in zip(SEQ[2:], QDOTS[2:]):
        u, st = c.step(q, qd)
        u2, st2 = twin.step(q, qd)
        assert st == st2 == 0
        assert u.tobytes() == u2.tobytes()
    assert core_bytes(c) == core_bytes(twin)


@pytest.mark.parametrize("dt", [0.0, -0.0, -PERIOD, -INF, -5e-324, "below_dt_min"])
def test_non_positive_dt_is_refused(lib, m, dt):
    if dt == "below_dt_min":
        import re
        found = re.search(r"#define RPDR_DT_MIN (\S+)", (ROOT / "generated" / "rpdr" / "rpdr.h").read_text())
        if not found:
            pytest.skip("this build documents no DT_MIN")
        dt = float(found.group(1)) / 2
    c = lib.controller(ccfg(m, velocity="filtered"))
    c.step(SEQ[0], (0, 0))
    before = core_bytes(c)
    u, st = c.step(SEQ[1], (0, 0), dt=dt)
    assert st == 1 and is_plus_zero(u) and core_bytes(c) == before


def test_input_limit_itself_is_accepted(lib, m):
    c = lib.controller(ccfg(m, watchdog_limit=0))
    u, st = c.step((1e6, -1e6), (1e6, -1e6), dt=1e6)
    assert st == 8 and np.all(np.isfinite(u))


def test_filtered_mode_does_not_read_qdot(lib, m):
    c = lib.controller(ccfg(m, velocity="filtered"))
    twin = lib.controller(ccfg(m, velocity="filtered"))
    for q in SEQ:
        u, st = c.step(q, (NAN, INF))
        u2, st2 = twin.step(q, (0.0, 0.0))
        assert st == st2 == 0 and u.tobytes() == u2.tobytes()


@pytest.mark.parametrize("limit", [(2.0, 3.0), (INF, INF)])
def test_saturation_of_huge_torques(lib, m, limit):
    big = (1e6, 1e6)
    c = lib.controller(ccfg(m, kp=big, kv=big, limit=limit))
    u, st = c.step((1e6, -1e6), (1e6, -1e6))
    assert st == 0 and np.all(np.isfinite(u))
    if limit[0] == INF:
        assert u[0] < -1e12 and u[1] > 1e12
    else:
        assert np.array_equal(u, [-2.0, 3.0])


def test_saturation_is_nan_safe(lib, m):
    """A velocity estimate that overflows gives NaN before saturation: refused, u = 0, never NaN."""
    c = lib.controller(ccfg(m, velocity="filtered", limit=(1.0, 1.0), watchdog_limit=0))
    c.step(SEQ[0], (0, 0))
    before = core_bytes(c)
    u, st = c.step(SEQ[1], (0, 0), dt=5e-324)
    assert 1 <= st <= 7 and is_plus_zero(u), (u, m.status_text(st))
    assert core_bytes(c) == before


# ---- the plant's input checks ------------------------------------------------------

@pytest.mark.parametrize("bad", [NAN, INF, -INF, 1e300, -1e300, 1e6 + 1], ids=lambda v: repr(v))
@pytest.mark.parametrize("index", [0, 1])
def test_plant_refuses_bad_torque_and_keeps_its_state(lib, m, bad, index):
    p = lib.plant(pcfg(m), SEQ[0], (0.1, -0.1))
    twin = lib.plant(pcfg(m), SEQ[0], (0.1, -0.1))
    assert p.step((0.2, 0.1)) == 0 and twin.step((0.2, 0.1)) == 0
    before = bytes(p.state)
    u = [0.2, 0.1]
    u[index] = bad
    assert p.step(u) == 1
    assert bytes(p.state) == before
    assert p.step((0.05, -0.05)) == 0 and twin.step((0.05, -0.05)) == 0
    assert bytes(p.state) == bytes(twin.state)


def test_plant_accepts_torque_at_the_input_limit(lib, m):
    p = lib.plant(pcfg(m), SEQ[0], (0.0, 0.0))
    before = bytes(p.state)
    st = p.step((1e6, -1e6))
    assert st != 1
    if st:
        assert bytes(p.state) == before


# ---- configuration checks of the safety fields ---------------------------------------

BAD_SAFETY = {
    "region_min_equals_max": dict(region_min=(0.5, -INF), region_max=(0.5, INF)),
    "region_min_above_max": dict(region_min=(-INF, 2.0), region_max=(INF, 1.0)),
    "region_min_nan": dict(region_min=(NAN, -INF)),
    "region_max_nan": dict(region_max=(INF, NAN)),
    "region_both_inf": dict(region_min=(INF, -INF), region_max=(INF, INF)),
    "negative_hysteresis": dict(region_hysteresis=-1e-3),
    "nan_hysteresis": dict(region_hysteresis=NAN),
    "infinite_hysteresis": dict(region_hysteresis=INF),
    "nan_det_min": dict(safety_det_min=NAN),
    "negative_det_min": dict(safety_det_min=-1e-3),
    "infinite_det_min": dict(safety_det_min=INF),
    "nan_det_hysteresis": dict(det_hysteresis=NAN),
    "negative_det_hysteresis": dict(det_hysteresis=-1e-3),
    "zero_jitter": dict(max_jitter_s=0.0),
    "negative_jitter": dict(max_jitter_s=-1e-4),
    "nan_jitter": dict(max_jitter_s=NAN),
    "infinite_jitter": dict(max_jitter_s=INF),
    "negative_watchdog": dict(watchdog_limit=-1),
    "unknown_safe_action": dict(safe_action=2),
    "negative_safe_action": dict(safe_action=-1),
    "nan_torque_limit": dict(torque_limit=(NAN, 1.0)),
}


@pytest.mark.parametrize("case", sorted(BAD_SAFETY))
def test_bad_safety_config_fails_init(lib, m, case):
    fields = dict(BAD_SAFETY[case])
    for key in ("region_min", "region_max", "torque_limit"):
        if key in fields:
            fields[key] = vec(m, *fields[key])
    cfg = ccfg(m)
    for key, value in fields.items():
        setattr(cfg, key, value)
    with pytest.raises(RuntimeError, match="BAD_CONFIG"):
        lib.controller(cfg)


def test_edge_safety_configs_are_accepted(lib, m):
    for kw in (dict(watchdog_limit=0), dict(region_hysteresis=0.0), dict(safety_det_min=0.0, det_hysteresis=0.0),
               dict(max_jitter_s=1e6), dict(region_deg=((-1e-9, 1e-9), (-INF, INF)))):
        lib.controller(ccfg(m, **kw))


def test_simulate_rejects_a_bad_safety_config(lib, m):
    log, status, st = lib.simulate(ccfg(m, max_jitter_s=0.0), pcfg(m), SEQ[0], (0, 0), 10)
    assert st == 5 and log.shape[0] == 0
