"""test_safety.py - the controller's run-time safety on the RPDR, through the generated ctypes binding.

Safe region and near-singular safe mode with hysteresis, sample timing (late
samples, the watchdog), refused inputs, the plant's input checks, the
configuration checks of the safety fields, and the experiment file's
[controller] safety keys down to a closed-loop run. Expected behaviour comes
from the contract in generated/rpdr/rpdr.h.
"""
from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from codegen.spec import experiment
from codegen.spec.errors import SpecError
from helpers import ROOT, binding_of, core_bytes, vec, write_toml

EXPERIMENTS = ROOT / "experiments"

INF = math.inf
NAN = math.nan
RATE = 1000.0
PERIOD = 1.0 / RATE
GOAL = (math.radians(30.0), math.radians(180.0))
KP = (10.0, 10.0)
KV = (0.65, 0.6)
SINGULAR_DEG = (56.944, 123.056)          # a type-2 singularity of the RPDR (det psi_q' ~ 0)
INSIDE = (0.0, math.radians(150.0))       # well inside the workspace and the test region below
REGION_DEG = ((-30.0, 40.0), (100.0, 200.0))


@pytest.fixture(scope="module")
def m(lib):
    """The generated binding module of the loaded library."""
    return binding_of(lib)


def ccfg(m, *, law="pd_simple_gravity", velocity="exact", rate_hz=RATE, cutoff=50.0, counts=0, goal=GOAL,
         kp=KP, kv=KV, ff=(0.0, 0.0), limit=(INF, INF), **safety):
    """A controller configuration; safety fields given by name (region_deg as ((lo, hi), (lo, hi)))."""
    fields = dict(
        law=m.LAWS[law], velocity=m.VELOCITY_MODES[velocity], rate_hz=rate_hz, filter_cutoff_hz=cutoff,
        encoder_counts=counts, goal=vec(m, *goal), kp=vec(m, *kp), kv=vec(m, *kv), coulomb_feedforward=vec(m, *ff),
        torque_limit=vec(m, *limit))
    region = safety.pop("region_deg", None)
    if region is not None:
        fields["region_min"] = vec(m, *[math.radians(lo) for lo, _ in region])
        fields["region_max"] = vec(m, *[math.radians(hi) for _, hi in region])
    if "safe_action" in safety and isinstance(safety["safe_action"], str):
        safety["safe_action"] = m.SAFE_ACTIONS[safety["safe_action"]]
    fields.update(safety)
    return m.ControllerConfig(**fields)


def pcfg(m, *, period_s=PERIOD, step_s=1e-4):
    return m.PlantConfig(period_s=period_s, step_s=step_s, viscous=vec(m, 0.1, 0.1), coulomb=vec(m, 0.05, 0.05),
                         static_friction=vec(m, 0.07, 0.07), stribeck_velocity=0.05, smoothing_velocity=0.01)


def deg(*q):
    return np.radians(np.array(q, dtype=float))


def is_plus_zero(u) -> bool:
    u = np.asarray(u)
    return bool(np.all(u == 0.0) and not np.any(np.signbit(u)))


def law_u(lib, m, q, qdot, **kw):
    """The law's torque at one sample, from a fresh controller with no safety limits."""
    u, st = lib.controller(ccfg(m, **kw)).step(q, qdot)
    assert st == 0
    return u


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


# ---- the experiment file's safety keys -----------------------------------------------

def paper() -> dict:
    return tomllib.loads((EXPERIMENTS / "paper.toml").read_text(encoding="utf-8"))


def test_experiment_safety_defaults():
    exp = experiment.load(EXPERIMENTS / "paper.toml")
    assert exp.safety == experiment.Safety(
        region=((-INF, INF), (-INF, INF)), region_hysteresis=math.radians(1.0), det_min=0.0, det_hysteresis=0.0,
        action="zero_torque", max_jitter_s=0.5 / 1000.0, watchdog_limit=10)


def test_experiment_safety_keys_load(tmp_path, lib, m):
    data = paper()
    data["controller"].update(safe_region_deg=[-30.0, 40.0, -INF, 200.0], region_hysteresis_deg=2.0,
                              safety_det_min=1e-3, det_hysteresis=5e-4, safe_action="damping", max_jitter_s=1e-4,
                              watchdog_limit=5)
    exp = experiment.load(write_toml(data, tmp_path / "safe.toml"))
    s = exp.safety
    assert s.region == ((math.radians(-30.0), math.radians(40.0)), (-INF, math.radians(200.0)))
    assert s.region_hysteresis == math.radians(2.0)
    assert (s.det_min, s.det_hysteresis, s.action, s.max_jitter_s, s.watchdog_limit) == \
        (1e-3, 5e-4, "damping", 1e-4, 5)
    from codegen.runtime.simulate import configs
    c, _ = configs(exp, lib)
    assert list(c.region_min) == [math.radians(-30.0), -INF]
    assert list(c.region_max) == [math.radians(40.0), math.radians(200.0)]
    assert (c.region_hysteresis, c.safety_det_min, c.det_hysteresis) == (math.radians(2.0), 1e-3, 5e-4)
    assert (c.safe_action, c.max_jitter_s, c.watchdog_limit) == (m.SAFE_ACTIONS["damping"], 1e-4, 5)
    lib.controller(c)


def test_experiment_default_jitter_follows_the_rate():
    data = paper()
    data["controller"]["rate_hz"] = 250.0
    data["plant"]["step_s"] = 4e-4
    assert experiment.parse(data, "x.toml").safety.max_jitter_s == 0.5 / 250.0


SAFETY_ERRORS = {
    "region_min_equals_max": ("safe_region_deg", [40.0, 40.0, -INF, INF]),
    "region_min_above_max": ("safe_region_deg", [-INF, INF, 200.0, 100.0]),
    "region_short": ("safe_region_deg", [-30.0, 40.0]),
    "region_nan": ("safe_region_deg", [NAN, 40.0, -INF, INF]),
    "region_string": ("safe_region_deg", ["-30", 40.0, -INF, INF]),
    "unknown_safe_action": ("safe_action", "brake"),
    "safe_action_not_a_string": ("safe_action", 1),
    "negative_watchdog": ("watchdog_limit", -1),
    "fractional_watchdog": ("watchdog_limit", 2.5),
    "bool_watchdog": ("watchdog_limit", True),
    "negative_hysteresis": ("region_hysteresis_deg", -1.0),
    "nan_hysteresis": ("region_hysteresis_deg", NAN),
    "negative_det_min": ("safety_det_min", -1e-3),
    "infinite_det_min": ("safety_det_min", INF),
    "negative_det_hysteresis": ("det_hysteresis", -1.0),
    "zero_jitter": ("max_jitter_s", 0.0),
    "negative_jitter": ("max_jitter_s", -1e-3),
}


@pytest.mark.parametrize("case", sorted(SAFETY_ERRORS))
def test_experiment_safety_errors_name_file_and_key(tmp_path, case):
    key, value = SAFETY_ERRORS[case]
    data = paper()
    data["controller"][key] = value
    with pytest.raises(SpecError) as exc:
        experiment.parse(copy.deepcopy(data), "exp_under_test.toml")
    assert "exp_under_test.toml" in str(exc.value) and key in str(exc.value), str(exc.value)
    with pytest.raises(SpecError) as exc:
        experiment.load(write_toml(data, tmp_path / "my_safety.toml"))
    msg = str(exc.value)
    assert "my_safety.toml" in msg and key in msg and "\n" not in msg, msg


@pytest.mark.parametrize("key, value", [("watchdog_limit", 2**31), ("watchdog_limit", 2**32 + 3),
                                        ("encoder_counts", 2**64 + 8000), ("encoder_counts", 2**63)])
def test_experiment_integers_beyond_the_c_type_are_not_wrapped(lib, key, value):
    """An integer the C config cannot hold is an error, never silently wrapped (2**32 + 3 must not become 3)."""
    data = paper()
    data["controller"][key] = value
    try:
        exp = experiment.parse(data, "x.toml")
    except SpecError as exc:
        assert "x.toml" in str(exc) and key in str(exc)
        return
    from codegen.runtime.simulate import configs
    c, _ = configs(exp, lib)
    assert getattr(c, key) == value, f"{key} = {value} reached C as {getattr(c, key)}"


# ---- a closed-loop run leaving the safe region ----------------------------------------

def safe_run_experiment(action: str):
    data = paper()
    data["controller"].update(safe_region_deg=[-INF, 35.0, -INF, INF], safe_action=action)
    return experiment.parse(data, "paper_safe.toml", EXPERIMENTS)


def test_closed_loop_overshoot_enters_the_safe_region_mode_zero_torque(lib):
    from codegen.runtime.simulate import simulate
    exp = safe_run_experiment("zero_torque")
    plain = simulate(experiment.load(EXPERIMENTS / "paper.toml"), lib)
    assert plain.q[:, 0].max() > math.radians(35.0)           # the overshoot leaves the region
    run = simulate(exp, lib)
    nine = np.nonzero(run.status == 9)[0]
    assert nine.size > 0
    first = nine[0]
    assert np.all(run.status[:first] == 0)
    quantum = 2 * math.pi / exp.encoder_counts
    assert run.q[first, 0] > math.radians(35.0) - quantum
    assert np.all(run.q[:first, 0] <= math.radians(35.0) + quantum)
    assert np.all(run.u[nine] == 0.0)
    # identical to the unrestricted run until the region is left
    np.testing.assert_array_equal(run.u[:first], plain.u[:first])
    # safe mode holds until q1 is back by the hysteresis margin
    for k in range(first, run.status.shape[0] - 1):
        if run.status[k] == 9 and run.status[k + 1] != 9:
            assert run.q[k + 1, 0] <= math.radians(35.0 - 1.0) + quantum


def test_closed_loop_damping_safe_action_matches_a_python_loop(lib):
    from codegen.runtime.simulate import configs, simulate
    exp = safe_run_experiment("damping")
    run = simulate(exp, lib)
    c_cfg, p_cfg = configs(exp, lib)
    c = lib.controller(c_cfg)
    p = lib.plant(p_cfg, exp.q0, exp.qdot0)
    kv = np.array(exp.kv)
    nine = 0
    for k in range(run.t.shape[0]):
        assert np.array_equal(p.q, run.q[k]) and np.array_equal(p.qdot, run.qdot[k])
        u, st = c.step(p.q, p.qdot)
        assert u.tobytes() == run.u[k].tobytes()
        if st == 9:
            nine += 1
            assert np.array_equal(u, -kv * np.array(c.state.v_filt[:]))
        assert run.status[k] == st or (k == run.t.shape[0] - 1 and run.run_status)
        if k + 1 < run.t.shape[0]:
            assert p.step(u) == 0
    assert nine > 0
    assert np.any(run.status == 9)
