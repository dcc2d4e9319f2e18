"""test_physics.py - physical identities of the compiled RPDR model: D SPD, Ḋ − 2C skew, energy, loop closure, singularities.

See §1, §3 and §7 of the RPDR model sheet.
"""
import math

import numpy as np
import pytest

import numeric_rpdr as nr
from helpers import DATA, ROOT, frictionless_plant, vec
from codegen.spec import experiment
from codegen.runtime import simulate as runtime

STATUS_NO_ASSEMBLY, STATUS_NEAR_SINGULAR = 2, 3
Q0_PAPER = np.radians([-26.0, 122.0])   # the paper's start (rad)
GOAL = np.radians([30.0, 180.0])         # the paper's goal (rad)
KP = np.array([10.0, 10.0])              # N m/rad


def _kinetic_plus_potential(lib, q, qd):
    """½ q̇ᵀ D q̇ + V (J) at rows of (q, q̇), from the library; every status must be OK."""
    q, qd = np.ascontiguousarray(q), np.ascontiguousarray(qd)   # the binding refuses strided views
    m = lib.model(q, qd)
    V, st = lib.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    return 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd) + V


def _sin34(qp):
    return np.sin(qp[:, 0] + qp[:, 2] - qp[:, 1] - qp[:, 3])


# ---- D and C ------------------------------------------------------------------

def test_mass_matrix_symmetric_positive_definite(lib, points):
    q, qd = points
    m = lib.model(q, qd)
    assert np.all(m["status"] == 0)
    D = m["D"]
    asym = float(np.max(np.abs(D - D.transpose(0, 2, 1))))
    eig_min = float(np.linalg.eigvalsh(0.5 * (D + D.transpose(0, 2, 1)))[:, 0].min())
    print(f"\n  D: worst |D - Dᵀ| {asym:.3e} kg m², smallest eigenvalue {eig_min:.4e} kg m²")
    # D12 and D21 are separate sums of products of entries ≤ 0.4 kg m²: rounding only.
    assert asym <= 1e-14
    np.linalg.cholesky(D)  # raises unless every D is positive definite
    # D = ρᵀD'ρ with ρ's top block I and D' ⪰ diag(Im, Im, 0, 0), so D ⪰ Im·I; 1e-12 relative for rounding.
    assert eig_min >= nr.P.Im * (1.0 - 1e-12)


def test_ddot_minus_2c_is_skew_symmetric(lib, points):
    """Ḋ = Σ_k ∂D/∂q_k q̇_k, by the central stencil in t along q(t) = q + t q̇."""
    q, qd = points
    h = 1e-5  # s
    D = {k: lib.model(q + k * h * qd, qd)["D"] for k in (-2, -1, 1, 2)}
    ddot = (D[-2] - 8.0 * D[-1] + 8.0 * D[1] - D[2]) / (12.0 * h)
    C, st = lib.coriolis(q, qd)
    assert np.all(st == 0)
    S = ddot - 2.0 * C
    scale = 1.0 + np.abs(ddot).max(axis=(1, 2))
    err = float(np.max(np.abs(S + S.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    wrong = float(np.min(np.abs((ddot - C) + (ddot - C).transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    print(f"\n  Ḋ − 2C: worst |S + Sᵀ| / (1 + |Ḋ|) {err:.3e}; with C instead of 2C the best is {wrong:.3e}")
    # FD error bound: truncation h⁴ |d⁵D/dt⁵| / 30 plus rounding (18/12) eps |D| / h ≈ 1e-11. |d⁵D/dt⁵|
    # grows like |q̇|⁵/|sin|⁵ near the singular margin (|q̇| ≤ 7, |sin| ≥ 0.2): measured 1.3e-10; 1e-8.
    assert err <= 1e-8
    assert wrong >= 1e-5  # the check has power: Ḋ − C fails it by orders of magnitude at every point
    assert np.median(np.abs(ddot).max(axis=(1, 2))) > 1e-2  # the identity is not trivially 0 = 0


# ---- energy -------------------------------------------------------------------

def test_energy_conserved_passive_frictionless(lib, binding):
    """u = 0, no friction, from (−26°, 122°) at rest: the C plant for 0.5 s (it leaves the workspace at ~0.58 s)."""
    plant = lib.plant(frictionless_plant(binding), Q0_PAPER, [0.0, 0.0])
    q, qd = [plant.q], [plant.qdot]
    for k in range(500):
        assert plant.step([0.0, 0.0]) == 0, f"plant failed at period {k}"
        q.append(plant.q)
        qd.append(plant.qdot)
    q, qd = np.array(q), np.array(qd)
    E = _kinetic_plus_potential(lib, q, qd)
    drift = float(np.max(np.abs(E - E[0])) / abs(E[0]))
    print(f"\n  passive: E0 = {E[0]:.6f} J, max |ΔE|/|E0| = {drift:.3e} over 0.5 s, |q̇| reaches "
          f"{np.abs(qd).max():.2f} rad/s")
    # The numeric model gives the same energy (independent check of D and V along the way).
    assert nr.energy(q[-1], qd[-1]) == pytest.approx(E[-1], rel=1e-12, abs=1e-12)  # rounding only
    # RK4 at 1e-4 s: local error ~h⁵; over 5000 steps the drift is ~1e-11 even as it nears the boundary.
    assert drift <= 1e-8
    assert np.abs(qd).max() > 1.0  # it really moved


def _rk4_pd_run(lib, q0, t_end, h):
    """Fixed-step RK4 of D q̈ + C q̇ + g = u, u = −Kp (q − q_d) + g(q_d) (K_v = 0) evaluated in each stage."""
    g_goal, st = lib.gravity(GOAL)
    assert st[0] == 0
    g_goal = g_goal[0]

    def f(x):
        u = -KP * (x[:2] - GOAL) + g_goal
        qdd, st = lib.forward_dynamics(x[:2], x[2:], u)
        assert st[0] == 0
        return np.r_[x[2:], qdd[0]]

    x = np.r_[q0, 0.0, 0.0]
    xs = [x]
    for _ in range(int(round(t_end / h))):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        xs.append(x)
    return np.array(xs), g_goal


def test_energy_conserved_pd_simple_gravity_without_damping(lib):
    """H = ½ q̇ᵀDq̇ + V + ½ q̃ᵀKp q̃ − g(q_d)ᵀq is conserved with K_v = 0 (sheet §7); (20°, 170°), 2 s."""
    xs, g_goal = _rk4_pd_run(lib, np.radians([20.0, 170.0]), t_end=2.0, h=1e-4)
    q, qd = np.ascontiguousarray(xs[:, :2]), np.ascontiguousarray(xs[:, 2:])
    qt = q - GOAL
    H = _kinetic_plus_potential(lib, q, qd) + 0.5 * np.einsum("ni,i,ni->n", qt, KP, qt) - q @ g_goal
    drift = float(np.max(np.abs(H - H[0])) / abs(H[0]))
    qp, _ = lib.sigma(q)
    print(f"\n  PD, K_v = 0: H0 = {H[0]:.6f} J, max |ΔH|/|H0| = {drift:.3e} over 2 s, "
          f"min |sin(θ3 − θ4)| = {np.abs(_sin34(qp)).min():.3f}")
    # The sheet measures ~3e-15 (RK4 at 1e-4 s, the motion stays at |sin| ≥ 0.7); 1e-8 as specified.
    assert drift <= 1e-8
    assert np.ptp(q, axis=0).min() > 0.05  # it really swung (rad)


# ---- loop closure -------------------------------------------------------------

@pytest.mark.parametrize("path", [DATA / "rpdr_paper_ideal.toml",
                                  ROOT / "experiments" / "paper.toml"], ids=["paper_ideal", "paper"])
def test_loop_closes_along_run(lib, path):
    run = runtime.simulate(experiment.load(path), lib)
    assert run.run_status == 0 and np.all(run.status == 0)
    assert len(run.t) == run.n_expected
    qp, st = lib.sigma(run.q)
    assert np.all(st == 0)
    residual = np.array([np.max(np.abs(nr.phi(x))) for x in qp])
    print(f"\n  {path.name}: max |φ(σ(q))| = {residual.max():.3e} m over {len(qp)} samples")
    # The closed-form σ is exact up to rounding: |φ| ~ eps · (a1 + a2 + a3 + a4 + c) ~ 1e-15 m.
    assert residual.max() <= 1e-12


# ---- singularity detection ----------------------------------------------------

def test_undamped_swing_from_paper_start_stops_at_singularity(lib, binding):
    """PD simple gravity, K_v = 0, from (−26°, 122°): nearing the type-2 point, it must stop with a status (§7)."""
    ccfg = binding.ControllerConfig(
        law=binding.LAWS["pd_simple_gravity"], velocity=binding.VELOCITY_MODES["exact"], rate_hz=1000.0,
        filter_cutoff_hz=50.0, encoder_counts=0, goal=vec(binding, *GOAL), kp=vec(binding, *KP),
        kv=vec(binding, 0.0, 0.0), coulomb_feedforward=vec(binding, 0.0, 0.0),
        torque_limit=vec(binding, math.inf, math.inf))
    n = 2001  # 2 s at 1 kHz, t = 0 included
    log, status, run_status = lib.simulate(ccfg, frictionless_plant(binding), Q0_PAPER, [0.0, 0.0], n)
    print(f"\n  undamped swing: run status {run_status} after {len(log)} of {n} samples "
          f"(t = {log[-1, 0]:.3f} s)")
    assert run_status in (STATUS_NEAR_SINGULAR, STATUS_NO_ASSEMBLY)
    assert len(log) < n                     # stopped before the end
    assert status[-1] == run_status         # the failing sample carries the status
    assert np.all(status[:-1] == 0)
    assert np.all(np.isfinite(log))         # no NaN (nor inf) was logged
