"""Inertial identification's numerical core (issue 25, items 3): preprocessing, weighted base LS, consistent fit.

The plant is tests/numeric_serial2r.py, a closed-form planar 2R arm independent of ccgen; its regressor is that
model evaluated at unit parameter vectors and its base map comes from a pivoted QR of its own.
"""
from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from codegen.identification.inertial_fit import (LinkParams, base_fit, condition_number, consistent_fit, identify,
                                           is_consistent, standard_from_links)
from codegen.identification.logs import preprocess, read_log
from codegen.identification.report import identified_toml
from codegen.spec.errors import SpecError
from numeric_serial2r import (LINKS, NAMES, NOMINAL_FILE, NOMINAL_MOTOR, Serial2R, base_map, energy,
                              inverse_dynamics, standard)

REG = Serial2R()
K = base_map(REG)
NOMINAL = standard(NOMINAL_FILE, NOMINAL_MOTOR)
# the true plant: every mass, com component, inertia and motor inertia 20% off the nominal (signs alternate)
TRUE_FILE = {"link1": (0.8 * 1.2, (0.15 * 0.8, 0.01 * 1.2), 6e-3 * 0.8),
             "link2": (0.5 * 0.8, (0.12 * 1.2, -0.005 * 0.8), 2.5e-3 * 1.2)}
TRUE_MOTOR = {"q1": 2e-3 * 1.2, "q2": 1e-3 * 0.8}
PI_TRUE = standard(TRUE_FILE, TRUE_MOTOR)


def multisine(t: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 5-harmonic multi-sine per joint at 0.1 Hz (period 10 s) with random phases; analytic derivatives."""
    rng = np.random.default_rng(seed)
    q, qd, qdd = (np.zeros((t.size, 2)) for _ in range(3))
    centre = (0.3, 0.8)
    for i in range(2):
        for k in range(1, 6):
            w, ph, A = 2 * math.pi * 0.1 * k, rng.uniform(0, 2 * math.pi), 0.9 / k
            q[:, i] += A * np.sin(w * t + ph)
            qd[:, i] += A * w * np.cos(w * t + ph)
            qdd[:, i] -= A * w * w * np.sin(w * t + ph)
        q[:, i] += centre[i]
    return q, qd, qdd


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def validation_error(pi: np.ndarray) -> float:
    """Relative RMS of u = Y π against the true plant's on a held-out trajectory (another seed)."""
    t = np.linspace(0, 10, 2001)
    q, qd, qdd = multisine(t, seed=99)
    return rel_rms(inverse_dynamics(pi, q, qd, qdd), inverse_dynamics(PI_TRUE, q, qd, qdd))


def noisy_log(seed: int = 1, counts: int = 4096, noise: float = 0.01, duration: float = 30.0):
    """The plant along a multi-sine at 1 kHz: q quantized to `counts` per revolution, u with `noise` x rms."""
    t = np.arange(0, duration, 1e-3)
    q, qd, qdd = multisine(t, seed)
    u = inverse_dynamics(PI_TRUE, q, qd, qdd)
    rng = np.random.default_rng(seed + 1000)
    if counts:
        step = 2 * math.pi / counts
        q = np.round(q / step) * step
    u = u + noise * np.sqrt(np.mean(u**2, axis=0)) * rng.standard_normal(u.shape)
    return t, q, u


def test_the_test_model_conserves_energy():
    # power u·qd equals dE/dt, E computed from the link velocities, not from M: checks M, c and g together
    t = np.linspace(0, 2, 20001)
    q, qd, qdd = multisine(t, seed=3)
    u = inverse_dynamics(PI_TRUE, q, qd, qdd)
    dE = np.gradient(energy(PI_TRUE, q, qd), t)
    # np.gradient's error is O(dt² E''') ~ 1e-7 here against a power of order 1-10 W
    assert np.max(np.abs(dE - np.sum(u * qd, axis=1))[5:-5]) < 1e-5 * np.max(np.abs(dE))


def test_the_base_map_spans_the_regressor_and_has_the_known_rank():
    # m2 appears only with h1x and I1, I1 only with Im1: 10 - 3 = 7 base parameters (numeric_serial2r's docstring)
    assert K.shape == (7, 10)
    q, qd, qdd = multisine(np.linspace(0, 10, 300), seed=5)
    Y = REG(q, qd, qdd)
    assert np.allclose(Y @ np.linalg.pinv(K) @ K, Y, rtol=0, atol=1e-12 * np.abs(Y).max())


def test_exact_data_recovers_the_base_parameters_to_rounding():
    q, qd, qdd = multisine(np.linspace(0, 10, 1000, endpoint=False), seed=2)
    Y = REG(q, qd, qdd)
    fit = base_fit(Y, inverse_dynamics(PI_TRUE, q, qd, qdd), K)
    truth = K @ PI_TRUE
    # rounding: ~1e-16 x the condition number (reported, < 1e3 here) of the weighted problem
    assert fit.condition < 1e3
    assert np.max(np.abs(fit.beta - truth) / np.abs(truth)) < 1e-10
    assert fit.relative_rms < 1e-12 and np.all(fit.std < 1e-10 * np.abs(truth))


def test_noisy_quantized_log_through_the_preprocessing_validates_under_half_a_percent():
    t, q, u = noisy_log()
    prep = preprocess(t, q, u)
    # the content ends at 0.5 Hz (5th harmonic of 0.1 Hz); the cutoff is 4x the detected edge, clamped >= 1 Hz
    assert 1.0 <= prep.cutoff_hz <= 5.0 and not prep.cutoff_given
    assert prep.edge_s > 0 and prep.decimation >= 1
    fit = base_fit(REG(prep.q, prep.qd, prep.qdd), prep.u, K)
    cons = consistent_fit(fit, K, NAMES, LINKS, NOMINAL)
    assert is_consistent(cons.pi, NAMES, LINKS)
    err, nominal_err = validation_error(cons.pi), validation_error(NOMINAL)
    # the target from a noisy log: 0.5%; the nominal, 20% off, is far worse
    assert err < 5e-3, (err, nominal_err)
    assert nominal_err > 0.05


def test_exact_log_through_the_preprocessing_validates_under_half_a_permille():
    # no quantization, no noise: what is left is the filter's and the differences' error (issue: 0.05%)
    t, q, u = noisy_log(counts=0, noise=0.0)
    prep = preprocess(t, q, u)
    fit = base_fit(REG(prep.q, prep.qd, prep.qdd), prep.u, K)
    assert validation_error(consistent_fit(fit, K, NAMES, LINKS, NOMINAL).pi) < 5e-4


def test_keeping_the_edges_costs_accuracy():
    # the cut is what makes the exact log's fit good: without it (decimation only), the error is larger
    from scipy.signal import butter, sosfiltfilt
    t, q, u = noisy_log(counts=0, noise=0.0)
    prep = preprocess(t, q, u)
    sos = butter(4, prep.cutoff_hz, fs=1000.0, output="sos")
    qf, uf = sosfiltfilt(sos, q, axis=0), sosfiltfilt(sos, u, axis=0)
    qd, qdd = np.gradient(qf, 1e-3, axis=0), np.gradient(np.gradient(qf, 1e-3, axis=0), 1e-3, axis=0)
    s = slice(0, None, prep.decimation)
    uncut = base_fit(REG(qf[s], qd[s], qdd[s]), uf[s], K)
    cut = base_fit(REG(prep.q, prep.qd, prep.qdd), prep.u, K)
    e_uncut = validation_error(np.linalg.pinv(K) @ uncut.beta + (np.eye(10) - np.linalg.pinv(K) @ K) @ NOMINAL)
    e_cut = validation_error(np.linalg.pinv(K) @ cut.beta + (np.eye(10) - np.linalg.pinv(K) @ K) @ NOMINAL)
    # measured: 1.3e-7 cut against 3.9e-3 kept (the issue says 0.5-1.6%); a factor 100 leaves room for both
    assert e_cut < 1e-2 * e_uncut, (e_cut, e_uncut)


def test_consistent_fit_equals_the_unconstrained_one_when_that_is_consistent():
    t, q, u = noisy_log()
    prep = preprocess(t, q, u)
    fit = base_fit(REG(prep.q, prep.qd, prep.qdd), prep.u, K)
    auto = consistent_fit(fit, K, NAMES, LINKS, NOMINAL)
    assert auto.unconstrained_consistent
    # the base part is the WLS estimate itself; started from the nominal instead, the solver reaches it too
    assert np.allclose(K @ auto.pi, fit.beta, rtol=1e-12, atol=0)
    cold = consistent_fit(fit, K, NAMES, LINKS, NOMINAL, start="nominal")
    # least_squares' tolerances 1e-12 on a problem whose Hessian is R's (cond < 1e3): 1e-8 relative is loose
    assert np.allclose(K @ cold.pi, fit.beta, rtol=1e-8, atol=0)
    assert np.allclose(cold.pi, auto.pi, rtol=1e-6, atol=1e-12)


def test_consistent_fit_holds_the_constraint_when_the_data_breaks_it():
    # a log whose motor-2 inertia estimate is negative (it is a base parameter on its own: K's row for Im2)
    q, qd, qdd = multisine(np.linspace(0, 10, 1000, endpoint=False), seed=2)
    bad = PI_TRUE.copy()
    bad[9] = -5e-4
    fit = base_fit(REG(q, qd, qdd), inverse_dynamics(bad, q, qd, qdd), K)
    cons = consistent_fit(fit, K, NAMES, LINKS, NOMINAL)
    assert not cons.unconstrained_consistent
    assert is_consistent(cons.pi, NAMES, LINKS)
    assert 0 <= cons.motor_inertia["q2"] < 1e-8           # at the bound (the solver's tolerance, in kg m²)
    assert cons.base_misfit > 0


def test_the_planar_consistency_condition():
    # m > 0 and I_zz about the origin >= |h|²/m, i.e. the inertia about the com >= 0
    pi = NOMINAL.copy()
    assert is_consistent(pi, NAMES, LINKS)
    m, hx, hy = pi[4:7]
    pi[7] = (hx * hx + hy * hy) / m * (1 - 1e-9)         # just below: a negative inertia about the com
    assert not is_consistent(pi, NAMES, LINKS)
    pi = NOMINAL.copy()
    pi[0] = -0.1
    assert not is_consistent(pi, NAMES, LINKS)


def test_the_file_form_round_trips():
    lps = [LinkParams(n, m, c, i) for n, (m, c, i) in TRUE_FILE.items()]
    pi = standard_from_links(NAMES, LINKS, lps, TRUE_MOTOR)
    assert np.allclose(pi, PI_TRUE, rtol=1e-14, atol=0)


def test_a_constant_log_is_refused_with_its_condition_number():
    N = 500
    q = np.tile([0.3, 0.8], (N, 1))
    Y = REG(q, np.zeros((N, 2)), np.zeros((N, 2)))
    with pytest.raises(SpecError, match=r"condition number is (\S+) .*above the bound 10000") as e:
        base_fit(Y, inverse_dynamics(PI_TRUE, q, np.zeros((N, 2)), np.zeros((N, 2))), K)
    # only gravity's columns live at one posture: rank 2 of 7, so the number is rounding's, ~1e16 or inf
    assert float(str(e.value).split("condition number is ")[1].split()[0]) > 1e12


def test_a_barely_moving_log_is_refused_with_its_condition_number():
    t = np.linspace(0, 10, 1000)
    q, qd, qdd = multisine(t, seed=2)
    q = 0.3 + 1e-4 * (q - 0.3)        # 0.1 mrad of motion: velocities and accelerations ~1e-4 of gravity's
    qd, qdd = 1e-4 * qd, 1e-4 * qdd
    with pytest.raises(SpecError, match=r"condition number is [0-9.e+]+ .*does not excite"):
        base_fit(REG(q, qd, qdd), inverse_dynamics(PI_TRUE, q, qd, qdd), K)


def test_a_base_map_of_another_mechanism_is_refused():
    q, qd, qdd = multisine(np.linspace(0, 10, 300), seed=5)
    with pytest.raises(SpecError, match="does not span"):
        base_fit(REG(q, qd, qdd), np.zeros((300, 2)), K[:5])


def test_the_condition_number_ignores_units():
    A = np.random.default_rng(0).standard_normal((100, 3))
    assert math.isclose(condition_number(A), condition_number(A * [1e-3, 1.0, 1e4]), rel_tol=1e-12)


def test_identified_planar_file_keeps_everything_else_and_loads():
    from codegen.spec.mechanism import load, resolve
    text = resolve("rpdr").read_text(encoding="utf-8")
    lps = [LinkParams(f"link{i}", 0.2 + 0.01 * i, (0.14, 0.001 * i), 2.5e-3 + 1e-4 * i) for i in range(1, 5)]
    out = identified_toml(text, lps, {"q1": 3.1e-3, "q2": 3.4e-3}, header=["identified by a test"])
    data = tomllib.loads(out)
    assert data["link"][2]["com"] == [0.14, 0.003] and data["link"][3]["inertia"] == 2.5e-3 + 4e-4
    assert data["joint"][1]["motor_inertia"] == 3.4e-3 and "motor_inertia" not in data["joint"][2]
    # every comment line of the nominal is still there, in order
    comments = [ln for ln in text.splitlines() if ln.lstrip().startswith("#")]
    kept = [ln for ln in out.splitlines() if ln.lstrip().startswith("#")]
    assert [c for c in kept if c in comments] == comments
    assert "motor_inertia = 0.0034    # kg m^2, motor and transmission" not in out   # q2's line has no comment
    assert "motor_inertia = 0.0031    # kg m^2, motor and transmission" in out
    import pathlib
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "ident.toml"
        p.write_text(out, encoding="utf-8")
        mech = load(str(p))
    assert mech.link("link3").com == (0.14, 0.003)


def test_identified_spatial_file_replaces_rods_and_loads():
    from codegen.spec.mechanism import load, resolve
    text = resolve("delta").read_text(encoding="utf-8")
    I_c = ((1e-4, 1e-6, 0.0), (1e-6, 2e-3, 0.0), (0.0, 0.0, 2.1e-3))
    lps = [LinkParams("arm1", 0.33, (0.12, 0.001, -0.002), I_c), LinkParams("platform", 0.45, (0.0, 0.0, 0.01),
                                                                            I_c)]
    out = identified_toml(text, lps, {"theta1": 1.2e-4})
    data = tomllib.loads(out)
    arm1 = data["link"][0]
    assert "rod" not in arm1 and arm1["inertia"][1] == [1e-6, 2e-3, 0.0] and arm1["mass"] == 0.33
    assert data["link"][1].get("rod") is True                     # forearm1 untouched
    import pathlib
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "ident.toml"
        p.write_text(out, encoding="utf-8")
        mech = load(str(p))
    assert mech.link("platform").com == (0.0, 0.0, 0.01)


def test_an_unknown_link_in_the_file_is_refused():
    from codegen.spec.mechanism import resolve
    with pytest.raises(SpecError, match="no \\[\\[link\\]\\] named nope"):
        identified_toml(resolve("rpdr").read_text(encoding="utf-8"), [LinkParams("nope", 1.0, (0.1, 0.0), 1e-3)],
                        {})


# ---- spatial links: the pseudo-inertia route, on a linear model with a random regressor (the fit needs no physics)

SPATIAL_NAMES = ["m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"] * 2 + ["Im"]
SPATIAL_LINKS = ["body"] * 10 + ["rod"] * 10 + ["j1"]
ROT = np.linalg.qr(np.random.default_rng(4).standard_normal((3, 3)))[0]
BODY = LinkParams("body", 1.3, (0.05, -0.02, 0.1),
                  tuple(map(tuple, ROT @ np.diag([2e-3, 3e-3, 4e-3]) @ ROT.T)))    # type: ignore[arg-type]
ROD = LinkParams("rod", 0.15, (0.275, 0.0, 0.0), ((0.0, 0.0, 0.0), (0.0, 3.78e-3, 0.0), (0.0, 0.0, 3.78e-3)))
SPATIAL_TRUE = standard_from_links(SPATIAL_NAMES, SPATIAL_LINKS, [BODY, ROD], {"j1": 1e-4})


def spatial_fit(pi: np.ndarray, K: np.ndarray) -> tuple:
    rng = np.random.default_rng(7)
    Y = rng.standard_normal((400, 3, K.shape[0])) @ K
    return base_fit(Y, Y @ pi, K, cond_max=1e6)


def test_spatial_exact_data_with_a_full_rank_map_returns_the_plant():
    # K = 1: every standard parameter identifiable; the rod's pseudo-inertia is singular (rank 2: a thin rod),
    # so the consistent solution sits on the boundary, reached to the ε margin (1e-10 of m ℓ²)
    K1 = np.eye(21)
    cons = consistent_fit(spatial_fit(SPATIAL_TRUE, K1), K1, SPATIAL_NAMES, SPATIAL_LINKS, SPATIAL_TRUE * 1.2)
    assert is_consistent(cons.pi, SPATIAL_NAMES, SPATIAL_LINKS)
    assert np.allclose(cons.pi, SPATIAL_TRUE, rtol=0, atol=1e-8)
    body = cons.links[0]
    assert np.allclose(body.com, BODY.com, atol=1e-9) and np.allclose(body.inertia, BODY.inertia, atol=1e-9)


def test_spatial_inconsistent_estimate_is_pulled_into_the_cone():
    # an estimate whose body breaks the triangle inequality (I_c = diag(1e-3, 1e-3, 5e-3): 5 > 1 + 1)
    bad = LinkParams("body", 1.3, (0.05, -0.02, 0.1), ((1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 5e-3)))
    pi_bad = standard_from_links(SPATIAL_NAMES, SPATIAL_LINKS, [bad, ROD], {"j1": 1e-4})
    assert not is_consistent(pi_bad, SPATIAL_NAMES, SPATIAL_LINKS)
    K1 = np.eye(21)
    cons = consistent_fit(spatial_fit(pi_bad, K1), K1, SPATIAL_NAMES, SPATIAL_LINKS, SPATIAL_TRUE)
    assert not cons.unconstrained_consistent and cons.base_misfit > 0 and cons.converged
    assert is_consistent(cons.pi, SPATIAL_NAMES, SPATIAL_LINKS)
    ev = np.linalg.eigvalsh(np.array(cons.links[0].inertia))
    assert ev[2] <= ev[0] + ev[1] + 1e-12        # the triangle inequality, to rounding of 1e-3-sized moments


def test_spatial_prior_fills_the_null_space():
    # K keeps the first 15 directions of a random basis: the other 6 come from the nominal (the prior)
    rng = np.random.default_rng(11)
    Q = np.linalg.qr(rng.standard_normal((21, 21)))[0]
    K15 = Q[:, :15].T
    nominal = SPATIAL_TRUE * 1.1
    cons = consistent_fit(spatial_fit(SPATIAL_TRUE, K15), K15, SPATIAL_NAMES, SPATIAL_LINKS, nominal)
    assert np.allclose(K15 @ cons.pi, K15 @ SPATIAL_TRUE, rtol=0, atol=1e-9)
    assert is_consistent(cons.pi, SPATIAL_NAMES, SPATIAL_LINKS)


def test_a_nan_sample_is_refused():
    q, qd, qdd = multisine(np.linspace(0, 10, 300), seed=5)
    Y = REG(q, qd, qdd)
    u = inverse_dynamics(PI_TRUE, q, qd, qdd)
    u[17, 1] = np.nan
    with pytest.raises(SpecError, match="1 sample.*index 17"):
        base_fit(Y, u, K)


def test_a_simulate_layout_log_read_preprocessed_and_identified(tmp_path):
    # `ccgen simulate`'s columns t,q1,q2,qd1,qd2,u1,u2,status; read by logs.read_log (qd and status ignored)
    t, q, u = noisy_log(seed=3, duration=20.0)
    p = tmp_path / "run.csv"
    rows = np.column_stack([t, q, np.zeros_like(q), u, np.zeros(t.size)])
    p.write_text("t,q1,q2,qd1,qd2,u1,u2,status\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows)
                 + "\n", encoding="utf-8")
    log = read_log(p, 2, 1e-3)
    prep = preprocess(log.t, log.q, log.u, where=log.name)
    t2, q2, u2 = noisy_log(seed=4, duration=20.0)
    prep2 = preprocess(t2, q2, u2)
    fit, cons = identify(REG, K, [prep, prep2], NOMINAL)
    assert fit.samples == prep.t.size + prep2.t.size
    assert validation_error(cons.pi) < 5e-3        # the target from noisy logs


def test_the_content_edge_is_found_under_quantization_noise():
    from codegen.identification.logs import content_edge_hz
    t = np.arange(0, 20, 1e-3)
    step = 2 * math.pi / 4096
    q = np.round(np.column_stack([0.8 * np.sin(2 * math.pi * 2.0 * t), 0.5 * np.sin(2 * math.pi * 0.5 * t)])
                 / step) * step
    # the 2 Hz sine is the highest content; the periodogram's resolution is 0.05 Hz, the window's main lobe
    # 4 bins wide either side
    assert 1.95 <= content_edge_hz(q, 1000.0) <= 2.25


def test_preprocess_refuses_uneven_time_stamps():
    t, q, u = noisy_log(duration=5.0)
    t = t.copy()
    t[100:] += 0.5e-3
    with pytest.raises(SpecError, match="not uniformly spaced"):
        preprocess(t, q, u)


def test_the_standard_errors_are_honest_on_noisy_logs():
    # over 5 logs (different noise and trajectories), (β̂ - β_true)/std should be ~N(0, 1): its rms over 35
    # estimates is sqrt(χ²₃₅/35), in [0.76, 1.23] with 95% probability; measured 1.07. The decimation to
    # 3x the cutoff is what makes the residuals white enough (at 10x, decimation 29, it came out 1.97)
    z = []
    for seed in range(1, 6):
        t, q, u = noisy_log(seed=seed)
        prep = preprocess(t, q, u)
        fit = base_fit(REG(prep.q, prep.qd, prep.qdd), prep.u, K)
        z.append((fit.beta - K @ PI_TRUE) / fit.std)
    assert 0.7 < float(np.sqrt(np.mean(np.square(z)))) < 1.4


def _objective(fit, K, names, links, nominal, prior_std=0.25):
    """consistent_fit's objective (the module docstring's): the weighted base misfit plus the null-space prior."""
    from codegen.identification.inertial_fit import _groups, _scales
    s, _ = _scales(_groups(names, links), nominal, K.shape[1])
    Ks = K * s
    Pnull = np.eye(K.shape[1]) - np.linalg.pinv(Ks) @ Ks
    return lambda pi: (float(np.sum((fit.R @ (K @ pi - fit.beta)) ** 2))
                       + float(np.sum((Pnull @ (pi / s - nominal / s)) ** 2)) / prior_std**2)


def test_barrier_solution_is_the_constrained_optimum_found_by_slsqp():
    # an independent solver on an independent form of the same constraints: SLSQP (scipy) with the planar
    # conditions as scalar inequalities m >= 0, m I_zz - |h|² >= 0, I_m >= 0, from the nominal. Both minimise
    # the same convex objective, so they agree to the solvers' tolerances.
    from scipy.optimize import minimize
    q, qd, qdd = multisine(np.linspace(0, 10, 1000, endpoint=False), seed=2)
    bad = PI_TRUE.copy()
    bad[9] = -5e-4                              # motor 2's inertia negative: the data break the constraint
    u = inverse_dynamics(bad, q, qd, qdd)
    u = u + 0.01 * np.std(u, axis=0) * np.random.default_rng(4).standard_normal(u.shape)   # 1% noise: real weights
    fit = base_fit(REG(q, qd, qdd), u, K)
    cons = consistent_fit(fit, K, NAMES, LINKS, NOMINAL)
    assert not cons.unconstrained_consistent and cons.converged
    f = _objective(fit, K, NAMES, LINKS, NOMINAL)
    scale = np.abs(NOMINAL) + 1e-3
    cs = []
    for base in (0, 4):                          # the two links' (m, mcx, mcy, Izz)
        cs.append({"type": "ineq", "fun": lambda x, b=base: (x * scale)[b]})
        cs.append({"type": "ineq", "fun": lambda x, b=base: ((x * scale)[b] * (x * scale)[b + 3]
                                                               - (x * scale)[b + 1] ** 2 - (x * scale)[b + 2] ** 2)})
    cs += [{"type": "ineq", "fun": lambda x, j=j: (x * scale)[j]} for j in (8, 9)]
    f0 = f(NOMINAL)
    ref = minimize(lambda x: f(x * scale) / f0, NOMINAL / scale, method="SLSQP", constraints=cs,
                   options={"ftol": 1e-15, "maxiter": 2000})
    assert ref.success, ref.message
    pi_ref = ref.x * scale
    # the barrier's gap bound is 1e-8 of the objective; SLSQP's ftol 1e-15 relative: the objectives agree to
    # 1e-6 relative (SLSQP's constraint tolerance leaves it a little below the feasible optimum at most)
    assert abs(f(cons.pi) - f(pi_ref)) <= 1e-6 * f(pi_ref), (f(cons.pi), f(pi_ref))
    # and the parameters: the objective is strictly convex (prior on the null space, data on the rest)
    assert np.allclose(cons.pi, pi_ref, rtol=1e-3, atol=1e-7 * float(np.max(np.abs(NOMINAL))))


def test_spatial_barrier_solution_is_not_improved_toward_any_consistent_point():
    # optimality over a convex set: from the solution toward any consistent point x (the segment stays
    # consistent), the objective does not decrease beyond the barrier's gap bound. The x are random bodies
    # built from a random positive second moment Σ (I = tr Σ 1 - Σ: the triangle inequality holds)
    bad = LinkParams("body", 1.3, (0.05, -0.02, 0.1), ((1e-3, 0, 0), (0, 1e-3, 0), (0, 0, 5e-3)))
    pi_bad = standard_from_links(SPATIAL_NAMES, SPATIAL_LINKS, [bad, ROD], {"j1": 1e-4})
    K1 = np.eye(21)
    fit = spatial_fit(pi_bad, K1)
    cons = consistent_fit(fit, K1, SPATIAL_NAMES, SPATIAL_LINKS, SPATIAL_TRUE)
    f = _objective(fit, K1, SPATIAL_NAMES, SPATIAL_LINKS, SPATIAL_TRUE)
    f_sol = f(cons.pi)
    assert cons.converged and cons.gap <= 1e-8 * max(f_sol, 1.0)
    rng = np.random.default_rng(3)

    def body(name: str) -> LinkParams:
        G = rng.standard_normal((3, 3)) * 0.05
        S = G @ G.T
        return LinkParams(name, float(rng.uniform(0.2, 2.0)), tuple(rng.uniform(-0.1, 0.1, 3)),
                          tuple(tuple(r) for r in np.trace(S) * np.eye(3) - S))
    for _ in range(200):
        x = standard_from_links(SPATIAL_NAMES, SPATIAL_LINKS, [body("body"), body(ROD.name)],
                                {"j1": float(rng.uniform(0, 1e-3))})
        assert is_consistent(x, SPATIAL_NAMES, SPATIAL_LINKS)
        for h in (1e-1, 1e-3, 1e-5):
            assert f(cons.pi + h * (x - cons.pi)) >= f_sol - 2 * cons.gap, h
