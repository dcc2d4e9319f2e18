"""test_controller.py - the generated controller, plant and closed-loop run of the RPDR, through the ctypes binding.

Expected values come from the contract in generated/rpdr/rpdr.h and from the
independent numpy model (numeric_rpdr), never from the generated code itself.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

import numeric_rpdr
from helpers import ROOT, binding_of, core_bytes, vec

EXPERIMENTS = ROOT / "experiments"

INF = math.inf
GOAL = (math.radians(30.0), math.radians(180.0))
KP = (10.0, 10.0)
KV = (0.65, 0.6)
RATE = 1000.0


@pytest.fixture(scope="module")
def m(lib):
    """The generated binding module of the loaded library."""
    return binding_of(lib)


def ccfg(m, *, law="pd_simple_gravity", velocity="exact", rate_hz=RATE, filter_cutoff_hz=50.0,
         encoder_counts=0, goal=GOAL, kp=KP, kv=KV, ff=(0.0, 0.0), limit=(INF, INF)):
    return m.ControllerConfig(
        law=m.LAWS[law] if isinstance(law, str) else law,
        velocity=m.VELOCITY_MODES[velocity] if isinstance(velocity, str) else velocity,
        rate_hz=rate_hz, filter_cutoff_hz=filter_cutoff_hz, encoder_counts=encoder_counts,
        goal=vec(m, *goal), kp=vec(m, *kp), kv=vec(m, *kv), coulomb_feedforward=vec(m, *ff),
        torque_limit=vec(m, *limit))


def pcfg(m, *, period_s=1e-3, step_s=1e-4, viscous=(0.0, 0.0), coulomb=(0.0, 0.0), static=(0.0, 0.0),
         vs=0.05, eps=0.01):
    return m.PlantConfig(period_s=period_s, step_s=step_s, viscous=vec(m, *viscous), coulomb=vec(m, *coulomb),
                         static_friction=vec(m, *static), stribeck_velocity=vs, smoothing_velocity=eps)


def g_ref(q) -> np.ndarray:
    """g(q), N m, from the independent numpy model."""
    return numeric_rpdr.reduced_model(np.asarray(q, dtype=float), np.zeros(2))["g"]


def state_of(handle) -> tuple:
    s = handle.state
    return tuple(s.q_prev), tuple(s.v_filt), int(s.primed)


# Sample points inside the workspace (checked by the numpy model in the tests below).
SAMPLES = [
    ((-0.4537856055185257, 2.129301687433082), (0.0, 0.0)),
    ((0.1, 2.5), (0.3, -0.2)),
    ((0.5, 3.0), (-1.5, 2.0)),
    ((-0.2, 2.0), (4.0, -3.5)),
]


# ---- the control law -------------------------------------------------------

def test_simple_gravity_law_matches_independent_model(lib, m):
    ff = (0.05, -0.03)
    g_goal = g_ref(GOAL)
    for q, qd in SAMPLES:
        c = lib.controller(ccfg(m, ff=ff))
        u, st = c.step(q, qd)
        expected = -np.array(KP) * (np.array(q) - GOAL) - np.array(KV) * np.array(qd) + g_goal + ff
        assert st == 0
        np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-15)
    # g(q_d) is computed once at init.
    np.testing.assert_allclose(np.array(c.state.g_goal), g_goal, rtol=1e-12)


def test_simple_gravity_does_not_depend_on_q_through_g(lib, m):
    """With Kp = Kv = 0 the simple law outputs the constant g(q_d) + f_c at any sample."""
    c = lib.controller(ccfg(m, kp=(0.0, 0.0), kv=(0.0, 0.0), ff=(0.01, 0.02)))
    for q, qd in SAMPLES:
        u, st = c.step(q, qd)
        assert st == 0
        np.testing.assert_allclose(u, g_ref(GOAL) + (0.01, 0.02), rtol=1e-12, atol=1e-15)


def test_full_gravity_law_uses_g_at_the_sample(lib, m):
    ff = (0.02, 0.04)
    for q, qd in SAMPLES:
        c = lib.controller(ccfg(m, law="pd_full_gravity", ff=ff))
        u, st = c.step(q, qd)
        expected = -np.array(KP) * (np.array(q) - GOAL) - np.array(KV) * np.array(qd) + g_ref(q) + ff
        assert st == 0
        np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-15)
        # and it really differs from the simple law away from the goal
        assert np.max(np.abs(g_ref(q) - g_ref(GOAL))) > 1e-3


def test_full_gravity_outside_workspace_fails_cleanly(lib, m):
    c = lib.controller(ccfg(m, law="pd_full_gravity"))
    c.step(SAMPLES[1][0], SAMPLES[1][1])
    before = state_of(c)
    u, st = c.step((math.pi, 0.0), (0.0, 0.0))      # the loop cannot be closed here
    assert st == 2
    assert list(u) == [0.0, 0.0]
    assert state_of(c) == before


def test_torque_limit_clamps_symmetrically(lib, m):
    limit = (0.5, 0.7)
    kp = (50.0, 50.0)
    # q1 far below its goal (u1 large positive), q2 far above (u2 large negative), then the reverse.
    for q in [(GOAL[0] - 0.3, GOAL[1] + 0.3), (GOAL[0] + 0.3, GOAL[1] - 0.3)]:
        free = lib.controller(ccfg(m, kp=kp)).step(q, (0.0, 0.0))[0]
        u, st = lib.controller(ccfg(m, kp=kp, limit=limit)).step(q, (0.0, 0.0))
        assert st == 0
        assert np.all(np.abs(free) > np.array(limit))
        assert list(u) == [math.copysign(limit[0], free[0]), math.copysign(limit[1], free[1])]
    # inside the limits the output is untouched
    q = (GOAL[0] + 1e-3, GOAL[1] - 1e-3)
    free = lib.controller(ccfg(m, kp=(1.0, 1.0))).step(q, (0.0, 0.0))[0]
    big = (10.0 * abs(free[0]), 10.0 * abs(free[1]))
    u, st = lib.controller(ccfg(m, kp=(1.0, 1.0), limit=big)).step(q, (0.0, 0.0))
    assert st == 0 and list(u) == list(free)


def test_infinite_torque_limit_does_not_clamp(lib, m):
    kp = (1e6, 1e6)
    q, qd = (GOAL[0] - 0.5, GOAL[1] + 0.5), (0.0, 0.0)
    u, st = lib.controller(ccfg(m, kp=kp, limit=(INF, INF))).step(q, qd)
    expected = -np.array(kp) * (np.array(q) - GOAL) + g_ref(GOAL)
    assert st == 0
    np.testing.assert_allclose(u, expected, rtol=1e-12)
    assert abs(u[0]) > 1e5 and abs(u[1]) > 1e5


@pytest.mark.parametrize("counts", [8000, 4096, 360])
def test_encoder_quantization_rounds_to_nearest(lib, m, counts):
    quantum = 2.0 * math.pi / counts
    kp, kv = (10.0, 20.0), (0.0, 0.0)
    c = lib.controller(ccfg(m, encoder_counts=counts, kp=kp, kv=kv))
    assert c.state.quantum == pytest.approx(quantum, rel=1e-15)
    k1, k2 = round(0.3 / quantum), round(2.6 / quantum)
    # q1 just above a step rounds down, q2 just below the next step rounds up
    q = ((k1 + 0.3) * quantum, (k2 + 0.7) * quantum)
    qm = np.array([k1 * quantum, (k2 + 1) * quantum])
    u, st = c.step(q, (0.0, 0.0))
    assert st == 0
    expected = -np.array(kp) * (qm - GOAL) + g_ref(GOAL)
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-14)
    unquantized = -np.array(kp) * (np.array(q) - GOAL) + g_ref(GOAL)
    # the rounding changes u by kp * (0.3 or 0.3) quanta, far above the tolerance
    assert np.all(np.abs(unquantized - u) > 0.25 * quantum * np.array(kp))
    # the measured (quantized) position is what the controller remembers
    np.testing.assert_allclose(np.array(c.state.q_prev), qm, rtol=1e-15)


def test_encoder_quantization_feeds_full_gravity(lib, m):
    counts = 360
    quantum = 2.0 * math.pi / counts
    k = (round(0.2 / quantum), round(2.4 / quantum))
    q = ((k[0] + 0.45) * quantum, (k[1] - 0.45) * quantum)
    qm = np.array([k[0] * quantum, k[1] * quantum])
    c = lib.controller(ccfg(m, law="pd_full_gravity", encoder_counts=counts, kv=(0.0, 0.0)))
    u, st = c.step(q, (0.0, 0.0))
    assert st == 0
    np.testing.assert_allclose(u, -np.array(KP) * (qm - GOAL) + g_ref(qm), rtol=1e-12, atol=1e-14)


# ---- velocity estimate ---------------------------------------------------------

def test_filtered_first_sample_has_zero_velocity(lib, m):
    kv = (3.0, 4.0)
    c = lib.controller(ccfg(m, velocity="filtered", kv=kv))
    assert int(c.state.primed) == 0
    q, qd = SAMPLES[1]
    u, st = c.step(q, (123.0, -456.0))   # the true velocity must not be used in filtered mode
    assert st == 0
    np.testing.assert_allclose(u, -np.array(KP) * (np.array(q) - GOAL) + g_ref(GOAL), rtol=1e-12, atol=1e-15)
    assert state_of(c) == (tuple(q), (0.0, 0.0), 1)


def test_filtered_velocity_converges_on_a_ramp(lib, m):
    fc, T = 50.0, 1.0 / RATE
    alpha = 1.0 - math.exp(-2.0 * math.pi * fc * T)
    kv = (0.65, 0.6)
    w = np.array([0.5, -0.3])            # rad/s
    q0 = np.array([0.1, 2.5])
    n = 300
    c = lib.controller(ccfg(m, velocity="filtered", filter_cutoff_hz=fc, kv=kv))
    assert c.state.alpha == pytest.approx(alpha, rel=1e-14)
    v = np.zeros(2)
    q_prev = None
    for k in range(n):
        q = q0 + w * (k * T)
        raw = np.zeros(2) if q_prev is None else (q - q_prev) / T
        v = v + alpha * (raw - v)
        q_prev = q
        u, st = c.step(q, (np.nan, np.nan))   # qdot is not read in filtered mode
        assert st == 0
        np.testing.assert_allclose(np.array(c.state.v_filt), v, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(u, -np.array(KP) * (q - GOAL) - np.array(kv) * v + g_ref(GOAL),
                                   rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(np.array(c.state.v_filt), w, rtol=1e-9)


def test_exact_mode_uses_qdot_and_keeps_no_filter_state(lib, m):
    c = lib.controller(ccfg(m, velocity="exact"))
    for q, qd in SAMPLES:
        u, st = c.step(q, qd)
        assert st == 0
        assert tuple(c.state.v_filt) == (0.0, 0.0)
        assert tuple(c.state.q_prev) == tuple(q)


# ---- non-finite input --------------------------------------------------------------

BAD_VALUES = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("bad", BAD_VALUES, ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("index", [0, 1])
def test_nonfinite_position_leaves_state_unchanged(lib, m, bad, index):
    cfg = dict(velocity="filtered", encoder_counts=8000)
    c, twin = lib.controller(ccfg(m, **cfg)), lib.controller(ccfg(m, **cfg))
    ramp = [np.array([0.1, 2.5]) + np.array([0.4, -0.2]) * k * 1e-3 for k in range(6)]
    for q in ramp[:5]:
        assert c.step(q, (0.0, 0.0))[1] == 0
        assert twin.step(q, (0.0, 0.0))[1] == 0
    before, raw_before = state_of(c), core_bytes(c)
    q_bad = ramp[5].copy()
    q_bad[index] = bad
    u, st = c.step(q_bad, (0.0, 0.0))
    assert st == 1
    assert list(u) == [0.0, 0.0]
    assert state_of(c) == before
    assert core_bytes(c) == raw_before
    # the next good sample is as if the bad one never happened
    u1, st1 = c.step(ramp[5], (0.0, 0.0))
    u2, st2 = twin.step(ramp[5], (0.0, 0.0))
    assert st1 == st2 == 0
    assert list(u1) == list(u2)
    assert state_of(c) == state_of(twin)


@pytest.mark.parametrize("bad", BAD_VALUES, ids=["nan", "inf", "-inf"])
def test_nonfinite_velocity_in_exact_mode(lib, m, bad):
    c, twin = lib.controller(ccfg(m)), lib.controller(ccfg(m))
    q, qd = SAMPLES[1]
    c.step(q, qd), twin.step(q, qd)
    before = core_bytes(c)
    u, st = c.step(SAMPLES[2][0], (0.1, bad))
    assert st == 1 and list(u) == [0.0, 0.0]
    assert core_bytes(c) == before
    assert list(c.step(*SAMPLES[3])[0]) == list(twin.step(*SAMPLES[3])[0])


def test_huge_input_is_refused_and_leaves_state_unchanged(lib, m):
    """A finite but absurd position (beyond INPUT_LIMIT = 1e6) is refused before -Kp q could overflow."""
    c = lib.controller(ccfg(m, velocity="filtered"))
    c.step(SAMPLES[1][0], (0.0, 0.0))
    before = core_bytes(c)
    u, st = c.step((1e308, 2.5), (0.0, 0.0))
    assert st == 1
    assert list(u) == [0.0, 0.0]
    assert core_bytes(c) == before


# ---- configuration checks ------------------------------------------------------------

BAD_CONFIGS = {
    "rate_zero": dict(rate_hz=0.0),
    "rate_negative": dict(rate_hz=-1000.0),
    "rate_nan": dict(rate_hz=math.nan),
    "rate_inf": dict(rate_hz=math.inf),
    "kp_nan": dict(kp=(math.nan, 10.0)),
    "kp_negative": dict(kp=(10.0, -1.0)),
    "kp_inf": dict(kp=(math.inf, 10.0)),
    "kv_negative": dict(kv=(-0.1, 0.6)),
    "kv_nan": dict(kv=(0.65, math.nan)),
    "torque_limit_zero": dict(limit=(0.0, 1.0)),
    "torque_limit_negative": dict(limit=(1.0, -1.0)),
    "torque_limit_nan": dict(limit=(math.nan, 1.0)),
    "cutoff_zero_filtered": dict(velocity="filtered", filter_cutoff_hz=0.0),
    "cutoff_negative_filtered": dict(velocity="filtered", filter_cutoff_hz=-5.0),
    "cutoff_nan_filtered": dict(velocity="filtered", filter_cutoff_hz=math.nan),
    "encoder_negative": dict(encoder_counts=-1),
    "unknown_law": dict(law=7),
    "unknown_velocity": dict(velocity=3),
    "goal_nan": dict(goal=(math.nan, math.pi)),
    "feedforward_inf": dict(ff=(0.0, math.inf)),
}


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_bad_controller_config_is_rejected(lib, m, name):
    cfg = ccfg(m, **BAD_CONFIGS[name])
    with pytest.raises(RuntimeError, match="BAD_CONFIG"):
        lib.controller(cfg)
    state = m.Controller()
    assert lib.lib.rpdr_controller_init(ctypes.byref(state), ctypes.byref(cfg)) == 5


def test_cutoff_is_irrelevant_in_exact_mode(lib, m):
    u, st = lib.controller(ccfg(m, velocity="exact", filter_cutoff_hz=0.0)).step(*SAMPLES[1])
    assert st == 0


def test_goal_outside_workspace_fails_init(lib, m):
    state = m.Controller()
    cfg = ccfg(m, goal=(math.pi, 0.0))
    assert lib.lib.rpdr_controller_init(ctypes.byref(state), ctypes.byref(cfg)) == 2
    with pytest.raises(RuntimeError):
        lib.controller(cfg)


# ---- plant -------------------------------------------------------------------

@pytest.mark.parametrize("period, step", [(1e-3, 3e-4), (1e-3, 2e-3), (1e-3, 1.5e-3), (1e-3, 0.0),
                                          (1e-3, -1e-4), (1e-3, math.nan), (0.0, 1e-4)])
def test_plant_rejects_step_that_does_not_divide_period(lib, m, period, step):
    cfg = pcfg(m, period_s=period, step_s=step)
    with pytest.raises(RuntimeError, match="BAD_CONFIG"):
        lib.plant(cfg, (0.1, 2.5), (0.0, 0.0))


@pytest.mark.parametrize("field, value", [("viscous", (-0.1, 0.0)), ("coulomb", (0.0, -0.05)),
                                          ("static", (math.nan, 0.0)), ("vs", 0.0), ("eps", -0.01)])
def test_plant_rejects_bad_friction(lib, m, field, value):
    with pytest.raises(RuntimeError, match="BAD_CONFIG"):
        lib.plant(pcfg(m, **{field: value}), (0.1, 2.5), (0.0, 0.0))


def friction_ref(b, fc, fs, vs, eps, v):
    v = np.asarray(v, dtype=float)
    return b * v + (fc + (fs - fc) * np.exp(-(v / vs) ** 2)) * np.tanh(v / eps)


@pytest.fixture(scope="module")
def c_friction(lib, m):
    """rpdr_friction from a private CDLL object (so the shared binding's prototypes are untouched)."""
    f = ctypes.CDLL(str(lib.path)).rpdr_friction
    f.argtypes = [ctypes.POINTER(m.PlantConfig), ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double)]
    f.restype = ctypes.c_int

    def call(cfg, v):
        out = (ctypes.c_double * 2)()
        st = f(ctypes.byref(cfg), vec(m, *v), out)
        return np.array(out[:]), st
    return call


def test_friction_matches_formula(m, c_friction):
    b, fc, fs, vs, eps = (0.1, 0.2), (0.05, 0.03), (0.07, 0.09), 0.05, 0.01
    cfg = pcfg(m, viscous=b, coulomb=fc, static=fs, vs=vs, eps=eps)
    vels = [0.0, 1e-4, -1e-4, 0.003, -0.01, 0.02, 0.05, -0.05, 0.2, -1.0, 5.0, -30.0]
    for v1, v2 in zip(vels, vels[::-1]):
        tau, st = c_friction(cfg, (v1, v2))
        assert st == 0
        ref = [friction_ref(b[0], fc[0], fs[0], vs, eps, v1), friction_ref(b[1], fc[1], fs[1], vs, eps, v2)]
        np.testing.assert_allclose(tau, ref, rtol=1e-13, atol=1e-300)
        # friction opposes the motion
        assert all(t * v >= 0.0 for t, v in zip(tau, (v1, v2)))
    assert list(c_friction(cfg, (0.0, 0.0))[0]) == [0.0, 0.0]
    # the break-away peak: near v = a few eps the Coulomb + Stribeck part exceeds f_c
    tau, _ = c_friction(cfg, (0.02, 0.02))
    assert tau[0] - b[0] * 0.02 > fc[0]


def test_friction_nonfinite_velocity(m, c_friction):
    cfg = pcfg(m, viscous=(0.1, 0.1), coulomb=(0.05, 0.05), static=(0.07, 0.07))
    tau, st = c_friction(cfg, (0.1, math.nan))
    assert st == 1 and list(tau) == [0.0, 0.0]


def test_plant_step_is_rk4_on_the_reduced_dynamics_with_friction(lib, m):
    """One control period, 10 RK4 substeps of D qdd + C qd + g = u - tau_f, recomputed in Python."""
    b, fc, fs, vs, eps = (0.1, 0.1), (0.05, 0.05), (0.07, 0.07), 0.05, 0.01
    cfg = pcfg(m, period_s=1e-3, step_s=1e-4, viscous=b, coulomb=fc, static=fs, vs=vs, eps=eps)
    q0, qd0, u = np.array([0.1, 2.5]), np.array([0.02, -0.5]), np.array([1.2, -0.4])
    plant = lib.plant(cfg, q0, qd0)

    def rhs(x):
        tau_f = friction_ref(np.array(b), np.array(fc), np.array(fs), vs, eps, x[2:])
        qdd, st = lib.forward_dynamics(x[:2], x[2:], u - tau_f)
        assert st[0] == 0
        return np.r_[x[2:], qdd[0]]

    x, h = np.r_[q0, qd0], 1e-4
    for _ in range(10):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert plant.step(u) == 0
    np.testing.assert_allclose(np.r_[plant.q, plant.qdot], x, rtol=1e-12, atol=1e-14)


def test_plant_error_leaves_state_unchanged(lib, m):
    plant = lib.plant(pcfg(m), (0.1, 2.5), (0.0, 0.0))
    assert plant.step((0.5, 0.5)) == 0
    before = core_bytes(plant)
    assert plant.step((math.nan, 0.0)) == 1
    assert core_bytes(plant) == before


# ---- closed-loop run -----------------------------------------------------------------

def python_loop(lib, c, p, q0, qd0, n):
    ctl, plant = lib.controller(c), lib.plant(p, q0, qd0)
    log, status = np.zeros((n, 7)), np.zeros(n, dtype=int)
    for k in range(n):
        q, qd = plant.q, plant.qdot
        u, st = ctl.step(q, qd)
        log[k] = [k / c.rate_hz, *q, *qd, *u]
        status[k] = st
        if k + 1 < n:
            pst = plant.step(u)
            assert pst == 0
    return log, status


@pytest.mark.parametrize("name", ["paper.toml", "paper_ideal.toml"])
def test_python_loop_reproduces_simulate_bit_for_bit(lib, name):
    from codegen.spec import experiment
    from codegen.runtime import simulate as runtime
    exp = experiment.load(EXPERIMENTS / name)
    c, p = runtime.configs(exp, lib)
    n = exp.n_samples
    assert n == 2001
    log, status, run_status = lib.simulate(c, p, exp.q0, exp.qdot0, n)
    assert run_status == 0
    assert log.shape == (n, 7)
    ref_log, ref_status = python_loop(lib, c, p, exp.q0, exp.qdot0, n)
    assert np.array_equal(status, ref_status)
    assert np.array_equal(log, ref_log)       # bit for bit, t included
    assert np.array_equal(log[:, 0], np.arange(n) / 1000.0)
    assert list(log[0, 1:3]) == list(exp.q0) and list(log[0, 3:5]) == list(exp.qdot0)
    # the run settles near the goal within the 2 s (§5: about 0.4-0.45 s); with friction, the
    # stiction dead band |Kp e| <= f_s + |f_c feed-forward| = 0.12 N m allows up to 0.012 rad
    assert np.max(np.abs(log[-1, 1:3] - exp.goal)) < (0.015 if exp.friction.static[0] else 1e-3)
    assert np.max(np.abs(log[-1, 3:5])) < 1e-2


def test_simulate_rejects_bad_configs(lib, m):
    log, status, st = lib.simulate(ccfg(m, rate_hz=0.0), pcfg(m), (0.1, 2.5), (0.0, 0.0), 10)
    assert st == 5 and log.shape == (0, 7)
    log, status, st = lib.simulate(ccfg(m), pcfg(m, step_s=3e-4), (0.1, 2.5), (0.0, 0.0), 10)
    assert st == 5 and log.shape == (0, 7)
