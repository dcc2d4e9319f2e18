"""test_slidercrank.py - the compiled slidercrank library against the independent generic numpy model.

q = (crank_angle); q' = (crank_angle, rod_angle, slider_x). The independent
sigma is the slider-crank closed form x = r cos q + sqrt(l^2 - r^2 sin^2 q) (no
code from C or codegen), polished by numeric_generic.sigma. Errors are |a - b| / (1 + |b|)
unless stated; angles are compared with the difference wrapped to (-pi, pi].
Worst errors are printed (pytest -s).
"""
import sys

import numpy as np
import pytest

import numeric_generic as ng
from codegen.spec import mechanism
from codegen.pipeline import library_for
from codegen.spec.mechanism import load as load_mechanism

MECH = mechanism.load("slidercrank")
N_POINTS = 200
R_CRANK, L_ROD = 0.1, 0.3          # m (slidercrank.toml); slider on the x axis through the pivot


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def _wrap(x):
    return np.pi - np.mod(np.pi - np.asarray(x, float), 2 * np.pi)


def _report(name, err, tol):
    print(f"\n  slidercrank {name:<28} worst {err:.3e}  (tol {tol:.0e})", end="")
    assert err <= tol, f"{name}: {err:.3e} > {tol:.0e}"


@pytest.fixture(scope="module")
def sc():
    return library_for(load_mechanism("slidercrank"))


@pytest.fixture(scope="module")
def binding(sc):
    return sys.modules[type(sc).__module__]


def independent_sigma(q):
    """q' on the branch with the slider at x > 0; also the other root's slider x (m)."""
    c, s = R_CRANK * np.cos(q), R_CRANK * np.sin(q)
    root = np.sqrt(L_ROD**2 - s**2)
    x = c + root
    guess = np.array([q, np.arctan2(-s, x - c) - q, x])
    return ng.sigma(MECH, [q], guess), c - root


@pytest.fixture(scope="module")
def samples(sc):
    """200 (q, qd, u) with sigma OK and |det| > 100 x the threshold; with C's and the numeric models."""
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, (4 * N_POINTS, 1))
    _, st = sc.sigma(q)
    det, _ = sc.det(q)
    keep = (st == 0) & (np.abs(det) > 100 * MECH.singular_det_tol)
    print(f"\n  slidercrank: {keep.sum()} of {len(q)} sampled q kept (l > r: all assemble)", end="")
    q = q[keep][:N_POINTS]
    qd = rng.uniform(-5.0, 5.0, q.shape)
    u = rng.uniform(-2.0, 2.0, q.shape)
    ind = [independent_sigma(x[0]) for x in q]
    qp_n = np.array([s for s, _ in ind])
    other_x = np.array([y for _, y in ind])
    num = [ng.reduced(MECH, q[i], qd[i], qp_n[i]) for i in range(len(q))]
    fd = np.array([ng.forward_dynamics_lagrange(MECH, q[i], qd[i], u[i], qp_n[i]) for i in range(len(q))])
    return dict(q=q, qd=qd, u=u, qp_n=qp_n, other_x=other_x, num=num, fd=fd, c=sc.model(q, qd))


def test_enough_samples(samples):
    assert len(samples["q"]) == N_POINTS


def test_numeric_jacobian_self_check(samples):
    # Analytic velocity-walk Jacobian vs complex step of phi: both exact, rounding only (~1e-16 m).
    err = max(np.abs(ng.phi_jacobian(MECH, x) - ng.phi_jacobian(MECH, x, "complex")).max() for x in samples["qp_n"])
    _report("phi_q analytic vs complex step", err, 1e-14)


def test_sigma_closes_and_matches(sc, samples):
    qp = samples["c"]["qp"]
    assert np.all(samples["c"]["status"] == 0)
    res = max(np.abs(ng.phi(MECH, x)).max() for x in qp)
    # Closed form on lengths <= 0.4 m: rounding ~1e-16 m; 1e-12 m is the brief's bound.
    _report("max|phi(C qp)| m", res, 1e-12)
    # Passive coordinates from the polished closed form (|phi| < 1e-14 m) amplified by |J_p^-1| <~ 3.6 /m.
    d = qp - samples["qp_n"]
    _report("qp angles vs independent rad", float(np.abs(_wrap(d[:, :2])).max()), 1e-12)
    _report("qp slider_x vs independent m", float(np.abs(d[:, 2]).max()), 1e-13)
    # The header promises dependent angles wrapped to (-pi, pi].
    assert np.all(np.abs(qp[:, 1]) <= np.pi)


def test_assembly_mode(sc, samples):
    """The slider is on the +x side of the crank pivot; the rule is meaningful: the other root has x < 0."""
    x = np.array([ng.point_position(MECH, p, "slider", "joint")[0] for p in samples["c"]["qp"]])
    other = samples["other_x"]
    print(f"\n  slidercrank slider x: chosen min {x.min():.4f} m, other branch max {other.max():.4f} m; "
          f"rule meaningful at {np.sum(other < 0)} of {len(x)}", end="")
    # Observed: with l = 3 r the roots are r cos q +- sqrt(l^2 - r^2 sin^2 q), always of opposite signs.
    assert np.all(x > 0) and np.all(other < 0)
    det, _ = sc.det(samples["q"])
    nd = np.array([ng.psi_det(MECH, p) for p in samples["qp_n"]])
    # One branch for all q (the rod is never vertical): one det sign; C's det equals det psi_q'.
    assert len(set(np.sign(det))) == 1
    _report("det vs numeric det psi", _rel(det, nd), 1e-13)


def test_mass_matrix(samples):
    D = samples["c"]["D"]
    assert np.all(D[:, 0, 0] > 0)    # 1x1: SPD means positive
    nD = np.array([r["D"] for r in samples["num"]])
    # rho^T D' rho, |D| <~ 0.011 kg m^2: rounding ~1e-18 plus qp error (<1e-15 rad) x dD/dq'; 100x margin.
    _report("D vs numeric (rel)", _rel(D, nD), 1e-15)


def test_gravity_and_potential(sc, samples):
    ng_g = np.array([r["g"] for r in samples["num"]])
    g, st = sc.gravity(samples["q"])
    assert np.all(st == 0)
    # |g| <~ 0.35 N m, sums of a few products: rounding ~1e-16 (the complex-step g' is exact).
    _report("g (model) vs numeric", _rel(samples["c"]["g"], ng_g), 1e-14)
    _report("g (gravity) vs numeric", _rel(g, ng_g), 1e-14)
    V, st = sc.potential(samples["q"])
    assert np.all(st == 0)
    _report("V vs numeric", _rel(V, [ng.potential(MECH, x) for x in samples["qp_n"]]), 1e-14)


def test_coriolis(sc, samples):
    nC = np.array([r["Cqd"] for r in samples["num"]])
    # Complex-step Lagrange route is exact to rounding; |Cqd| <~ 0.12 N m at |qd| <= 5 rad/s.
    _report("Cqd vs Lagrange route", _rel(samples["c"]["Cqdot"], nC), 1e-14)
    C, st = sc.coriolis(samples["q"], samples["qd"])
    assert np.all(st == 0)
    _report("C qd vs Cqdot", _rel(np.einsum("nij,nj->ni", C, samples["qd"]), samples["c"]["Cqdot"]), 1e-14)


def test_forward_dynamics(sc, samples):
    qdd, st = sc.forward_dynamics(samples["q"], samples["qd"], samples["u"])
    assert np.all(st == 0)
    # Saddle-point solve (condition <~ 2e3) vs D^-1(u - Cqd - g), |qdd| <~ 950 rad/s^2: cond x eps.
    scale = 1.0 + np.abs(samples["fd"]).max()
    _report("qdd vs saddle point (rel max)", float(np.abs(qdd - samples["fd"]).max() / scale), 1e-12)


def _frictionless(binding):
    z = (binding._D * binding.N)(0.0)
    return binding.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=z, coulomb=z, static_friction=z,
                               stribeck_velocity=0.05, smoothing_velocity=0.01)


def test_energy_and_closure_along_free_run(sc, binding):
    plant = sc.plant(_frictionless(binding), [0.3], [4.0])
    qs, qds, plant_qp = [plant.q], [plant.qdot], [np.array(plant.state.qp[:])]
    for _ in range(2000):       # 2 s of 1 ms periods, u = 0 held, RK4 at 1e-4 s
        assert plant.step([0.0]) == 0
        qs.append(plant.q), qds.append(plant.qdot), plant_qp.append(np.array(plant.state.qp[:]))
    q, qd = np.array(qs), np.array(qds)
    m = sc.model(q, qd)
    V, st = sc.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    E = T + V
    # V's zero is arbitrary, so the scale is the kinetic energy exchanged (max T).
    drift = float(np.abs(E - E[0]).max() / T.max())
    print(f"\n  slidercrank free run: q from {q.min():.2f} to {q.max():.2f} rad, max T {T.max():.4f} J", end="")
    # RK4 at h = 1e-4 s: local error ~h^5 |d^5 q/dt^5|, globally ~1e-12 relative here; 1e-8 is the spec.
    _report("energy drift (rel to max T)", drift, 1e-8)
    E_n = [ng.energy(MECH, q[k], qd[k], ng.sigma(MECH, q[k], m["qp"][k])) for k in range(0, len(q), 100)]
    _report("energy C vs numeric (rel)", _rel(E[::100], E_n), 1e-12)
    qp, st = sc.sigma(q)
    assert np.all(st == 0)
    _report("closure along run: sigma(q) m", max(np.abs(ng.phi(MECH, x)).max() for x in qp), 1e-12)
    _report("closure along run: plant qp m", max(np.abs(ng.phi(MECH, x)).max() for x in plant_qp), 1e-12)


def test_pd_simple_gravity_converges(sc, binding):
    arr = lambda x: (binding._D * binding.N)(x)  # noqa: E731
    goal = 1.2
    c = binding.ControllerConfig(law=binding.LAWS["pd_simple_gravity"], velocity=binding.VELOCITY_MODES["exact"],
                                 rate_hz=1000.0, filter_cutoff_hz=100.0, encoder_counts=0, goal=arr(goal),
                                 kp=arr(2.0), kv=arr(0.3), coulomb_feedforward=arr(0.0), torque_limit=arr(5.0))
    log, st, run_st = sc.simulate(c, _frictionless(binding), [-0.5], [0.0], 4000)
    assert run_st == 0 and np.all(st == 0) and len(log) == 4000
    err, vel = abs(log[-1, 1] - goal), abs(log[-1, 2])
    print(f"\n  slidercrank PD simple gravity: final |q - goal| {err:.3e} rad, |qd| {vel:.3e} rad/s", end="")
    # Gravity at the goal: q_d is an equilibrium, the only one as kp = 2 > max|dg/dq| ~ 0.4 N m/rad;
    # after 4 s (~15 time constants) the error has decayed by far more than 1e-6 of the 1.7 rad step.
    assert err < 1e-6 and vel < 1e-5
