"""test_spatial_physics.py - physical identities of the generated `delta` and `stewart` C (issue 13 §4 Physics).

D symmetric positive definite (with each mechanism's own lower bound), Ḋ − 2C skew (Ḋ by central
differences of the C's D), energy conserved by the C plant (RK4) with no input and under PD with
K_v = 0 (the controller's zero-order hold accounted for exactly), and the loops closed to 1e-12 m
along those runs. Energies are the independent numpy model's (tests/numeric_spatial.py), evaluated
at the states the C integrated. Worst figures are printed (`pytest -s`).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import numeric_spatial as ns
from helpers import binding_of, frictionless_plant, report, vec
from spatial_common import NAMES, lib_of, points, residual_from_outputs

PERIOD = 1e-3            # s: 1 kHz (frictionless_plant), RK4 substeps of 1e-4 s
N_RUN = 1001             # samples: 1 s, t = 0 included
EVERY = 10               # energies (numpy, ~1-5 ms a point) at every 10th sample


@pytest.fixture(scope="module", params=NAMES)
def name(request):
    return request.param


# ---- D and C ------------------------------------------------------------------

# D ⪰ d_min 1: the Delta's arm rods and rotors alone have T = ½ Σ (m_a L_a²/3 + J_m) θ̇_i²; in Stewart every
# point of piston i moves along the leg at ṡ_i (the leg's rotation is perpendicular), so T ≥ ½ Σ m_piston ṡ_i².
D_MIN = {"delta": ns.DELTA["m_a"] * ns.DELTA["L_a"] ** 2 / 3 + ns.DELTA["J_m"], "stewart": ns.STEWART["piston_mass"]}


def test_D_symmetric_positive_definite(name):
    p = points(name)
    m = lib_of(name).model(p["q"], p["qd"])
    assert np.all(m["status"] == 0)
    D = m["D"]
    asym = float(np.max(np.abs(D - D.transpose(0, 2, 1)) / np.abs(D).max(axis=(1, 2))[:, None, None]))
    eig = np.linalg.eigvalsh(0.5 * (D + D.transpose(0, 2, 1)))[:, 0]
    print(f"\n  {name}: |D − Dᵀ| / max|D| {asym:.2e}, smallest eigenvalue {eig.min():.4e} (bound {D_MIN[name]:.4e})",
          end="")
    # D_ij and D_ji are separate sums (ρᵀD'ρ formed entry by entry): rounding of a few hundred terms.
    assert asym <= 1e-13
    np.linalg.cholesky(D)                                  # raises unless every D is positive definite
    assert eig.min() >= D_MIN[name] * (1.0 - 1e-12)        # the physical floor, less rounding


def test_Ddot_minus_2C_is_skew(name):
    """Ḋ by the 5-point central stencil of the C's D along q(t) = q + t q̇, against the C's Coriolis matrix."""
    lib, p = lib_of(name), points(name)
    q, qd = p["q"], p["qd"]
    # h = 1e-4 s (|q̇| ~ 1: steps of ~0.1 mrad / 0.1 mm). Truncation h⁴|D⁽⁵⁾|/30: measured on the numpy
    # model's smooth D, Stewart's worst point is 1.4e-7 of |Ḋ| at h = 1e-3, so ~1.4e-11 at 1e-4. Rounding:
    # D's own error (σ stops at |φ| ≤ 1e-12 m; the C's D is within ~1e-12 of numpy's, a smooth offset
    # more than noise) over h: ≲ (18/12) 1e-13 / 1e-4 ~ 1.5e-9. Measured: Delta 9.7e-11, Stewart 6.0e-10.
    h = 1e-4
    D = {k: lib.model(q + k * h * qd, qd)["D"] for k in (-2, -1, 1, 2)}
    Ddot = (D[-2] - 8.0 * D[-1] + 8.0 * D[1] - D[2]) / (12.0 * h)
    C, st = lib.coriolis(q, qd)
    assert np.all(st == 0)
    S = Ddot - 2.0 * C
    scale = np.abs(Ddot).max(axis=(1, 2))
    err = float(np.max(np.abs(S + S.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    W = Ddot - C            # the check has power: with C instead of 2C it fails by orders of magnitude
    wrong = float(np.min(np.abs(W + W.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    print(f"\n  {name}: Ḋ − C instead fails by at least {wrong:.2e}", end="")
    report(name, "|S + S^T| / max|Ddot|", err, 1e-8)        # ≲ 1.5e-9 expected (above)
    assert wrong >= 1e-3


# ---- energy and loop closure along C runs ----------------------------------------

def _start(name):
    """(q0, q̇0, u0). The Delta with u = 0, swinging about its hanging equilibrium (θ_i equal, V minimal:
    found on the numpy model). Stewart with the constant leg forces that hold home: with u = 0 its platform
    falls through the base within the second, and a constant u is conservative too (potential −uᵀq). Home
    is a saddle of V − u0ᵀq, so most starts drift to the singular surface within the second (measured: 7
    of seeds 0-7); seed 5 (test_numeric_spatial's) stays clear, and the test asserts that it does."""
    if name == "delta":
        m = ns.Spatial("delta")
        th = minimize_scalar(lambda t: m.potential(m.sigma([t] * 3)), bounds=(0, 3), method="bounded",
                             options={"xatol": 1e-10}).x
        rng = np.random.default_rng(31)
        return th + rng.uniform(-0.2, 0.2, 3), 0.5 * rng.normal(size=3), np.zeros(3)
    u0 = ns.Spatial("stewart").model(ns.HOME_S, np.zeros(6))["g"]
    rng = np.random.default_rng(5)
    return ns.HOME_S + rng.uniform(-0.02, 0.02, 6), 0.02 * rng.normal(size=6), u0


def _energies(name, q, qd):
    m = ns.Spatial(name)
    return np.array([m.energy(a, b) for a, b in zip(q, qd)])


def _loop_residuals(name, q):
    """Along logged q: (the C's σ residual warm-started from the previous sample, numpy's residual of the
    C's platform pose in `outputs`), worst over the run, m."""
    lib = lib_of(name)
    q = np.ascontiguousarray(q)
    qp, st = lib.sigma(q)
    assert np.all(st == 0)
    _, res, st = lib.sigma_from(q, np.vstack([qp[:1], qp[:-1]]))
    assert np.all(st == 0)
    out, st = lib.outputs(q)
    assert np.all(st == 0)
    return float(res.max()), max(residual_from_outputs(name, a, b) for a, b in zip(q, out))


def _check_loops(label, name, q):
    """The loop residual along a run (issue 13 §4: ≤ 1e-12 m)."""
    res_c, res_np = _loop_residuals(name, q)
    # The C's own measure, max |φ| over the loop equations' components: the built-ins' Newton stops only
    # below newton_tol = 1e-13 m (their [sigma] table), well inside the bound.
    report(name, f"{label} loop residual, sigma_from (m)", res_c, 1e-12)
    # Independently, numpy's leg-length / forearm-length error of the C's platform pose (outputs): the norm
    # of a loop's 3 components, each ≤ 1e-13 m, is ≤ √3 1e-13 m, plus rounding of the forward kinematics
    # (~1e-16 m), so the 1e-12 m as a distance holds with a margin of ~5.
    report(name, f"{label} loop residual, numpy of outputs (m)", res_np, 1e-12)


def test_energy_conserved_open_loop(name):
    """u = u0 held (0 for the Delta) for 1 s in the C plant: E − u0ᵀq stays constant to RK4 accuracy."""
    lib = lib_of(name)
    q0, qd0, u0 = _start(name)
    log, st = lib.plant_run(frictionless_plant(binding_of(lib)), q0, qd0, np.tile(u0, (N_RUN, 1)))
    assert st == 0 and len(log) == N_RUN
    n = lib.n
    q, qd = log[::EVERY, :n], log[::EVERY, n:]
    E = _energies(name, q, qd) - q @ u0
    T = 0.5 * np.array([b @ ns.Spatial(name).model(a, b)["D"] @ b for a, b in zip(q[::10], qd[::10])])
    drift = float(np.max(np.abs(E - E[0])))
    print(f"\n  {name} open loop: max T {T.max():.3e} J, motion {np.ptp(log[:, :n], axis=0).max():.3f}", end="")
    # RK4 at h = 1e-4 s: the global error ~ t h⁴ ω⁵ |x| for the fastest motion present (ω ≲ 100 rad/s):
    # ≲ 1e-9 of the energy exchanged (max T); 1e-8 of max T as the bound.
    report(name, "open loop |ΔE| / max T", drift / T.max(), 1e-8)
    assert np.ptp(log[:, :n], axis=0).max() > (0.05 if name == "delta" else 0.005)    # it really moved
    det, _ = lib.det(np.ascontiguousarray(log[:, :n]))
    assert np.abs(det).min() > 1e3 * binding_of(lib).DET_TOL     # well clear of the singular surface
    _check_loops("open loop", name, log[:, :n])


# PD with K_v = 0 (pd_simple_gravity: u = −Kp (q − q_d) + g(q_d)). Kp: a few times the gravity stiffness.
PD = {"delta": (np.array([0.2, -0.1, 0.3]), 2.0, np.array([0.5, 0.4, 0.6])),
      "stewart": (ns.HOME_S + np.array([0.03, -0.02, 0.01, 0.02, -0.03, 0.0]), 2000.0, ns.HOME_S)}


def test_energy_conserved_pd_without_damping(name):
    """H = T + V + ½ q̃ᵀKp q̃ − g(q_d)ᵀq under the C controller (1 kHz) and plant, K_v = 0, 1 s.

    The controller holds u over each period, which injects exactly ½ Δqᵀ Kp Δq per period (the work of
    the held spring force against the moving one); H minus that sum is conserved to RK4 accuracy.
    """
    lib = lib_of(name)
    b = binding_of(lib)
    goal, kp, q0 = PD[name]
    n = lib.n
    ccfg = b.ControllerConfig(law=b.LAWS["pd_simple_gravity"], velocity=b.VELOCITY_MODES["exact"], rate_hz=1 / PERIOD,
                              filter_cutoff_hz=50.0, encoder_counts=0, goal=vec(b, *goal), kp=vec(b, *[kp] * n),
                              kv=vec(b, *[0.0] * n), coulomb_feedforward=vec(b, *[0.0] * n),
                              torque_limit=vec(b, *[np.inf] * n))
    log, status, run = lib.simulate(ccfg, frictionless_plant(b), q0, np.zeros(n), N_RUN)
    assert run == 0 and np.all(status == 0) and len(log) == N_RUN
    q, qd, u = log[:, 1:1 + n], log[:, 1 + n:1 + 2 * n], log[:, 1 + 2 * n:]
    g_goal = ns.Spatial(name).model(goal, np.zeros(n))["g"]
    # the law, checked against the numpy g(q_d): the C's g agrees to ≤ 1e-11 (test_spatial_models)
    assert np.max(np.abs(u - (-kp * (q - goal) + g_goal))) <= 1e-9 * (1 + np.abs(u).max())
    dq = np.diff(q, axis=0)
    zoh = np.concatenate([[0.0], np.cumsum(0.5 * kp * np.einsum("ki,ki->k", dq, dq))])
    k = np.arange(0, N_RUN, EVERY)
    qt = q[k] - goal
    H = _energies(name, q[k], qd[k]) + 0.5 * kp * np.einsum("ki,ki->k", qt, qt) - q[k] @ g_goal
    swing = float(np.ptp(0.5 * kp * np.einsum("ki,ki->k", qt, qt)))      # the energy exchanged, J
    drift = float(np.max(np.abs(H - zoh[k] - (H[0] - zoh[0]))))
    print(f"\n  {name} PD: spring energy exchanged {swing:.3e} J, hold injection {zoh[-1]:.3e} J "
          f"(|ΔH| {np.max(np.abs(H - H[0])):.3e} J)", end="")
    # RK4 at 1e-4 s as in the open-loop run: 1e-8 of the energy exchanged.
    report(name, "PD |ΔH − hold| / exchanged", drift / swing, 1e-8)
    assert zoh[-1] > 1e3 * drift          # the hold's term is resolved: it is not noise being subtracted
    _check_loops("PD", name, q)
