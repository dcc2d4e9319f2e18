"""test_builtins_spatial.py - the spatial built-ins' (delta, stewart) compiled libraries against the independent numpy model.

test_builtins.py's counterpart for dimension 3: the planar suite's independent model
(numeric_generic) walks planar chains, so the spatial built-ins are checked against
tests/numeric_spatial.py instead, which shares no code with codegen (σ by three-sphere
intersection / a pose Newton continued from home, the reduced model from constant quadratic
forms in point velocities). The two models parameterise the free system differently (the
C's q' has universal-joint angles, the numpy model has none), so σ is compared where both
have it: the platform's world pose (the C's `outputs`), and the loops are closed by the
numpy model's geometry evaluated at the C's pose. D, C q̇, g, V, q̈ and u are the same
quantities in both. Errors are |a − b| / (1 + |b|) unless stated; worst errors are printed
(pytest -s). The runs (energy with constant u, PD) are on the C plant and controller alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import numeric_spatial as ns
from codegen.pipeline import library_for
from codegen.spec.mechanism import load
from helpers import binding_of, frictionless_plant, rel, report, vec

N_POINTS = 200               # issue 13 §4: 200 random points per mechanism
QDD_MAX = 20.0               # rad/s² or m/s²: q̈ ~ U(−QDD_MAX, QDD_MAX) for inverse dynamics


@dataclass(frozen=True)
class Case:
    """What one spatial mechanism's checks need: the sample draw, the runs, the tolerances."""

    seed: int
    qd_max: float        # rad/s or m/s
    u_max: float         # N m or N
    free_q0: tuple[float, ...]
    free_qd0: tuple[float, ...]
    pd: dict             # law, goal, kp, kv, limit, q0 (4 s at 1 kHz)
    tol: dict


HOME_S = tuple(float(s) for s in ns.HOME_S)

SPATIAL_CASES = {
    "delta": Case(
        seed=13, qd_max=3.0, u_max=1.0,
        free_q0=(0.3, 0.1, -0.2), free_qd0=(0.5, -0.4, 0.3),
        # D's eigenvalues 0.032-0.054 kg m² at the goal: kp = 2, kv = 0.6 give damping ratios 0.9-1.2,
        # every mode decaying at ≥ 4 /s, so 4 s shrink the 0.5 rad step below 1e-7.
        pd=dict(law="pd_full_gravity", goal=(0.4, 0.2, 0.5), kp=(2.0,) * 3, kv=(0.6,) * 3, limit=5.0,
                q0=(-0.2, 0.1, 0.0)),
        tol={
            # σ is a Newton solve (or a closed form) to ≲1e-14 m; |ρ| ≲ 10 at these points
            "pose": 1e-12,    # m: P against the three-sphere intersection
            "close": 1e-12,   # m: the loop bound
            "D": 1e-13,       # |D| ≤ 0.05 kg m²: rounding and the q' error × ρ (measured 2.5e-16)
            "g": 1e-12,       # |g| ≤ 1.4 N m (measured 2.2e-15)
            "V": 1e-12,       # J: both zero at z = 0 (measured 8e-15)
            "Cqd": 1e-12,     # |C q̇| ≤ 0.1 N m at |q̇| ≤ 3 rad/s (measured ~1e-16 at 1 rad/s)
            "qdd": 1e-10,     # cond(D) ≲ 10, |q̈| ≲ 1e2: the 1e-12 agreement of the parts grows
        }),
    "stewart": Case(
        seed=13, qd_max=0.3, u_max=100.0,
        free_q0=tuple(np.add(HOME_S, (0.02, -0.01, 0.015, 0.0, -0.02, 0.01))),
        free_qd0=(0.02, -0.01, 0.0, 0.015, -0.02, 0.01),
        # D's eigenvalues 2.1-81 kg at the goal: kp = 5000 N/m, kv = 1200 N s/m give damping ratios ≥ 0.94,
        # every mode decaying at ≥ 4 /s (the light ones overdamped), so 4 s shrink the 0.04 m step below 1e-8.
        pd=dict(law="pd_full_gravity", goal=tuple(np.add(HOME_S, (0.03, -0.02, 0.04, 0.01, -0.03, 0.02))),
                kp=(5000.0,) * 6, kv=(1200.0,) * 6, limit=1000.0, q0=HOME_S),
        tol={
            # C's Newton stops at max|φ| < newton_tol (1e-12 m); the numpy model's at 1e-14 m, and
            # the pose's sensitivity to the loops is ≲ 100 /m here: 1e-10 covers both
            "pose": 1e-10,    # m and (rotation entries) 1
            "close": 1e-12,   # m: the loop bound, the numpy model's legs at C's pose
            "D": 1e-10,       # |D| ≤ 45 kg: the q' error 1e-12 × D's sensitivity (measured 6.6e-13)
            "g": 1e-10,       # |g| ≤ 120 N (measured 1.1e-12)
            "V": 1e-10,       # J, |V| ~ 200 J (measured 1.8e-11 absolute)
            "Cqd": 1e-10,     # |C q̇| ≤ 200 N at 1 m/s (measured 2.2e-12)
            "qdd": 1e-9,      # the issue's bound; cond(D) ≲ 20 amplifies the parts' 1e-10
        }),
}


def _q_places(mech) -> list[int]:
    return [mech.coordinates.index(c) for c in mech.independent]


# ---- fixtures ---------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=sorted(SPATIAL_CASES))
def name(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def mech(name):
    return load(name)


@pytest.fixture(scope="module")
def case(name) -> Case:
    return SPATIAL_CASES[name]


@pytest.fixture(scope="module")
def lib(mech):
    return library_for(mech)


@pytest.fixture(scope="module")
def model(name):
    return ns.Spatial(name)


def _pose(name, sg):
    """The numpy model's platform pose: (position, rotation) at its σ."""
    return (sg["P"], np.eye(3)) if name == "delta" else (sg["pos"], sg["R"])


@pytest.fixture(scope="module")
def samples(name, mech, case, lib, model):
    """N_POINTS (q, q̇, u, q̈) in the numpy model's workspace near home, the C's outputs and the model's."""
    rng = np.random.default_rng(case.seed)
    q = np.array([model.random_q(rng) for _ in range(N_POINTS)])
    qd = rng.uniform(-case.qd_max, case.qd_max, q.shape)
    u = rng.uniform(-case.u_max, case.u_max, q.shape)
    qdd = rng.uniform(-QDD_MAX, QDD_MAX, q.shape)
    num = [model.model(q[i], qd[i]) for i in range(N_POINTS)]
    return dict(q=q, qd=qd, u=u, qdd=qdd, c=lib.model(q, qd), num=num)


def _stack(rows, key):
    return np.array([r[key] for r in rows])


# ---- the model at sampled points ----------------------------------------------------------------

def test_sigma_pose_and_closure(name, mech, case, lib, samples):
    """The C's σ: q passed through, the platform pose the numpy σ's, the numpy loops closed at it."""
    c, q = samples["c"], samples["q"]
    assert np.all(c["status"] == 0)
    assert np.array_equal(c["qp"][:, _q_places(mech)], q), "σ must pass the independent coordinates through"
    out, st = lib.outputs(q)
    assert np.all(st == 0)
    assert mech.output_columns[:3] == ("platform_x", "platform_y", "platform_z")
    pos, R = out[:, :3], out[:, 3:12].reshape(-1, 3, 3)
    ref = [_pose(name, r["sigma"]) for r in samples["num"]]
    report(name, "platform position vs numpy σ m", float(np.abs(pos - [p for p, _ in ref]).max()), case.tol["pose"])
    report(name, "platform rotation vs numpy σ", float(np.abs(R - [r for _, r in ref]).max()), case.tol["pose"])
    # the numpy model's own loop residual, evaluated at the C's pose (its elbows / legs from q)
    if name == "delta":
        worst = max(ns.delta_residual({"B": ns.delta_elbows(q[i]), "C": pos[i] + 0.05 * ns.delta_geometry()[1]})
                    for i in range(len(q)))
    else:
        worst = max(ns.stewart_residual({"pos": pos[i], "R": R[i], "s": q[i]}) for i in range(len(q)))
    report(name, "numpy loops at C's pose m", worst, case.tol["close"])
    det, st = lib.det(q)
    # one branch for all samples: one det sign, well away from DET_TOL
    assert np.all(st == 0) and len(set(np.sign(det))) == 1
    assert np.abs(det).min() > 100 * mech.singular_det_tol


def test_warm_start_follows_the_branch(name, mech, lib, samples):
    q, qp = samples["q"], samples["c"]["qp"]
    rng = np.random.default_rng(8)
    warm, res, st = lib.sigma_from(q, qp + rng.uniform(-1e-3, 1e-3, qp.shape))
    assert np.all(st == 0) and np.all(res < 1e-12)     # the residual bound the C promises (newton_tol)
    # two Newton solutions of one well-conditioned system, each ~newton_tol × |J_p⁻¹| from the exact one
    report(name, "sigma_from vs cold σ", float(np.abs(warm - qp).max()), 1e-9)


def test_mass_matrix(name, case, samples):
    D = samples["c"]["D"]
    # D_ij and D_ji are separate sums: rounding only, relative to |D|
    report(name, "|D − Dᵀ| / max|D|", float(np.abs(D - D.transpose(0, 2, 1)).max() / np.abs(D).max()), 1e-14)
    np.linalg.cholesky(D)                   # raises unless every D is positive definite
    report(name, "D vs numpy", rel(D, _stack(samples["num"], "D")), case.tol["D"])


def test_gravity_and_potential(name, case, lib, samples, model):
    g, st = lib.gravity(samples["q"])
    V, st_v = lib.potential(samples["q"])
    assert np.all(st == 0) and np.all(st_v == 0)
    ref = _stack(samples["num"], "g")
    report(name, "g (model) vs numpy", rel(samples["c"]["g"], ref), case.tol["g"])
    report(name, "g (gravity) vs numpy", rel(g, ref), case.tol["g"])
    report(name, "V vs numpy", rel(V, [model.potential(r["sigma"]) for r in samples["num"]]), case.tol["V"])


def test_coriolis(name, case, lib, samples):
    """C q̇ is unique and compared; the C matrix is not (any C with Ḋ − 2C skew will do): its own checks."""
    q, qd = samples["q"], samples["qd"]
    cq = samples["c"]["Cqdot"]
    report(name, "C q̇ vs numpy", rel(cq, _stack(samples["num"], "Cqd")), case.tol["Cqd"])
    C, st = lib.coriolis(q, qd)
    assert np.all(st == 0)
    # C and C q̇ are different expressions of one quantity: rounding, relative to |C| |q̇|
    scale = 1.0 + np.einsum("nij,nj->ni", np.abs(C), np.abs(qd))
    report(name, "C(q, q̇) q̇ vs C q̇", float(np.max(np.abs(np.einsum("nij,nj->ni", C, qd) - cq) / scale)), 1e-13)
    # Ḋ − 2C skew, Ḋ by central differences of the C's D along q̇ (ε = 1e-6: truncation ε² |D'''| and
    # rounding 1e-16 |D| / ε, so 1e-8 of max|Ḋ| + 1e-9 |D|, measured ≲ 1e-9)
    eps, k = 1e-6, 20
    Dp = lib.model(q[:k] + eps * qd[:k], qd[:k])["D"]
    Dm = lib.model(q[:k] - eps * qd[:k], qd[:k])["D"]
    Dd = (Dp - Dm) / (2 * eps)
    S = Dd - 2 * C[:k]
    skew = float(np.abs(S + S.transpose(0, 2, 1)).max() / (np.abs(Dd).max() + np.abs(samples["c"]["D"]).max()))
    report(name, "(Ḋ − 2C) + (Ḋ − 2C)ᵀ rel", skew, 1e-7)


def test_forward_dynamics(name, case, lib, samples, model):
    q, qd, u = samples["q"], samples["qd"], samples["u"]
    qdd, st = lib.forward_dynamics(q, qd, u)
    assert np.all(st == 0)
    ref = np.array([np.linalg.solve(r["D"], u[i] - r["Cqd"] - r["g"]) for i, r in enumerate(samples["num"])])
    scale = 1.0 + np.abs(ref).max(axis=1)
    report(name, "q̈ vs numpy (rel row max)", float((np.abs(qdd - ref).max(axis=1) / scale).max()), case.tol["qdd"])


def test_inverse_dynamics(name, case, lib, samples):
    q, qd, qdd = samples["q"], samples["qd"], samples["qdd"]
    u, st = lib.inverse_dynamics(q, qd, qdd)
    assert np.all(st == 0)
    D, Cqd, g = (_stack(samples["num"], k) for k in ("D", "Cqd", "g"))
    ref = np.einsum("nij,nj->ni", D, qdd) + Cqd + g
    # each part within its tolerance t (|a − b| ≤ t (1 + |b|)); u's bound is their propagation
    t = case.tol
    bound = t["D"] * np.einsum("nij,nj->ni", 1.0 + np.abs(D), np.abs(qdd)) + t["Cqd"] * (1.0 + np.abs(Cqd)) \
        + t["g"] * (1.0 + np.abs(g)) + 1e-15 * (1.0 + np.abs(ref))
    report(name, "u vs numpy (worst error / bound)", float(np.max(np.abs(u - ref) / bound)), 1.0)


# ---- runs on the C plant and controller ---------------------------------------------------------

def test_energy_and_closure_along_free_run(name, mech, case, lib):
    """1 s with u held at g(q0): a constant u is the force of the potential −uᵀq, so T + V − uᵀq is conserved."""
    binding = binding_of(lib)
    q0 = np.array(case.free_q0)
    u0, st = lib.gravity(q0[None])
    assert st[0] == 0
    plant = lib.plant(frictionless_plant(binding), list(q0), list(case.free_qd0))
    qs, qds = [plant.q], [plant.qdot]
    for _ in range(1000):          # 1 ms periods, RK4 at 1e-4 s
        assert plant.step(list(u0[0])) == 0
        qs.append(plant.q), qds.append(plant.qdot)
    q, qd = np.array(qs), np.array(qds)
    m = lib.model(q, qd)
    V, st = lib.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    E = T + V - q @ u0[0]
    print(f"\n  {name} free run: |q − q0| ≤ {np.abs(q - q0).max():.3f}, max T {T.max():.3e} J", end="")
    assert np.abs(q - q0).max() > 1e-3, "the run must move"
    # RK4 at h = 1e-4 s: globally ~1e-12 relative here; 1e-8 is the planar suite's bound
    report(name, "energy drift (rel to max T)", float(np.abs(E - E[0]).max() / T.max()), 1e-8)
    out, st = lib.outputs(q)
    assert np.all(st == 0)
    if name == "delta":
        worst = max(ns.delta_residual({"B": ns.delta_elbows(q[k]), "C": out[k, :3] + 0.05 * ns.delta_geometry()[1]})
                    for k in range(0, len(q), 10))
    else:
        worst = max(ns.stewart_residual({"pos": out[k, :3], "R": out[k, 3:12].reshape(3, 3), "s": q[k]})
                    for k in range(0, len(q), 10))
    report(name, "closure along run (numpy loops) m", worst, case.tol["close"])


def test_pd_converges(name, mech, case, lib):
    binding = binding_of(lib)
    pd = case.pd
    n = len(pd["goal"])
    c = binding.ControllerConfig(law=binding.LAWS[pd["law"]], velocity=binding.VELOCITY_MODES["exact"],
                                 rate_hz=1000.0, filter_cutoff_hz=100.0, encoder_counts=0,
                                 goal=vec(binding, *pd["goal"]), kp=vec(binding, *pd["kp"]),
                                 kv=vec(binding, *pd["kv"]), coulomb_feedforward=vec(binding, *[0.0] * n),
                                 torque_limit=vec(binding, *[pd["limit"]] * n))
    log, st, run_st = lib.simulate(c, frictionless_plant(binding), list(pd["q0"]), [0.0] * n, 4000)
    assert run_st == 0 and np.all(st == 0) and len(log) == 4000
    err, vel = np.abs(log[-1, 1:1 + n] - pd["goal"]).max(), np.abs(log[-1, 1 + n:1 + 2 * n]).max()
    print(f"\n  {name} PD ({pd['law']}): final |q − goal| {err:.3e}, |q̇| {vel:.3e}", end="")
    # exact gravity compensation: q_d is the only equilibrium; 4 s are ≥ 16 time constants (the case's note)
    assert err < 1e-6 and vel < 1e-5
